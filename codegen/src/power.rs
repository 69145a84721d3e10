//! The recursive strategy on power coefficients of the arc, for models whose trial
//! functions are at most linear in `ξ` (docs/THEORY.md, "The power form of the
//! recursion").
//!
//! On `[0, ξ]`, with `s = ξ t`, the rotation `R̂(t) = R_ek(ξ t)` solves
//! `dR̂/dt = R̂ K̃'(t)` with `K'(t) = ξ K(ξ t) = Σ_k K_k ξ^(k+1) t^k`: the pose at `ξ` is the
//! pose at the tip of a beam whose strain coefficients are scaled by `ξ^(k+1)`. So one
//! program serves every station, and the tip (`ξ = 1`) is its special case.
//!
//! With `C_{n,d}` the coefficient of `t^n` in `R_d` (homogeneous of degree `d` in `q`):
//!
//! - `C_{0,0} = I`, `C_{n,d} = Σ_k C_{n−1−k,d−1} W̃_{k,n}`, `W_{k,n} = K'_k / n`, nonzero
//!   only for `d ≤ n ≤ d·p` (`p` coefficients per field): the products skip the
//!   coefficients that vanish at `t = 0`, and `∫_0^t` is a division folded into `W`;
//! - `R^(m) = I + Σ_{d≤m} Σ_n C_{n,d}` (the value at `t = 1` is a plain sum);
//! - `u^(m) = ξ Σ_{d=1..m} Σ_n C_{n,d} e1 / (n+1) + Σ_k G_k γ'_k`, with
//!   `G_k = Σ_{d≤m−1} Σ_n C_{n,d} / (n+k+1)` on the shear columns and `γ'_k` the scaled
//!   shear coefficients.
//!
//! Jacobians, without differentiating the recursion coordinate by coordinate:
//!
//! - rotation: `R_ek(q)` is orthogonal as a formal power series in `q`, so
//!   `∂R/∂q_i = [∫_0^ξ R δK_i ds]~ R` (`δK_i = ψ_i e_f`), degree by degree:
//!   `∂R^(m) = Σ_{b<m} [∫_0^ξ R^(m−1−b) δK_i]~ R_b`;
//! - displacement: `u^(m) = Σ C_{n,d} y_{n,d}` is linear in the `C`, so its derivative is
//!   the adjoint of the recursion, on vectors: `b_{n,d} = y_{n,d} + Σ_k W_{k,n'} × b_{n',d+1}`
//!   (`n' = n+1+k`) and `∂u/∂q_i = Σ C_{n−1−k,d−1} (∂W_{k,n}/∂q_i × b_{n,d})`;
//! - shear coordinates move only `u`: `∂u/∂q_i = Σ_k ψ_ik ξ^(k+1) G_k e_c`.
//!
//! The power form loses accuracy with the degree of the trial functions (the
//! coefficients of shifted Legendre `P_2` sum to 13 times its range): the rounding grows
//! like `ε e^Θ`, `Θ = Σ_k ‖K_k‖₁/(k+1)`, which for linear fields is at most `5√3 θ`
//! (asserted in `tests/tests/hard_cases.rs`); [`applies`] keeps every other model on the
//! shifted-Chebyshev recursion.

use rustc_hash::FxHashMap as HashMap;

use num_traits::Zero;
use ritz::Field;

use crate::program::{NodeId, Program};
use crate::rational::{int, ratio};
use crate::series::CoordinateSpec;
use crate::strategy::{Outputs, PoseNodes, Station};

type Mat = [[NodeId; 3]; 3];
type Vec3 = [NodeId; 3];

/// The highest trial-function degree the power form accepts.
pub const MAX_DEGREE: usize = 1;

/// `true` when the power form serves the order-`order` series of these coordinates:
/// every trial function at most linear in `ξ`, and [`rounding_fits`] for the worst ratio
/// `ρ = Θ/θ` of the model ([`majorant_ratio`]).
pub fn applies(coordinates: &[CoordinateSpec], order: usize) -> bool {
    !coordinates.is_empty()
        && coordinates.iter().all(|c| c.trial.degree() <= MAX_DEGREE)
        && rounding_fits(majorant_ratio(coordinates), order)
}

/// The largest `Θ/θ` over all strains of the model (`Θ = Σ_k ‖K_k‖₁/(k+1)`,
/// `θ = ∫_0^1 ‖K‖₂`), for trial functions at most linear, with `c` curvature fields:
/// `√c` when all are constant (`‖·‖₁ ≤ √c ‖·‖₂`, `Θ = ‖K‖₁`); otherwise `5√c`: with
/// `K = a + b(2ξ − 1)`, `Θ = ‖a − b‖₁ + ‖b‖₁ ≤ √c (‖a‖ + 2‖b‖)`, and `θ ≥ ‖a‖` (Jensen)
/// and `θ ≥ ‖b‖/2`.
pub fn majorant_ratio(coordinates: &[CoordinateSpec]) -> f64 {
    let curvature: Vec<&CoordinateSpec> = coordinates
        .iter()
        .filter(|c| c.field.is_curvature())
        .collect();
    let mut fields: Vec<Field> = curvature.iter().map(|c| c.field).collect();
    fields.dedup();
    let root = (fields.len().max(1) as f64).sqrt();
    if curvature.iter().all(|c| c.trial.degree() == 0) {
        root
    } else {
        5.0 * root
    }
}

/// `true` when, wherever the truncation bound `Σ_{j>m} θ^j/j!` is at most 1, the power
/// form's rounding bound `(5Θ + 4m + 8) ε e^Θ` at `Θ = ρθ` stays below a tenth of the
/// truncation bound or within ten times the shifted-Chebyshev form's `(4m + 8) ε e^θ`:
/// the power form then costs no accuracy the series has. (For the catalogue's `spatial`,
/// `ρ = 5√3`, this holds to order 6; for a single constant field, `ρ = 1`, at every order.)
pub fn rounding_fits(rho: f64, order: usize) -> bool {
    let n = 4.0 * order as f64 + 8.0;
    let mut theta = 1e-4;
    while theta < 200.0 {
        let tail = ritz::reference::truncation::series_bound(theta, order);
        if tail > 1.0 {
            return true;
        }
        let big = rho * theta;
        let power = (5.0 * big + n) * f64::EPSILON * big.exp();
        let chebyshev = n * f64::EPSILON * theta.exp();
        if power > (0.1 * tail).max(10.0 * chebyshev) {
            return false;
        }
        theta *= 1.02;
    }
    true
}

/// The index of a curvature field in `K = (K1, K2, K3)`, or of a shear field in
/// `(φ12, φ13)`.
enum Role {
    Curvature(usize),
    Shear(usize),
}

fn role(field: Field) -> Role {
    match field {
        Field::K1 => Role::Curvature(0),
        Field::K2 => Role::Curvature(1),
        Field::K3 => Role::Curvature(2),
        Field::Phi12 => Role::Shear(0),
        Field::Phi13 => Role::Shear(1),
    }
}

/// The pose of the order-`order` series at `station` and, with `jacobian`, its
/// derivative by every coordinate; one program, inputs `q` (and `ξ`).
pub fn recursive_power(
    p: &mut Program,
    coordinates: &[CoordinateSpec],
    order: usize,
    station: Station,
    jacobian: bool,
) -> Outputs {
    let mut r = Recursion::new(p, coordinates, order, station);
    let pose = r.pose(p);
    let jacobian = if jacobian {
        (0..coordinates.len()).map(|i| r.column(p, i)).collect()
    } else {
        Vec::new()
    };
    Outputs { pose, jacobian }
}

struct Recursion<'a> {
    coordinates: &'a [CoordinateSpec],
    order: usize,
    /// Coefficients per field and strain (`p`).
    len: usize,
    /// `ξ^j`, `j ≤ len` (all one at the tip).
    xi_powers: Vec<NodeId>,
    /// `K'_k` per `k`.
    curvature: Vec<Vec3>,
    /// `(φ12'_k, φ13'_k)` per `k`.
    shear: Vec<[NodeId; 2]>,
    /// `W_{k,n} = K'_k / n`, by `(k, n)`.
    scaled: HashMap<(usize, usize), Vec3>,
    /// `c[d][n − d] = C_{n,d}`.
    c: Vec<Vec<Mat>>,
    /// `R_d(1) = Σ_n C_{n,d}`.
    degree_sums: Vec<Mat>,
    /// `G_k` (rows, shear columns), when the model has shear.
    shear_weights: Vec<[[NodeId; 2]; 3]>,
    /// `Σ_{b<m} [M_{f,k,m−1−b}]~ R_b` by `(f, k)`: the rotation column of `K'_{f,k}`.
    rotation_columns: HashMap<(usize, usize), Mat>,
    /// `Σ_n Z_{f,k,n} / n` by `(f, k)`: the displacement column of `K'_{f,k}`.
    displacement_columns: HashMap<(usize, usize), Vec3>,
    /// `b_{n,d}` as `adjoint[d][n − d]` (`d ≥ 1`), built on first use.
    adjoint: Vec<Vec<Vec3>>,
}

impl<'a> Recursion<'a> {
    fn new(
        p: &mut Program,
        coordinates: &'a [CoordinateSpec],
        order: usize,
        station: Station,
    ) -> Recursion<'a> {
        let len = coordinates
            .iter()
            .map(|c| c.trial.coeffs().len())
            .max()
            .unwrap_or(1)
            .max(1);
        let one = p.constant(int(1));
        let xi_powers: Vec<NodeId> = match station {
            Station::Tip => vec![one; len + 1],
            Station::General => {
                let xi = p.xi();
                let mut powers = vec![one];
                for _ in 0..len {
                    let last = *powers.last().expect("ξ^0");
                    powers.push(p.mul(last, xi));
                }
                powers
            }
        };
        // K'_{f,k} = ξ^(k+1) Σ_i ψ_ik q_i over the coordinates of the field.
        let strain = |p: &mut Program, field: Field, k: usize| -> NodeId {
            let terms: Vec<NodeId> = coordinates
                .iter()
                .enumerate()
                .filter(|(_, c)| c.field == field)
                .filter_map(|(i, c)| {
                    let a = c.trial.coeffs().get(k)?;
                    if a.is_zero() {
                        return None;
                    }
                    let qi = p.coordinate(i);
                    Some(p.scale(a, qi))
                })
                .collect();
            let sum = p.sum(&terms);
            p.mul(xi_powers[k + 1], sum)
        };
        let curvature: Vec<Vec3> = (0..len)
            .map(|k| [Field::K1, Field::K2, Field::K3].map(|f| strain(p, f, k)))
            .collect();
        let shear: Vec<[NodeId; 2]> = (0..len)
            .map(|k| [Field::Phi12, Field::Phi13].map(|f| strain(p, f, k)))
            .collect();
        Recursion {
            coordinates,
            order,
            len,
            xi_powers,
            curvature,
            shear,
            scaled: HashMap::default(),
            c: Vec::new(),
            degree_sums: Vec::new(),
            shear_weights: Vec::new(),
            rotation_columns: HashMap::default(),
            displacement_columns: HashMap::default(),
            adjoint: Vec::new(),
        }
    }

    /// `C_{n,d}`, if `d ≤ n ≤ d·p`.
    fn get(&self, d: usize, n: usize) -> Option<&Mat> {
        n.checked_sub(d).and_then(|offset| self.c[d].get(offset))
    }

    fn has_shear(&self) -> bool {
        self.coordinates
            .iter()
            .any(|c| matches!(role(c.field), Role::Shear(_)))
    }

    /// `W_{k,n} = K'_k / n`.
    fn w(&mut self, p: &mut Program, k: usize, n: usize) -> Vec3 {
        if let Some(w) = self.scaled.get(&(k, n)) {
            return *w;
        }
        let inverse = ratio(1, n as i64);
        let w = self.curvature[k].map(|x| p.scale(&inverse, x));
        self.scaled.insert((k, n), w);
        w
    }

    /// The pose: the primal recursion, the rotation sum and the displacement.
    fn pose(&mut self, p: &mut Program) -> PoseNodes {
        let (zero, one) = (p.zero(), p.constant(int(1)));
        let identity: Mat =
            std::array::from_fn(|a| std::array::from_fn(|b| if a == b { one } else { zero }));
        self.c = vec![vec![identity]];
        for d in 1..=self.order {
            let mut row = Vec::new();
            for n in d..=d * self.len {
                let mut acc: Mat = [[zero; 3]; 3];
                for k in 0..self.len {
                    let Some(source) = n.checked_sub(1 + k) else {
                        continue;
                    };
                    let Some(&previous) = self.get(d - 1, source) else {
                        continue;
                    };
                    let w = self.w(p, k, n);
                    let product = times_skew(p, &previous, &w);
                    acc = add(p, &acc, &product);
                }
                row.push(acc);
            }
            self.c.push(row);
        }
        self.degree_sums = self
            .c
            .iter()
            .map(|row| row.iter().fold([[zero; 3]; 3], |s, m| add(p, &s, m)))
            .collect();
        // Smallest terms first.
        let mut rotation = [[zero; 3]; 3];
        for d in (1..=self.order).rev() {
            rotation = add(p, &rotation, &self.degree_sums[d]);
        }
        let rotation = add(p, &rotation, &identity);

        // e1 part: ξ Σ_n (Σ_{d≥1} C_{n,d} e1) / (n+1).
        let mut e1_part = [zero; 3];
        for n in (1..=self.order * self.len).rev() {
            let mut column = [zero; 3];
            for d in 1..=self.order {
                if let Some(m) = self.get(d, n) {
                    column = std::array::from_fn(|a| p.add(column[a], m[a][0]));
                }
            }
            let weight = ratio(1, (n + 1) as i64);
            e1_part = std::array::from_fn(|a| {
                let term = p.scale(&weight, column[a]);
                p.add(e1_part[a], term)
            });
        }
        let xi = self.xi_powers[1];
        let mut displacement = e1_part.map(|x| p.mul(xi, x));
        if self.has_shear() {
            self.shear_weights = (0..self.len).map(|k| self.shear_weight(p, k)).collect();
            for k in 0..self.len {
                let g = self.shear_weights[k];
                let [s12, s13] = self.shear[k];
                displacement = std::array::from_fn(|a| {
                    let x = p.mul(g[a][0], s12);
                    let y = p.mul(g[a][1], s13);
                    let xy = p.add(x, y);
                    p.add(displacement[a], xy)
                });
            }
        }
        PoseNodes {
            rotation,
            displacement,
        }
    }

    /// `G_k = Σ_{d≤m−1} Σ_n C_{n,d} / (n+k+1)` on columns 2 and 3.
    fn shear_weight(&self, p: &mut Program, k: usize) -> [[NodeId; 2]; 3] {
        let zero = p.zero();
        let mut g = [[zero; 2]; 3];
        let top = self.order.saturating_sub(1);
        for n in (0..=top * self.len).rev() {
            let mut f = [[zero; 2]; 3];
            for d in 0..=top {
                if let Some(m) = self.get(d, n) {
                    f = std::array::from_fn(|a| {
                        std::array::from_fn(|j| p.add(f[a][j], m[a][j + 1]))
                    });
                }
            }
            let weight = ratio(1, (n + k + 1) as i64);
            g = std::array::from_fn(|a| {
                std::array::from_fn(|j| {
                    let term = p.scale(&weight, f[a][j]);
                    p.add(g[a][j], term)
                })
            });
        }
        g
    }

    /// `ψ_ik ξ^(k+1)`: the derivative of `K'_{f,k}` (or `γ'_k`) by coordinate `i`.
    fn trial_scale(&self, p: &mut Program, i: usize, k: usize) -> Option<NodeId> {
        let a = self.coordinates[i].trial.coeffs().get(k)?;
        if a.is_zero() {
            return None;
        }
        Some(p.scale(a, self.xi_powers[k + 1]))
    }

    /// `∂(R^(m), u^(m)) / ∂q_i`.
    fn column(&mut self, p: &mut Program, i: usize) -> PoseNodes {
        let zero = p.zero();
        let mut rotation: Mat = [[zero; 3]; 3];
        let mut displacement: Vec3 = [zero; 3];
        for k in 0..self.len {
            let Some(scale) = self.trial_scale(p, i, k) else {
                continue;
            };
            match role(self.coordinates[i].field) {
                Role::Curvature(f) => {
                    let dr = self.rotation_column(p, f, k);
                    let du = self.displacement_column(p, f, k);
                    rotation = std::array::from_fn(|a| {
                        std::array::from_fn(|b| {
                            let term = p.mul(scale, dr[a][b]);
                            p.add(rotation[a][b], term)
                        })
                    });
                    displacement = std::array::from_fn(|a| {
                        let term = p.mul(scale, du[a]);
                        p.add(displacement[a], term)
                    });
                }
                Role::Shear(j) => {
                    let g = self.shear_weights[k];
                    displacement = std::array::from_fn(|a| {
                        let term = p.mul(scale, g[a][j]);
                        p.add(displacement[a], term)
                    });
                }
            }
        }
        PoseNodes {
            rotation,
            displacement,
        }
    }

    /// `Σ_{b<m} [M_{f,k,m−1−b}]~ R_b(1)` with
    /// `M_{f,k,j} = Σ_{d≤j} Σ_n C_{n,d} e_f / (n+k+1)`: `∂R^(m)/∂K'_{f,k}`.
    fn rotation_column(&mut self, p: &mut Program, f: usize, k: usize) -> Mat {
        if let Some(m) = self.rotation_columns.get(&(f, k)) {
            return *m;
        }
        let zero = p.zero();
        // M_{f,k,j}, j = 0..m−1.
        let mut partial = Vec::with_capacity(self.order);
        let mut running = [zero; 3];
        for d in 0..self.order {
            let mut homogeneous = [zero; 3];
            for n in (d..=d * self.len).rev() {
                let m = self.get(d, n).expect("d ≤ n ≤ d·p");
                let weight = ratio(1, (n + k + 1) as i64);
                homogeneous = std::array::from_fn(|a| {
                    let term = p.scale(&weight, m[a][f]);
                    p.add(homogeneous[a], term)
                });
            }
            running = std::array::from_fn(|a| p.add(running[a], homogeneous[a]));
            partial.push(running);
        }
        let mut column: Mat = [[zero; 3]; 3];
        for b in (0..self.order).rev() {
            let v = partial[self.order - 1 - b];
            let product = skew_times(p, &v, &self.degree_sums[b]);
            column = add(p, &column, &product);
        }
        self.rotation_columns.insert((f, k), column);
        column
    }

    /// The adjoint vectors `b_{n,d}`, `d = m` down to 1:
    /// `b_{n,d} = y_{n,d} + Σ_k W_{k,n+1+k} × b_{n+1+k,d+1}` with
    /// `y_{n,d} = ξ e1 / (n+1) + [d < m] Σ_k γ'_k / (n+k+1)`.
    fn build_adjoint(&mut self, p: &mut Program) {
        if !self.adjoint.is_empty() {
            return;
        }
        let zero = p.zero();
        let m = self.order;
        let has_shear = self.has_shear();
        let mut adjoint: Vec<Vec<Vec3>> = vec![Vec::new(); m + 1];
        for d in (1..=m).rev() {
            let mut row = Vec::new();
            for n in d..=d * self.len {
                let weight = ratio(1, (n + 1) as i64);
                let mut y = [p.scale(&weight, self.xi_powers[1]), zero, zero];
                if d < m && has_shear {
                    for k in 0..self.len {
                        let weight = ratio(1, (n + k + 1) as i64);
                        for j in 0..2 {
                            let term = p.scale(&weight, self.shear[k][j]);
                            y[j + 1] = p.add(y[j + 1], term);
                        }
                    }
                }
                if d < m {
                    for k in 0..self.len {
                        let target = n + 1 + k;
                        let Some(&next) = target
                            .checked_sub(d + 1)
                            .and_then(|offset| adjoint[d + 1].get(offset))
                        else {
                            continue;
                        };
                        let w = self.w(p, k, target);
                        let product = cross(p, &w, &next);
                        y = std::array::from_fn(|a| p.add(y[a], product[a]));
                    }
                }
                row.push(y);
            }
            adjoint[d] = row;
        }
        self.adjoint = adjoint;
    }

    /// `Σ_n Z_{f,k,n} / n` with `Z_{f,k,n} = Σ_d C_{n−1−k,d−1} (e_f × b_{n,d})`:
    /// `∂u^(m)/∂K'_{f,k}`.
    fn displacement_column(&mut self, p: &mut Program, f: usize, k: usize) -> Vec3 {
        if let Some(v) = self.displacement_columns.get(&(f, k)) {
            return *v;
        }
        self.build_adjoint(p);
        let zero = p.zero();
        let mut total = [zero; 3];
        for n in (1 + k..=self.order * self.len).rev() {
            let mut z = [zero; 3];
            for d in 1..=self.order {
                let Some(b) = n.checked_sub(d).and_then(|o| self.adjoint[d].get(o)) else {
                    continue;
                };
                let Some(previous) = self.get(d - 1, n - 1 - k) else {
                    continue;
                };
                let term = times_cross_axis(p, previous, f, b);
                z = std::array::from_fn(|a| p.add(z[a], term[a]));
            }
            let weight = ratio(1, n as i64);
            total = std::array::from_fn(|a| {
                let term = p.scale(&weight, z[a]);
                p.add(total[a], term)
            });
        }
        self.displacement_columns.insert((f, k), total);
        total
    }
}

fn add(p: &mut Program, a: &Mat, b: &Mat) -> Mat {
    std::array::from_fn(|r| std::array::from_fn(|c| p.add(a[r][c], b[r][c])))
}

/// `C W̃`: row `a` is `C_a × w`, `(C W̃)_{ab} = C_{a,b+1} w_{b+2} − C_{a,b+2} w_{b+1}`.
fn times_skew(p: &mut Program, c: &Mat, w: &Vec3) -> Mat {
    std::array::from_fn(|a| cross(p, &c[a], w))
}

/// `x × y`.
fn cross(p: &mut Program, x: &Vec3, y: &Vec3) -> Vec3 {
    std::array::from_fn(|a| {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let left = p.mul(x[b], y[c]);
        let right = p.mul(x[c], y[b]);
        p.sub(left, right)
    })
}

/// `ṽ M`: column `b` is `v × M e_b`.
fn skew_times(p: &mut Program, v: &Vec3, m: &Mat) -> Mat {
    let columns: [Vec3; 3] =
        std::array::from_fn(|b| cross(p, v, &std::array::from_fn(|a| m[a][b])));
    std::array::from_fn(|a| std::array::from_fn(|b| columns[b][a]))
}

/// `C (e_f × b)`: `(e_f × b)_{f+1} = −b_{f+2}`, `(e_f × b)_{f+2} = b_{f+1}`.
fn times_cross_axis(p: &mut Program, c: &Mat, f: usize, b: &Vec3) -> Vec3 {
    let (g, h) = ((f + 1) % 3, (f + 2) % 3);
    std::array::from_fn(|a| {
        let left = p.mul(c[a][h], b[g]);
        let right = p.mul(c[a][g], b[h]);
        p.sub(left, right)
    })
}
