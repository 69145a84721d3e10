//! `ritz`: the command-line program of ritz (the commands live in `ritz-cli`).
//!
//! - `ritz`: the default job, `ritz run scenes/spin_up.toml`.
//! - `ritz run SCENE`: simulates a scene file (series.csv, summary.json, tip.svg).
//! - `ritz demo`: the kinematics demo, a table of each catalogue model's tip
//!   error against the exact reference, order by order.
//! - `ritz eval`: evaluates one pose (`--model … --order … --q …`), a batch of JSON
//!   requests on stdin (`--batch`), or lists the catalogue (`--list`), as JSON.
//! - `ritz accuracy`: every path's error against time (docs/ACCURACY.md).
//!
//! Wrong input exits with status 2 and one line on stderr.
//!
//! This crate is the only one that sees both the program and the scene models, and it
//! is this file alone: a scene edit recompiles `ritz-scenes` and this file.

fn main() -> std::process::ExitCode {
    ritz_cli::main(&ritz_scenes::COMPILED)
}

/// mimalloc: the uncompiled set-up (projection and tables, tens of thousands of small
/// polynomials, freed on other threads) spends a quarter of its instructions in the
/// allocator; the run itself allocates nothing.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;
