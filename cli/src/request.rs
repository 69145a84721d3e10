//! Requests of `ritz eval`: parsing, validation and evaluation. The command line
//! (`--model … --q …`) and `--batch` (one JSON request per line) build the same
//! [`Request`]; [`evaluate`] turns it into a [`Response`] or a one-line message, without
//! side effects, so both modes behave alike.

use std::collections::BTreeMap;

use ritz::reference::exact::{self, RitzField};
use ritz::reference::generic::{GenericKinematics, MAX_ORDER};
use ritz::{Coordinate, Kinematics, ModelInfo, Path, Pose};
use serde::{Deserialize, Serialize, Serializer};

/// Where a request came from; only changes how error messages name its keys
/// (`--q` on the command line, `q` in a batch).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// `ritz eval --model … --order … --q …`.
    CommandLine,
    /// One line of `ritz eval --batch`.
    Batch,
}

impl Source {
    fn key(self, name: &str) -> String {
        match self {
            Source::CommandLine => format!("--{name}"),
            Source::Batch => name.to_string(),
        }
    }
}

/// The truncation order asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Order `m` of the series.
    Truncated(usize),
    /// The untruncated reference, `ritz::reference::exact::pose`.
    Exact,
}

impl Serialize for Order {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            Order::Truncated(m) => serializer.serialize_u64(*m as u64),
            Order::Exact => serializer.serialize_str("exact"),
        }
    }
}

/// A request, syntactically valid; [`evaluate`] checks it against the model.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// Catalogue model name.
    pub model: String,
    /// Truncation order.
    pub order: Order,
    /// `expanded`, `recursive`, `magnus` or `generic`; `None` for the builder's choice.
    pub strategy: Option<String>,
    /// With `magnus`: the number of segments.
    pub segments: Option<usize>,
    /// `ξ`; `None` for the tip, `ξ = 1`.
    pub xi: Option<f64>,
    /// Generalised coordinates.
    pub q: Vec<f64>,
    /// Where the request came from (for messages).
    pub source: Source,
}

/// One coordinate in a response: its field, mode and trial function in power form.
#[derive(Debug, Serialize)]
pub struct CoordinateJson {
    /// Field name (`"K3"`).
    pub field: &'static str,
    /// Mode index within the field.
    pub mode: usize,
    /// `ψ(ξ) = Σ_k trial[k] ξ^k`, each coefficient correctly rounded.
    pub trial: &'static [f64],
    /// The same coefficients exactly, as `"p/q"`.
    pub trial_exact: &'static [&'static str],
}

impl CoordinateJson {
    fn of(c: &'static Coordinate) -> CoordinateJson {
        CoordinateJson {
            field: c.field.name(),
            mode: c.mode,
            trial: &c.power,
            trial_exact: &c.power_exact,
        }
    }
}

/// The result of one request, serialised as one JSON object.
#[derive(Debug, Serialize)]
pub struct Response {
    /// Model name.
    pub model: &'static str,
    /// Order `m`, or `"exact"`.
    pub order: Order,
    /// `expanded`, `recursive`, `magnus`, `generic` or `exact`.
    pub path: &'static str,
    /// `magnus`: the number of segments.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segments: Option<usize>,
    /// `ξ`.
    pub xi: f64,
    /// The model's coordinates, in `q` order.
    pub coordinates: Vec<CoordinateJson>,
    /// `R_ek(ξ)`, by rows.
    pub rotation: [[f64; 3]; 3],
    /// `u_k(ξ)`, in units of the beam length.
    pub displacement: [f64; 3],
}

/// Builds a request from the command line's strings (`--order`, `--strategy`,
/// `--segments`, `--xi`, `--q`); malformed numbers are errors here, everything else is
/// checked by [`evaluate`].
pub fn from_args(
    model: &str,
    order: &str,
    strategy: Option<&str>,
    segments: Option<&str>,
    xi: Option<&str>,
    q: &str,
) -> Result<Request, String> {
    let source = Source::CommandLine;
    let order = parse_order(order, source)?;
    let segments = segments.map(parse_segments).transpose()?;
    let xi = xi.map(|x| parse_number(x, "--xi")).transpose()?;
    let q = if q.trim().is_empty() {
        Vec::new()
    } else {
        q.split(',')
            .enumerate()
            .map(|(i, v)| parse_number(v, &format!("--q value {}", i + 1)))
            .collect::<Result<Vec<f64>, String>>()?
    };
    Ok(Request {
        model: model.to_string(),
        order,
        strategy: strategy.map(str::to_string),
        segments,
        xi,
        q,
        source,
    })
}

/// One line of `--batch`, as sent.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BatchLine {
    model: String,
    order: serde_json::Value,
    #[serde(default)]
    strategy: Option<String>,
    #[serde(default)]
    segments: Option<usize>,
    #[serde(default)]
    xi: Option<f64>,
    q: Vec<f64>,
}

/// Parses one `--batch` line: `{"model", "order" (a number or "exact"), "strategy"
/// (optional), "segments" (optional, with "magnus"), "xi" (optional), "q"}`, no other
/// keys.
pub fn from_json(line: &str) -> Result<Request, String> {
    let source = Source::Batch;
    let raw: BatchLine =
        serde_json::from_str(line).map_err(|e| format!("malformed request: {e}"))?;
    let order = match &raw.order {
        serde_json::Value::Number(n) => match n.as_u64() {
            Some(m) => Order::Truncated(usize::try_from(m).unwrap_or(usize::MAX)),
            None => return Err(format!("order {n} is not a positive integer or \"exact\"")),
        },
        serde_json::Value::String(s) => parse_order(s, source)?,
        other => {
            return Err(format!(
                "order {other} is not a positive integer or \"exact\""
            ));
        }
    };
    Ok(Request {
        model: raw.model,
        order,
        strategy: raw.strategy,
        segments: raw.segments,
        xi: raw.xi,
        q: raw.q,
        source,
    })
}

fn parse_order(text: &str, source: Source) -> Result<Order, String> {
    let text = text.trim();
    if text == "exact" {
        return Ok(Order::Exact);
    }
    text.parse::<usize>().map(Order::Truncated).map_err(|_| {
        format!(
            "{} \"{text}\" is not a positive integer or \"exact\"",
            source.key("order")
        )
    })
}

fn parse_segments(text: &str) -> Result<usize, String> {
    let text = text.trim();
    text.parse::<usize>()
        .map_err(|_| format!("--segments \"{text}\" is not a positive integer"))
}

fn parse_number(text: &str, what: &str) -> Result<f64, String> {
    let text = text.trim();
    text.parse::<f64>()
        .map_err(|_| format!("{what} \"{text}\" is not a number"))
}

/// Checks `request` against the catalogue and evaluates it.
///
/// # Errors
/// A one-line message: unknown model or strategy, wrong number of `q`, non-finite `q`
/// or `ξ`, `ξ` outside `[0, 1]`, an order out of range or not compiled for the
/// strategy, a strategy given with the exact order, or a non-finite result.
pub fn evaluate(request: &Request) -> Result<Response, String> {
    let key = |name: &str| request.source.key(name);
    let model = find_model(&request.model)?;
    let strategy = request
        .strategy
        .as_deref()
        .map(|s| parse_strategy(s, &key("strategy")))
        .transpose()?;

    match (request.order, strategy) {
        (Order::Exact, Some(s)) => {
            return Err(format!(
                "{} {} cannot be combined with {} exact: the exact reference has no strategy",
                key("strategy"),
                s.name(),
                key("order")
            ));
        }
        (Order::Truncated(0), _) => {
            return Err(format!(
                "{} 0 is out of range: orders start at 1",
                key("order")
            ));
        }
        _ => {}
    }
    if let Some(n) = request.segments
        && strategy != Some(Path::Magnus)
    {
        return Err(format!(
            "{} {n} applies only to {} magnus (the series strategies have no segments)",
            key("segments"),
            key("strategy")
        ));
    }

    let xi = request.xi.unwrap_or(1.0);
    if !xi.is_finite() {
        return Err(format!("{} = {xi} is not finite", key("xi")));
    }
    if !(0.0..=1.0).contains(&xi) {
        return Err(format!("{} = {xi} is outside [0, 1]", key("xi")));
    }
    // −0 is 0 (and is printed as 0).
    let xi = if xi == 0.0 { 0.0 } else { xi };

    let q = &request.q;
    let n = model.coordinates.len();
    if q.len() != n {
        return Err(format!(
            "{} has {} but model \"{}\" has {} ({})",
            key("q"),
            plural(q.len(), "value"),
            model.name,
            plural(n, "coordinate"),
            coordinate_names(model)
        ));
    }
    if let Some((i, v)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(format!("{} value {} is {v}: not finite", key("q"), i + 1));
    }

    let (pose, path) = match (request.order, strategy) {
        (Order::Exact, _) => (exact_pose(model, xi, q)?, Path::Exact),
        (Order::Truncated(m), Some(Path::Magnus)) => {
            let variant = magnus_variant(model, m, request.segments, &key)?;
            (pose_of(variant.kinematics, xi, q), Path::Magnus)
        }
        (Order::Truncated(m), Some(Path::Generic)) => {
            let kinematics = GenericKinematics::new(model.coordinates, m)
                .map_err(|e| format!("model \"{}\": {e}", model.name))?;
            (pose_of(&kinematics, xi, q), Path::Generic)
        }
        (Order::Truncated(m), Some(path)) => {
            let variant = model.variant(path, m).ok_or_else(|| {
                format!(
                    "model \"{}\" has no compiled {path} variant of order {m} \
                     (compiled {path} orders: {}; {} generic takes orders 1..={MAX_ORDER})",
                    model.name,
                    ranges(&model.orders(path)),
                    key("strategy")
                )
            })?;
            (pose_of(variant.kinematics, xi, q), path)
        }
        (Order::Truncated(m), None) => {
            let variant = model.preferred_variant(m).ok_or_else(|| {
                format!(
                    "model \"{}\" has no compiled variant of order {m} \
                     (compiled orders: {}; {} generic takes orders 1..={MAX_ORDER})",
                    model.name,
                    ranges(&model.all_orders()),
                    key("strategy")
                )
            })?;
            (pose_of(variant.kinematics, xi, q), variant.path)
        }
    };
    if !pose.is_finite() {
        return Err(format!(
            "the pose of model \"{}\" is not finite for this q (values too large)",
            model.name
        ));
    }
    let r = &pose.rotation;
    let u = &pose.displacement;
    Ok(Response {
        model: model.name,
        order: request.order,
        path: path.name(),
        segments: request.segments.filter(|_| path == Path::Magnus),
        xi,
        coordinates: model.coordinates.iter().map(CoordinateJson::of).collect(),
        rotation: [0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]),
        displacement: [u.x, u.y, u.z],
    })
}

/// The Magnus variant of order `m` on `segments`, or a message naming the flag, the
/// value and what is compiled.
fn magnus_variant(
    model: &'static ModelInfo,
    m: usize,
    segments: Option<usize>,
    key: &dyn Fn(&str) -> String,
) -> Result<&'static ritz::Variant, String> {
    let orders = model.orders(Path::Magnus);
    if !orders.contains(&m) {
        return Err(format!(
            "{} {m} is not a compiled Magnus order of model \"{}\": {} magnus takes {} {}",
            key("order"),
            model.name,
            key("strategy"),
            key("order"),
            list_or(&orders)
        ));
    }
    let compiled = model.segments(m);
    let Some(n) = segments else {
        return Err(format!(
            "{} magnus needs {} N: model \"{}\" compiles order {m} on {} segments",
            key("strategy"),
            key("segments"),
            model.name,
            list_or(&compiled)
        ));
    };
    model.magnus(m, n).ok_or_else(|| {
        format!(
            "{} {n} is not compiled for Magnus order {m} of model \"{}\": {} takes {}",
            key("segments"),
            model.name,
            key("segments"),
            list_or(&compiled)
        )
    })
}

/// `4 or 6`, `1, 2, 4 or 8`, `none`.
fn list_or(values: &[usize]) -> String {
    match values {
        [] => "none".to_string(),
        [one] => one.to_string(),
        [init @ .., last] => format!(
            "{} or {last}",
            init.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `tip(q)` at `ξ = 1`, else `at(ξ, q)`.
fn pose_of(kinematics: &dyn Kinematics, xi: f64, q: &[f64]) -> Pose {
    if xi == 1.0 {
        kinematics.tip(q)
    } else {
        kinematics.at(xi, q)
    }
}

/// The untruncated pose; an error if the reference integrator did not converge
/// (a strain field far too large for it).
fn exact_pose(model: &ModelInfo, xi: f64, q: &[f64]) -> Result<Pose, String> {
    let field = RitzField {
        coordinates: model.coordinates,
        q,
    };
    let reference = exact::pose(&field, xi);
    if reference.estimate.is_nan() || reference.estimate > 1e-8 {
        return Err(format!(
            "the exact reference of model \"{}\" did not converge for this q \
             (successive refinements differ by {:e} at {} steps): the strains are too large",
            model.name, reference.estimate, reference.steps
        ));
    }
    Ok(reference.pose)
}

fn find_model(name: &str) -> Result<&'static ModelInfo, String> {
    ritz_catalogue::model(name).ok_or_else(|| {
        let known: Vec<&str> = ritz_catalogue::catalogue().iter().map(|m| m.name).collect();
        format!(
            "unknown model \"{name}\": the catalogue has {}",
            known.join(", ")
        )
    })
}

fn parse_strategy(name: &str, key: &str) -> Result<Path, String> {
    match Path::from_name(name) {
        Some(p @ (Path::Expanded | Path::Recursive | Path::Magnus | Path::Generic)) => Ok(p),
        Some(Path::Exact) => Err(format!(
            "{key} exact is not a strategy: ask for the order \"exact\" instead"
        )),
        None => Err(format!(
            "unknown {key} \"{name}\": expected expanded, recursive, magnus or generic"
        )),
    }
}

fn plural(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// `K3_0..K3_2, phi12_0..phi12_2`: the coordinates of each field, in `q` order.
pub fn coordinate_names(model: &ModelInfo) -> String {
    let mut groups: Vec<(&str, usize, usize)> = Vec::new();
    for c in model.coordinates {
        match groups.last_mut() {
            Some((name, _, last)) if *name == c.field.name() && c.mode == *last + 1 => {
                *last = c.mode;
            }
            _ => groups.push((c.field.name(), c.mode, c.mode)),
        }
    }
    groups
        .iter()
        .map(|&(name, first, last)| {
            if first == last {
                format!("{name}_{first}")
            } else {
                format!("{name}_{first}..{name}_{last}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Ascending orders as runs: `1..=7`, `1..=3, 5`, or `none`.
fn ranges(orders: &[usize]) -> String {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &m in orders {
        match runs.last_mut() {
            Some((_, last)) if m == *last + 1 => *last = m,
            _ => runs.push((m, m)),
        }
    }
    if runs.is_empty() {
        return "none".to_string();
    }
    runs.iter()
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}..={b}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// One field of a model whose fields differ in basis or modes.
#[derive(Debug, Serialize)]
pub struct FieldBasis {
    /// Field name.
    pub field: &'static str,
    /// Basis name.
    pub basis: &'static str,
    /// Modes of the field.
    pub modes: usize,
}

/// One entry of `ritz eval --list`.
#[derive(Debug, Serialize)]
pub struct Listing {
    /// Model name.
    pub model: &'static str,
    /// Active fields, in coordinate order.
    pub fields: Vec<&'static str>,
    /// The shared basis, or `"mixed"`.
    pub basis: &'static str,
    /// The shared number of modes, or `null`.
    pub modes: Option<usize>,
    /// Every compiled order.
    pub orders: Vec<usize>,
    /// Compiled orders by strategy (strategies with at least one order; Magnus apart).
    pub strategies: BTreeMap<&'static str, Vec<usize>>,
    /// The compiled Magnus variants: each order with its segment counts.
    pub magnus: Vec<MagnusListing>,
    /// Each field's basis and modes, when they are not uniform.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field_bases: Option<Vec<FieldBasis>>,
}

/// One Magnus order of a model in `ritz eval --list`.
#[derive(Debug, Serialize)]
pub struct MagnusListing {
    /// Order of the method (4 or 6).
    pub order: usize,
    /// Compiled segment counts, ascending.
    pub segments: Vec<usize>,
}

/// The listing of one model.
pub fn listing(model: &'static ModelInfo) -> Listing {
    let basis = model.uniform_basis();
    let modes = model.uniform_modes();
    let mut strategies = BTreeMap::new();
    for path in [Path::Expanded, Path::Recursive] {
        let orders = model.orders(path);
        if !orders.is_empty() {
            strategies.insert(path.name(), orders);
        }
    }
    let uniform = basis.is_some() && modes.is_some();
    Listing {
        model: model.name,
        fields: model.fields.iter().map(|f| f.field.name()).collect(),
        basis: basis.map_or("mixed", |b| b.name()),
        modes,
        orders: model.all_orders(),
        strategies,
        magnus: model
            .orders(Path::Magnus)
            .into_iter()
            .map(|order| MagnusListing {
                order,
                segments: model.segments(order),
            })
            .collect(),
        field_bases: (!uniform).then(|| {
            model
                .fields
                .iter()
                .map(|f| FieldBasis {
                    field: f.field.name(),
                    basis: f.basis.name(),
                    modes: f.modes,
                })
                .collect()
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_compress_runs() {
        assert_eq!(ranges(&[]), "none");
        assert_eq!(ranges(&[1, 2, 3, 5]), "1..=3, 5");
        assert_eq!(ranges(&[4]), "4");
    }

    #[test]
    fn list_or_joins() {
        assert_eq!(list_or(&[]), "none");
        assert_eq!(list_or(&[4]), "4");
        assert_eq!(list_or(&[4, 6]), "4 or 6");
        assert_eq!(list_or(&[1, 2, 4, 8]), "1, 2, 4 or 8");
    }

    #[test]
    fn planar_coordinate_names() {
        let planar = ritz_catalogue::model("planar").unwrap();
        assert_eq!(coordinate_names(planar), "K3_0..K3_2, phi12_0..phi12_2");
    }
}
