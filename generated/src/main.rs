//! `ritz`: the command-line program of ritz.
//!
//! - `ritz`: the default job, `ritz run scenes/spin_up.toml`.
//! - `ritz run SCENE`: simulates a scene file (series.csv, summary.json, tip.svg).
//! - `ritz demo`: the kinematics demo, a table of each catalogue model's tip
//!   error against the exact reference, order by order.
//! - `ritz eval`: evaluates one pose (`--model … --order … --q …`), a batch of JSON
//!   requests on stdin (`--batch`), or lists the catalogue (`--list`), as JSON.
//!
//! Wrong input exits with status 2 and one line on stderr.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
