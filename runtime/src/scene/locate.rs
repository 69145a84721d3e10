//! Locating dotted keys (`beam.ei[1]`) in the spanned TOML tree, for the line and the value
//! as written in messages, and the key of a span for serde's errors.

use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// One step of a key path.
#[derive(Clone, Debug)]
pub(super) enum Segment {
    Key(String),
    Index(usize),
}

/// `beam.ei[1]` as text; keys that are not bare TOML keys are quoted.
pub(super) fn render_path(path: &[Segment]) -> String {
    let mut out = String::new();
    for segment in path {
        match segment {
            Segment::Key(key) => {
                if !out.is_empty() {
                    out.push('.');
                }
                let bare = !key.is_empty()
                    && key
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
                if bare {
                    out.push_str(key);
                } else {
                    out.push_str(&format!("{key:?}"));
                }
            }
            Segment::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

/// Parses a dotted key of our own (bare keys and `[i]` indices only).
fn parse_path(path: &str) -> Vec<Segment> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let mut pieces = part.split('[');
        if let Some(key) = pieces.next() {
            out.push(Segment::Key(key.to_string()));
        }
        for index in pieces {
            if let Ok(i) = index.trim_end_matches(']').parse() {
                out.push(Segment::Index(i));
            }
        }
    }
    out
}

fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
    outer.start <= inner.start && inner.end <= outer.end
}

/// The path of the deepest key or value whose span holds `span`.
pub(super) fn path_of_span(table: &DeTable<'_>, span: &Range<usize>) -> Option<Vec<Segment>> {
    let mut path = Vec::new();
    table_path(table, span, &mut path)
}

fn table_path(
    table: &DeTable<'_>,
    span: &Range<usize>,
    path: &mut Vec<Segment>,
) -> Option<Vec<Segment>> {
    for (key, value) in table.iter() {
        path.push(Segment::Key(key.get_ref().to_string()));
        if contains(&key.span(), span) {
            return Some(path.clone());
        }
        if let Some(found) = value_path(value, span, path) {
            return Some(found);
        }
        path.pop();
    }
    None
}

fn value_path(
    value: &toml::Spanned<DeValue<'_>>,
    span: &Range<usize>,
    path: &mut Vec<Segment>,
) -> Option<Vec<Segment>> {
    match value.get_ref() {
        DeValue::Table(table) => {
            if let Some(found) = table_path(table, span, path) {
                return Some(found);
            }
        }
        DeValue::Array(array) => {
            for (i, item) in array.iter().enumerate() {
                path.push(Segment::Index(i));
                if let Some(found) = value_path(item, span, path) {
                    return Some(found);
                }
                path.pop();
            }
        }
        _ => {}
    }
    contains(&value.span(), span).then(|| path.clone())
}

/// Where a dotted key sits in the source.
pub(super) struct Located {
    /// The span giving the line: the key itself if found, else the deepest enclosing
    /// key that exists.
    pub(super) line_span: Option<Range<usize>>,
    /// The value's span when the whole path exists and the value is not a table.
    pub(super) value_span: Option<Range<usize>>,
}

pub(super) fn locate(tree: &DeTable<'_>, path: &str) -> Located {
    let mut located = Located {
        line_span: None,
        value_span: None,
    };
    let mut current: Option<&toml::Spanned<DeValue<'_>>> = None;
    for segment in parse_path(path) {
        let next = match (segment, current.map(|v| v.get_ref())) {
            (Segment::Key(key), None) => tree
                .iter()
                .find(|(k, _)| k.get_ref().as_ref() == key)
                .map(|(k, v)| (k.span(), v)),
            (Segment::Key(key), Some(DeValue::Table(table))) => table
                .iter()
                .find(|(k, _)| k.get_ref().as_ref() == key)
                .map(|(k, v)| (k.span(), v)),
            (Segment::Index(i), Some(DeValue::Array(array))) => {
                array.get(i).map(|item| (item.span(), item))
            }
            _ => None,
        };
        let Some((line_span, value)) = next else {
            return located;
        };
        located.line_span = Some(line_span);
        current = Some(value);
    }
    if let Some(value) = current
        && !value.get_ref().is_table()
    {
        located.value_span = Some(value.span());
    }
    located
}
