//! Independent reference for the spin-up benchmark (Kane, Ryan & Banerjee 1987; Simo &
//! Vu-Quoc 1986): a uniform Euler–Bernoulli cantilever clamped at the axis of a hub whose
//! angle `θ(t)` is prescribed, in-plane bending only.
//!
//! Nothing here uses ritz's own kinematics, dynamics or integrators: the beam is
//! discretised with the clamped–free eigenfunctions
//! `φ_k(x) = cosh βx − cos βx − σ_k (sinh βx − sin βx)`, `cos β_kL cosh β_kL = −1`,
//! and integrated with classical fourth-order Runge–Kutta.
//!
//! # Equations
//! Rotating frame `(e1, e2)`, hub rate `θ̇ e3`; a point of the neutral axis at `(x + u1, w)`.
//! Its inertial acceleration has the components
//!
//! ```text
//! a1 = ü1 − 2θ̇ ẇ − θ̈ w − θ̇² (x + u1)
//! a2 = ẅ + 2θ̇ u̇1 + θ̈ (x + u1) − θ̇² w
//! ```
//!
//! With `w = Σ φ_k q_k`, Kane's equations are `∫ ρA (a1 ∂u1/∂q_k + a2 φ_k) dx + K q = 0`.
//!
//! * **Linear** (conventional) model: `u1 = 0`, so only `a2 = ẅ + θ̈ x − θ̇² w` acts:
//!   `M q̈ + (K − θ̇² M) q = −θ̈ b`.
//! * **Foreshortening** model: inextensible axis, `u1 = −½ ∫_0^x w'² ds`, so
//!   `∂u1/∂q_k = −∫_0^x w' φ_k' ds` (first order in `q`). Kept to first order in `q`,
//!   `a2 φ_k` is unchanged and only the zeroth-order part `−θ̇² x` of `a1` contributes:
//!   `∫_0^L ρA θ̇² x ∫_0^x w'φ_k' ds dx = θ̇² ∫_0^L ρA (L² − x²)/2 · w'φ_k' dx = θ̇² (K_g q)_k`,
//!   hence `M q̈ + (K + θ̇² (K_g − M)) q = −θ̈ b`.
//!
//! Here `M_kl = ∫ ρA φ_k φ_l`, `K_kl = ∫ EI φ_k'' φ_l''`, `K_g,kl = ∫ ρA (L² − x²)/2 φ_k' φ_l'`,
//! `b_k = ∫ ρA x φ_k`; the tip deflection in the rotating frame is `u2(L) = Σ φ_k(L) q_k`.

use ritz::nalgebra::DMatrix;

/// The spin-up problem: uniform cantilever on a hub with the smoothed ramp in rate.
#[derive(Clone, Debug, PartialEq)]
pub struct SpinUpCase {
    /// Final hub rate `Ω_s` (rad/s).
    pub rate: f64,
    /// Ramp time `T_s` (s).
    pub ramp: f64,
    /// End of the simulation (s).
    pub duration: f64,
    /// Beam length `L` (m).
    pub length: f64,
    /// Bending stiffness `EI` (N m²).
    pub ei: f64,
    /// Mass per length `ρA` (kg/m).
    pub rho_a: f64,
}

impl SpinUpCase {
    /// The benchmark beam: `L = 10 m`, `EI = 1.4e4 N m²`, `ρA = 1.2 kg/m`, `T_s = 15 s`,
    /// simulated over 0–20 s.
    pub fn benchmark(rate: f64) -> SpinUpCase {
        SpinUpCase {
            rate,
            ramp: 15.0,
            duration: 20.0,
            length: 10.0,
            ei: 1.4e4,
            rho_a: 1.2,
        }
    }

    /// Hub angle `θ(t)`.
    pub fn hub_angle(&self, t: f64) -> f64 {
        let (w, tr) = (self.rate, self.ramp);
        if t <= tr {
            let c = tr / (2.0 * std::f64::consts::PI);
            w / tr * (t * t / 2.0 + c * c * ((t / c).cos() - 1.0))
        } else {
            w * (t - tr / 2.0)
        }
    }

    /// Hub rate `θ̇(t)`.
    pub fn hub_rate(&self, t: f64) -> f64 {
        let (w, tr) = (self.rate, self.ramp);
        if t <= tr {
            let c = tr / (2.0 * std::f64::consts::PI);
            w / tr * (t - c * (t / c).sin())
        } else {
            w
        }
    }

    /// Hub angular acceleration `θ̈(t)`.
    pub fn hub_acceleration(&self, t: f64) -> f64 {
        let (w, tr) = (self.rate, self.ramp);
        if t <= tr {
            let c = tr / (2.0 * std::f64::consts::PI);
            w / tr * (1.0 - (t / c).cos())
        } else {
            0.0
        }
    }
}

/// Which first-order model to integrate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Formulation {
    /// Conventional linear model, `M q̈ + (K − θ̇² M) q = −θ̈ b`.
    Linear,
    /// Consistent first-order model with foreshortening,
    /// `M q̈ + (K + θ̇² (K_g − M)) q = −θ̈ b`.
    Foreshortening,
}

/// The result of one reference simulation.
#[derive(Clone, Debug)]
pub struct ReferenceRun {
    /// Sample times (s), `0, h, 2h, …, duration`.
    pub times: Vec<f64>,
    /// In-plane tip deflection `u2(L, t)` in the rotating frame (m).
    pub tip_deflection: Vec<f64>,
    /// `max |u2|` over the run, refined between samples by cubic Hermite interpolation.
    pub peak: f64,
    /// Time of the peak (s).
    pub t_peak: f64,
    /// `|u2| > L` at some time.
    pub diverged: bool,
}

/// `β_k L` of the `k`-th clamped–free mode (`k ≥ 1`): the root of `cos z cosh z = −1`
/// in `[(k−1)π, kπ]`, by bisection on `cos z + 1/cosh z` to the last bit.
pub fn clamped_free_root(k: usize) -> f64 {
    assert!(k >= 1);
    let f = |z: f64| z.cos() + 1.0 / z.cosh();
    let pi = std::f64::consts::PI;
    let (mut a, mut b) = ((k - 1) as f64 * pi, k as f64 * pi);
    let fa = f(a);
    assert!(fa * f(b) < 0.0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if f(m) * fa > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// One clamped–free eigenfunction, evaluated in a cancellation-free form:
/// `cosh y − σ sinh y = ½[(1+σ) e^{−y} + (1−σ) e^{y}]` with `1 − σ` computed directly.
#[derive(Clone, Copy, Debug)]
struct Mode {
    /// `β` (1/m).
    beta: f64,
    sigma: f64,
    one_minus_sigma: f64,
}

impl Mode {
    fn new(k: usize, length: f64) -> Mode {
        let z = clamped_free_root(k);
        let den = z.sinh() + z.sin();
        Mode {
            beta: z / length,
            sigma: (z.cosh() + z.cos()) / den,
            one_minus_sigma: (z.sin() - z.cos() - (-z).exp()) / den,
        }
    }

    /// `(φ, φ', φ'')` at `x`.
    fn eval(&self, x: f64) -> (f64, f64, f64) {
        let (b, s, r) = (self.beta, self.sigma, self.one_minus_sigma);
        let y = b * x;
        let (em, ep) = ((-y).exp(), y.exp());
        let (sn, cs) = y.sin_cos();
        let even = 0.5 * ((1.0 + s) * em + r * ep);
        let odd = 0.5 * (-(1.0 + s) * em + r * ep);
        (
            even - cs + s * sn,
            b * (odd + sn + s * cs),
            b * b * (even + cs - s * sn),
        )
    }
}

/// Gauss–Legendre nodes and weights on `[−1, 1]`.
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for j in 2..=n {
                    let p2 = ((2 * j - 1) as f64 * x * p1 - (j - 1) as f64 * p0) / j as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// The discretised beam in the eigenfunction basis.
#[derive(Clone, Debug)]
pub struct ModalBasis {
    /// `β_k L`.
    pub beta_l: Vec<f64>,
    /// `M_kl = ∫ ρA φ_k φ_l dx`.
    pub mass: DMatrix<f64>,
    /// `K_kl = ∫ EI φ_k'' φ_l'' dx`.
    pub stiffness: DMatrix<f64>,
    /// `K_g,kl = ∫ ρA (L² − x²)/2 φ_k' φ_l' dx`.
    pub geometric: DMatrix<f64>,
    /// `b_k = ∫ ρA x φ_k dx`.
    pub forcing: Vec<f64>,
    /// `φ_k(L)`.
    pub tip: Vec<f64>,
}

/// Mass, stiffness and geometric-stiffness matrices of the first `modes` eigenfunctions,
/// by 12-point Gauss–Legendre on 64 panels.
pub fn modal_basis(case: &SpinUpCase, modes: usize) -> ModalBasis {
    let l = case.length;
    let shapes: Vec<Mode> = (1..=modes).map(|k| Mode::new(k, l)).collect();
    let rule = gauss_legendre(12);
    let panels = 64;
    let mut mass = DMatrix::zeros(modes, modes);
    let mut stiffness = DMatrix::zeros(modes, modes);
    let mut geometric = DMatrix::zeros(modes, modes);
    let mut forcing = vec![0.0; modes];
    let dx = l / panels as f64;
    for p in 0..panels {
        for &(xi, wi) in &rule {
            let x = dx * (p as f64 + 0.5 * (xi + 1.0));
            let w = 0.5 * dx * wi;
            let v: Vec<(f64, f64, f64)> = shapes.iter().map(|m| m.eval(x)).collect();
            let tension = case.rho_a * (l * l - x * x) / 2.0;
            for k in 0..modes {
                forcing[k] += w * case.rho_a * x * v[k].0;
                for j in 0..modes {
                    mass[(k, j)] += w * case.rho_a * v[k].0 * v[j].0;
                    stiffness[(k, j)] += w * case.ei * v[k].2 * v[j].2;
                    geometric[(k, j)] += w * tension * v[k].1 * v[j].1;
                }
            }
        }
    }
    ModalBasis {
        beta_l: shapes.iter().map(|m| m.beta * l).collect(),
        mass,
        stiffness,
        geometric,
        forcing,
        tip: shapes.iter().map(|m| m.eval(l).0).collect(),
    }
}

/// First bending frequency of the non-rotating cantilever, `(β_1 L)² √(EI/(ρA L⁴))` (rad/s).
pub fn first_bending_frequency(case: &SpinUpCase) -> f64 {
    let z = clamped_free_root(1);
    z * z * (case.ei / (case.rho_a * case.length.powi(4))).sqrt()
}

/// Integrate `M q̈ + (K + θ̇² (c K_g − M)) q = −θ̈ b` (`c` = 0 or 1) from `(q0, v0)` with
/// RK4, `hub(t) = (θ̇, θ̈)`. Returns the run and the final state.
fn integrate(
    case: &SpinUpCase,
    basis: &ModalBasis,
    formulation: Formulation,
    hub: &dyn Fn(f64) -> (f64, f64),
    q0: &[f64],
    v0: &[f64],
    step: f64,
) -> (ReferenceRun, Vec<f64>, Vec<f64>) {
    let n = basis.tip.len();
    let c = match formulation {
        Formulation::Linear => 0.0,
        Formulation::Foreshortening => 1.0,
    };
    let minv = basis
        .mass
        .clone()
        .cholesky()
        .expect("mass matrix positive definite")
        .inverse();
    let a0 = &minv * &basis.stiffness;
    let g = &minv * (&basis.geometric * c - &basis.mass);
    let f = &minv * DMatrix::from_column_slice(n, 1, &basis.forcing);
    // Row-major copies for a tight inner loop.
    let a0: Vec<f64> = (0..n * n).map(|i| a0[(i / n, i % n)]).collect();
    let g: Vec<f64> = (0..n * n).map(|i| g[(i / n, i % n)]).collect();
    let f: Vec<f64> = (0..n).map(|i| f[(i, 0)]).collect();

    let accel = |t: f64, q: &[f64], out: &mut [f64]| {
        let (rate, acc) = hub(t);
        let r2 = rate * rate;
        for i in 0..n {
            let mut s = -acc * f[i];
            for j in 0..n {
                s -= (a0[i * n + j] + r2 * g[i * n + j]) * q[j];
            }
            out[i] = s;
        }
    };

    let steps = (case.duration / step).round().max(1.0) as usize;
    let h = case.duration / steps as f64;
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();

    let mut q = q0.to_vec();
    let mut v = v0.to_vec();
    let mut times = Vec::with_capacity(steps + 1);
    let mut tip = Vec::with_capacity(steps + 1);
    let mut tip_rate = Vec::with_capacity(steps + 1);
    times.push(0.0);
    tip.push(dot(&basis.tip, &q));
    tip_rate.push(dot(&basis.tip, &v));

    let (mut k1v, mut k2v, mut k3v, mut k4v) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut qs = vec![0.0; n];
    for s in 0..steps {
        let t = s as f64 * h;
        // k_q = v, k_v = a(q).
        accel(t, &q, &mut k1v);
        for i in 0..n {
            qs[i] = q[i] + 0.5 * h * v[i];
        }
        accel(t + 0.5 * h, &qs, &mut k2v);
        for i in 0..n {
            qs[i] = q[i] + 0.5 * h * (v[i] + 0.5 * h * k1v[i]);
        }
        accel(t + 0.5 * h, &qs, &mut k3v);
        for i in 0..n {
            qs[i] = q[i] + h * (v[i] + 0.5 * h * k2v[i]);
        }
        accel(t + h, &qs, &mut k4v);
        for i in 0..n {
            // k1q = v, k2q = v + h/2 k1v, k3q = v + h/2 k2v, k4q = v + h k3v.
            q[i] += h * (v[i] + h / 6.0 * (k1v[i] + k2v[i] + k3v[i]));
            v[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        times.push((s + 1) as f64 * h);
        tip.push(dot(&basis.tip, &q));
        tip_rate.push(dot(&basis.tip, &v));
        if !tip.last().unwrap().is_finite() {
            break;
        }
    }

    let (peak, t_peak) = refined_peak(&times, &tip, &tip_rate);
    let diverged = tip.iter().any(|u| u.is_nan() || u.abs() > case.length);
    (
        ReferenceRun {
            times,
            tip_deflection: tip,
            peak,
            t_peak,
            diverged,
        },
        q,
        v,
    )
}

/// `max |u|` of the cubic Hermite interpolant of samples `(t_i, u_i, u̇_i)`.
fn refined_peak(t: &[f64], u: &[f64], du: &[f64]) -> (f64, f64) {
    let mut best = (u[0].abs(), t[0]);
    for i in 0..u.len() {
        if u[i].abs() > best.0 {
            best = (u[i].abs(), t[i]);
        }
    }
    for i in 0..u.len() - 1 {
        if du[i] * du[i + 1] > 0.0 {
            continue;
        }
        let h = t[i + 1] - t[i];
        let (p0, p1, m0, m1) = (u[i], u[i + 1], du[i] * h, du[i + 1] * h);
        // p(s) = h00 p0 + h10 m0 + h01 p1 + h11 m1; p'(s) = A s² + B s + C.
        let a = 6.0 * p0 + 3.0 * m0 - 6.0 * p1 + 3.0 * m1;
        let b = -6.0 * p0 - 4.0 * m0 + 6.0 * p1 - 2.0 * m1;
        let c = m0;
        let mut roots = Vec::new();
        if a.abs() < 1e-300 {
            if b != 0.0 {
                roots.push(-c / b);
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let sq = disc.sqrt();
                let qq = -0.5 * (b + b.signum() * sq);
                if qq != 0.0 {
                    roots.push(qq / a);
                    roots.push(c / qq);
                } else {
                    roots.push(0.0);
                }
            }
        }
        for s in roots {
            if !(0.0..=1.0).contains(&s) {
                continue;
            }
            let (s2, s3) = (s * s, s * s * s);
            let p = (2.0 * s3 - 3.0 * s2 + 1.0) * p0
                + (s3 - 2.0 * s2 + s) * m0
                + (-2.0 * s3 + 3.0 * s2) * p1
                + (s3 - s2) * m1;
            if p.abs() > best.0 {
                best = (p.abs(), t[i] + s * h);
            }
        }
    }
    best
}

/// Simulate the spin-up from rest with `modes` eigenfunctions and RK4 step `step`.
pub fn simulate(
    case: &SpinUpCase,
    formulation: Formulation,
    modes: usize,
    step: f64,
) -> ReferenceRun {
    let basis = modal_basis(case, modes);
    let hub = |t: f64| (case.hub_rate(t), case.hub_acceleration(t));
    let zero = vec![0.0; modes];
    integrate(case, &basis, formulation, &hub, &zero, &zero, step).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use ritz::nalgebra::SymmetricEigen;
    use std::fmt::Write;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    /// Tip deflection at time `t` (nearest sample).
    fn sample(run: &ReferenceRun, t: f64) -> f64 {
        let h = run.times[1] - run.times[0];
        let i = ((t / h).round() as usize).min(run.times.len() - 1);
        run.tip_deflection[i]
    }

    #[test]
    fn first_frequency_and_roots() {
        let case = SpinUpCase::benchmark(6.0);
        let w1 = first_bending_frequency(&case);
        let scale = (case.ei / (case.rho_a * case.length.powi(4))).sqrt();
        println!(
            "first bending frequency ω1 = {w1:.10} rad/s  (= {:.8} √(EI/ρAL⁴), √(EI/ρAL⁴) = {scale:.10})",
            w1 / scale
        );
        assert!(rel(w1 / scale, 3.516015) < 1e-6);
        let known = [
            1.875104068711961,
            4.694091132974175,
            7.854757438237613,
            10.995540734875467,
            14.13716839104647,
            17.278759532088237,
        ];
        for (k, z) in known.iter().enumerate() {
            let r = clamped_free_root(k + 1);
            println!("β_{} L = {r:.15}", k + 1);
            assert!(rel(r, *z) < 1e-12, "root {k}: {r} vs {z}");
        }
    }

    #[test]
    fn orthogonality_and_modal_identities() {
        let case = SpinUpCase::benchmark(6.0);
        let n = 6;
        let b = modal_basis(&case, n);
        let (l, ra, ei) = (case.length, case.rho_a, case.ei);
        let mut worst_m: f64 = 0.0;
        let mut worst_k: f64 = 0.0;
        for k in 0..n {
            for j in 0..n {
                if k != j {
                    let sm = (b.mass[(k, k)] * b.mass[(j, j)]).sqrt();
                    let sk = (b.stiffness[(k, k)] * b.stiffness[(j, j)]).sqrt();
                    worst_m = worst_m.max(b.mass[(k, j)].abs() / sm);
                    worst_k = worst_k.max(b.stiffness[(k, j)].abs() / sk);
                }
            }
            let z = b.beta_l[k];
            let m_ratio = b.mass[(k, k)] / (ra * l);
            let k_expected = z.powi(4) * ei / l.powi(3) * m_ratio;
            let b_expected = 2.0 * ra * l * l / (z * z);
            println!(
                "mode {}: M_kk/(ρAL) = {m_ratio:.14}, K_kk = {:.10e} (expected {k_expected:.10e}), \
                 b_k = {:.12} (2ρAL²/(βL)² = {b_expected:.12}), φ(L) = {:+.12}, K_g,kk/M_kk = {:.8}",
                k + 1,
                b.stiffness[(k, k)],
                b.forcing[k],
                b.tip[k],
                b.geometric[(k, k)] / b.mass[(k, k)],
            );
            assert!(rel(m_ratio, 1.0) < 1e-10);
            assert!(rel(b.stiffness[(k, k)], k_expected) < 1e-8);
            assert!(rel(b.forcing[k], b_expected) < 1e-10);
            assert!(rel(b.tip[k].abs(), 2.0) < 1e-10);
        }
        println!(
            "largest off-diagonal |M_kl|/√(M_kk M_ll) = {worst_m:.2e}, same for K: {worst_k:.2e}"
        );
        assert!(worst_m < 1e-8 && worst_k < 1e-8);
        // K_g is symmetric positive definite.
        let asym = (&b.geometric - b.geometric.transpose()).abs().max();
        assert!(asym < 1e-12 * b.geometric.abs().max());
        assert!(b.geometric.clone().cholesky().is_some());
    }

    /// Flapwise (out-of-plane) rotating-cantilever frequencies from the same `K_g`,
    /// `μ² = eig(K + λ² K_g)/M` in units of `√(EI/ρAL⁴)`, against the published values of
    /// Wright et al. (1982) / Hodges & Rutkowski (1981): a check of the geometric
    /// stiffness independent of the time integration.
    #[test]
    fn geometric_stiffness_gives_rotating_frequencies() {
        let case = SpinUpCase::benchmark(0.0);
        let scale = (case.ei / (case.rho_a * case.length.powi(4))).sqrt();
        let published = [
            (1.0, 3.6817),
            (2.0, 4.1373),
            (3.0, 4.7973),
            (4.0, 5.5850),
            (12.0, 13.1702),
        ];
        for &modes in &[1usize, 3, 6] {
            let b = modal_basis(&case, modes);
            for &(lambda, mu_ref) in &published {
                let omega = lambda * scale;
                // M is ρAL·I to 1e-14, so the symmetric form divides by it.
                let a =
                    (&b.stiffness + &b.geometric * (omega * omega)) / (case.rho_a * case.length);
                let eig = SymmetricEigen::new(a);
                let w2 = eig
                    .eigenvalues
                    .iter()
                    .cloned()
                    .fold(f64::INFINITY, f64::min);
                let mu = w2.sqrt() / scale;
                let lag = (w2 - omega * omega).max(0.0).sqrt() / scale;
                println!(
                    "modes {modes}: λ = {lambda:4.1}: flap μ1 = {mu:.5} (published {mu_ref}), in-plane μ1 = {lag:.5}"
                );
                if modes == 6 {
                    assert!(rel(mu, mu_ref) < 2e-4, "λ {lambda}: {mu} vs {mu_ref}");
                }
            }
        }
    }

    /// Constant hub rate, linear model, free vibration from a first-mode initial shape:
    /// below `ω1` the motion is `u0 cos(√(ω1² − Ω²) t)`, bounded; above it `u0 cosh(...)`.
    #[test]
    fn constant_rate_linear_model() {
        let base = SpinUpCase::benchmark(0.0);
        let w1 = first_bending_frequency(&base);
        for &modes in &[1usize, 3, 5] {
            let basis = modal_basis(&base, modes);
            let u0 = 0.1;
            let mut q0 = vec![0.0; modes];
            q0[0] = u0 / basis.tip[0];
            let zero = vec![0.0; modes];
            for &rate in &[3.5, 4.0] {
                let hub = move |_t: f64| (rate, 0.0);
                let (run, _, _) =
                    integrate(&base, &basis, Formulation::Linear, &hub, &q0, &zero, 1e-3);
                let d = w1 * w1 - rate * rate;
                let mut err: f64 = 0.0;
                for (t, u) in run.times.iter().zip(&run.tip_deflection) {
                    let exact = if d > 0.0 {
                        u0 * (d.sqrt() * t).cos()
                    } else {
                        u0 * ((-d).sqrt() * t).cosh()
                    };
                    err = err.max(rel(*u, exact).min((u - exact).abs() / u0));
                }
                println!(
                    "constant Ω = {rate} ({}), modes {modes}: max |u2| = {:.6e} m over 20 s, \
                     largest deviation from the closed form {err:.2e}, diverged {}",
                    if d > 0.0 { "below ω1" } else { "above ω1" },
                    run.peak,
                    run.diverged
                );
                assert!(err < 1e-8);
                if d > 0.0 {
                    assert!(!run.diverged && run.peak < u0 * (1.0 + 1e-8));
                } else {
                    assert!(run.diverged);
                }
            }
        }
    }

    #[test]
    fn time_step_convergence() {
        let mut out = String::new();
        let mut failures = Vec::new();
        for formulation in [Formulation::Foreshortening, Formulation::Linear] {
            for &rate in &[2.0, 4.0, 6.0, 10.0] {
                let case = SpinUpCase::benchmark(rate);
                let a = simulate(&case, formulation, 5, 1e-3);
                let b = simulate(&case, formulation, 5, 5e-4);
                let c = simulate(&case, formulation, 5, 2.5e-4);
                let d1 = rel(a.peak, b.peak);
                let d2 = rel(b.peak, c.peak);
                let end = rel(
                    *a.tip_deflection.last().unwrap(),
                    *b.tip_deflection.last().unwrap(),
                );
                writeln!(
 out,
                    "{formulation:?} Ω = {rate:4.1}: peak h=1e-3 {:.10e} (t {:.4}), h=5e-4 {:.10e}, \
                     h=2.5e-4 {:.10e}; rel. changes {d1:.1e}, {d2:.1e}; u2(20) change {end:.1e}",
                    a.peak, a.t_peak, b.peak, c.peak
                ).unwrap();
                if !(d1 < 1e-6 && d2 < 1e-6) {
                    failures.push(format!("{formulation:?} Ω {rate}: {d1} {d2}"));
                }
            }
        }
        print!("{out}");
        assert!(failures.is_empty(), "{failures:?}");
    }

    #[test]
    fn mode_convergence_tables() {
        let mut out = String::new();
        let mut failures = Vec::new();
        let mut final_peaks = Vec::new();
        for formulation in [Formulation::Foreshortening, Formulation::Linear] {
            writeln!(
                out,
                "\n{formulation:?} model, h = 5e-4, peak |u2(L)| (m) and time (s):"
            )
            .unwrap();
            writeln!(
                out,
                "{:>5} {:>5} {:>16} {:>9} {:>14} {:>14} {:>14} {:>14} {:>9}",
                "Ω", "modes", "peak", "t_peak", "u2(5)", "u2(10)", "u2(15)", "u2(20)", "diverged"
            )
            .unwrap();
            for &rate in &[2.0, 4.0, 6.0, 10.0] {
                let case = SpinUpCase::benchmark(rate);
                let mut prev: Option<f64> = None;
                for modes in 1..=6 {
                    let run = simulate(&case, formulation, modes, 5e-4);
                    writeln!(
 out,
                        "{rate:5.1} {modes:5} {:16.9e} {:9.4} {:+14.7e} {:+14.7e} {:+14.7e} {:+14.7e} {:>9}",
                        run.peak,
                        run.t_peak,
                        sample(&run, 5.0),
                        sample(&run, 10.0),
                        sample(&run, 15.0),
                        sample(&run, 20.0),
                        run.diverged
                    ).unwrap();
                    if formulation == Formulation::Foreshortening || rate < 3.0 {
                        if run.diverged {
                            failures
                                .push(format!("{formulation:?} Ω {rate} modes {modes} diverged"));
                        }
                        // Peak from 5 to 6 modes: converged to 1e-4 relative.
                        if modes == 6 {
                            let change = rel(run.peak, prev.unwrap());
                            if change >= 1e-4 {
                                failures.push(format!("Ω {rate} modes {modes}: {change}"));
                            }
                        }
                    }
                    if modes == 6 {
                        final_peaks.push((formulation, rate, run.peak, run.diverged));
                    }
                    prev = Some(run.peak);
                }
            }
        }
        print!("{out}");
        assert!(failures.is_empty(), "{failures:?}");
        for (f, rate, _, diverged) in &final_peaks {
            if *f == Formulation::Linear && *rate == 2.0 {
                assert!(!diverged);
            }
            if *f == Formulation::Linear && *rate == 6.0 {
                assert!(*diverged);
            }
        }
    }

    #[test]
    fn linear_model_diverges_above_first_frequency() {
        let w1 = first_bending_frequency(&SpinUpCase::benchmark(0.0));
        for &rate in &[2.0, 4.0, 6.0, 10.0] {
            let case = SpinUpCase::benchmark(rate);
            let lin = simulate(&case, Formulation::Linear, 5, 1e-3);
            let fs = simulate(&case, Formulation::Foreshortening, 5, 1e-3);
            let first_past = lin
                .times
                .iter()
                .zip(&lin.tip_deflection)
                .find(|(_, u)| u.abs() > case.length)
                .map(|(t, _)| *t);
            // Time at which the hub rate first exceeds ω1.
            let crossing = (0..=20000)
                .map(|i| i as f64 * 1e-3)
                .find(|&t| case.hub_rate(t) > w1);
            println!(
                "Ω = {rate:4.1}: linear peak {:.6e} m, diverged {} (|u2| > L first at {:?} s; θ̇ > ω1 from {:?} s); \
                 foreshortening peak {:.6e} m at {:.4} s",
                lin.peak, lin.diverged, first_past, crossing, fs.peak, fs.t_peak
            );
            assert!(!fs.diverged);
            if rate < w1 {
                assert!(!lin.diverged);
            }
        }
        assert!(simulate(&SpinUpCase::benchmark(6.0), Formulation::Linear, 5, 1e-3).diverged);
    }
}
