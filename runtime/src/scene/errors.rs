//! [`SceneError`], the one-line rejection of a scene, and the text helpers its messages
//! use.

use std::fmt;
use std::path::{Path, PathBuf};

/// Why a scene was rejected. `Display` is one line:
/// `<file>[:<line>]: <key>[ = <value>]: <what is allowed>`, or
/// `<file>[:<line>]: unknown key <key> (allowed: …)`, or `<file>[:<line>]: <message>`
/// for unreadable files and TOML syntax errors.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    pub(super) file: PathBuf,
    pub(super) line: Option<usize>,
    pub(super) key: Option<String>,
    pub(super) value: Option<String>,
    pub(super) message: String,
    pub(super) unknown_key: bool,
}

impl SceneError {
    pub(super) fn plain(file: &Path, line: Option<usize>, message: String) -> SceneError {
        SceneError {
            file: file.to_path_buf(),
            line,
            key: None,
            value: None,
            message,
            unknown_key: false,
        }
    }

    /// The scene file.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The 1-based line of the offending key, when known.
    pub fn line(&self) -> Option<usize> {
        self.line
    }

    /// The dotted key (`"beam.length"`, `"model.effects[2]"`, `"--duration"`), when the
    /// error concerns one.
    pub fn key(&self) -> Option<&str> {
        self.key.as_deref()
    }

    /// The offending value as written (`"-1"`, `"\"ten\""`), when there is one.
    pub fn value(&self) -> Option<&str> {
        self.value.as_deref()
    }

    /// What is wrong or allowed (for an unknown key: `"allowed: length, rho_a, …"`).
    pub fn message(&self) -> &str {
        &self.message
    }

    /// `true` for an unknown key.
    pub fn is_unknown_key(&self) -> bool {
        self.unknown_key
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        f.write_str(": ")?;
        let message = one_line(&self.message);
        match (&self.key, &self.value) {
            (Some(key), _) if self.unknown_key => {
                write!(f, "unknown key {key} ({message})")
            }
            (Some(key), Some(value)) => write!(f, "{key} = {}: {message}", one_line(value)),
            (Some(key), None) => write!(f, "{key}: {message}"),
            (None, _) => f.write_str(&message),
        }
    }
}

impl std::error::Error for SceneError {}

// ---------------------------------------------------------------------------------------
// Text helpers
// ---------------------------------------------------------------------------------------

/// The 1-based line of byte offset `at`.
pub(super) fn line_of(text: &str, at: usize) -> usize {
    let at = at.min(text.len());
    1 + text.as_bytes()[..at]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// Collapses whitespace (a value written over several lines) to one line.
pub(super) fn one_line(text: &str) -> String {
    if text.contains(['\n', '\r']) {
        text.split_whitespace().collect::<Vec<_>>().join(" ")
    } else {
        text.to_string()
    }
}

/// A value as shown in a message: one line, at most 60 characters.
pub(super) fn shorten(text: &str) -> String {
    const MAX: usize = 60;
    let text = one_line(text.trim());
    if text.chars().count() <= MAX {
        text
    } else {
        let mut short: String = text.chars().take(MAX - 1).collect();
        short.push('…');
        short
    }
}

pub(super) fn format_numbers(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
    format!("[{}]", items.join(", "))
}

/// serde's `expected …` phrase as a requirement.
pub(super) fn must_be(expected: &str) -> String {
    match expected {
        "f64" | "f32" => "must be a number".to_string(),
        "i64" | "i32" | "u64" | "u32" | "usize" => "must be an integer".to_string(),
        "a string" => "must be a string".to_string(),
        "a boolean" => "must be true or false".to_string(),
        "a sequence" => "must be an array".to_string(),
        e if e.starts_with("struct ") => "must be a table".to_string(),
        e => format!("must be {e}"),
    }
}
