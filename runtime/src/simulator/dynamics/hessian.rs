//! The second derivatives of the Gauss-point path at order `m ≥ 3`, from a table made
//! once at set-up: the exact tangent's kinematics by two contractions of the table.
//!
//! At order `m` the pose is a polynomial of degree `m` in `q` at every `ξ`, so each second
//! derivative `X_{,ij}` (`X = R, u`) is a polynomial of degree `d = m − 2`:
//!
//! ```text
//! X_{,ij}(q) = Σ_α h_{ij,α} q^α  (|α| ≤ d),    D³X[e_j, q̇, q̇] = Σ_l D X_{,jl}(q)[q̇] q̇_l,
//! D X_{,ij}(q)[q̇] = Σ_α h_{ij,α} D(q^α)[q̇].
//! ```
//!
//! The coefficients come from `X_{,ij}` polarised at the lattice `q = β / d`, `|β| ≤ d`
//! (which determines a polynomial of degree `d` uniquely), by solving the monomials'
//! Vandermonde system once for every station, pair and component. The monomials and
//! their derivatives along `q̇` are formed once a state, `q^α = q^{α − e_k} q_k` from a
//! parent; the contractions cost `24 M` a pair and station with `M = C(n + d, d)`
//! monomials. Polarising at every tangent instead costs `n (n + 1) / 2` directional
//! evaluations a station and `2⌊(m − 1)/2⌋ n` more for `D³X` (docs/DYNAMICS.md).

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::FlexibleLink;
use super::tangent::SecondDerivatives;

/// Tables above this many numbers are not made (the Gauss-point path then keeps its
/// approximate tangent): 2²¹ numbers, 16 MiB.
const HESSIAN_TABLE_LIMIT: usize = 1 << 21;

/// The orders the table is made for: up to 6, a Hessian of degree 4. The monomials'
/// rounding grows with the amplitude as `|q|^d` (a roll-up to a full circle at order 30
/// on one coordinate: Newton on the table's tangent did not converge), and the
/// monomials' count as `C(n + d, d)`: above, the Gauss-point path keeps the approximate
/// tangent.
const HESSIAN_TABLE_ORDERS: usize = 6;

/// How closely the table must reproduce the polarised second derivatives off its lattice,
/// relative to their largest entry (orders 3 to 5 on demo_arm: 2e-16; order 30 on one
/// coordinate: 1e-3, so not used).
const TABLE_CHECK: f64 = 1e-11;

/// What the exact tangent from the table costs with the residual at order 3, in residual
/// evaluations ([`crate::simulator::integrator::SecondOrderSystem::iteration_matrix_cost`]):
/// measured (perf, `arm_payload_gravity` at order 3 on the generic evaluator, a fresh
/// tangent every step) the station terms and the table's contractions took 34 % of the
/// run over 5 000 tangents and the residuals 55 % over 15 000, `1 + 1.85`. With it Newton
/// keeps the last step's matrix where that needs few corrections: `shear_stiff` at order 3
/// 0.124 → 0.067 s (1.0 → 1.1 corrections a step), the arm 0.99 → 1.03 s (2.0 → 2.4),
/// medians of alternating runs (docs/BENCHMARKS.md). Above order 3 the contractions'
/// part grows with the monomials, `M / (n + 1)` times ([`HessianTable::tangent_cost`]).
const ORDER_3_TANGENT_COST: f64 = 3.0;

/// The table of every station of the exact tangent (the Gauss points, then the tip).
#[derive(Clone, Debug)]
pub(super) struct HessianTable {
    /// The monomials `q^α`, `|α| ≤ d`, by degree: the first is `1`, each other
    /// `q^{parent} q_k` as `(parent, k)`.
    monomials: Vec<(usize, usize)>,
    /// Each station's `h_{ij,α}` as 12 numbers (`R` column-major, then `u`), at
    /// `pair · M + α` for the pair index of `(i, j)` ([`SecondDerivatives`]' packing).
    stations: Vec<Vec<[f64; 12]>>,
    n: usize,
}

/// The buffers of one evaluation of the table.
#[derive(Clone, Debug, Default)]
pub(super) struct HessianWork {
    /// The second derivatives at every station.
    pub(super) out: Vec<SecondDerivatives>,
    /// `D X_{,ij}[q̇]` of one station, one entry a pair.
    rate: Vec<[f64; 12]>,
    /// `q^α` and `D(q^α)[q̇]`.
    values: Vec<f64>,
    rates: Vec<f64>,
}

/// The monomials of degree ≤ `degree` in `n` variables as `(parent, k)` (the first, `1`,
/// has no parent: `(0, n)`), with their exponents.
fn monomials(n: usize, degree: usize) -> (Vec<(usize, usize)>, Vec<Vec<u8>>) {
    let mut links = vec![(0, n)];
    let mut exponents = vec![vec![0u8; n]];
    // The last variable of each monomial: a child multiplies by it or a later one, so
    // each monomial comes once.
    let mut last = vec![0usize];
    let mut level = 0..1;
    for _ in 0..degree {
        let start = links.len();
        for parent in level.clone() {
            for k in last[parent]..n {
                let mut alpha = exponents[parent].clone();
                alpha[k] += 1;
                links.push((parent, k));
                exponents.push(alpha);
                last.push(k);
            }
        }
        level = start..links.len();
    }
    (links, exponents)
}

/// `q^α` and `D(q^α)[v]` of every monomial into `values`, `rates`.
#[inline(always)]
fn monomial_values(
    links: &[(usize, usize)],
    q: &[f64],
    v: &[f64],
    values: &mut [f64],
    rates: &mut [f64],
) {
    values[0] = 1.0;
    rates[0] = 0.0;
    for (a, &(parent, k)) in links.iter().enumerate().skip(1) {
        values[a] = values[parent] * q[k];
        rates[a] = rates[parent] * q[k] + values[parent] * v[k];
    }
}

impl FlexibleLink {
    /// The Hessian table at orders 3 to [`HESSIAN_TABLE_ORDERS`] on the Gauss-point path
    /// when within [`HESSIAN_TABLE_LIMIT`] and its check; `None` otherwise.
    pub(super) fn hessian_table(&self) -> Option<HessianTable> {
        let (n, m) = (self.n, self.kinematics.order());
        if !(3..=HESSIAN_TABLE_ORDERS).contains(&m) {
            return None;
        }
        let degree = m - 2;
        let stations = self.gauss.len() + 1;
        let pairs = n * (n + 1) / 2;
        // M = C(n + d, d), in u128 against overflow at large n and d.
        let count = (1..=degree as u128).fold(1u128, |c, k| c * (n as u128 + k) / k);
        if count * (stations * pairs * 12) as u128 > HESSIAN_TABLE_LIMIT as u128 {
            return None;
        }
        let (links, exponents) = monomials(n, degree);
        let count = links.len();
        // The lattice β / d, |β| ≤ d: the monomials' exponents scaled.
        let mut vandermonde = DMatrix::zeros(count, count);
        let mut rhs = DMatrix::zeros(count, stations * pairs * 12);
        let (mut values, mut rates) = (vec![0.0; count], vec![0.0; count]);
        let zero = vec![0.0; n];
        for (p, beta) in exponents.iter().enumerate() {
            let point: Vec<f64> = beta.iter().map(|&b| f64::from(b) / degree as f64).collect();
            monomial_values(&links, &point, &zero, &mut values, &mut rates);
            for (a, &value) in values.iter().enumerate() {
                vandermonde[(p, a)] = value;
            }
            let second = self.second_derivatives_everywhere(&point, &zero);
            for (g, second) in second.iter().enumerate() {
                for pair in 0..pairs {
                    let (r, u) = second.packed(pair);
                    let column = (g * pairs + pair) * 12;
                    for c in 0..9 {
                        rhs[(p, column + c)] = r[c];
                    }
                    for c in 0..3 {
                        rhs[(p, column + 9 + c)] = u[c];
                    }
                }
            }
        }
        let coefficients = vandermonde.lu().solve(&rhs)?;
        let stations = (0..stations)
            .map(|g| {
                let mut table = vec![[0.0; 12]; pairs * count];
                for pair in 0..pairs {
                    let column = (g * pairs + pair) * 12;
                    for a in 0..count {
                        for c in 0..12 {
                            table[pair * count + a][c] = coefficients[(a, column + c)];
                        }
                    }
                }
                table
            })
            .collect();
        let table = HessianTable {
            monomials: links,
            stations,
            n,
        };
        // The interpolation's check, off the lattice: the Vandermonde system of high
        // degrees is ill-conditioned (order 30 on one coordinate: 1e-3 wrong), and a table
        // that does not reproduce the polarised derivatives to 1e-11 is not used.
        let point: Vec<f64> = (0..n).map(|k| 0.3 * ((k + 1) as f64).sin()).collect();
        let expected = self.second_derivatives_everywhere(&point, &zero);
        let mut work = table.work();
        second_derivatives_baseline(&table, &point, &zero, &mut work, false);
        let (mut scale, mut error) = (0.0f64, 0.0f64);
        for (expected, got) in expected.iter().zip(&work.out) {
            for pair in 0..pairs {
                let ((r, u), (r_got, u_got)) = (expected.packed(pair), got.packed(pair));
                scale = scale.max(r.amax()).max(u.amax());
                error = error.max((r - r_got).amax()).max((u - u_got).amax());
            }
        }
        (error <= TABLE_CHECK * scale).then_some(table)
    }
}

impl HessianTable {
    /// The buffers of [`second_derivatives_into`] for this table.
    pub(super) fn work(&self) -> HessianWork {
        let n = self.n;
        let count = self.monomials.len();
        HessianWork {
            out: vec![SecondDerivatives::zeros(n); self.stations.len()],
            rate: vec![[0.0; 12]; n * (n + 1) / 2],
            values: vec![0.0; count],
            rates: vec![0.0; count],
        }
    }

    /// Whether Newton iterates on the table's exact tangent (else on the approximate
    /// matrix, with the table's tangent where that does not contract): at order 3, where
    /// it measured about as fast as the approximate one (`arm_payload_gravity` 0.92 →
    /// 0.99–1.03 s, `shear_stiff` 0.077 → 0.067 s); not at order 4, where it measured
    /// slower (the arm 1.40 → 1.94 s, 2.998 → 3.646 corrections a step on kept
    /// matrices; `shear_stiff` 0.104 → 0.126 s; docs/BENCHMARKS.md).
    pub(super) fn serves_newton(&self) -> bool {
        self.monomials.len() == self.n + 1
    }

    /// What the exact tangent from the table costs with the residual, in residual
    /// evaluations: [`ORDER_3_TANGENT_COST`] with the contractions' part scaled by the
    /// monomials, `M / (n + 1)` (`1` at order 3).
    pub(super) fn tangent_cost(&self) -> f64 {
        let growth = self.monomials.len() as f64 / (self.n + 1) as f64;
        1.0 + (ORDER_3_TANGENT_COST - 1.0) * growth
    }
}

with_avx2_build! {
    /// Every station's second derivatives at `(q, q̇)` into `work.out` (module docs), in
    /// the AVX2 build when `wide` (`with_avx2_build!`): the flat loops over the 12 numbers
    /// of `(R, u)`.
    pub(super) fn second_derivatives_into(
        table: &HessianTable,
        q: &[f64],
        v: &[f64],
        work: &mut HessianWork,
        wide: bool,
    ) = second_derivatives_baseline, if wide;
}

#[inline(always)]
fn second_derivatives_baseline(
    table: &HessianTable,
    q: &[f64],
    v: &[f64],
    work: &mut HessianWork,
    _wide: bool,
) {
    let n = q.len();
    let count = table.monomials.len();
    let HessianWork {
        out,
        rate,
        values,
        rates,
    } = work;
    monomial_values(&table.monomials, q, v, values, rates);
    for (coefficients, out) in table.stations.iter().zip(out.iter_mut()) {
        for (pair, (row, rate)) in coefficients
            .chunks_exact(count)
            .zip(rate.iter_mut())
            .enumerate()
        {
            let (mut value, mut along_v) = ([0.0; 12], [0.0; 12]);
            for (entry, (&x, &dx)) in row.iter().zip(values.iter().zip(rates.iter())) {
                for c in 0..12 {
                    value[c] += entry[c] * x;
                    along_v[c] += entry[c] * dx;
                }
            }
            *rate = along_v;
            out.set_packed(
                pair,
                Matrix3::from_column_slice(&value[..9]),
                Vector3::from_column_slice(&value[9..]),
            );
        }
        // D³X[e_j, q̇, q̇] = Σ_l D X_{,jl}[q̇] q̇_l.
        for j in 0..n {
            let mut sum = [0.0; 12];
            for (l, &vl) in v.iter().enumerate() {
                let entry = &rate[out.index(j, l)];
                for c in 0..12 {
                    sum[c] += entry[c] * vl;
                }
            }
            out.set_third(
                j,
                Matrix3::from_column_slice(&sum[..9]),
                Vector3::from_column_slice(&sum[9..]),
            );
        }
    }
}
