//! Generation: a model's variants as independent jobs run on the cores, and
//! [`Model::auto_for`]'s choice among candidates.

use std::time::Instant;

use ritz::Path;

use super::settings::{Plan, Resolved};
use super::{Candidate, CodegenError, GeneratedModel, GeneratedVariant, Model, Strategy};
use crate::emit;
use crate::series::{self, CoordinateSpec, Series};

impl Model {
    /// Resolves the settings (an error for contradictory ones, whatever the order of the
    /// calls), then expands, emits and formats every variant (nothing is written).
    pub fn generate(&self) -> Result<GeneratedModel, CodegenError> {
        match self.resolve()? {
            Resolved::Fixed(plan) => plan.generate(),
            Resolved::Auto {
                plan,
                series_order,
                tolerance,
                max_curvature,
            } => plan.generate_auto(series_order, tolerance, max_curvature),
        }
    }
}

impl Plan {
    /// Every variant of the plan.
    fn generate(&self) -> Result<GeneratedModel, CodegenError> {
        let start = Instant::now();
        let fields = self.fields.clone();
        let coordinates = series::coordinates(&fields);
        // Independent jobs, run on the build's cores: the expanded chain (orders in turn, since
        // it stops at the first order that does not fit), each recursive order, each
        // Magnus variant.
        let recursive_wanted = matches!(
            self.strategy,
            Strategy::Auto | Strategy::Recursive | Strategy::Both
        );
        let listed = match (self.strategy, &self.expanded_orders) {
            (Strategy::Expanded, _) => Some(self.orders.clone()),
            (Strategy::Both, Some(list)) => Some(list.clone()),
            _ => None,
        };
        let mut jobs = match &listed {
            // Largest first, so the long jobs start early.
            Some(list) => list
                .iter()
                .rev()
                .map(|&order| Job::Expanded(order))
                .collect(),
            None => vec![Job::ExpandedChain],
        };
        if recursive_wanted {
            jobs.extend(self.orders.iter().rev().map(|&order| Job::Recursive(order)));
        }
        jobs.extend(
            self.magnus
                .iter()
                .rev()
                .map(|&(order, segments)| Job::Magnus(order, segments)),
        );
        // The series of the highest expanded order, expanded once and truncated for the
        // lower orders (its terms do not depend on the truncation order).
        let highest = match &listed {
            Some(list) => list.iter().max().copied(),
            None => self
                .orders
                .iter()
                .copied()
                .filter(|&m| !expanded_hopeless(coordinates.len(), m, self.operation_limit))
                .max(),
        };
        let series = std::sync::OnceLock::new();
        let series_to = |order: usize| -> Series {
            series
                .get_or_init(|| series::expand(&coordinates, highest.unwrap_or(order)))
                .truncated(order)
        };
        let results = run_jobs(&jobs, |job| match *job {
            Job::ExpandedChain => {
                JobResult::Expanded(self.expanded_chain(&coordinates, &series_to))
            }
            Job::Expanded(order) => JobResult::Expanded(
                self.expanded_listed(&coordinates, &series_to(order), order)
                    .map(|v| vec![v]),
            ),
            Job::Recursive(order) => {
                JobResult::Variant(self.variant(&coordinates, Path::Recursive, order, None, None))
            }
            Job::Magnus(order, segments) => JobResult::Variant(self.variant(
                &coordinates,
                Path::Magnus,
                order,
                Some(segments),
                None,
            )),
        });
        let mut expanded_variants = Vec::new();
        let mut recursive_variants = Vec::new();
        let mut variants = Vec::new();
        let mut first_error: Option<(usize, CodegenError)> = None;
        for result in results {
            match result {
                JobResult::Expanded(Ok(chain)) => expanded_variants.extend(chain),
                JobResult::Expanded(Err((order, e))) => {
                    // Report the lowest failing order, as a sequential run would.
                    if first_error.as_ref().is_none_or(|(o, _)| order < *o) {
                        first_error = Some((order, e));
                    }
                }
                JobResult::Variant(v) if v.path == Path::Recursive => recursive_variants.push(v),
                JobResult::Variant(v) => variants.push(v),
            }
        }
        if let Some((_, e)) = first_error {
            return Err(e);
        }
        let mut preferred = Vec::new();
        for &order in &self.orders {
            let take = |list: &mut Vec<GeneratedVariant>| {
                list.iter()
                    .position(|v| v.order == order)
                    .map(|i| list.swap_remove(i))
            };
            let expanded = take(&mut expanded_variants);
            let recursive = take(&mut recursive_variants);
            let choice = match (&expanded, &recursive) {
                (Some(e), Some(r)) if e.operations.emitted <= r.operations.emitted => {
                    Path::Expanded
                }
                (Some(_), None) => Path::Expanded,
                _ => Path::Recursive,
            };
            preferred.push((order, choice));
            if self.strategy == Strategy::Auto {
                variants.extend(if choice == Path::Expanded {
                    expanded
                } else {
                    recursive
                });
            } else {
                variants.extend(expanded);
                variants.extend(recursive);
            }
        }
        variants.sort_by_key(|v| (v.path, v.order, v.segments));
        format_variants(&mut variants);
        Ok(GeneratedModel {
            name: self.name.clone(),
            fields,
            coordinates,
            variants,
            preferred,
            generation_time: start.elapsed(),
            choice: Vec::new(),
            header: self.header.clone(),
            runtime: self.runtime.clone(),
        })
    }

    /// [`Model::auto_for`]: generates each candidate (the series at `series_order`,
    /// Magnus on the fewest segments meeting the tolerance), keeps the cheapest.
    fn generate_auto(
        &self,
        series_order: Result<usize, String>,
        tolerance: f64,
        theta: f64,
    ) -> Result<GeneratedModel, CodegenError> {
        let start = Instant::now();
        let coordinates = series::coordinates(&self.fields);
        let mut models = Vec::new();
        if let Ok(order) = series_order {
            let mut series_model = self.clone();
            series_model.orders = vec![order];
            // Both strategies where they fit (the operation limit, the budget): the cost
            // decides between them, as between the series and Magnus.
            if !self.dynamics {
                series_model.strategy = Strategy::Both;
            }
            models.push(series_model.generate()?);
        }
        // The Magnus estimates, computed once while choosing the segments.
        let mut estimates: Vec<(usize, usize, f64)> = Vec::new();
        if !self.dynamics {
            for order in crate::magnus::ORDERS {
                if let Some((n, estimate)) =
                    crate::choice::magnus_segments_for(&coordinates, order, tolerance, theta)
                {
                    estimates.push((order, n, estimate));
                    let mut magnus_model = self.clone();
                    magnus_model.magnus = vec![(order, n)];
                    models.push(magnus_model.generate()?);
                }
            }
        }
        let candidate = |v: &GeneratedVariant| Candidate {
            path: v.path,
            order: v.order,
            segments: v.segments,
            error: match v.segments {
                Some(n) => estimates
                    .iter()
                    .find(|&&(order, segments, _)| (order, segments) == (v.order, n))
                    .map_or(f64::INFINITY, |&(_, _, estimate)| estimate),
                None => ritz::reference::truncation::series_bound(theta, v.order),
            },
            cost: crate::choice::cost(v.operations.tip, v.tip_depth, v.tip_calls),
        };
        let mut ranked: Vec<(Candidate, usize, usize)> = models
            .iter()
            .enumerate()
            .flat_map(|(m, model)| {
                model
                    .variants
                    .iter()
                    .enumerate()
                    .map(move |(v, variant)| (m, v, variant))
            })
            .map(|(m, v, variant)| (candidate(variant), m, v))
            .collect();
        ranked.sort_by_key(|(c, _, _)| c.cost);
        let choice: Vec<Candidate> = ranked.iter().map(|(c, _, _)| c.clone()).collect();
        let Some(&(ref best, m, v)) = ranked.first() else {
            return Err(CodegenError::Tolerance(series_order.err().unwrap_or_else(
                || format!("nothing meets the tolerance {tolerance:e} at ∫|K| = {theta} rad"),
            )));
        };
        let mut chosen = models.swap_remove(m);
        let variant = chosen.variants.swap_remove(v);
        chosen.variants = vec![variant];
        chosen.preferred = match best.path {
            Path::Magnus => Vec::new(),
            path => vec![(best.order, path)],
        };
        chosen.choice = choice;
        chosen.generation_time = start.elapsed();
        Ok(chosen)
    }

    /// The expanded variants of `Auto` and of `Both` without a list of orders: order by
    /// order up to the first that does not fit (the limit, and for `Both` the budget),
    /// after which costs only grow.
    fn expanded_chain(
        &self,
        coordinates: &[CoordinateSpec],
        series_to: &(dyn Fn(usize) -> Series + Sync),
    ) -> Result<Vec<GeneratedVariant>, (usize, CodegenError)> {
        let mut chain = Vec::new();
        if self.strategy == Strategy::Recursive {
            return Ok(chain);
        }
        for &order in &self.orders {
            if expanded_hopeless(coordinates.len(), order, self.operation_limit) {
                break;
            }
            let v = self.expanded_variant(coordinates, &series_to(order), order);
            let fits = v.largest_part <= self.operation_limit
                && (self.strategy == Strategy::Auto
                    || v.operations.emitted <= self.expanded_budget);
            if !fits {
                break;
            }
            chain.push(v);
        }
        Ok(chain)
    }

    /// One listed expanded order (of [`Strategy::Expanded`] or
    /// [`Model::expanded_orders`]): an error when it does not fit.
    fn expanded_listed(
        &self,
        coordinates: &[CoordinateSpec],
        series: &Series,
        order: usize,
    ) -> Result<GeneratedVariant, (usize, CodegenError)> {
        let v = self.expanded_variant(coordinates, series, order);
        if v.largest_part > self.operation_limit {
            return Err((
                order,
                CodegenError::ExpandedTooLarge {
                    order,
                    operations: v.largest_part,
                    limit: self.operation_limit,
                },
            ));
        }
        if self.strategy == Strategy::Both && v.operations.emitted > self.expanded_budget {
            return Err((
                order,
                CodegenError::ExpandedOverBudget {
                    order,
                    operations: v.operations.emitted,
                    budget: self.expanded_budget,
                },
            ));
        }
        Ok(v)
    }

    fn expanded_variant(
        &self,
        coordinates: &[CoordinateSpec],
        series: &Series,
        order: usize,
    ) -> GeneratedVariant {
        self.variant(coordinates, Path::Expanded, order, None, Some(series))
    }
}

/// Threads for `jobs` units of work: cargo's job count when running in a build script
/// (`num_jobs`, the value of `NUM_JOBS`, which cargo sets for build scripts from `-j`),
/// else the `available` cores; at least 1 and no more than there are jobs.
fn thread_count(num_jobs: Option<&str>, available: usize, jobs: usize) -> usize {
    num_jobs
        .and_then(|n| n.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or(available)
        .min(jobs)
        .max(1)
}

/// [`thread_count`] from this process's `NUM_JOBS` and available cores.
fn threads_for(jobs: usize) -> usize {
    let available = std::thread::available_parallelism().map_or(1, |n| n.get());
    thread_count(std::env::var("NUM_JOBS").ok().as_deref(), available, jobs)
}

/// Formats the kept variants (`quote` tokens → `syn::File` → `prettyplease`, then the
/// straight-line bodies put in), on [`threads_for`] threads: each variant's code holds
/// its header, then its unformatted tokens.
fn format_variants(variants: &mut [GeneratedVariant]) {
    let threads = threads_for(variants.len());
    let chunk = variants.len().div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        for part in variants.chunks_mut(chunk) {
            scope.spawn(move || {
                for v in part {
                    let split = v.code.find("\n\n").map_or(0, |i| i + 2);
                    let (header, source) = v.code.split_at(split);
                    let file: syn::File =
                        syn::parse_str(source).expect("emitted tokens parse as a Rust file");
                    let formatted = prettyplease::unparse(&file);
                    v.code = header.to_string()
                        + &emit::substitute_bodies(&formatted, &std::mem::take(&mut v.bodies));
                }
            });
        }
    });
}

/// `true` when the expanded form at `order` is not worth trying under `limit`: it has
/// one product per monomial `q^α` of degree ≤ `order` in `n` coordinates (`C(n + m, m)`
/// of them for a general field) in the pose alone, and several times that in `at` and
/// the Jacobians; above `limit / 8` monomials it has never fitted (the catalogue's
/// `planar` order 8 and `spatial` order 5 exceed their budget), and expanding it would
/// take long before the check.
fn expanded_hopeless(n: usize, order: usize, limit: usize) -> bool {
    let mut monomials: f64 = 1.0;
    for k in 1..=order {
        monomials = monomials * (n + k) as f64 / k as f64;
    }
    monomials > limit as f64 / 8.0
}

/// One unit of a model's generation.
enum Job {
    ExpandedChain,
    Expanded(usize),
    Recursive(usize),
    Magnus(usize, usize),
}

enum JobResult {
    Expanded(Result<Vec<GeneratedVariant>, (usize, CodegenError)>),
    Variant(GeneratedVariant),
}

/// Runs `work` on every job, on [`threads_for`] threads (each thread takes the next job
/// not yet taken); results in the order of `jobs`.
pub(crate) fn run_jobs<J: Sync, R: Send>(jobs: &[J], work: impl Fn(&J) -> R + Sync) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let threads = threads_for(jobs.len());
    let next = AtomicUsize::new(0);
    let mut results: Vec<(usize, R)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let index = next.fetch_add(1, Ordering::Relaxed);
                        let Some(job) = jobs.get(index) else {
                            return done;
                        };
                        done.push((index, work(job)));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a generation job panicked"))
            .collect()
    });
    results.sort_by_key(|(index, _)| *index);
    results.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::thread_count;

    #[test]
    fn a_build_script_uses_cargos_job_count() {
        assert_eq!(thread_count(Some("2"), 16, 40), 2);
        assert_eq!(thread_count(Some("24"), 16, 40), 24);
        // Never more threads than jobs.
        assert_eq!(thread_count(Some("8"), 16, 3), 3);
    }

    #[test]
    fn without_a_usable_job_count_every_core() {
        assert_eq!(thread_count(None, 16, 40), 16);
        assert_eq!(thread_count(Some(""), 16, 40), 16);
        assert_eq!(thread_count(Some("zero"), 16, 40), 16);
        assert_eq!(thread_count(Some("0"), 16, 40), 16);
        assert_eq!(thread_count(None, 16, 0), 1);
    }
}
