//! `ritz eval`: one request from the command line, a batch of JSON lines, or the
//! catalogue listing. The work is done by [`super::request`]; this module only reads
//! and writes.

use std::io::{self, BufRead, Write};

use super::request::{self, Response};
use super::{Failure, report};

/// `ritz eval --list`: the catalogue as one line of JSON.
pub fn list(out: &mut impl Write) -> io::Result<()> {
    let listings: Vec<request::Listing> = ritz_catalogue::catalogue()
        .iter()
        .map(|m| request::listing(m))
        .collect();
    writeln!(out, "{}", to_json(&listings))?;
    out.flush()
}

/// `ritz eval --model … --order … [--strategy … [--segments …]] [--xi …] --q …`: one
/// JSON line.
pub fn single(
    out: &mut impl Write,
    model: &str,
    order: &str,
    strategy: Option<&str>,
    segments: Option<&str>,
    xi: Option<&str>,
    q: &str,
) -> Result<(), Failure> {
    let response = request::from_args(model, order, strategy, segments, xi, q)
        .and_then(|r| request::evaluate(&r))
        .map_err(Failure::Input)?;
    write_response(out, &response)?;
    Ok(())
}

/// `ritz eval --batch`: one result (or `{"error": …}`) per non-blank input line,
/// flushed line by line. Fails with [`Failure::BatchErrors`] at the end if any line
/// failed.
pub fn batch(input: &mut impl BufRead, out: &mut impl Write) -> Result<(), Failure> {
    let mut failed = 0usize;
    let mut buffer = Vec::new();
    let mut line_number = 0usize;
    loop {
        buffer.clear();
        if input.read_until(b'\n', &mut buffer)? == 0 {
            break;
        }
        line_number += 1;
        let outcome = match std::str::from_utf8(&buffer) {
            Ok(line) if line.trim().is_empty() => continue,
            Ok(line) => request::from_json(line).and_then(|r| request::evaluate(&r)),
            Err(_) => Err("malformed request: the line is not valid UTF-8".to_string()),
        };
        match outcome {
            Ok(response) => write_response(out, &response)?,
            Err(message) => {
                failed += 1;
                report(&format!("line {line_number}: {message}"));
                writeln!(out, "{}", serde_json::json!({ "error": message }))?;
                out.flush()?;
            }
        }
    }
    if failed > 0 {
        Err(Failure::BatchErrors)
    } else {
        Ok(())
    }
}

fn write_response(out: &mut impl Write, response: &Response) -> io::Result<()> {
    writeln!(out, "{}", to_json(response))?;
    out.flush()
}

fn to_json(value: &impl serde::Serialize) -> String {
    // Serialising plain structs of numbers and strings cannot fail.
    serde_json::to_string(value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}
