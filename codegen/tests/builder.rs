//! The builder's parallel generation: listed expanded orders, their errors, and
//! byte-for-byte reproducible output whatever the scheduling.

use ritz_codegen::{CodegenError, Field, Model, Strategy};

fn planar(name: &str) -> Model {
    Model::new(name)
        .fields([Field::K3, Field::Phi12])
        .modes(2)
        .orders(1..=4)
        .strategy(Strategy::Both)
}

#[test]
fn listed_expanded_orders_are_exactly_the_expanded_variants() {
    let model = planar("listed")
        .expanded_orders([1, 3])
        .generate()
        .expect("generates");
    let expanded: Vec<usize> = model
        .variants
        .iter()
        .filter(|v| v.path == ritz_codegen::Path::Expanded)
        .map(|v| v.order)
        .collect();
    let recursive: Vec<usize> = model
        .variants
        .iter()
        .filter(|v| v.path == ritz_codegen::Path::Recursive)
        .map(|v| v.order)
        .collect();
    assert_eq!(expanded, [1, 3]);
    assert_eq!(recursive, [1, 2, 3, 4]);
}

#[test]
fn a_listed_order_over_the_budget_is_an_error_naming_it() {
    // Orders 3 and 4 both exceed 500 operations; the lower one is reported.
    let Err(error) = planar("budget")
        .expanded_orders(1..=4)
        .expanded_budget(500)
        .generate()
    else {
        panic!("orders 3 and 4 exceed a budget of 500 operations");
    };
    let text = error.to_string();
    assert!(
        matches!(
            error,
            CodegenError::ExpandedOverBudget {
                order: 3,
                budget: 500,
                ..
            }
        ),
        "{text}"
    );
    assert!(
        text.contains("order 3") && text.contains("budget of 500"),
        "{text}"
    );
}

#[test]
fn an_expanded_order_outside_the_model_is_an_error() {
    let Err(error) = planar("outside").expanded_orders([2, 7]).generate() else {
        panic!("order 7 is not among orders 1..=4");
    };
    assert!(matches!(error, CodegenError::ExpandedOrder(7)), "{error}");
}

#[test]
fn strategy_expanded_reports_the_lowest_order_over_the_limit() {
    // Order 3's largest function needs 216 operations, order 4's more: both jobs fail,
    // in parallel; the lower order is the one reported.
    let Err(error) = planar("limit")
        .strategy(Strategy::Expanded)
        .operation_limit(150)
        .generate()
    else {
        panic!("orders 3 and 4 exceed 150 operations in one function");
    };
    assert!(
        matches!(
            error,
            CodegenError::ExpandedTooLarge {
                order: 3,
                limit: 150,
                ..
            }
        ),
        "{error}"
    );
}

/// Jobs run on several threads in whatever order they are taken: the files must not
/// depend on it.
#[test]
fn generation_is_reproducible() {
    let build = || {
        planar("again")
            .expanded_orders(1..=3)
            .magnus([4], [1, 2])
            .generate()
            .expect("generates")
            .single_file()
    };
    let first = build();
    for _ in 0..3 {
        assert_eq!(build(), first);
    }
    // The bodies were put back: no placeholder survives, and the file parses.
    assert!(!first.contains("__ritz_body"));
    syn::parse_file(&first).expect("the generated file parses");
}
