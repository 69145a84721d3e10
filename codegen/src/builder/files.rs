//! The generated model and its file layouts: one self-contained file for `OUT_DIR`, or
//! the catalogue's model file and variant files; writing only what changed.

use std::path::{Path as FsPath, PathBuf};
use std::time::Duration;

use proc_macro2::TokenStream;
use quote::{format_ident, quote};
use ritz::{FieldSpec, Operations, Path};

use super::{CodegenError, Model, capitalised, lit, plural, type_name};
use crate::emit::{self, Runtime};
use crate::rational;
use crate::series::CoordinateSpec;

/// One emitted variant: a strategy at one order.
#[derive(Clone, Debug)]
pub struct GeneratedVariant {
    /// `Expanded`, `Recursive` or `Magnus`.
    pub path: Path,
    /// Truncation order (for `Magnus`, the order of the method).
    pub order: usize,
    /// `Magnus`: the number of segments.
    pub segments: Option<usize>,
    /// Operations of the four functions.
    pub operations: Operations,
    /// Largest single emitted function (after splitting).
    pub largest_part: usize,
    /// Number of functions emitted, parts included.
    pub functions: usize,
    /// The formatted code, header included.
    pub code: String,
    /// Until formatted: the statements behind `code`'s body placeholders.
    pub(super) bodies: Vec<(usize, String)>,
    /// Calls into `ritz::se3` per `tip` call (Magnus; 0 for the series).
    pub tip_calls: usize,
    /// The critical path of a `tip` call in operations (first stage included).
    pub tip_depth: usize,
}

impl GeneratedVariant {
    /// `Expanded3`, `Recursive8`, `Magnus6x8` (order 6 on 8 segments).
    pub fn type_name(&self) -> String {
        type_name(self.path, self.order, self.segments)
    }

    /// `expanded_3`, `magnus_6x8`.
    pub fn file_stem(&self) -> String {
        match self.segments {
            Some(n) => format!("{}_{}x{n}", self.path.name(), self.order),
            None => format!("{}_{}", self.path.name(), self.order),
        }
    }

    /// Lines of the formatted code.
    pub fn lines(&self) -> usize {
        self.code.lines().count()
    }
}

/// The lint attribute on the module that holds a generated model (the `pub mod` of
/// [`GeneratedModel::single_file`], the catalogue's `pub mod` around each model file):
/// generated code is not held to the including crate's lints, rustc's or clippy's (as
/// prost and bindgen do). An outer attribute, since inner ones do not work in a file
/// pulled in with `include!`. Laid out as `prettyplease` prints it.
pub const ALLOW_LINTS: &str = "#[allow(\n    clippy::all,\n    clippy::pedantic,\n    clippy::nursery,\n    clippy::restriction,\n    missing_docs,\n    non_camel_case_types,\n    non_snake_case,\n    non_upper_case_globals,\n    unreachable_pub,\n    unused,\n    unused_qualifications\n)]";

/// A generated model: metadata and variants, ready to be written.
#[derive(Clone, Debug)]
pub struct GeneratedModel {
    /// Model name.
    pub name: String,
    /// Active fields, in coordinate order.
    pub fields: Vec<FieldSpec>,
    /// The coordinates and their exact trial functions.
    pub coordinates: Vec<CoordinateSpec>,
    /// Emitted variants, by strategy then order.
    pub variants: Vec<GeneratedVariant>,
    /// The builder's choice at each order.
    pub preferred: Vec<(usize, Path)>,
    /// Time spent generating.
    pub generation_time: Duration,
    /// [`Model::auto_for`]: every candidate considered, the chosen one first.
    pub choice: Vec<Candidate>,
    pub(super) header: String,
    pub(super) runtime: Runtime,
}

/// A configuration [`Model::auto_for`] considered.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Strategy.
    pub path: Path,
    /// Truncation order, or the order of the Magnus method.
    pub order: usize,
    /// Magnus segments.
    pub segments: Option<usize>,
    /// Its error bound (series) or estimate (Magnus) at `max_curvature`.
    pub error: f64,
    /// [`crate::choice::cost`]: `tip` operations or critical path, calls counted.
    pub cost: usize,
}

impl Model {
    /// Generates and writes `$OUT_DIR/<name>.rs`, for `ritz::include_model!("<name>")`.
    /// Reads `OUT_DIR` and `NUM_JOBS` (the threads to use), both set by cargo for build
    /// scripts.
    pub fn write_to_out_dir(&self) -> Result<PathBuf, CodegenError> {
        let dir = std::env::var_os("OUT_DIR").ok_or(CodegenError::NoOutDir)?;
        self.write_to(FsPath::new(&dir))
    }

    /// Generates and writes `<dir>/<name>.rs` (only if its content changed).
    pub fn write_to(&self, dir: &FsPath) -> Result<PathBuf, CodegenError> {
        let model = self.generate()?;
        let path = dir.join(format!("{}.rs", self.name()));
        write_if_changed(&path, &model.single_file())?;
        Ok(path)
    }
}

/// Writes `contents` to `path` unless it already holds exactly that (prost's
/// `write_file_if_changed`), through a temporary file so readers never see half a file.
pub fn write_if_changed(path: &FsPath, contents: &str) -> Result<bool, CodegenError> {
    if std::fs::read(path).is_ok_and(|old| old == contents.as_bytes()) {
        return Ok(false);
    }
    let io = |error| CodegenError::Io {
        path: path.to_path_buf(),
        error,
    };
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io)?;
    }
    let temporary = path.with_extension("rs.tmp");
    std::fs::write(&temporary, contents).map_err(io)?;
    std::fs::rename(&temporary, path).map_err(io)?;
    Ok(true)
}

impl GeneratedModel {
    /// The model-level items: coordinates, fields and `MODEL`; `includes` are the
    /// variant files (catalogue layout) or `None` for one self-contained file.
    fn model_items(&self, include_dir: Option<&str>) -> String {
        let rt = &self.runtime;
        let n = self.coordinates.len();
        let field_tokens = self.fields.iter().map(|f| {
            let field = format_ident!("{}", format!("{:?}", f.field));
            let basis = format_ident!("{}", format!("{:?}", f.basis));
            let modes = lit(f.modes);
            quote!(#rt::FieldSpec { field: #rt::Field::#field, basis: #rt::Basis::#basis, modes: #modes })
        });
        let n_fields = lit(self.fields.len());
        let n = lit(n);
        let coordinate_tokens = self.coordinates.iter().map(|c| {
            let field = format_ident!("{}", format!("{:?}", c.field));
            let mode = lit(c.mode);
            let power = c
                .trial
                .coeffs()
                .iter()
                .map(|r| emit::literal(rational::to_f64(r)));
            let exact = c.trial.coeffs().iter().map(rational::to_exact_string);
            let chebyshev = c.trial.to_chebyshev();
            let chebyshev = chebyshev.iter().map(|r| emit::literal(rational::to_f64(r)));
            quote! {
                #rt::Coordinate {
                    field: #rt::Field::#field,
                    mode: #mode,
                    power: ::std::borrow::Cow::Borrowed(&[#(#power),*]),
                    power_exact: ::std::borrow::Cow::Borrowed(&[#(#exact),*]),
                    chebyshev: ::std::borrow::Cow::Borrowed(&[#(#chebyshev),*]),
                }
            }
        });
        let variant_token = |v: &GeneratedVariant| {
            let path = format_ident!("{}", capitalised(v.path.name()));
            let order = lit(v.order);
            let Operations {
                tip,
                at,
                tip_jacobian,
                jacobian_at,
                emitted,
            } = v.operations;
            let [tip, at, tip_jacobian, jacobian_at, emitted] =
                [tip, at, tip_jacobian, jacobian_at, emitted].map(lit);
            let lines = lit(v.lines());
            let ty = format_ident!("{}", v.type_name());
            let segments = match v.segments {
                Some(s) => {
                    let s = lit(s);
                    quote!(Some(#s))
                }
                None => quote!(None),
            };
            quote! {
                #rt::Variant {
                    path: #rt::Path::#path,
                    order: #order,
                    segments: #segments,
                    operations: #rt::Operations { tip: #tip, at: #at, tip_jacobian: #tip_jacobian, jacobian_at: #jacobian_at, emitted: #emitted },
                    lines: #lines,
                    kinematics: &#ty,
                }
            }
        };
        let variant_tokens = self
            .variants
            .iter()
            .filter(|v| v.segments.is_none())
            .map(variant_token);
        let magnus_tokens: Vec<TokenStream> = self
            .variants
            .iter()
            .filter(|v| v.segments.is_some())
            .map(variant_token)
            .collect();
        let preferred_tokens = self.preferred.iter().map(|(order, path)| {
            let order = lit(*order);
            let path = format_ident!("{}", capitalised(path.name()));
            quote!((#order, #rt::Path::#path))
        });
        let aliases = self.aliases();
        let name = &self.name;
        let includes = include_dir.map(|dir| {
            let files = self
                .variants
                .iter()
                .map(|v| format!("{dir}/{}.rs", v.file_stem()));
            quote!(#(include!(#files);)*)
        });
        let doc = format!(
            " Fields {}; {} coordinates, field-major.",
            self.fields
                .iter()
                .map(|f| format!("{} ({}, {} modes)", f.field, f.basis, f.modes))
                .collect::<Vec<_>>()
                .join(", "),
            n
        );
        let tokens = quote! {
            #[doc = #doc]
            pub const N: usize = #n;

            /// The active fields with their bases and modes.
            pub static FIELDS: [#rt::FieldSpec; #n_fields] = [#(#field_tokens),*];

            /// Each coordinate's trial function, exact and rounded.
            pub static COORDINATES: [#rt::Coordinate; #n] = [#(#coordinate_tokens),*];

            /// The model and its compiled variants.
            pub static MODEL: #rt::ModelInfo = #rt::ModelInfo {
                name: #name,
                fields: &FIELDS,
                coordinates: &COORDINATES,
                variants: &[#(#variant_tokens),*],
                magnus: &[#(#magnus_tokens),*],
                preferred: &[#(#preferred_tokens),*],
            };

            #aliases

            #includes
        };
        emit::format_file(tokens)
    }

    /// Stable names whatever strategy wins: `OrderN`, the preferred variant at order `N`
    /// (one per entry of `preferred`), and `Chosen`, the variant [`Model::auto_for`]
    /// chose (only when it was used).
    fn aliases(&self) -> TokenStream {
        let mut tokens = TokenStream::new();
        for &(order, path) in &self.preferred {
            let alias = format_ident!("Order{order}");
            let target = type_name(path, order, None);
            let doc = format!(
                " The builder's preferred variant at order {order}: `{target}`, the {} strategy.",
                path.name()
            );
            let target = format_ident!("{target}");
            tokens.extend(quote! {
                #[doc = #doc]
                pub type #alias = #target;
            });
        }
        if let Some(c) = self.choice.first() {
            let target = type_name(c.path, c.order, c.segments);
            let configuration = match c.segments {
                Some(n) => format!("order {} on {}", c.order, plural(n, "segment")),
                None => format!("order {}", c.order),
            };
            let doc = format!(
                " The variant `Model::auto_for` chose: `{target}`, the {} strategy at {configuration}.",
                c.path.name()
            );
            let target = format_ident!("{target}");
            tokens.extend(quote! {
                #[doc = #doc]
                pub type Chosen = #target;
            });
        }
        tokens
    }

    fn header_line(&self) -> String {
        format!("// @generated {}: do not edit by hand.\n", self.header)
    }

    /// One self-contained file (for `OUT_DIR`): `pub mod <name> { … }`, the module
    /// carrying [`ALLOW_LINTS`].
    pub fn single_file(&self) -> String {
        let mut body = self.model_items(None);
        for v in &self.variants {
            body.push('\n');
            body.push_str(&v.code);
        }
        let indented: String = body
            .lines()
            .map(|l| {
                if l.is_empty() {
                    "\n".to_string()
                } else {
                    format!("    {l}\n")
                }
            })
            .collect();
        format!(
            "{}\n/// Generated model `{}`.\n{ALLOW_LINTS}\npub mod {} {{\n{}}}\n",
            self.header_line(),
            self.name,
            self.name,
            indented
        )
    }

    /// The catalogue layout: `<name>.rs` (model items, `include!`s) and
    /// `<name>/<strategy>_<order>.rs`, paths relative to the catalogue directory.
    pub fn files(&self) -> Vec<(PathBuf, String)> {
        let mut files = vec![(
            PathBuf::from(format!("{}.rs", self.name)),
            format!(
                "{}\n{}",
                self.header_line(),
                self.model_items(Some(&self.name))
            ),
        )];
        for v in &self.variants {
            files.push((
                PathBuf::from(format!("{}/{}.rs", self.name, v.file_stem())),
                v.code.clone(),
            ));
        }
        files
    }
}
