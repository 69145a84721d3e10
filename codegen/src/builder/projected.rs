//! Emitting the projected equations of a variant: straight-line sums of monomials of `z`
//! with every coefficient rounded once, a shared table of monomials (each the product of
//! a lower one and one variable), and the `ritz::ProjectedEquations` impl.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};
use ritz::GroupKind;

use crate::emit::{self, Runtime};
use crate::projection::{ExactPoly, Projection};
use crate::qpoly::Monomial;
use crate::rational::{self, Rational};

/// The emitted projected equations of one variant.
pub(super) struct EmittedProjection {
    /// Items of the variant's inherent impl.
    pub items: TokenStream,
    /// The `ProjectedEquations` impl.
    pub trait_impl: TokenStream,
    /// Statements behind the placeholders.
    pub bodies: Vec<(usize, String)>,
    /// Operations of `values` and of `tangent`.
    pub operations: (usize, usize),
    /// Monomials of the tangent's table.
    pub monomials: usize,
}

/// One function's straight-line body.
struct Body {
    text: String,
    operations: usize,
    monomials: usize,
}

/// A polynomial in `q` alone, normalised so that its first coefficient is `+1`.
type QPart = Vec<(Monomial, Rational)>;

/// The monomial `z^e` as a product chain: each monomial of degree ≥ 2 is a lower one
/// times one variable; returns the names in order of definition.
struct MonomialTable {
    names: BTreeMap<Monomial, String>,
    text: String,
    operations: usize,
    prefix: char,
}

impl MonomialTable {
    fn new(prefix: char) -> MonomialTable {
        MonomialTable {
            names: BTreeMap::new(),
            text: String::new(),
            operations: 0,
            prefix,
        }
    }

    /// Defines every monomial of `used` and the lower ones it is built from.
    fn define(&mut self, used: impl IntoIterator<Item = Monomial>) {
        let mut needed: BTreeSet<Monomial> = BTreeSet::new();
        for mut m in used {
            while m.degree() > 1 && needed.insert(m.clone()) {
                let last = m.0.iter().rposition(|&e| e > 0).expect("degree > 1");
                m.0[last] -= 1;
            }
        }
        // BTreeSet order is by degree first: parents come before children.
        for m in &needed {
            let last = m.0.iter().rposition(|&e| e > 0).expect("degree > 1");
            let mut parent = m.clone();
            parent.0[last] -= 1;
            let name = format!("{}{}", self.prefix, self.names.len());
            let _ = writeln!(self.text, "let {name} = {} * z{last};", self.name(&parent));
            self.operations += 1;
            self.names.insert(m.clone(), name);
        }
    }

    /// The name of a monomial (`""` for 1, `z7` for a variable).
    fn name(&self, m: &Monomial) -> String {
        match m.degree() {
            0 => String::new(),
            1 => format!("z{}", m.0.iter().position(|&e| e > 0).expect("degree 1")),
            _ => self.names[m].clone(),
        }
    }
}

/// Appends `± c · factor` to `sum`, counting operations (`factor` empty: the constant).
fn push_term(sum: &mut String, value: f64, factor: &str, operations: &mut usize) {
    let negative = value < 0.0;
    let magnitude = rational::f64_literal(value.abs());
    let term = match (factor.is_empty(), magnitude.as_str()) {
        (true, _) => magnitude,
        (false, "1.0") => factor.to_string(),
        (false, _) => {
            *operations += 1;
            format!("{magnitude} * {factor}")
        }
    };
    if sum.is_empty() {
        if negative {
            *operations += 1;
            sum.push('-');
        }
        sum.push_str(&term);
    } else {
        *operations += 1;
        let _ = write!(sum, " {} {term}", if negative { '-' } else { '+' });
    }
}

/// The body that writes `outputs`, factored by the variables after `q`: each output
/// `P(z) = Σ_β y^β C_β(q)` (`y` = everything but `q`), every distinct `C_β` (up to its
/// scale) computed once — so `M_ik = M_ki` and the `q̇`/`q̈` derivatives, which reuse
/// the coefficients of the values, cost nothing extra.
fn body(outputs: &[(String, &ExactPoly)], n: usize) -> Body {
    let split = |m: &Monomial| -> (Monomial, Monomial) {
        let mut q = m.clone();
        let mut y = m.clone();
        q.0[n..].iter_mut().for_each(|e| *e = 0);
        y.0[..n].iter_mut().for_each(|e| *e = 0);
        (q, y)
    };
    // Interned coefficient polynomials and, per output, its terms (y^β, scale, index).
    let mut parts: Vec<QPart> = Vec::new();
    let mut index: BTreeMap<Vec<(Vec<u8>, String)>, usize> = BTreeMap::new();
    let mut factored: Vec<Vec<(Monomial, Rational, usize)>> = Vec::new();
    for (_, poly) in outputs {
        let mut by_y: BTreeMap<Monomial, QPart> = BTreeMap::new();
        for (m, c) in poly.iter() {
            let (q, y) = split(m);
            by_y.entry(y).or_default().push((q, c.clone()));
        }
        let mut terms = Vec::new();
        for (y, mut part) in by_y {
            part.sort_by(|a, b| a.0.cmp(&b.0));
            let lead = part[0].1.clone();
            for term in &mut part {
                term.1 = &term.1 / &lead;
            }
            let key: Vec<(Vec<u8>, String)> = part
                .iter()
                .map(|(m, c)| (m.0.clone(), rational::to_exact_string(c)))
                .collect();
            let k = *index.entry(key).or_insert_with(|| {
                parts.push(part);
                parts.len() - 1
            });
            terms.push((y, lead, k));
        }
        factored.push(terms);
    }
    let mut operations = 0;
    let mut variables: BTreeSet<usize> = BTreeSet::new();
    for (_, poly) in outputs {
        for (m, _) in poly.iter() {
            variables.extend(
                m.0.iter()
                    .enumerate()
                    .filter(|(_, e)| **e > 0)
                    .map(|(i, _)| i),
            );
        }
    }
    let mut text = String::new();
    for i in &variables {
        let _ = writeln!(text, "let z{i} = z[{i}];");
    }
    let mut q_table = MonomialTable::new('m');
    q_table.define(parts.iter().flatten().map(|(m, _)| m.clone()));
    let mut y_table = MonomialTable::new('y');
    y_table.define(factored.iter().flatten().map(|(y, _, _)| y.clone()));
    text.push_str(&q_table.text);
    text.push_str(&y_table.text);
    operations += q_table.operations + y_table.operations;
    // A coefficient that is a single constant (`1`) needs no name.
    let constant_part = |k: usize| parts[k].len() == 1 && parts[k][0].0.degree() == 0;
    for (k, part) in parts.iter().enumerate() {
        if constant_part(k) {
            continue;
        }
        let mut sum = String::new();
        for (m, c) in part {
            push_term(
                &mut sum,
                rational::to_f64(c),
                &q_table.name(m),
                &mut operations,
            );
        }
        let _ = writeln!(text, "let c{k} = {sum};");
    }
    for ((target, _), terms) in outputs.iter().zip(&factored) {
        let mut sum = String::new();
        for (y, lead, k) in terms {
            let y_name = y_table.name(y);
            let factor = match (y_name.is_empty(), constant_part(*k)) {
                (true, true) => String::new(),
                (true, false) => format!("c{k}"),
                (false, true) => y_name,
                (false, false) => {
                    operations += 1;
                    format!("{y_name} * c{k}")
                }
            };
            push_term(&mut sum, rational::to_f64(lead), &factor, &mut operations);
        }
        let _ = writeln!(text, "{target} = {sum};");
    }
    Body {
        text,
        operations,
        monomials: q_table.names.len() + y_table.names.len() + variables.len(),
    }
}

fn group_tokens(kind: GroupKind, rt: &Runtime) -> TokenStream {
    match kind {
        GroupKind::BeamTranslation => quote!(#rt::GroupKind::BeamTranslation),
        GroupKind::PayloadTranslation => quote!(#rt::GroupKind::PayloadTranslation),
        GroupKind::BeamRotary(c) => {
            let c = Literal::usize_unsuffixed(c);
            quote!(#rt::GroupKind::BeamRotary(#c))
        }
        GroupKind::PayloadRotary(c) => {
            let c = Literal::usize_unsuffixed(c);
            quote!(#rt::GroupKind::PayloadRotary(#c))
        }
        GroupKind::DeadLoad => quote!(#rt::GroupKind::DeadLoad),
        GroupKind::FollowerLoad => quote!(#rt::GroupKind::FollowerLoad),
    }
}

/// Emits, for each group `g`, `projected_forces_g` (rows `0..n`),
/// `projected_forces_tangent_g` (with their derivatives), `projected_hub_g` and
/// `projected_hub_tangent_g` (the hub row), `projected_values_g` (the energy and moment
/// rows), and the `ProjectedEquations` impl dispatching on the group.
pub(super) fn emit_projection(
    projection: &Projection,
    type_name: &proc_macro2::Ident,
    runtime: &Runtime,
) -> EmittedProjection {
    let rt = runtime;
    let variables = projection.variables;
    let d = variables.differentiated();
    let total = Literal::usize_unsuffixed(variables.total());
    let rows = projection.rows();
    let rows_lit = Literal::usize_unsuffixed(rows);
    let jacobian_len = Literal::usize_unsuffixed(rows * d);
    let mut items = TokenStream::new();
    let mut bodies = Vec::new();
    let mut groups = TokenStream::new();
    let (mut forces_arms, mut forces_tangent_arms, mut hub_arms, mut hub_tangent_arms) = (
        TokenStream::new(),
        TokenStream::new(),
        TokenStream::new(),
        TokenStream::new(),
    );
    let mut values_arms = TokenStream::new();
    let (mut operations_values, mut operations_tangent, mut monomials) = (0, 0, 0);
    let mut row = 0;
    for (g, (kind, group_rows)) in projection.groups.iter().enumerate() {
        let kind_tokens = group_tokens(*kind, rt);
        let first = Literal::usize_unsuffixed(row);
        let zero = group_rows.iter().all(|r| r.value.is_empty());
        groups.extend(quote!(#rt::Group { kind: #kind_tokens, first_row: #first, zero: #zero },));
        // Rows 0..n are forces; a differentiated row after them is the hub row.
        let (mut forces, mut forces_tangent, mut hub, mut hub_tangent, mut values) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (i, r) in group_rows.iter().enumerate() {
            let (value_list, tangent_list) = match (&r.derivatives, i < variables.n) {
                (None, _) => (&mut values, None),
                (Some(_), true) => (&mut forces, Some(&mut forces_tangent)),
                (Some(_), false) => (&mut hub, Some(&mut hub_tangent)),
            };
            if !r.value.is_empty() {
                value_list.push((format!("values[{row}]"), &r.value));
            }
            if let Some(list) = tangent_list {
                if !r.value.is_empty() {
                    list.push((format!("values[{row}]"), &r.value));
                }
                for (var, poly) in r.derivatives.iter().flatten().enumerate() {
                    if !poly.is_empty() {
                        list.push((format!("jacobian[{}]", row * d + var), poly));
                    }
                }
            }
            row += 1;
        }
        let g_lit = Literal::usize_unsuffixed(g);
        for (stem, outputs, arms) in [
            ("forces", &forces, &mut forces_arms),
            ("forces_tangent", &forces_tangent, &mut forces_tangent_arms),
            ("hub", &hub, &mut hub_arms),
            ("hub_tangent", &hub_tangent, &mut hub_tangent_arms),
            ("values", &values, &mut values_arms),
        ] {
            let body = body(outputs, variables.n);
            match stem {
                "forces" | "values" => operations_values += body.operations,
                "forces_tangent" => {
                    operations_tangent += body.operations;
                    monomials = monomials.max(body.monomials);
                }
                _ => {}
            }
            let id = emit::next_body_id();
            bodies.push((id, body.text));
            let placeholder = Literal::usize_unsuffixed(id);
            let name = format_ident!("projected_{stem}_{g}");
            let doc = format!(
                " Group {g} ({kind:?}), {stem}: {} operations.",
                body.operations
            );
            let tangent = stem.ends_with("tangent");
            let jacobian_param = tangent.then(|| quote!(, jacobian: &mut [f64; #jacobian_len]));
            items.extend(quote! {
                #[doc = #doc]
                pub fn #name(z: &[f64; #total], values: &mut [f64; #rows_lit] #jacobian_param) {
                    __ritz_body!(#placeholder);
                }
            });
            let call = if tangent {
                quote!(Self::#name(z, values, jacobian))
            } else {
                quote!(Self::#name(z, values))
            };
            arms.extend(quote!(#g_lit => #call,));
        }
    }
    let n = Literal::usize_unsuffixed(variables.n);
    let base = match variables.base {
        ritz::BaseClass::Planar => quote!(#rt::BaseClass::Planar),
        ritz::BaseClass::General => quote!(#rt::BaseClass::General),
    };
    let group_count = Literal::usize_unsuffixed(projection.groups.len());
    let (ops_values, ops_tangent, monomials_lit) = (
        Literal::usize_unsuffixed(operations_values),
        Literal::usize_unsuffixed(operations_tangent),
        Literal::usize_unsuffixed(monomials),
    );
    let trait_impl = quote! {
        impl #rt::ProjectedEquations for #type_name {
            fn layout(&self) -> &'static #rt::ProjectedLayout {
                static GROUPS: [#rt::Group; #group_count] = [#groups];
                static LAYOUT: #rt::ProjectedLayout = #rt::ProjectedLayout {
                    variables: #rt::ProjectedVariables { n: #n, base: #base },
                    groups: &GROUPS,
                    rows: #rows_lit,
                    monomials: #monomials_lit,
                    operations_values: #ops_values,
                    operations_tangent: #ops_tangent,
                };
                &LAYOUT
            }
            fn forces(&self, group: usize, z: &[f64], values: &mut [f64]) {
                let (z, values) = (#rt::support::fixed(z), #rt::support::fixed_mut(values));
                match group { #forces_arms _ => panic!("no group {group}") }
            }
            fn forces_tangent(&self, group: usize, z: &[f64], values: &mut [f64], jacobian: &mut [f64]) {
                let (z, values, jacobian) = (#rt::support::fixed(z), #rt::support::fixed_mut(values), #rt::support::fixed_mut(jacobian));
                match group { #forces_tangent_arms _ => panic!("no group {group}") }
            }
            fn hub(&self, group: usize, z: &[f64], values: &mut [f64]) {
                let (z, values) = (#rt::support::fixed(z), #rt::support::fixed_mut(values));
                match group { #hub_arms _ => panic!("no group {group}") }
            }
            fn hub_tangent(&self, group: usize, z: &[f64], values: &mut [f64], jacobian: &mut [f64]) {
                let (z, values, jacobian) = (#rt::support::fixed(z), #rt::support::fixed_mut(values), #rt::support::fixed_mut(jacobian));
                match group { #hub_tangent_arms _ => panic!("no group {group}") }
            }
            fn energies(&self, group: usize, z: &[f64], values: &mut [f64]) {
                let (z, values) = (#rt::support::fixed(z), #rt::support::fixed_mut(values));
                match group { #values_arms _ => panic!("no group {group}") }
            }
        }
    };
    EmittedProjection {
        items,
        trait_impl,
        bodies,
        operations: (operations_values, operations_tangent),
        monomials,
    }
}
