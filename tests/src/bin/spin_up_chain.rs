//! The spin-up's geometrically exact reference (`ritz_tests::spin_up_chain`): the peak
//! in-plane tip deflection of the chain at `N` rods for each `N` given (default 8 16 32),
//! with Richardson's extrapolation of successive pairs (second order in `1/N`).
//!
//!     cargo run --release -p ritz-tests --bin spin_up_chain -- [RATE] [N…]

use ritz_tests::spin_up_chain::{simulate, stable_step};
use ritz_tests::spin_up_reference::SpinUpCase;

fn main() {
    let mut args = std::env::args().skip(1);
    let rate: f64 = args
        .next()
        .map_or(6.0, |a| a.parse().expect("RATE is a number"));
    let links: Vec<usize> = {
        let given: Vec<usize> = args.map(|a| a.parse().expect("N is an integer")).collect();
        if given.is_empty() {
            vec![8, 16, 32]
        } else {
            given
        }
    };
    let case = SpinUpCase::benchmark(rate);
    let mut peaks = Vec::new();
    for &n in &links {
        let start = std::time::Instant::now();
        let step = stable_step(&case, n);
        let run = simulate(&case, n, step);
        println!(
            "N = {n:4}: peak |u2| = {:.9} m at t = {:.4} s ({} steps of {:.3e} s, {:.1} s)",
            run.peak,
            run.t_peak,
            run.steps,
            step,
            start.elapsed().as_secs_f64()
        );
        peaks.push((n, run.peak));
    }
    for w in peaks.windows(2) {
        let ((n0, p0), (n1, p1)) = (w[0], w[1]);
        let r = (n1 as f64 / n0 as f64).powi(2);
        println!(
            "Richardson N = {n0}, {n1}: {:.9} m (change {:.2e})",
            (r * p1 - p0) / (r - 1.0),
            p1 - p0
        );
    }
}
