//! Criterion benchmarks of ritz live in `benches/` (docs/BENCHMARKS.md); this library is empty.
