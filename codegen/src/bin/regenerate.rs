//! `cargo codegen [--check]`: regenerates every committed file under
//! `generated/catalogue/src/`, or with `--check` fails (listing what differs) when one is
//! stale.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let check = match args.as_slice() {
        [] => false,
        [flag] if flag == "--check" => true,
        _ => {
            eprintln!("usage: cargo codegen [--check]");
            return ExitCode::from(2);
        }
    };
    let dir = ritz_codegen::catalogue::default_dir();
    let (catalogue, outcome) = match ritz_codegen::catalogue::regenerate(&dir, check) {
        Ok(result) => result,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    for m in &catalogue.models {
        println!("{}", m.report());
    }
    let total: usize = catalogue.models.iter().map(|m| m.total_operations()).sum();
    println!(
        "catalogue: {} files, {total} operations, generated in {:.0} ms",
        catalogue.files.len(),
        catalogue.generation_time.as_secs_f64() * 1e3
    );
    if outcome.changed.is_empty() && outcome.stale.is_empty() {
        println!("catalogue is fresh");
        return ExitCode::SUCCESS;
    }
    let verb = if check { "stale" } else { "updated" };
    for path in &outcome.changed {
        println!("{verb}: {}", path.display());
    }
    for path in &outcome.stale {
        println!(
            "{}: {} (not produced by the generator)",
            if check { "extra" } else { "removed" },
            path.display()
        );
    }
    if check {
        eprintln!("generated/catalogue/src is stale: run `cargo codegen` and commit the result");
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
