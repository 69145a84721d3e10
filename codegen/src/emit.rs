//! Emission of straight-line programs as Rust: the skeleton by `quote` → `syn::File` →
//! `prettyplease`, the straight-line bodies as text (see [`substitute_bodies`]).
//!
//! Every reachable node becomes one `let`, named in emission order; constants are
//! rounded to `f64` here, once, and inlined as literals. A function whose program needs
//! more than the operation limit is split by output (pose, then Jacobian columns) into
//! parts that each recompute what they need.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{ToTokens, format_ident, quote};

use crate::program::{Node, NodeId, Program};
use crate::rational;
use crate::strategy::{Outputs, PoseNodes, Station};

/// The path by which emitted code names the runtime crate: `::ritz` unless
/// [`crate::Model::runtime_crate`] says otherwise (a crate that re-exports `ritz`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Runtime {
    text: String,
}

impl Runtime {
    /// The runtime at `path`, a plain path without generic arguments (`::ritz`,
    /// `::my_reexport::ritz`, `crate::deps::ritz`); `None` for anything else.
    pub fn new(path: &str) -> Option<Runtime> {
        let parsed: syn::Path = syn::parse_str(path.trim()).ok()?;
        if parsed.segments.iter().any(|s| !s.arguments.is_none()) {
            return None;
        }
        let segments: Vec<String> = parsed
            .segments
            .iter()
            .map(|s| s.ident.to_string())
            .collect();
        let lead = if parsed.leading_colon.is_some() {
            "::"
        } else {
            ""
        };
        Some(Runtime {
            text: format!("{lead}{}", segments.join("::")),
        })
    }

    /// The path as written in emitted code.
    pub fn as_str(&self) -> &str {
        &self.text
    }
}

impl Default for Runtime {
    /// `::ritz`.
    fn default() -> Runtime {
        Runtime {
            text: "::ritz".to_string(),
        }
    }
}

impl ToTokens for Runtime {
    fn to_tokens(&self, tokens: &mut TokenStream) {
        tokens.extend(
            self.text
                .parse::<TokenStream>()
                .expect("a runtime path parses as tokens"),
        );
    }
}

/// Which of a variant's four functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FunctionKind {
    /// `tip(q) -> Pose`.
    Tip,
    /// `at(xi, q) -> Pose`.
    At,
    /// `tip_jacobian(q, d_rotation, d_displacement) -> Pose`.
    TipJacobian,
    /// `jacobian_at(xi, q, d_rotation, d_displacement) -> Pose`.
    JacobianAt,
    /// `directional_at(xi, q, v) -> [Pose; 3]`: the pose, its derivative along `v` and the
    /// second derivative along `v` (emitted for models with dynamics).
    DirectionalAt,
    /// `next_term(q) -> Pose`: the first omitted series terms at the tip (truncated-series
    /// variants).
    NextTerm,
}

impl FunctionKind {
    /// All four, in emission order.
    pub const ALL: [FunctionKind; 4] = [
        FunctionKind::Tip,
        FunctionKind::At,
        FunctionKind::TipJacobian,
        FunctionKind::JacobianAt,
    ];

    /// The function's name.
    pub fn name(self) -> &'static str {
        match self {
            FunctionKind::Tip => "tip",
            FunctionKind::At => "at",
            FunctionKind::TipJacobian => "tip_jacobian",
            FunctionKind::JacobianAt => "jacobian_at",
            FunctionKind::DirectionalAt => "directional_at",
            FunctionKind::NextTerm => "next_term",
        }
    }

    /// The station it evaluates at.
    pub fn station(self) -> Station {
        match self {
            FunctionKind::Tip | FunctionKind::TipJacobian | FunctionKind::NextTerm => Station::Tip,
            FunctionKind::At | FunctionKind::JacobianAt | FunctionKind::DirectionalAt => {
                Station::General
            }
        }
    }

    /// `true` for the Jacobian functions.
    pub fn jacobian(self) -> bool {
        matches!(self, FunctionKind::TipJacobian | FunctionKind::JacobianAt)
    }
}

/// What one part of a function writes: the pose it returns, or a Jacobian column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Unit {
    Pose,
    Column(usize),
}

/// An emitted function (with its parts) and its operation count.
pub struct EmittedFunction {
    /// Items: the function and its helper parts, as inherent associated functions.
    pub items: TokenStream,
    /// Operations summed over the parts.
    pub operations: usize,
    /// Operations of the largest part.
    pub largest_part: usize,
    /// Number of parts (1 when not split).
    pub parts: usize,
    /// The statements behind the placeholders in `items` (see [`substitute_bodies`]).
    pub bodies: Vec<(usize, String)>,
    /// Calls into `ritz::se3` (each distinct argument once), summed over the parts.
    pub calls: usize,
    /// The critical path: operations on the longest chain from an input to an output
    /// ([`Program::depth`]).
    pub depth: usize,
}

/// Packs `units` greedily, in order, into parts whose cones stay within `limit`
/// operations (a unit larger than the limit gets a part of its own).
fn pack<U: Copy>(
    program: &Program,
    units: &[U],
    nodes_of: impl Fn(U) -> Vec<NodeId>,
    limit: usize,
) -> Vec<Vec<U>> {
    let mut parts: Vec<Vec<U>> = Vec::new();
    let mut current: Vec<U> = Vec::new();
    let mut current_nodes: Vec<NodeId> = Vec::new();
    for &unit in units {
        let mut nodes = current_nodes.clone();
        nodes.extend(nodes_of(unit));
        if current.is_empty() || program.operation_count(&nodes) <= limit {
            current.push(unit);
            current_nodes = nodes;
        } else {
            parts.push(std::mem::take(&mut current));
            current = vec![unit];
            current_nodes = nodes_of(unit);
        }
    }
    parts.push(current);
    parts
}

/// How a function's inputs are named: `q[i]` directly, or the coefficients `c[k]` that
/// a first stage (`call`, e.g. `let c = Self::coefficients(q);`) computes from `q`.
#[derive(Clone)]
pub struct Inputs {
    /// The array the program's `Coordinate(k)` nodes read.
    pub array: &'static str,
    /// Statements run first, in the main function only.
    pub call: Option<TokenStream>,
    /// What the pose functions' doc comments call the pose (`R_ek^(m)` and `u_k^(m)`).
    pub pose: &'static str,
    /// `Some(len)`: the function is `<kind>_from` (`jacobian_from` for `jacobian_at`) and takes the first stage's array
    /// `array` (`len` numbers) instead of the coordinates (and `call` is `None`), so that
    /// one stage serves several stations (`stations_at`).
    pub from_stage: Option<usize>,
}

impl Inputs {
    /// The program reads `q` directly.
    pub fn coordinates() -> Inputs {
        Inputs {
            array: "q",
            call: None,
            pose: "`R_ek^(m)` and `u_k^(m)`",
            from_stage: None,
        }
    }
}

/// Emits `kind` for the outputs in `program`, splitting above `operation_limit`; the
/// runtime crate is named `runtime`.
pub fn function(
    program: &Program,
    kind: FunctionKind,
    outputs: &Outputs,
    n: usize,
    operation_limit: usize,
    inputs: &Inputs,
    runtime: &Runtime,
) -> EmittedFunction {
    let nodes_of = |unit: Unit| -> Vec<NodeId> {
        match unit {
            Unit::Pose => outputs.pose.all(),
            Unit::Column(i) => outputs.jacobian[i].all(),
        }
    };
    let mut units = vec![Unit::Pose];
    units.extend((0..outputs.jacobian.len()).map(Unit::Column));
    let parts = pack(program, &units, nodes_of, operation_limit);

    let mut items = TokenStream::new();
    let mut operations = 0;
    let mut largest_part = 0;
    let mut bodies = Vec::with_capacity(parts.len());
    let mut se3_calls = 0;
    let mut calls = TokenStream::new();
    let name = match inputs.from_stage {
        // `jacobian_at` → `jacobian_from`.
        Some(_) => format_ident!("{}_from", kind.name().trim_end_matches("_at")),
        None => format_ident!("{}", kind.name()),
    };
    let general = kind.station() == Station::General;
    let n_lit = Literal::usize_unsuffixed(n);
    let matrices = quote!(&mut [#runtime::nalgebra::Matrix3<f64>; #n_lit]);
    let vectors = quote!(&mut [#runtime::nalgebra::Vector3<f64>; #n_lit]);
    let emit_part = |units: &[Unit]| -> (Body, TokenStream) {
        let roots: Vec<NodeId> = units.iter().flat_map(|&u| nodes_of(u)).collect();
        let body = Body::new(program, &roots, inputs.array, runtime);
        if kind == FunctionKind::DirectionalAt {
            let poses = std::iter::once(&outputs.pose)
                .chain(&outputs.jacobian)
                .map(|pose| {
                    let (rotation, displacement) = pose_tokens(&body.names, pose, runtime);
                    quote! { #runtime::Pose { rotation: #rotation, displacement: #displacement } }
                });
            let tail = quote! { [#(#poses),*] };
            return (body, tail);
        }
        let mut writes = TokenStream::new();
        for &u in units {
            match u {
                Unit::Pose => {
                    let (rotation, displacement) = pose_tokens(&body.names, &outputs.pose, runtime);
                    writes.extend(quote! { #runtime::Pose { rotation: #rotation, displacement: #displacement } });
                }
                Unit::Column(i) => {
                    let (rotation, displacement) =
                        pose_tokens(&body.names, &outputs.jacobian[i], runtime);
                    let i = Literal::usize_unsuffixed(i);
                    writes = quote! {
                        d_rotation[#i] = #rotation;
                        d_displacement[#i] = #displacement;
                        #writes
                    };
                }
            }
        }
        (body, writes)
    };
    for (index, units) in parts.iter().enumerate().skip(1) {
        let part_name = format_ident!("{}_part{}", kind.name(), index);
        let (body, writes) = emit_part(units);
        operations += body.operations;
        largest_part = largest_part.max(body.operations);
        se3_calls += body.calls;
        let xi_param = body.xi_param(general);
        let xi_arg = general.then(|| quote!(xi,));
        let q_param = body.q_param(n);
        let statements = &body.statements;
        bodies.push(body.text);
        items.extend(quote! {
            #[doc = " One part of the function above, split to keep each function small."]
            fn #part_name(#xi_param #q_param, d_rotation: #matrices, d_displacement: #vectors) {
                #statements
                #writes
            }
        });
        calls.extend(quote! { Self::#part_name(#xi_arg q, d_rotation, d_displacement); });
    }
    let (body, writes) = emit_part(&parts[0]);
    operations += body.operations;
    largest_part = largest_part.max(body.operations);
    se3_calls += body.calls;
    let uses_q_elsewhere = parts.len() > 1 || inputs.call.is_some();
    let q_param = match inputs.from_stage {
        Some(len) => {
            assert!(
                parts.len() == 1 && inputs.call.is_none(),
                "a function from a stage's array is one part, with no call"
            );
            let (array, len) = (
                format_ident!("{}", inputs.array),
                Literal::usize_unsuffixed(len),
            );
            quote!(#array: &[f64; #len])
        }
        None if uses_q_elsewhere => quote!(q: &[f64; #n_lit]),
        None => body.q_param(n),
    };
    let xi_param = if parts.len() > 1 && general {
        Some(quote!(xi: f64,))
    } else {
        body.xi_param(general)
    };
    let statements = &body.statements;
    bodies.push(body.text);
    let pose = inputs.pose;
    let doc = match kind {
        FunctionKind::Tip => format!(" {pose} at the tip, `ξ = 1`."),
        FunctionKind::At => format!(" {pose} at `ξ`."),
        FunctionKind::TipJacobian => {
            " The pose at the tip and its Jacobian columns `∂R_ek/∂q_i`, `∂u_k/∂q_i`.".to_string()
        }
        FunctionKind::JacobianAt => {
            " The pose at `ξ` and its Jacobian columns `∂R_ek/∂q_i`, `∂u_k/∂q_i`.".to_string()
        }
        FunctionKind::DirectionalAt => {
            " At `ξ`: the pose, its derivative along `v` (`D[v]`) and its second derivative along `v` (`D²[v, v]`).".to_string()
        }
        FunctionKind::NextTerm => {
            " The first omitted terms `R_ek(m+1)` and `u_k(m+1)` at the tip: the a-posteriori truncation estimate.".to_string()
        }
    };
    let doc = match inputs.from_stage {
        Some(_) => format!("{doc} From its first stage's array `{}`.", inputs.array),
        None => doc,
    };
    let ops_doc = format!(" {operations} operations here.");
    let jacobian_params = kind
        .jacobian()
        .then(|| quote!(, d_rotation: #matrices, d_displacement: #vectors));
    let (extra_params, returns) = if kind == FunctionKind::DirectionalAt {
        (
            inputs
                .from_stage
                .is_none()
                .then(|| quote!(, v: &[f64; #n_lit])),
            quote!([#runtime::Pose; 3]),
        )
    } else {
        (None, quote!(#runtime::Pose))
    };
    let call = &inputs.call;
    items = quote! {
        #[doc = #doc]
        #[doc = ""]
        #[doc = #ops_doc]
        pub fn #name(#xi_param #q_param #jacobian_params #extra_params) -> #returns {
            #call
            #calls
            #statements
            #writes
        }
        #items
    };
    let all: Vec<NodeId> = units.iter().flat_map(|&u| nodes_of(u)).collect();
    EmittedFunction {
        items,
        operations,
        largest_part,
        parts: parts.len(),
        bodies,
        calls: se3_calls,
        depth: program.depth(&all),
    }
}

/// Emits `fn <name>(q: &[f64; N], c: &mut [f64; L])`, writing each unit's nodes to
/// consecutive slots of `c` (split into parts above `operation_limit`). Returns the
/// function, and the offset of each unit in `c`.
pub fn coefficients_function(
    program: &Program,
    name: &str,
    units: &[Vec<NodeId>],
    n: usize,
    operation_limit: usize,
    runtime: &Runtime,
) -> (EmittedFunction, Vec<usize>, usize) {
    // `n` counts the stage's inputs: the coordinates, and for the directional stage the
    // direction after them.
    let mut offsets = Vec::with_capacity(units.len());
    let mut total = 0;
    for u in units {
        offsets.push(total);
        total += u.len();
    }
    let indices: Vec<usize> = (0..units.len()).collect();
    let parts = pack(program, &indices, |u| units[u].clone(), operation_limit);
    let n_lit = Literal::usize_unsuffixed(n);
    let len_lit = Literal::usize_unsuffixed(total);
    let mut items = TokenStream::new();
    let mut calls = TokenStream::new();
    let mut operations = 0;
    let mut largest_part = 0;
    let mut bodies = Vec::with_capacity(parts.len());
    let main = format_ident!("{}", name);
    for (index, part) in parts.iter().enumerate() {
        let roots: Vec<NodeId> = part.iter().flat_map(|&u| units[u].clone()).collect();
        let body = Body::new(program, &roots, "q", runtime);
        operations += body.operations;
        largest_part = largest_part.max(body.operations);
        let mut writes = TokenStream::new();
        for &u in part {
            for (k, &id) in units[u].iter().enumerate() {
                let slot = Literal::usize_unsuffixed(offsets[u] + k);
                let value = operand(&body.names, id);
                writes.extend(quote! { c[#slot] = #value; });
            }
        }
        let q_param = body.q_param(n);
        let statements = &body.statements;
        bodies.push(body.text);
        let part_name = format_ident!("{}_part{}", name, index);
        items.extend(quote! {
            #[doc = " One part of the coefficient computation, split to keep each function small."]
            fn #part_name(#q_param, c: &mut [f64; #len_lit]) {
                #statements
                #writes
            }
        });
        calls.extend(quote! { Self::#part_name(q, &mut c); });
    }
    let doc = format!(
        " Shifted-Chebyshev coefficients of the recursion's outputs ({operations} operations)."
    );
    items = quote! {
        #[doc = #doc]
        #[inline]
        fn #main(q: &[f64; #n_lit]) -> [f64; #len_lit] {
            let mut c = [0.0; #len_lit];
            #calls
            c
        }
        #items
    };
    (
        EmittedFunction {
            items,
            operations,
            largest_part,
            parts: parts.len(),
            bodies,
            calls: 0,
            depth: program.depth(&units.concat()),
        },
        offsets,
        total,
    )
}

/// The `let`s for the cone of `roots`, and the name or literal of every node in it.
///
/// The statements are written as text, one `let` a line, the way `prettyplease` would
/// print them; the token skeleton holds the placeholder `__ritz_body!(id);` in their
/// place, which [`substitute_bodies`] replaces after formatting (parsing and printing
/// hundreds of thousands of `let`s through `syn` and `prettyplease` took most of the
/// generation time).
struct Body {
    /// The placeholder statement.
    statements: TokenStream,
    /// `(id, text)` of the statements behind the placeholder.
    text: (usize, String),
    names: Vec<Option<String>>,
    operations: usize,
    calls: usize,
    uses_xi: bool,
    uses_q: bool,
}

/// Source of unique placeholder ids (unique across threads; they never reach a file).
static NEXT_BODY: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// A fresh placeholder id: `__ritz_body!(id);` in a token stream, replaced by its
/// statements after formatting ([`substitute_bodies`]).
pub fn next_body_id() -> usize {
    NEXT_BODY.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// The placeholder's macro name.
const PLACEHOLDER: &str = "__ritz_body!(";

impl Body {
    fn new(program: &Program, roots: &[NodeId], input_array: &str, runtime: &Runtime) -> Body {
        use std::fmt::Write;
        let reachable = program.reachable(roots);
        let mut names: Vec<Option<String>> = vec![None; program.len()];
        let mut text = String::new();
        let mut operations = 0;
        let mut calls = 0;
        let mut uses_xi = false;
        let mut inputs: Vec<usize> = Vec::new();
        let mut counter = 0usize;
        for (index, &is_reachable) in reachable.iter().enumerate() {
            if !is_reachable {
                continue;
            }
            let id = NodeId(index as u32);
            let name = match program.node(id) {
                Node::Const(c) => {
                    let value = rational::to_f64(c);
                    let magnitude = rational::f64_literal(value.abs());
                    if value < 0.0 {
                        format!("-{magnitude}")
                    } else {
                        magnitude
                    }
                }
                Node::Coordinate(i) => {
                    inputs.push(*i);
                    format!("{input_array}{i}")
                }
                Node::Xi => {
                    uses_xi = true;
                    "xi".to_string()
                }
                node => {
                    let ident = format!("t{counter}");
                    counter += 1;
                    let _ = write!(text, "let {ident} = ");
                    match node {
                        Node::Call(f, a) => {
                            let _ = write!(
                                text,
                                "{}::se3::{}({})",
                                runtime.as_str(),
                                f.name(),
                                name_of(&names, *a)
                            );
                        }
                        Node::Add(a, b) => binary(&mut text, &names, *a, "+", *b),
                        Node::Sub(a, b) => binary(&mut text, &names, *a, "-", *b),
                        Node::Mul(a, b) => binary(&mut text, &names, *a, "*", *b),
                        Node::Neg(a) => {
                            let a = name_of(&names, *a);
                            if a.starts_with('-') {
                                let _ = write!(text, "-({a})");
                            } else {
                                let _ = write!(text, "-{a}");
                            }
                        }
                        _ => unreachable!("inputs and constants are handled above"),
                    }
                    if matches!(node, Node::Call(..)) {
                        calls += 1;
                    } else {
                        operations += 1;
                    }
                    text.push_str(";\n");
                    ident
                }
            };
            names[index] = Some(name);
        }
        inputs.sort_unstable();
        let mut bindings = String::new();
        for &i in &inputs {
            let _ = writeln!(bindings, "let {input_array}{i} = {input_array}[{i}];");
        }
        let id = NEXT_BODY.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let placeholder = Literal::usize_unsuffixed(id);
        Body {
            statements: quote! { __ritz_body!(#placeholder); },
            text: (id, bindings + &text),
            names,
            operations,
            calls,
            uses_xi,
            uses_q: !inputs.is_empty(),
        }
    }

    fn q_param(&self, n: usize) -> TokenStream {
        let n = Literal::usize_unsuffixed(n);
        if self.uses_q {
            quote!(q: &[f64; #n])
        } else {
            quote!(_q: &[f64; #n])
        }
    }

    fn xi_param(&self, general: bool) -> Option<TokenStream> {
        match (general, self.uses_xi) {
            (false, _) => None,
            (true, true) => Some(quote!(xi: f64,)),
            (true, false) => Some(quote!(_xi: f64,)),
        }
    }
}

/// `a op b` as text.
fn binary(text: &mut String, names: &[Option<String>], a: NodeId, op: &str, b: NodeId) {
    text.push_str(name_of(names, a));
    text.push(' ');
    text.push_str(op);
    text.push(' ');
    text.push_str(name_of(names, b));
}

fn name_of(names: &[Option<String>], id: NodeId) -> &str {
    names[id.0 as usize]
        .as_deref()
        .expect("operands are emitted before their uses")
}

/// A node's name or literal as tokens (for the few expressions built with `quote`).
fn operand(names: &[Option<String>], id: NodeId) -> TokenStream {
    let name = name_of(names, id);
    if let Some(magnitude) = name.strip_prefix('-') {
        let lit = syn::LitFloat::new(magnitude, Span::call_site());
        quote!(-#lit)
    } else if name.starts_with(|c: char| c.is_ascii_digit()) {
        let lit = syn::LitFloat::new(name, Span::call_site());
        quote!(#lit)
    } else {
        let ident = Ident::new(name, Span::call_site());
        quote!(#ident)
    }
}

/// Replaces each placeholder line `__ritz_body!(id);` of formatted code by the
/// statements registered for `id`, at the placeholder's indentation.
pub fn substitute_bodies(formatted: &str, bodies: &[(usize, String)]) -> String {
    let lookup: std::collections::HashMap<usize, &str> = bodies
        .iter()
        .map(|(id, text)| (*id, text.as_str()))
        .collect();
    let extra: usize = bodies.iter().map(|(_, t)| t.len() + t.len() / 8).sum();
    let mut out = String::with_capacity(formatted.len() + extra);
    for line in formatted.split_inclusive('\n') {
        let trimmed = line.trim_start();
        let Some(rest) = trimmed.strip_prefix(PLACEHOLDER) else {
            out.push_str(line);
            continue;
        };
        let id: usize = rest
            .split(')')
            .next()
            .and_then(|n| n.parse().ok())
            .expect("placeholders carry an id");
        let indent = &line[..line.len() - trimmed.len()];
        let text = lookup
            .get(&id)
            .expect("every placeholder has its statements");
        for statement in text.lines() {
            out.push_str(indent);
            out.push_str(statement);
            out.push('\n');
        }
    }
    out
}

fn pose_tokens(
    names: &[Option<String>],
    pose: &PoseNodes,
    runtime: &Runtime,
) -> (TokenStream, TokenStream) {
    let r: Vec<TokenStream> = pose
        .rotation
        .iter()
        .flatten()
        .map(|&id| operand(names, id))
        .collect();
    let u: Vec<TokenStream> = pose
        .displacement
        .iter()
        .map(|&id| operand(names, id))
        .collect();
    (
        quote!(#runtime::nalgebra::Matrix3::new(#(#r),*)),
        quote!(#runtime::nalgebra::Vector3::new(#(#u),*)),
    )
}

/// A float literal. Programs keep constants in binary operations positive, so a
/// negative literal only stands alone (an argument or array element).
pub fn literal(value: f64) -> TokenStream {
    let text = rational::f64_literal(value.abs());
    let lit = syn::LitFloat::new(&text, Span::call_site());
    if value < 0.0 {
        quote!(-#lit)
    } else {
        quote!(#lit)
    }
}

/// Formats items as a file: `quote` tokens → `syn::File` → `prettyplease`.
pub fn format_file(tokens: TokenStream) -> String {
    let file: syn::File = syn::parse2(tokens).expect("emitted tokens parse as a Rust file");
    prettyplease::unparse(&file)
}
