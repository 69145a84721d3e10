//! Emitting one variant: its programs, functions and `Kinematics` impl.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};
use ritz::{Operations, Path};

use super::settings::Plan;
use super::{GeneratedVariant, MAX_ORDER, capitalised, lit, plural, type_name};
use crate::emit::{self, FunctionKind};
use crate::program::Program;
use crate::series::{self, CoordinateSpec, Series};
use crate::strategy;

/// Slots of the first stage's output array: each non-constant coefficient node once (a
/// negated node by the node it negates), in order, grouped by set (pose, then columns).
fn stage_slots(
    first: &Program,
    sets: &[[strategy::NodePoly; 12]],
) -> (
    rustc_hash::FxHashMap<crate::program::NodeId, usize>,
    Vec<Vec<crate::program::NodeId>>,
) {
    let mut slots = rustc_hash::FxHashMap::default();
    let mut units = Vec::new();
    for set in sets {
        let mut unit = Vec::new();
        for poly in set {
            for &id in poly {
                // A negated coefficient is stored positive: the second stage negates it
                // where it reads it (and absorbs the sign into its sums).
                let stored = match *first.node(id) {
                    crate::program::Node::Const(_) => continue,
                    crate::program::Node::Neg(inner)
                        if !matches!(first.node(inner), crate::program::Node::Const(_)) =>
                    {
                        inner
                    }
                    _ => id,
                };
                if !slots.contains_key(&stored) {
                    slots.insert(stored, slots.len());
                    unit.push(stored);
                }
            }
        }
        units.push(unit);
    }
    (slots, units)
}

/// Running totals while a variant's functions are emitted.
#[derive(Default)]
pub(super) struct Tally {
    items: TokenStream,
    bodies: Vec<(usize, String)>,
    tip_calls: usize,
    tip_depth: usize,
    operations: Operations,
    largest_part: usize,
    functions: usize,
}

impl Tally {
    /// Adds a function whose calls also run a first stage of `shared` operations and
    /// critical path `shared_depth`.
    fn record(
        &mut self,
        kind: FunctionKind,
        f: emit::EmittedFunction,
        (shared, shared_depth): (usize, usize),
    ) {
        let per_call = f.operations + shared;
        match kind {
            FunctionKind::Tip => {
                self.operations.tip = per_call;
                self.tip_calls = f.calls;
                self.tip_depth = f.depth + shared_depth;
            }
            FunctionKind::At => self.operations.at = per_call,
            FunctionKind::TipJacobian => self.operations.tip_jacobian = per_call,
            FunctionKind::JacobianAt => self.operations.jacobian_at = per_call,
            FunctionKind::DirectionalAt | FunctionKind::NextTerm => {}
        }
        self.operations.emitted += f.operations;
        // `next_term` and the dynamics stage are not part of the strategy: their size
        // does not decide whether the strategy fits the operation limit.
        if !matches!(kind, FunctionKind::NextTerm | FunctionKind::DirectionalAt) {
            self.largest_part = self.largest_part.max(f.largest_part);
        }
        self.functions += f.parts;
        self.items.extend(f.items);
        self.bodies.extend(f.bodies);
    }

    /// Adds a first stage (coefficient function and its parts); returns its operations
    /// and critical path, which every call of the functions reading it also runs.
    fn record_stage(&mut self, stage: emit::EmittedFunction) -> (usize, usize) {
        self.operations.emitted += stage.operations;
        self.largest_part = self.largest_part.max(stage.largest_part);
        self.functions += stage.parts + 1;
        self.items.extend(stage.items);
        self.bodies.extend(stage.bodies);
        (stage.operations, stage.depth)
    }
}

impl Plan {
    /// Emits one variant (`series`: the expansion to `order`, for `expanded`).
    pub(super) fn variant(
        &self,
        coordinates: &[CoordinateSpec],
        path: Path,
        order: usize,
        segments: Option<usize>,
        series: Option<&Series>,
    ) -> GeneratedVariant {
        let rt = &self.runtime;
        let n = coordinates.len();
        let mut tally = Tally::default();
        // Recursive on linear trial functions: the power form, one program per station.
        let power_form = path == Path::Recursive && crate::power::applies(coordinates, order);
        // Whether `jacobian_at` runs a first stage that `jacobian_from` evaluates.
        let mut jacobian_stage = false;
        match path {
            _ if path != Path::Recursive || power_form => {
                // One program per station: the pose is built first, so the pose
                // function's cone is the same whether or not the Jacobian follows it, and
                // `tip`/`at` are emitted from the programs of `tip_jacobian`/`jacobian_at`.
                let derivatives = match (path, series) {
                    (Path::Expanded, Some(series)) => {
                        Some(strategy::SeriesDerivatives::new(series))
                    }
                    (Path::Expanded, None) => Some(strategy::SeriesDerivatives::new(
                        &series::expand(coordinates, order),
                    )),
                    _ => None,
                };
                let inputs = match path {
                    Path::Magnus => emit::Inputs {
                        pose: "`R_ek` and `u_k` by the Magnus method",
                        ..emit::Inputs::coordinates()
                    },
                    _ => emit::Inputs::coordinates(),
                };
                let mut functions = Vec::new();
                for (pose_kind, jacobian_kind) in [
                    (FunctionKind::Tip, FunctionKind::TipJacobian),
                    (FunctionKind::At, FunctionKind::JacobianAt),
                ] {
                    let station = pose_kind.station();
                    let mut program = Program::new();
                    let outputs = match &derivatives {
                        Some(derivatives) => {
                            strategy::expanded_with(&mut program, derivatives, station)
                        }
                        None if power_form => crate::power::recursive_power(
                            &mut program,
                            coordinates,
                            order,
                            station,
                            true,
                        ),
                        None => crate::magnus::magnus(
                            &mut program,
                            coordinates,
                            order,
                            segments.expect("Magnus variants have segments"),
                            station,
                            true,
                        ),
                    };
                    let pose_only = strategy::Outputs {
                        pose: outputs.pose,
                        jacobian: Vec::new(),
                    };
                    for (kind, outputs) in [(pose_kind, &pose_only), (jacobian_kind, &outputs)] {
                        let f = emit::function(
                            &program,
                            kind,
                            outputs,
                            n,
                            self.operation_limit,
                            &inputs,
                            &self.runtime,
                        );
                        functions.push((kind, f));
                    }
                }
                // Recorded in the order of `FunctionKind::ALL`.
                functions.sort_by_key(|(kind, _)| FunctionKind::ALL.iter().position(|k| k == kind));
                for (kind, f) in functions {
                    tally.record(kind, f, (0, 0));
                }
            }
            _ => {
                // Two stages: the recursion (shared by the tip and the general-ξ function)
                // writes coefficient arrays; each function evaluates them at its station.
                for (jacobian, stage_name, kinds) in [
                    (false, "coefficients", [FunctionKind::Tip, FunctionKind::At]),
                    (
                        true,
                        "coefficients_with_jacobian",
                        [FunctionKind::TipJacobian, FunctionKind::JacobianAt],
                    ),
                ] {
                    let mut first = Program::new();
                    let sets = strategy::recursive(&mut first, coordinates, order, jacobian);
                    let (slots, units) = stage_slots(&first, &sets);
                    let (stage, _, stage_len) = emit::coefficients_function(
                        &first,
                        stage_name,
                        &units,
                        n,
                        self.operation_limit,
                        &self.runtime,
                    );
                    let stage_ident = format_ident!("{}", stage_name);
                    // With dynamics, `jacobian_at` is the stage and `jacobian_from`, so
                    // that `stations_at` runs the stage once for all stations.
                    let from_stage = self.dynamics && jacobian;
                    jacobian_stage |= from_stage;
                    let inputs = emit::Inputs {
                        array: "c",
                        call: Some(quote!(let c = Self::#stage_ident(q);)),
                        ..emit::Inputs::coordinates()
                    };
                    let shared = tally.record_stage(stage);
                    for kind in kinds {
                        let mut second = Program::new();
                        let outputs = strategy::evaluate_coefficients(
                            &mut second,
                            &first,
                            &sets,
                            &slots,
                            kind.station(),
                        );
                        let general_from = from_stage && kind == FunctionKind::JacobianAt;
                        let from_inputs = emit::Inputs {
                            array: "c",
                            call: None,
                            from_stage: Some(stage_len),
                            ..emit::Inputs::coordinates()
                        };
                        let f = emit::function(
                            &second,
                            kind,
                            &outputs,
                            n,
                            usize::MAX,
                            if general_from { &from_inputs } else { &inputs },
                            &self.runtime,
                        );
                        tally.record(kind, f, shared);
                        if general_from {
                            tally.items.extend(jacobian_at_from_stage(
                                n,
                                &stage_ident,
                                &self.runtime,
                            ));
                        }
                    }
                }
            }
        }
        if self.dynamics && path == Path::Recursive {
            self.directional_stage(coordinates, order, &mut tally);
            tally
                .items
                .extend(stations_at(n, jacobian_stage, &self.runtime));
        }
        let projection = (self.dynamics && path == Path::Recursive)
            .then(|| self.cost.admit(coordinates, order, self.base, self.inertia))
            .flatten()
            .map(|projection| {
                let type_ident = format_ident!("{}", type_name(path, order, segments));
                super::projected::emit_projection(&projection, &type_ident, &self.runtime)
            });
        // Above the projection limit at order ≤ 2, the fused assembly's table as
        // constants (the runtime's loops read it; generated bodies measured slower).
        let fused =
            (self.dynamics && path == Path::Recursive && projection.is_none() && order <= 2).then(
                || {
                    super::projected::emit_fused_stations(
                        coordinates,
                        order,
                        self.inertia.rotary || self.inertia.payload,
                        &self.runtime,
                    )
                },
            );
        let next_term = path != Path::Magnus && order < MAX_ORDER;
        if next_term {
            let mut program = Program::new();
            let outputs = strategy::next_term(&mut program, coordinates, order);
            let f = emit::function(
                &program,
                FunctionKind::NextTerm,
                &outputs,
                n,
                self.operation_limit,
                &emit::Inputs::coordinates(),
                &self.runtime,
            );
            tally.record(FunctionKind::NextTerm, f, (0, 0));
        }
        let Tally {
            mut items,
            mut bodies,
            tip_calls,
            tip_depth,
            operations,
            largest_part,
            functions,
        } = tally;
        let type_name = format_ident!("{}", type_name(path, order, segments));
        let (n, order_lit) = (lit(n), lit(order));
        let path_ident = format_ident!("{}", capitalised(path.name()));
        let strategy_text = match segments {
            Some(s) => format!("{} strategy on {}", path.name(), plural(s, "segment")),
            None => format!("{} strategy", path.name()),
        };
        let doc = format!(
            " Model `{}` at order {order}, {strategy_text}: {} coordinates.",
            self.name, n
        );
        let directional = (self.dynamics && path == Path::Recursive).then(|| {
            quote! {
                fn directional_at(&self, xi: f64, q: &[f64], v: &[f64]) -> Option<[#rt::Pose; 3]> {
                    Some(Self::directional_at(xi, #rt::support::fixed(q), #rt::support::fixed(v)))
                }
                fn stations_at(
                    &self,
                    xis: &[f64],
                    q: &[f64],
                    v: &[f64],
                    poses: &mut [[#rt::Pose; 3]],
                    d_rotation: &mut [#rt::nalgebra::Matrix3<f64>],
                    d_displacement: &mut [#rt::nalgebra::Vector3<f64>],
                ) -> bool {
                    Self::stations_at(xis, #rt::support::fixed(q), #rt::support::fixed(v), poses, d_rotation, d_displacement);
                    true
                }
            }
        });
        let projected_counts = projection
            .as_ref()
            .map(|p| (p.operations.0, p.operations.1, p.monomials));
        let (projected_impl, projected_fn) = match projection {
            Some(p) => {
                items.extend(p.items);
                bodies.extend(p.bodies);
                (
                    p.trait_impl,
                    quote! {
                        fn projected(&self) -> Option<&dyn #rt::ProjectedEquations> { Some(self) }
                    },
                )
            }
            None => (TokenStream::new(), TokenStream::new()),
        };
        let fused_fn = match fused {
            Some((fused_items, method)) => {
                items.extend(fused_items);
                method
            }
            None => TokenStream::new(),
        };
        let next_term_impl = next_term.then(|| {
            quote! {
                fn next_term(&self, q: &[f64]) -> Option<#rt::Pose> {
                    Some(Self::next_term(#rt::support::fixed(q)))
                }
            }
        });
        let tokens = quote! {
            #[doc = #doc]
            #[derive(Clone, Copy, Debug, Default)]
            pub struct #type_name;

            impl #type_name {
                /// Number of generalised coordinates.
                pub const N: usize = #n;
                #items
            }

            impl #rt::Kinematics for #type_name {
                fn order(&self) -> usize { #order_lit }
                fn path(&self) -> #rt::Path { #rt::Path::#path_ident }
                fn n_coordinates(&self) -> usize { #n }
                fn tip(&self, q: &[f64]) -> #rt::Pose {
                    Self::tip(#rt::support::fixed(q))
                }
                fn at(&self, xi: f64, q: &[f64]) -> #rt::Pose {
                    Self::at(xi, #rt::support::fixed(q))
                }
                fn tip_jacobian(&self, q: &[f64], d_rotation: &mut [#rt::nalgebra::Matrix3<f64>], d_displacement: &mut [#rt::nalgebra::Vector3<f64>]) -> #rt::Pose {
                    Self::tip_jacobian(#rt::support::fixed(q), #rt::support::fixed_mut(d_rotation), #rt::support::fixed_mut(d_displacement))
                }
                fn jacobian_at(&self, xi: f64, q: &[f64], d_rotation: &mut [#rt::nalgebra::Matrix3<f64>], d_displacement: &mut [#rt::nalgebra::Vector3<f64>]) -> #rt::Pose {
                    Self::jacobian_at(xi, #rt::support::fixed(q), #rt::support::fixed_mut(d_rotation), #rt::support::fixed_mut(d_displacement))
                }
                #directional
                #next_term_impl
                #projected_fn
                #fused_fn
            }

            #projected_impl
        };
        let projected_text = projected_counts.map_or_else(String::new, |(values, tangent, monomials)| {
            format!("\n// Projected equations: {values} operations for every row group's values, {tangent} for the force tangents ({monomials} monomials).")
        });
        let header = format!(
            "// @generated {}: do not edit by hand.\n// Model `{}`, order {order}, {}: {} operations emitted; per call: tip {}, at {}, tip_jacobian {}, jacobian_at {}.{projected_text}\n\n",
            self.header,
            self.name,
            match segments {
                Some(s) => format!("{} on {}", path.name(), plural(s, "segment")),
                None => path.name().to_string(),
            },
            operations.emitted,
            operations.tip,
            operations.at,
            operations.tip_jacobian,
            operations.jacobian_at
        );
        GeneratedVariant {
            path,
            order,
            segments,
            operations,
            largest_part,
            functions,
            // Formatted later, only if kept (see `format_variants`).
            code: header + &tokens.to_string(),
            bodies,
            tip_calls,
            tip_depth,
        }
    }

    /// The directional stage of a model with dynamics: `coefficients_directional(q, v)`
    /// (the recursion on second-order jets) and `directional_at(ξ, q, v)`.
    pub(super) fn directional_stage(
        &self,
        coordinates: &[CoordinateSpec],
        order: usize,
        tally: &mut Tally,
    ) {
        let n = coordinates.len();
        let mut first = Program::new();
        let sets = strategy::recursive_directional(&mut first, coordinates, order);
        let (slots, units) = stage_slots(&first, &sets);
        let (stage, _, stage_len) = emit::coefficients_function(
            &first,
            "coefficients_directional",
            &units,
            2 * n,
            self.operation_limit,
            &self.runtime,
        );
        let (n_lit, two_n) = (lit(n), lit(2 * n));
        let rt = &self.runtime;
        // `directional_at` is the stage and `directional_from`, so that `stations_at`
        // runs the stage once for all stations.
        tally.items.extend(quote! {
            /// At `ξ`: the pose, its derivative along `v` (`D[v]`) and its second derivative along `v` (`D²[v, v]`): the stage, then [`Self::directional_from`].
            pub fn directional_at(xi: f64, q: &[f64; #n_lit], v: &[f64; #n_lit]) -> [#rt::Pose; 3] {
                let mut qv = [0.0; #two_n];
                qv[..#n_lit].copy_from_slice(q);
                qv[#n_lit..].copy_from_slice(v);
                Self::directional_from(xi, &Self::coefficients_directional(&qv))
            }
        });
        let inputs = emit::Inputs {
            array: "c",
            call: None,
            from_stage: Some(stage_len),
            ..emit::Inputs::coordinates()
        };
        tally.record_stage(stage);
        let mut second = Program::new();
        let outputs = strategy::evaluate_coefficients(
            &mut second,
            &first,
            &sets,
            &slots,
            strategy::Station::General,
        );
        let f = emit::function(
            &second,
            FunctionKind::DirectionalAt,
            &outputs,
            n,
            usize::MAX,
            &inputs,
            &self.runtime,
        );
        tally.record(FunctionKind::DirectionalAt, f, (0, 0));
    }
}

/// `jacobian_at` of a model with dynamics: its first stage, then `jacobian_from`.
fn jacobian_at_from_stage(n: usize, stage: &proc_macro2::Ident, rt: &emit::Runtime) -> TokenStream {
    let n = lit(n);
    quote! {
        /// The pose at `ξ` and its Jacobian columns `∂R_ek/∂q_i`, `∂u_k/∂q_i`: the stage, then [`Self::jacobian_from`].
        pub fn jacobian_at(
            xi: f64,
            q: &[f64; #n],
            d_rotation: &mut [#rt::nalgebra::Matrix3<f64>; #n],
            d_displacement: &mut [#rt::nalgebra::Vector3<f64>; #n],
        ) -> #rt::Pose {
            Self::jacobian_from(xi, &Self::#stage(q), d_rotation, d_displacement)
        }
    }
}

/// `stations_at` of a model with dynamics (`ritz::Kinematics::stations_at`): the
/// directional stage once for all stations, and the Jacobian's (`jacobian_stage`) or
/// `jacobian_at` at each station — the same numbers as the per-station functions.
fn stations_at(n: usize, jacobian_stage: bool, rt: &emit::Runtime) -> TokenStream {
    let (n_lit, two_n) = (lit(n), lit(2 * n));
    // The Jacobian at one station: from the shared stage where there is one.
    let (stage, jacobian) = if jacobian_stage {
        (
            Some(quote!(let c = Self::coefficients_with_jacobian(q);)),
            quote!(Self::jacobian_from(xi, &c, #rt::support::fixed_mut(d_rotation), #rt::support::fixed_mut(d_displacement))),
        )
    } else {
        (
            None,
            quote!(Self::jacobian_at(xi, q, #rt::support::fixed_mut(d_rotation), #rt::support::fixed_mut(d_displacement))),
        )
    };
    let jacobians = quote! {
        #stage
        for ((&xi, d_rotation), d_displacement) in xis
            .iter()
            .zip(d_rotation.chunks_exact_mut(#n_lit))
            .zip(d_displacement.chunks_exact_mut(#n_lit))
        {
            #jacobian;
        }
    };
    quote! {
        /// At every `ξ` of `xis`: `directional_at` into `poses` and, unless `d_rotation` is empty, `jacobian_at` into `d_rotation`, `d_displacement` (`N` columns a station), each first stage run once for all stations.
        pub fn stations_at(
            xis: &[f64],
            q: &[f64; #n_lit],
            v: &[f64; #n_lit],
            poses: &mut [[#rt::Pose; 3]],
            d_rotation: &mut [#rt::nalgebra::Matrix3<f64>],
            d_displacement: &mut [#rt::nalgebra::Vector3<f64>],
        ) {
            let mut qv = [0.0; #two_n];
            qv[..#n_lit].copy_from_slice(q);
            qv[#n_lit..].copy_from_slice(v);
            let directional = Self::coefficients_directional(&qv);
            for (&xi, pose) in xis.iter().zip(poses.iter_mut()) {
                *pose = Self::directional_from(xi, &directional);
            }
            if d_rotation.is_empty() {
                return;
            }
            #jacobians
        }
    }
}
