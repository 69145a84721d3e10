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

/// `Conflict` naming `first` and `second`, else a panic showing what came instead.
fn assert_conflict(result: Result<ritz_codegen::GeneratedModel, CodegenError>, pair: [&str; 2]) {
    match result {
        Err(CodegenError::Conflict { first, second, .. }) => {
            assert_eq!([first, second], pair, "the conflict names both settings")
        }
        Err(other) => panic!("expected a conflict of {pair:?}, got: {other}"),
        Ok(_) => panic!("expected a conflict of {pair:?}, but the model generated"),
    }
}

fn small(name: &str) -> Model {
    Model::new(name).fields([Field::K3]).modes(1)
}

#[test]
fn dynamics_with_the_expanded_strategy_is_rejected_in_either_order() {
    let pair = ["dynamics(true)", "strategy(Strategy::Expanded)"];
    assert_conflict(
        small("dyn")
            .dynamics(true)
            .strategy(Strategy::Expanded)
            .generate(),
        pair,
    );
    assert_conflict(
        small("dyn")
            .strategy(Strategy::Expanded)
            .dynamics(true)
            .generate(),
        pair,
    );
    let Err(error) = small("dyn")
        .dynamics(true)
        .strategy(Strategy::Expanded)
        .generate()
    else {
        unreachable!()
    };
    assert!(
        error
            .to_string()
            .contains("only the recursive strategy has the dynamics stage"),
        "{error}"
    );
}

#[test]
fn auto_for_with_order_or_orders_is_rejected_in_either_order() {
    assert_conflict(
        small("auto").order(3).auto_for(1e-6, 1.0).generate(),
        ["order", "auto_for"],
    );
    assert_conflict(
        small("auto").auto_for(1e-6, 1.0).order(3).generate(),
        ["order", "auto_for"],
    );
    assert_conflict(
        small("auto").auto_for(1e-6, 1.0).orders([2, 3]).generate(),
        ["orders", "auto_for"],
    );
    assert_conflict(
        small("auto")
            .order_for(1e-6, 1.0)
            .auto_for(1e-6, 1.0)
            .generate(),
        ["order_for", "auto_for"],
    );
}

#[test]
fn auto_for_with_a_strategy_or_magnus_is_rejected() {
    assert_conflict(
        small("auto")
            .auto_for(1e-6, 1.0)
            .strategy(Strategy::Recursive)
            .generate(),
        ["strategy(Strategy::Recursive)", "auto_for"],
    );
    assert_conflict(
        small("auto")
            .magnus([4], [1])
            .auto_for(1e-6, 1.0)
            .generate(),
        ["magnus", "auto_for"],
    );
    // `Strategy::Auto` is what `auto_for` does anyway.
    small("auto")
        .strategy(Strategy::Auto)
        .auto_for(1e-3, 0.5)
        .generate()
        .expect("Strategy::Auto agrees with auto_for");
}

/// An `order_for` that found no order, then a valid `order`: before, the stale tolerance
/// error surfaced (and the other call order generated order 3). Both orders of the calls
/// are now the same conflict.
#[test]
fn order_for_with_order_is_a_conflict_not_a_stale_tolerance_error() {
    for result in [
        small("stale").order_for(-1.0, 1.0).order(3).generate(),
        small("stale").order(3).order_for(-1.0, 1.0).generate(),
        small("stale").order_for(1e-6, 1.0).order(3).generate(),
    ] {
        assert_conflict(result, ["order", "order_for"]);
    }
    // The same setter again replaces what it recorded: the last `order_for` counts.
    let model = small("again")
        .order_for(-1.0, 1.0)
        .order_for(1e-6, 1.0)
        .generate()
        .expect("the valid order_for replaces the invalid one");
    assert_eq!(model.preferred.len(), 1);
    assert_eq!(model.preferred[0].0, 9, "order 9 meets 1e-6 at 1 rad");
}

/// Settings that used to be resolved by the order of the calls give the same files in
/// either order.
#[test]
fn the_order_of_the_calls_does_not_matter() {
    let same = |a: Model, b: Model| {
        assert_eq!(
            a.generate().expect("generates").single_file(),
            b.generate().expect("generates").single_file()
        );
    };
    let planar = || {
        Model::new("calls")
            .fields([Field::K3, Field::Phi12])
            .modes(2)
            .orders([1, 2])
    };
    same(
        planar().dynamics(true).strategy(Strategy::Both),
        planar().strategy(Strategy::Both).dynamics(true),
    );
    same(
        planar().dynamics(true).strategy(Strategy::Auto),
        planar().strategy(Strategy::Auto).dynamics(true),
    );
    same(
        planar().dynamics(true).dynamics(false),
        planar()
            .strategy(Strategy::Recursive)
            .dynamics(false)
            .strategy(Strategy::Auto),
    );
    same(
        Model::new("calls")
            .field(Field::Phi12, ritz_codegen::Basis::Legendre, 2)
            .fields([Field::K3]),
        Model::new("calls").fields([Field::K3]).field(
            Field::Phi12,
            ritz_codegen::Basis::Legendre,
            2,
        ),
    );
}

#[test]
fn the_runtime_crate_path_is_configurable() {
    let model = || {
        Model::new("reexport")
            .fields([Field::K3, Field::Phi12])
            .modes(1)
            .orders([1, 2])
            .magnus([4], [1])
    };
    let default = model().generate().expect("generates").single_file();
    let explicit = model()
        .runtime_crate("::ritz")
        .generate()
        .expect("generates")
        .single_file();
    assert_eq!(explicit, default, "`::ritz` is the default");
    let custom = model()
        .runtime_crate("::my_reexport::ritz")
        .generate()
        .expect("generates")
        .single_file();
    let uses = default.matches("::ritz::").count();
    assert!(
        default.contains("::ritz::se3::"),
        "Magnus calls the runtime's se3"
    );
    assert_eq!(custom.matches("::my_reexport::ritz::").count(), uses);
    assert_eq!(
        custom.matches("::ritz::").count(),
        uses,
        "no `::ritz::` left"
    );
    syn::parse_file(&custom).expect("the file with the custom path parses");
    for bad in ["", "::ritz<u8>", "not a path", "::ritz::"] {
        let Err(error) = model().runtime_crate(bad).generate() else {
            panic!("{bad:?} is not a runtime crate path");
        };
        assert!(
            matches!(error, CodegenError::RuntimeCrate(_)),
            "{bad:?}: {error}"
        );
    }
}

#[test]
fn every_order_has_a_stable_name_and_auto_for_a_chosen_one() {
    let model = Model::new("names")
        .fields([Field::K3, Field::Phi12])
        .modes(2)
        .orders([1, 3])
        .generate()
        .expect("generates");
    let file = model.single_file();
    for &(order, path) in &model.preferred {
        let target = format!(
            "{}{order}",
            if path == ritz_codegen::Path::Expanded {
                "Expanded"
            } else {
                "Recursive"
            }
        );
        assert!(
            file.contains(&format!("pub type Order{order} = {target};")),
            "order {order}"
        );
    }
    assert_eq!(model.preferred.len(), 2);
    assert!(
        !file.contains("pub type Chosen"),
        "Chosen only with auto_for"
    );

    let auto = Model::new("names")
        .fields([Field::K3, Field::Phi12])
        .modes(2)
        .auto_for(1e-3, 2.0)
        .generate()
        .expect("generates");
    let chosen = auto.variants[0].type_name();
    assert!(
        auto.single_file()
            .contains(&format!("pub type Chosen = {chosen};")),
        "{chosen}"
    );
}

#[test]
fn the_model_module_allows_lints() {
    let file = small("lints").generate().expect("generates").single_file();
    let attribute = format!("{}\npub mod lints {{", ritz_codegen::builder::ALLOW_LINTS);
    assert!(
        file.contains(&attribute),
        "{}",
        &file[..400.min(file.len())]
    );
    assert!(ritz_codegen::builder::ALLOW_LINTS.contains("clippy::all"));
}
