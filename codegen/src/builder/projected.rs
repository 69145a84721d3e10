//! Emitting the projected equations of a variant: straight-line sums of monomials of `z`
//! with every coefficient rounded once, a shared table of monomials (each the product of
//! a lower one and one variable), and the `ritz::ProjectedEquations` impl.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};
use ritz::GroupKind;

use crate::emit::{self, Runtime};
use crate::projection::{ExactPoly, Poly, Projection, Station, reduce};
use crate::qpoly::Monomial;
use crate::rational;
use crate::ring::{Coefficient, Scalar};
use crate::series::CoordinateSpec;
use crate::xipoly::XiPoly;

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

/// A polynomial in `q` alone, normalised so that its first coefficient is `+1`: each
/// coefficient the exact quotient `c_α / c_lead`, rounded once to `f64` (all that the
/// emitted code and the tables read).
type QPart = Vec<(Monomial, f64)>;

/// A term `scale · y^β · C_part` of a factored output: `(y^β, scale, part)`, the scale
/// (the exact leading coefficient) rounded once.
type FactoredTerm = (Monomial, f64, usize);

/// Where an output goes: the value array or the Jacobian array, at an index.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Target {
    Value(usize),
    Jacobian(usize),
}

/// A function's outputs factored by the variables after `q`: each output
/// `P(z) = Σ_β y^β C_β(q)` (`y` = everything but `q`), every distinct `C_β` (up to its
/// scale) once — so `M_ik = M_ki` and the `q̇`/`q̈` derivatives, which reuse the
/// coefficients of the values, cost nothing extra.
pub(crate) struct Factored {
    /// The variables read.
    variables: BTreeSet<usize>,
    /// Monomials of degree ≥ 2 in `q`, then in `y`, each after the one it extends: (the
    /// monomial, its parent, the variable that extends it).
    q_monomials: Vec<(Monomial, Monomial, usize)>,
    y_monomials: Vec<(Monomial, Monomial, usize)>,
    /// The distinct coefficient polynomials.
    parts: Vec<QPart>,
    /// Per output: its target and terms `(y^β, scale, part)`.
    outputs: Vec<(Target, Vec<FactoredTerm>)>,
}

/// The monomials of degree ≥ 2 needed to build `used`, each after its parent (the
/// monomial with its last variable's exponent lowered), with that variable.
fn chains(used: impl IntoIterator<Item = Monomial>) -> Vec<(Monomial, Monomial, usize)> {
    let mut needed: rustc_hash::FxHashSet<Monomial> = rustc_hash::FxHashSet::default();
    for mut m in used {
        let mut degree = m.degree();
        while degree > 1 && !needed.contains(&m) {
            needed.insert(m.clone());
            let last = m.0.iter().rposition(|&e| e > 0).expect("degree > 1");
            m.0[last] -= 1;
            degree -= 1;
        }
    }
    // Monomial order is by degree first: parents come before children (each degree
    // computed once; the keys are distinct, so the unstable sort is the order itself).
    let mut needed: Vec<(usize, Monomial)> = needed.into_iter().map(|m| (m.degree(), m)).collect();
    needed.sort_unstable_by(|a, b| monomial_order((&a.1.0, a.0), (&b.1.0, b.0)));
    needed
        .into_iter()
        .map(|(_, m)| {
            let last = m.0.iter().rposition(|&e| e > 0).expect("degree > 1");
            let mut parent = m.clone();
            parent.0[last] -= 1;
            (m, parent, last)
        })
        .collect()
}

/// A hash of a normalised part: its monomials' exponents in `q` and the leading 20 bits of
/// its coefficients' significands, so that parts equal within [`Scalar::SHARED_WITHIN`]
/// almost always meet (values a few ulps apart straddle a 2^-20 boundary about once in
/// 10^7; the parts are then compared in full).
fn fingerprint<'a>(part: impl Iterator<Item = (&'a [u8], &'a f64)>) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut hasher = rustc_hash::FxHasher::default();
    for (m, c) in part {
        m.hash(&mut hasher);
        (c.to_bits() >> 32).hash(&mut hasher);
    }
    hasher.finish()
}

/// [`Monomial`]'s order on exponent slices of the same length whose degrees are given.
fn monomial_order(a: (&[u8], usize), b: (&[u8], usize)) -> std::cmp::Ordering {
    a.1.cmp(&b.1).then_with(|| b.0.cmp(a.0))
}

/// The exponents `e` as a monomial in `total` variables, after `offset` zeros (a part in
/// `y` alone) or followed by zeros (a part in `q` alone).
fn padded(offset: usize, e: &[u8], total: usize) -> Monomial {
    let mut exponents = vec![0; total];
    exponents[offset..offset + e.len()].copy_from_slice(e);
    Monomial(exponents)
}

pub(crate) fn factor<S: Scalar>(outputs: &[(Target, &Poly<S>)], n: usize) -> Factored {
    factor_outputs(outputs, n).with_chains()
}

/// One term group of an output prepared for [`factor_outputs`]: its exponents in `y`,
/// its lead coefficient, its terms in `q` (sorted) with their coefficients normalised by
/// the lead, and their fingerprint.
struct Prepared<'a, S> {
    y: &'a [u8],
    lead: &'a S,
    exact: Vec<QTerm<'a, S>>,
    normalised: Vec<f64>,
    fingerprint: u64,
}

/// A term's exponents in `q`, their degree and its coefficient (borrowed).
type QTerm<'a, S> = (&'a [u8], usize, &'a S);
/// A group's exponents in `y`, their degree and its terms.
type YGroup<'a, S> = (&'a [u8], usize, Vec<QTerm<'a, S>>);

/// The term groups of one output polynomial, by their monomial in `y` in a BTreeMap's
/// order (the work of [`factor_outputs`] that needs no other output), the variables it
/// reads and the number of variables.
fn prepare<S: Scalar>(poly: &Poly<S>, n: usize) -> (Vec<Prepared<'_, S>>, Vec<bool>, usize) {
    let degree = |e: &[u8]| e.iter().map(|&x| usize::from(x)).sum::<usize>();
    let mut read: Vec<bool> = Vec::new();
    let mut by_y: rustc_hash::FxHashMap<&[u8], Vec<QTerm<'_, S>>> =
        rustc_hash::FxHashMap::default();
    let mut total = 0;
    for (m, c) in poly.iter() {
        total = m.0.len();
        if read.len() < total {
            read.resize(total, false);
        }
        for (r, &e) in read.iter_mut().zip(&m.0) {
            *r |= e > 0;
        }
        let (q, y) = m.0.split_at(n);
        by_y.entry(y).or_default().push((q, degree(q), c));
    }
    let mut by_y: Vec<YGroup<'_, S>> = by_y.into_iter().map(|(y, t)| (y, degree(y), t)).collect();
    by_y.sort_unstable_by(|a, b| monomial_order((a.0, a.1), (b.0, b.1)));
    let groups = by_y
        .into_iter()
        .map(|(y, _, mut exact)| {
            exact.sort_unstable_by(|a, b| monomial_order((a.0, a.1), (b.0, b.1)));
            let lead = exact[0].2;
            let normalised: Vec<f64> = exact
                .iter()
                .enumerate()
                .map(|(i, (_, _, c))| if i == 0 { 1.0 } else { c.quotient_to_f64(lead) })
                .collect();
            let fingerprint = fingerprint(exact.iter().map(|t| t.0).zip(&normalised));
            Prepared {
                y,
                lead,
                exact,
                normalised,
                fingerprint,
            }
        })
        .collect();
    (groups, read, total)
}

/// [`factor`] without the monomial chains (left empty: [`Factored::with_chains`]). Each
/// output's term groups are prepared on the cores ([`prepare`]); the parts are then found,
/// output by output in order, serially.
fn factor_outputs<S: Scalar>(outputs: &[(Target, &Poly<S>)], n: usize) -> Factored {
    let prepared = super::run_jobs(outputs, |(_, poly)| prepare(poly, n));
    let mut parts: Vec<QPart> = Vec::new();
    // The parts by fingerprint (indices into `parts`).
    let mut index: rustc_hash::FxHashMap<u64, Vec<usize>> = rustc_hash::FxHashMap::default();
    let mut factored = Vec::new();
    // Which variables the outputs read.
    let mut read: Vec<bool> = Vec::new();
    for ((target, _), (groups, own_read, total)) in outputs.iter().zip(prepared) {
        if read.len() < own_read.len() {
            read.resize(own_read.len(), false);
        }
        for (r, own) in read.iter_mut().zip(own_read) {
            *r |= own;
        }
        let mut terms = Vec::new();
        for group in groups {
            let (exact, normalised) = (&group.exact, &group.normalised);
            let candidates = index.entry(group.fingerprint).or_default();
            let same = |k: &usize| {
                let part = &parts[*k];
                part.len() == exact.len()
                    && part
                        .iter()
                        .zip(exact)
                        .zip(normalised)
                        .all(|(((m, a), t), b)| {
                            m.0[..n] == *t.0
                                && (a.to_bits() == b.to_bits()
                                    || (a - b).abs() <= S::SHARED_WITHIN * a.abs().max(b.abs()))
                        })
            };
            let k = match candidates.iter().find(|k| same(k)) {
                Some(&k) => k,
                None => {
                    candidates.push(parts.len());
                    parts.push(
                        exact
                            .iter()
                            .zip(normalised)
                            .map(|(t, &c)| (padded(0, t.0, total), c))
                            .collect(),
                    );
                    parts.len() - 1
                }
            };
            terms.push((padded(n, group.y, total), group.lead.to_f64(), k));
        }
        factored.push((*target, terms));
    }
    Factored {
        variables: (0..read.len()).filter(|&i| read[i]).collect(),
        q_monomials: Vec::new(),
        y_monomials: Vec::new(),
        parts,
        outputs: factored,
    }
}

/// [`factor`] of several functions' outputs at once, for the tables: a polynomial that
/// several functions read (a force row's value: the tangent's and the residual's; the hub
/// row's) is factored once and the parts are found across all of them
/// ([`Union::new`]); each function then holds the parts (renumbered in the order it first
/// uses them) and the monomials its own outputs read ([`Union::share`]).
struct Union {
    /// The distinct polynomials' index, by address (the lists borrow them from the rows).
    index: rustc_hash::FxHashMap<usize, usize>,
    /// Their factored outputs and the parts (no monomial chains).
    all: Factored,
}

impl Union {
    fn new<S: Scalar>(lists: &[Vec<(Target, &Poly<S>)>], n: usize) -> Union {
        let mut index: rustc_hash::FxHashMap<usize, usize> = rustc_hash::FxHashMap::default();
        let mut distinct: Vec<(Target, &Poly<S>)> = Vec::new();
        for &(target, poly) in lists.iter().flatten() {
            index.entry(address(poly)).or_insert_with(|| {
                distinct.push((target, poly));
                distinct.len() - 1
            });
        }
        Union {
            index,
            all: factor_outputs(&distinct, n),
        }
    }

    /// The factored program of one function's `list`.
    fn share<S: Scalar>(&self, list: &[(Target, &Poly<S>)]) -> Factored {
        let all = &self.all;
        let mut local: rustc_hash::FxHashMap<usize, usize> = rustc_hash::FxHashMap::default();
        let mut parts: Vec<QPart> = Vec::new();
        let outputs: Vec<(Target, Vec<FactoredTerm>)> = list
            .iter()
            .map(|&(target, poly)| {
                let (_, terms) = &all.outputs[self.index[&address(poly)]];
                let terms = terms
                    .iter()
                    .map(|(y, scale, k)| {
                        let own = *local.entry(*k).or_insert_with(|| {
                            parts.push(all.parts[*k].clone());
                            parts.len() - 1
                        });
                        (y.clone(), *scale, own)
                    })
                    .collect();
                (target, terms)
            })
            .collect();
        let mut variables = BTreeSet::new();
        let monomials = parts.iter().flatten().map(|(m, _)| m).chain(
            outputs
                .iter()
                .flat_map(|(_, terms)| terms.iter().map(|(y, _, _)| y)),
        );
        for m in monomials {
            variables.extend(
                m.0.iter()
                    .enumerate()
                    .filter(|(_, e)| **e > 0)
                    .map(|(i, _)| i),
            );
        }
        Factored {
            variables,
            q_monomials: Vec::new(),
            y_monomials: Vec::new(),
            parts,
            outputs,
        }
        .with_chains()
    }
}

/// A polynomial's address: its identity in the lists, which borrow it from the rows.
fn address<S>(poly: &Poly<S>) -> usize {
    std::ptr::from_ref(poly) as usize
}

impl Factored {
    /// With the monomial chains its parts and outputs need ([`chains`]).
    fn with_chains(self) -> Factored {
        Factored {
            q_monomials: chains(self.parts.iter().flatten().map(|(m, _)| m.clone())),
            y_monomials: chains(
                self.outputs
                    .iter()
                    .flat_map(|(_, terms)| terms.iter().map(|(y, _, _)| y.clone())),
            ),
            ..self
        }
    }

    /// A part that is the constant 1 needs no name.
    fn constant_part(&self, k: usize) -> bool {
        self.parts[k].len() == 1 && self.parts[k][0].0.degree() == 0
    }

    /// The straight-line Rust statements.
    fn body(&self) -> Body {
        let mut text = String::new();
        let mut operations = 0;
        for i in &self.variables {
            let _ = writeln!(text, "let z{i} = z[{i}];");
        }
        let mut names: BTreeMap<Monomial, String> = BTreeMap::new();
        let name = |m: &Monomial, names: &BTreeMap<Monomial, String>| -> String {
            match m.degree() {
                0 => String::new(),
                1 => format!("z{}", m.0.iter().position(|&e| e > 0).expect("degree 1")),
                _ => names[m].clone(),
            }
        };
        for (prefix, table) in [('m', &self.q_monomials), ('y', &self.y_monomials)] {
            for (k, (m, parent, var)) in table.iter().enumerate() {
                let own = format!("{prefix}{k}");
                let _ = writeln!(text, "let {own} = {} * z{var};", name(parent, &names));
                operations += 1;
                names.insert(m.clone(), own);
            }
        }
        for (k, part) in self.parts.iter().enumerate() {
            if self.constant_part(k) {
                continue;
            }
            let mut sum = String::new();
            for (m, c) in part {
                push_term(&mut sum, *c, &name(m, &names), &mut operations);
            }
            let _ = writeln!(text, "let c{k} = {sum};");
        }
        for (target, terms) in &self.outputs {
            let mut sum = String::new();
            for (y, lead, k) in terms {
                let y_name = name(y, &names);
                let factor = match (y_name.is_empty(), self.constant_part(*k)) {
                    (true, true) => String::new(),
                    (true, false) => format!("c{k}"),
                    (false, true) => y_name,
                    (false, false) => {
                        operations += 1;
                        format!("{y_name} * c{k}")
                    }
                };
                push_term(&mut sum, *lead, &factor, &mut operations);
            }
            let target = match target {
                Target::Value(i) => format!("values[{i}]"),
                Target::Jacobian(i) => format!("jacobian[{i}]"),
            };
            let _ = writeln!(text, "{target} = {sum};");
        }
        Body {
            text,
            operations,
            monomials: self.q_monomials.len() + self.y_monomials.len() + self.variables.len(),
        }
    }

    /// The operations [`Factored::body`] counts, without writing it.
    fn operations(&self) -> usize {
        let term = |value: f64, factor: bool, first: bool| -> usize {
            let multiply = usize::from(factor && value.abs() != 1.0);
            let combine = if first { usize::from(value < 0.0) } else { 1 };
            multiply + combine
        };
        let mut operations = self.q_monomials.len() + self.y_monomials.len();
        for (k, part) in self.parts.iter().enumerate() {
            if !self.constant_part(k) {
                for (i, (m, c)) in part.iter().enumerate() {
                    operations += term(*c, m.degree() > 0, i == 0);
                }
            }
        }
        for (_, terms) in &self.outputs {
            for (i, (y, lead, k)) in terms.iter().enumerate() {
                let (has_y, has_part) = (y.degree() > 0, !self.constant_part(*k));
                operations += usize::from(has_y && has_part);
                operations += term(*lead, has_y || has_part, i == 0);
            }
        }
        operations
    }

    /// The same program as a table for `ritz::TabulatedFunction` (slot 0 holds 1), in
    /// `total` variables.
    pub(crate) fn tabulate(&self, total: usize) -> ritz::TabulatedFunction {
        let mut slot_of: rustc_hash::FxHashMap<Monomial, usize> = rustc_hash::FxHashMap::default();
        let mut slots = 1;
        let mut inputs = Vec::new();
        for &i in &self.variables {
            let mut m = Monomial::one(total);
            m.0[i] = 1;
            slot_of.insert(m, slots);
            inputs.push(i);
            slots += 1;
        }
        let mut products = Vec::new();
        for (m, parent, var) in self.q_monomials.iter().chain(&self.y_monomials) {
            let parent_slot = if parent.degree() == 0 {
                0
            } else {
                slot_of[parent]
            };
            let mut v = Monomial::one(total);
            v.0[*var] = 1;
            products.push((parent_slot, slot_of[&v]));
            slot_of.insert(m.clone(), slots);
            slots += 1;
        }
        let slot = |m: &Monomial| if m.degree() == 0 { 0 } else { slot_of[m] };
        let mut sums = Vec::new();
        let mut part_slot = Vec::new();
        for (k, part) in self.parts.iter().enumerate() {
            if self.constant_part(k) {
                part_slot.push(0);
                continue;
            }
            sums.push(part.iter().map(|(m, c)| (*c, slot(m))).collect());
            part_slot.push(slots);
            slots += 1;
        }
        let outputs = self
            .outputs
            .iter()
            .map(|(target, terms)| {
                let (jacobian, index) = match *target {
                    Target::Value(i) => (false, i),
                    Target::Jacobian(i) => (true, i),
                };
                ritz::TabulatedOutput {
                    jacobian,
                    index,
                    terms: terms
                        .iter()
                        .map(|(y, lead, k)| (*lead, slot(y), part_slot[*k]))
                        .collect(),
                }
            })
            .collect();
        ritz::TabulatedFunction {
            inputs,
            products,
            sums,
            outputs,
            slots,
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

fn body(outputs: &[(Target, &ExactPoly)], n: usize) -> Body {
    let factored = factor(outputs, n);
    let body = factored.body();
    debug_assert_eq!(body.operations, factored.operations());
    body
}

/// A group's rows (the first at `first_row`) sorted into the outputs of its six
/// functions: forces with tangent, hub row, hub row with tangent, energies, all rows
/// (forces, hub row and energies from one program: the residual's), and a chain link's
/// root sums (`Row::root_sum`, in that program alone).
/// Rows `0..n` are forces; a differentiated row after them is the hub row.
fn functions<S>(
    rows: &[crate::projection::Row<S>],
    first_row: usize,
    n: usize,
    d: usize,
) -> [Vec<(Target, &Poly<S>)>; FUNCTIONS] {
    let [
        mut forces_tangent,
        mut hub,
        mut hub_tangent,
        mut values,
        mut all_rows,
        mut root_sums,
    ] = std::array::from_fn(|_| Vec::new());
    for (i, r) in rows.iter().enumerate() {
        let row = first_row + i;
        if r.root_sum {
            if !r.value.is_empty() {
                root_sums.push((Target::Value(row), &r.value));
            }
            continue;
        }
        let (value_list, tangent_list) = match (&r.derivatives, i < n) {
            (None, _) => (Some(&mut values), None),
            (Some(_), true) => (None, Some(&mut forces_tangent)),
            (Some(_), false) => (Some(&mut hub), Some(&mut hub_tangent)),
        };
        if !r.value.is_empty() {
            if let Some(list) = value_list {
                list.push((Target::Value(row), &r.value));
            }
            all_rows.push((Target::Value(row), &r.value));
        }
        if let Some(list) = tangent_list {
            if !r.value.is_empty() {
                list.push((Target::Value(row), &r.value));
            }
            for (var, poly) in r.derivatives.iter().flatten().enumerate() {
                if !poly.is_empty() {
                    list.push((Target::Jacobian(row * d + var), poly));
                }
            }
        }
    }
    [
        forces_tangent,
        hub,
        hub_tangent,
        values,
        all_rows,
        root_sums,
    ]
}

/// Functions a group has (`functions`, `ritz::TabulatedProjection`).
const FUNCTIONS: usize = ritz::PROJECTED_FUNCTIONS;

/// The projected equations as tables the runtime interprets
/// (`ritz::TabulatedProjection`): the uncompiled path's form of the same factored
/// program the generator emits, coefficients rounded once.
pub fn tabulate<S: Scalar>(projection: &Projection<S>) -> ritz::TabulatedProjection {
    let variables = projection.variables;
    let d = variables.differentiated();
    let total = variables.total();
    let mut row = 0;
    let mut groups = Vec::new();
    let mut lists = Vec::new();
    for (kind, rows) in &projection.groups {
        groups.push(ritz::Group {
            kind: *kind,
            first_row: row,
            zero: rows.iter().all(|r| r.value.is_empty()),
        });
        lists.push(functions(rows, row, variables.n, d));
        row += rows.len();
    }
    let unions: Vec<Union> = lists.iter().map(|l| Union::new(l, variables.n)).collect();
    // Every function's share of its group's union, and its table, on the cores
    // (`run_jobs`, one scope for all), the largest first; the results in order.
    let mut jobs: Vec<(usize, usize)> = (0..lists.len())
        .flat_map(|g| (0..FUNCTIONS).map(move |k| (g, k)))
        .collect();
    let size =
        |&(g, k): &(usize, usize)| -> usize { lists[g][k].iter().map(|(_, p)| p.len()).sum() };
    jobs.sort_by_key(|job| std::cmp::Reverse(size(job)));
    let done = super::run_jobs(&jobs, |&(g, k)| {
        let factored = unions[g].share(&lists[g][k]);
        let table = factored.tabulate(total);
        (factored, table)
    });
    let (mut operations_values, mut operations_tangent, mut monomials) = (0, 0, 0);
    let mut tables: Vec<Vec<Option<ritz::TabulatedFunction>>> =
        (0..lists.len()).map(|_| vec![None; FUNCTIONS]).collect();
    let mut spent = Vec::new();
    for (&(g, k), (factored, table)) in jobs.iter().zip(done) {
        match k {
            0 => {
                operations_tangent += factored.operations();
                monomials = monomials.max(
                    factored.q_monomials.len()
                        + factored.y_monomials.len()
                        + factored.variables.len(),
                );
            }
            4 => operations_values += factored.operations(),
            _ => {}
        }
        tables[g][k] = Some(table);
        spent.push(factored);
    }
    let programs: Vec<[ritz::TabulatedFunction; FUNCTIONS]> = tables
        .into_iter()
        .map(|group| {
            let mut group = group.into_iter().map(|t| t.expect("every job ran"));
            std::array::from_fn(|_| group.next().expect("six functions"))
        })
        .collect();
    let layout = ritz::ProjectedLayout {
        variables,
        groups: Box::leak(groups.into_boxed_slice()),
        rows: row,
        monomials,
        operations_values,
        operations_tangent,
    };
    let tables = ritz::TabulatedProjection::new(layout, &programs);
    // Freeing the intermediate forms (0.3 ms of the order-3 spin-up's set-up) is left to
    // a thread of its own: nothing waits for it.
    std::thread::spawn(move || drop((spent, programs)));
    tables
}

/// The tip pose `R_ek(1)`, `u_k(1)` of the model with `coordinates` at `order` and its
/// first omitted series terms `R_ek(m+1)(1)`, `u_k(m+1)(1)` (when `next_term`), as tables
/// (`ritz::TabulatedTip`): the series expanded exactly (to `m + 1` for the next term),
/// its coefficients taken at `ξ = 1`, factored as the projected tables are and rounded
/// once.
pub fn tabulate_tip(
    coordinates: &[CoordinateSpec],
    order: usize,
    next_term: bool,
) -> ritz::TabulatedTip {
    tabulate_tip_in::<XiPoly>((), coordinates, order, next_term)
}

/// [`tabulate_tip`] with the series expanded in the ring `C` (the sampled ring for the
/// uncompiled path: the tip values by the nodes' integration matrix).
pub fn tabulate_tip_in<C: Coefficient>(
    context: C::Context,
    coordinates: &[CoordinateSpec],
    order: usize,
    next_term: bool,
) -> ritz::TabulatedTip {
    let n = coordinates.len();
    let series =
        crate::series::expand_in::<C>(context, coordinates, order + usize::from(next_term));
    let table = |rotation: &crate::qpoly::QMat3<C>, displacement: &crate::qpoly::QVec3<C>| {
        let at_tip = |p: &crate::qpoly::QPoly<C>| reduce(p, Station::Tip, context);
        // Column-major R, then u: the layout of ritz::TabulatedPose.
        let entries: Vec<Poly<C::Scalar>> = (0..3)
            .flat_map(|col| (0..3).map(move |row| (row, col)))
            .map(|(row, col)| at_tip(&rotation[row][col]))
            .chain(displacement.iter().map(at_tip))
            .collect();
        let outputs: Vec<(Target, &Poly<C::Scalar>)> = entries
            .iter()
            .enumerate()
            .filter(|(_, p)| !p.is_empty())
            .map(|(i, p)| (Target::Value(i), p))
            .collect();
        ritz::TabulatedPose::new(&factor(&outputs, n).tabulate(n))
    };
    let truncated = series.truncated(order);
    ritz::TabulatedTip {
        pose: table(&truncated.total_rotation(), &truncated.total_displacement()),
        next_term: next_term.then(|| table(&series.rotation[order], &series.displacement[order])),
    }
}

/// The highest order at which the uncompiled path projects in `f64`
/// ([`uncompiled_tables`]). Above it the roll-up's cancellation defeats `f64`: the
/// coefficients of high powers of `q` carry errors that the powers, at `4π`, bring up to
/// the row. One `K3` mode at 4π, the worst difference from the exact projection over the
/// sum of the terms' magnitudes (measured in the session of 2026-12-24): 2.4e-15 at order
/// 16, 2.0e-13 at order 24, 2.0e-11 at order 32, where that sum is 3.6e4 times the value
/// (`tests/tests/projected.rs`: the exact tables stay within `ε Σ|terms|` there).
pub const SAMPLED_MAX_ORDER: usize = 16;

/// The uncompiled path's tables of a model (start-up, no compiler): the projected
/// equations by the default cost model, expanded and integrated in `f64` on the Gauss
/// nodes of [`crate::projection::sampled_nodes`] up to [`SAMPLED_MAX_ORDER`]
/// ([`crate::projection::CostModel::admit_sampled`]: no rational arithmetic), in exact
/// rationals above, holding the rows of `uses` (what the one scene of the run uses); and
/// the tip pose with, when `next_term`, the first omitted series term. `None` where the
/// cost model sends the model to the Gauss points.
pub fn uncompiled_tables(
    coordinates: &[CoordinateSpec],
    order: usize,
    base: ritz::BaseClass,
    inertia: crate::projection::Inertia,
    uses: crate::projection::Uses,
    next_term: bool,
) -> Option<(ritz::TabulatedProjection, ritz::TabulatedTip)> {
    let cost = super::DEFAULT_COST_MODEL;
    if order > SAMPLED_MAX_ORDER {
        let projection = cost.admit_in::<XiPoly>((), coordinates, order, base, inertia, uses)?;
        return Some((
            tabulate(&projection),
            tabulate_tip(coordinates, order, next_term),
        ));
    }
    let nodes = crate::projection::sampled_nodes(coordinates, order, inertia);
    // The tip tables on a second thread while the projection's serial part (the series,
    // the acceleration) runs.
    std::thread::scope(|scope| {
        let tip = scope
            .spawn(|| tabulate_tip_in::<crate::ring::Nodal>(nodes, coordinates, order, next_term));
        let tables = cost
            .admit_sampled(coordinates, order, base, inertia, uses)
            .map(|projection| {
                let tables = tabulate(&projection);
                // Freeing the projection's many small allocations (0.3 ms of the order-3
                // spin-up's set-up) is left to a thread of its own: nothing waits for it.
                std::thread::spawn(move || drop(projection));
                tables
            });
        let tip = tip.join().expect("the tip tables do not panic");
        tables.map(|tables| (tables, tip))
    })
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

/// Emits, for each group `g`, `projected_forces_tangent_g` (rows `0..n` with their
/// derivatives), `projected_hub_g` and
/// `projected_hub_tangent_g` (the hub row), `projected_values_g` (the energy and moment
/// rows), `projected_all_rows_g` (every row's value from one program),
/// `projected_root_sums_g` (a chain link's root sums), and the `ProjectedEquations` impl
/// dispatching on the group.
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
    let (mut forces_tangent_arms, mut hub_arms, mut hub_tangent_arms) =
        (TokenStream::new(), TokenStream::new(), TokenStream::new());
    let (mut values_arms, mut all_rows_arms, mut root_sums_arms) =
        (TokenStream::new(), TokenStream::new(), TokenStream::new());
    let (mut operations_values, mut operations_tangent, mut monomials) = (0, 0, 0);
    let mut row = 0;
    for (g, (kind, group_rows)) in projection.groups.iter().enumerate() {
        let kind_tokens = group_tokens(*kind, rt);
        let first = Literal::usize_unsuffixed(row);
        let zero = group_rows.iter().all(|r| r.value.is_empty());
        groups.extend(quote!(#rt::Group { kind: #kind_tokens, first_row: #first, zero: #zero },));
        let [
            forces_tangent,
            hub,
            hub_tangent,
            values,
            all_rows,
            root_sums,
        ] = functions(group_rows, row, variables.n, d);
        row += group_rows.len();
        let g_lit = Literal::usize_unsuffixed(g);
        for (stem, outputs, arms) in [
            ("forces_tangent", &forces_tangent, &mut forces_tangent_arms),
            ("hub", &hub, &mut hub_arms),
            ("hub_tangent", &hub_tangent, &mut hub_tangent_arms),
            ("values", &values, &mut values_arms),
            ("all_rows", &all_rows, &mut all_rows_arms),
            ("root_sums", &root_sums, &mut root_sums_arms),
        ] {
            let body = body(outputs, variables.n);
            match stem {
                "all_rows" => operations_values += body.operations,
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
            fn all_rows(&self, group: usize, z: &[f64], values: &mut [f64]) {
                let (z, values) = (#rt::support::fixed(z), #rt::support::fixed_mut(values));
                match group { #all_rows_arms _ => panic!("no group {group}") }
            }
            fn root_sums(&self, group: usize, z: &[f64], values: &mut [f64]) {
                let (z, values) = (#rt::support::fixed(z), #rt::support::fixed_mut(values));
                match group { #root_sums_arms _ => panic!("no group {group}") }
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

/// The fused table of a model whose projected equations the cost model rejected, at
/// order ≤ 2 (`ritz::FusedStations`): at each station — the Gauss points of the link's
/// assembly (`ritz::simulator::dynamics::gauss_points`, with `rotary` for rotary inertia
/// or a payload), then the tip — the exact series' Taylor coefficients about `q = 0`
/// (the pose is quadratic in `q`), evaluated at the exact value of the `f64` node and
/// rounded once; only the nonzero numbers are listed. Returns the item (the
/// `FUSED_STATIONS` constant) and the `Kinematics` method.
pub(super) fn emit_fused_stations(
    coordinates: &[CoordinateSpec],
    order: usize,
    rotary: bool,
    runtime: &Runtime,
) -> (TokenStream, TokenStream) {
    assert!(order <= 2, "the pose is quadratic in q only at order ≤ 2");
    let rt = runtime;
    let n = coordinates.len();
    let degree = coordinates
        .iter()
        .map(|c| c.trial.degree())
        .max()
        .unwrap_or(0);
    let points = ritz::simulator::dynamics::gauss_points(order, degree, rotary);
    let xis: Vec<f64> = ritz::simulator::dynamics::gauss_legendre(points)
        .into_iter()
        .map(|(xi, _)| xi)
        .chain([1.0])
        .collect();
    let series = crate::series::expand(coordinates, order);
    let rotation = series.total_rotation();
    let displacement = series.total_displacement();
    // The 12 numbers of an entry: R column-major, then u.
    let components: Vec<&crate::qpoly::QPoly> = (0..3)
        .flat_map(|c| (0..3).map(move |r| (r, c)))
        .map(|(r, c)| &rotation[r][c])
        .chain(displacement.iter())
        .collect();
    let (mut pose, mut first, mut second) = (Vec::new(), Vec::new(), Vec::new());
    // The nonzero numbers of `entries` (12 each, the first being entry `offset`) as
    // (12 · entry + component, value), rounded once.
    let sparse =
        |list: &mut Vec<TokenStream>, offset: usize, entries: &[Vec<rational::Rational>]| {
            for (e, x) in entries.iter().enumerate() {
                for (k, v) in x.iter().enumerate() {
                    let value = rational::to_f64(v);
                    if value != 0.0 {
                        let index = u32::try_from(12 * (offset + e) + k).expect("a small table");
                        let (index, value) = (Literal::u32_unsuffixed(index), emit::literal(value));
                        list.push(quote!((#index, #value)));
                    }
                }
            }
        };
    for (s, &xi) in xis.iter().enumerate() {
        let at = rational::Rational::from_float(xi).expect("a finite node");
        let mut p = vec![rational::int(0); 12];
        let mut d = vec![vec![rational::int(0); 12]; n];
        let mut dd = vec![vec![rational::int(0); 12]; n * n];
        for (k, component) in components.iter().enumerate() {
            for (monomial, c) in component.terms() {
                let value = c.eval(&at);
                let powers: Vec<(usize, u8)> = monomial
                    .0
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| **e > 0)
                    .map(|(i, &e)| (i, e))
                    .collect();
                match powers[..] {
                    [] => p[k] += value,
                    [(i, 1)] => d[i][k] += value,
                    // ∂²(c q_i²)/∂q_i² = 2c.
                    [(i, 2)] => dd[i * n + i][k] += &value + &value,
                    [(i, 1), (j, 1)] => {
                        dd[i * n + j][k] += &value;
                        dd[j * n + i][k] += value;
                    }
                    _ => panic!("a term of degree above 2 at order {order}"),
                }
            }
        }
        sparse(&mut pose, s, std::slice::from_ref(&p));
        sparse(&mut first, n * s, &d);
        sparse(&mut second, n * n * s, &dd);
    }
    let stations = xis.len();
    let xis = xis.iter().map(|&x| emit::literal(x));
    let doc = format!(
        " The fused table: {stations} stations ({points} Gauss points and the tip), {n} \
         coordinates, {} nonzero second derivatives (`ritz::FusedStations`).",
        second.len()
    );
    let items = quote! {
        #[doc = #doc]
        pub const FUSED_STATIONS: #rt::FusedStations = #rt::FusedStations {
            xis: &[#(#xis),*],
            pose: &[#(#pose),*],
            first: &[#(#first),*],
            second: &[#(#second),*],
        };
    };
    let method = quote! {
        fn fused_stations(&self) -> Option<&'static #rt::FusedStations> {
            Some(&Self::FUSED_STATIONS)
        }
    };
    (items, method)
}
