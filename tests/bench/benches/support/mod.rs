//! What both benchmark binaries share: criterion's configuration and a small random
//! number generator for the input rings.

use std::time::Duration;

use criterion::Criterion;

/// Inputs per ring: each iteration takes the next one.
pub const RING: usize = 64;

/// Short runs by default (the whole kinematics suite is some 400 benchmarks):
/// `RITZ_BENCH_WARM_UP` seconds of warm-up (0.3), `RITZ_BENCH_MEASUREMENT` seconds of
/// measurement (1), `RITZ_BENCH_SAMPLES` samples (20), no plots. Criterion's command-line
/// options (`--warm-up-time`, `--measurement-time`, `--sample-size`, a filter) are applied
/// afterwards by `criterion_group!` and take precedence.
pub fn config() -> Criterion {
    let seconds = |name: &str, default: f64| {
        let value = std::env::var(name).map_or(default, |v| {
            v.parse::<f64>()
                .ok()
                .filter(|s| s.is_finite() && *s > 0.0)
                .unwrap_or_else(|| panic!("{name}={v}: expected a positive number of seconds"))
        });
        Duration::from_secs_f64(value)
    };
    let samples = std::env::var("RITZ_BENCH_SAMPLES").map_or(20, |v| {
        v.parse::<usize>()
            .ok()
            .filter(|&n| n >= 10)
            .unwrap_or_else(|| panic!("RITZ_BENCH_SAMPLES={v}: expected an integer ≥ 10"))
    });
    Criterion::default()
        .warm_up_time(seconds("RITZ_BENCH_WARM_UP", 0.3))
        .measurement_time(seconds("RITZ_BENCH_MEASUREMENT", 1.0))
        .sample_size(samples)
        .without_plots()
}

/// SplitMix64: deterministic, dependency-free inputs.
pub struct Random(u64);

impl Random {
    /// A generator seeded by a name (FNV-1a of its bytes).
    pub fn seeded(name: &str) -> Random {
        let seed = name.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        });
        Random(seed)
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[low, high)`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let unit = (self.next() >> 11) as f64 / (1u64 << 53) as f64;
        low + (high - low) * unit
    }
}
