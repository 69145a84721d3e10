//! `ritz run SCENE [--out DIR] [--duration T]`: simulates a scene file and writes
//! `series.csv`, `summary.json` and `tip.svg` into the output directory
//! (`crate::output`).
//!
//! The kinematics are the model the build script compiled for the scene's
//! `ModelSpec::key()` (`ritz::CompiledScene::find`); a scene whose model is not
//! compiled falls back to the generic evaluator.
//!
//! Exit status: 2 for bad input (the scene, `--duration`, `--out`; one line on stderr, no
//! output files), 1 when the integration fails (Newton, singular matrix) or the outputs
//! cannot be written (one line on stderr, no output files), 0 otherwise — a run that
//! diverges still writes its outputs and exits 0, with status "diverged".

use std::borrow::Cow;
use std::io::{self, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use ritz::scene::{Effect, ModelSpec, Scene, SceneFile};
use ritz::simulator::driver::{self, Run, Status};
use ritz::simulator::dynamics::FlexibleLink;
use ritz::{CompiledScene, Coordinate, Kinematics};

use crate::output::{self, Report, Source};

use crate::Failure;

/// The kinematics a run uses.
pub(crate) struct Chosen {
    pub(crate) kinematics: Box<dyn Kinematics>,
    pub(crate) coordinates: Cow<'static, [Coordinate]>,
    pub(crate) source: Source,
}

/// Runs `ritz run`.
pub fn run(
    compiled: &'static [CompiledScene],
    scene_file: &Path,
    out: Option<&Path>,
    duration: Option<f64>,
) -> Result<(), Failure> {
    let scene = ritz::scene::load_any(scene_file).map_err(|e| Failure::Input(e.to_string()))?;
    let mut scene = match scene {
        SceneFile::Link(scene) => scene,
        SceneFile::Chain(chain) => {
            let out = out.map_or_else(|| default_out(scene_file), Path::to_path_buf);
            return crate::chain::run(compiled, chain, &out, duration);
        }
    };
    for warning in &scene.warnings {
        eprintln!("warning: {}", one_line(warning));
    }
    if let Some(duration) = duration {
        scene = scene
            .with_duration(duration)
            .map_err(|e| Failure::Input(e.to_string()))?;
    }
    validate_initial(&scene)?;
    let out = out.map_or_else(|| default_out(scene_file), Path::to_path_buf);
    check_out_dir(&out)?;

    let setup_start = std::time::Instant::now();
    let duration = scene.simulation.duration;
    let steps = driver::step_count(duration, scene.simulation.step);
    // The sample buffers are reserved on a second thread while the model is chosen
    // (the uncompiled set-up leaves a core idle in its serial parts).
    let torque_driven = matches!(scene.hub.motion, ritz::scene::HubMotion::Torque { .. });
    let dimension = scene.model.n_coordinates() + usize::from(torque_driven);
    let (chosen, recording) = std::thread::scope(|scope| {
        let recording = scope.spawn(|| driver::Recording::reserve(steps, dimension));
        let chosen = choose(compiled, &scene);
        let recording = recording.join().expect("reserving buffers does not panic");
        (chosen, recording)
    });
    let chosen = chosen?;
    let mut link = FlexibleLink::new(&scene.link(), chosen.kinematics, &chosen.coordinates)
        .map_err(|e| Failure::Input(format!("{}: {e}", scene.file.display())))?;
    assert_eq!(
        link.dimension(),
        dimension,
        "the link's coordinates are the model's and a torque-driven hub's angle"
    );
    let setup = setup_start.elapsed();

    let run = with_progress(&scene.file, steps, |tick| {
        driver::simulate_into(&mut link, &scene.integration(), duration, recording, tick)
    })?;

    let report = Report {
        scene: &scene,
        coordinates: &chosen.coordinates,
        dimension,
        source: chosen.source,
        run: &run,
        setup,
        assembly: link.assembly().name(),
        exact_tangent: link.exact_tangent(),
    };
    for warning in output::run_warnings(&report) {
        eprintln!("warning: {warning}");
    }
    output::write(&out, &report).map_err(Failure::Failed)?;
    print_summary(&mut io::stdout().lock(), &report, &out)?;
    Ok(())
}

/// An `--out` directory that is a file is wrong input (checked before any work).
pub(crate) fn check_out_dir(out: &Path) -> Result<(), Failure> {
    if out.exists() && !out.is_dir() {
        return Err(Failure::Input(format!(
            "--out {}: exists and is not a directory",
            out.display()
        )));
    }
    Ok(())
}

/// `out/<scene file stem>/`.
fn default_out(scene_file: &Path) -> PathBuf {
    let stem = scene_file
        .file_stem()
        .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    Path::new("out").join(stem)
}

/// `initial.q` against the model's elastic coordinates (a torque-driven hub's angle
/// starts at 0 and is not part of it).
pub(crate) fn validate_initial(scene: &Scene) -> Result<(), Failure> {
    scene
        .validate_initial(scene.model.n_coordinates())
        .map_err(|e| Failure::Input(e.to_string()))
}

/// The compiled model of the scene's key, or the generic evaluator.
pub(crate) fn choose(compiled: &'static [CompiledScene], scene: &Scene) -> Result<Chosen, Failure> {
    // One link: no root sums, only the scene's tip load, if any, and the base's
    // derivatives only for a torque-driven hub.
    let follower = scene.load.as_ref().map(|load| load.follower);
    let uses = ritz_codegen::projection::Uses {
        root_sums: false,
        dead_load: follower == Some(false),
        follower_load: follower == Some(true),
        base_tangent: matches!(scene.hub.motion, ritz::scene::HubMotion::Torque { .. }),
    };
    choose_model(compiled, &scene.model, &scene.file, "model", uses)
}

/// The compiled model of `model`'s key, or the generic evaluator (whose projected
/// equations hold the rows of `uses`: what the scene uses); `file` and `table` (`model`,
/// `link[1].model`) name it in messages.
pub(crate) fn choose_model(
    compiled: &'static [CompiledScene],
    model: &ModelSpec,
    file: &Path,
    table: &str,
    uses: ritz_codegen::projection::Uses,
) -> Result<Chosen, Failure> {
    let key = model.key();
    if let Some((kinematics, coordinates, variant)) = CompiledScene::find(compiled, &key) {
        return Ok(Chosen {
            kinematics: Box::new(kinematics),
            coordinates: Cow::Borrowed(coordinates),
            source: Source::Compiled {
                variant: variant.to_string(),
            },
        });
    }
    let chosen = generic(model, file, table, uses)?;
    eprintln!(
        "notice: scene model {key} is not compiled: using the generic evaluator (slower; add \
         the scene under scenes/ and rebuild to compile it)"
    );
    Ok(chosen)
}

/// The generic evaluator (with its second-order jets) for a model that is not compiled:
/// the coordinates come from the exact bases, as the build script would emit them.
fn generic(
    model: &ModelSpec,
    file: &Path,
    table: &str,
    uses: ritz_codegen::projection::Uses,
) -> Result<Chosen, Failure> {
    let fields = model.field_specs();
    let coordinates = ritz_codegen::series::runtime_coordinates(&fields);
    let kinematics = ritz::reference::generic::GenericKinematics::new(&coordinates, model.order)
        .map_err(|e| Failure::Input(format!("{}: {table}.order: {e}", file.display())))?;
    // The projected equations, by the builder's cost model: expanded in f64 on Gauss
    // nodes and integrated exactly there, interpreted as tables; otherwise the
    // Gauss-point assembly.
    let inertia = ritz_codegen::projection::Inertia {
        rotary: model.has(Effect::RotaryInertia),
        payload: model.has(Effect::Payload),
    };
    let order = model.order;
    let exact = ritz_codegen::series::coordinates(&fields);
    // The observed tip pose and the truncation estimate's next term as tables too (the
    // generic recursion otherwise, at every sample: 10 % and 13 % of the order-3 spin-up).
    let kinematics: Box<dyn ritz::Kinematics> = match ritz_codegen::builder::uncompiled_tables(
        &exact,
        order,
        model.base,
        inertia,
        uses,
        order < ritz::reference::generic::MAX_ORDER,
    ) {
        Some((equations, tip)) => Box::new(ritz::WithProjection {
            kinematics,
            equations,
            tip: Some(tip),
        }),
        None => Box::new(kinematics),
    };
    Ok(Chosen {
        kinematics,
        coordinates: Cow::Owned(coordinates),
        source: Source::Generic,
    })
}

/// `simulate` (a run calling its argument after every step) with a [`Progress`] bar over
/// `steps`; its error as the failure naming the scene `file`.
pub(crate) fn with_progress<R, E: std::fmt::Display>(
    file: &Path,
    steps: usize,
    simulate: impl FnOnce(&mut dyn FnMut(f64)) -> Result<R, E>,
) -> Result<R, Failure> {
    let mut progress = Progress::new(steps);
    let result = simulate(&mut |t| progress.tick(t));
    progress.finish();
    result.map_err(|e| Failure::Failed(format!("{}: {e}", file.display())))
}

/// A progress bar on stderr, only when stderr is a terminal and the run is long: more
/// than 5000 steps, or more than 2 s expected from the pace of the first steps.
pub(crate) struct Progress {
    enabled: bool,
    steps: usize,
    done: usize,
    start: Instant,
    bar: Option<ProgressBar>,
}

impl Progress {
    const MANY_STEPS: usize = 5000;
    const LONG: Duration = Duration::from_secs(2);

    pub(crate) fn new(steps: usize) -> Progress {
        Progress {
            enabled: io::stderr().is_terminal(),
            steps,
            done: 0,
            start: Instant::now(),
            bar: None,
        }
    }

    pub(crate) fn tick(&mut self, t: f64) {
        self.done += 1;
        if !self.enabled {
            return;
        }
        if self.bar.is_none() && self.is_long() {
            let bar = ProgressBar::with_draw_target(
                Some(self.steps as u64),
                ProgressDrawTarget::stderr(),
            );
            let style = ProgressStyle::with_template(
                "{elapsed_precise} [{wide_bar}] {pos}/{len} steps, t = {msg} s, eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
            bar.set_style(style);
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_position(self.done as u64);
            let every = (self.steps / 500).max(1);
            if self.done.is_multiple_of(every) || self.done == 1 {
                bar.set_message(format!("{t:.3}"));
            }
        }
    }

    fn is_long(&self) -> bool {
        if self.steps > Self::MANY_STEPS {
            return true;
        }
        let elapsed = self.start.elapsed();
        // Estimate once there is something to go by (a tenth of a second of steps).
        elapsed > Duration::from_millis(100)
            && elapsed.as_secs_f64() * self.steps as f64 / self.done as f64
                > Self::LONG.as_secs_f64()
    }

    pub(crate) fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

/// The short summary on stdout.
fn print_summary(out: &mut impl Write, report: &Report, dir: &Path) -> io::Result<()> {
    let scene = report.scene;
    let run: &Run = report.run;
    let path = match &report.source {
        Source::Compiled { variant } => format!("compiled, {variant}"),
        Source::Generic => "generic evaluator".to_string(),
    };
    writeln!(out, "{} ({})", scene.title, scene.file.display())?;
    match &run.status {
        Status::Completed => writeln!(out, "  status      completed")?,
        Status::Diverged { .. } => writeln!(out, "  status      {}", run.status)?,
    }
    writeln!(out, "  model       {} ({path})", scene.model.key())?;
    writeln!(
        out,
        "  equations   {}, {} tangent (set up in {:.3} s)",
        match report.assembly {
            "projected" => "projected",
            "fused" => "fused (Gauss points on tabulated stations)",
            _ => "Gauss points",
        },
        if report.exact_tangent {
            "exact"
        } else {
            "approximate"
        },
        report.setup.as_secs_f64()
    )?;
    writeln!(
        out,
        "  steps       {} of {} s ({} Newton iterations{})",
        run.steps,
        output::number(scene.simulation.step),
        run.newton_iterations,
        if run.refined_steps > 0 {
            format!(
                ", {} steps on the finite-difference tangent",
                run.refined_steps
            )
        } else {
            String::new()
        }
    )?;
    let factor = run.real_time_factor();
    let factor = if factor.is_finite() {
        format!("{factor:.3}")
    } else {
        "∞".to_string()
    };
    writeln!(
        out,
        "  time        {} s simulated in {:.3} s (real-time factor {factor})",
        seconds(run.simulated),
        run.wall_time.as_secs_f64()
    )?;
    if let Some(extremes) = run.extremes() {
        let peak = extremes.tip_deflection;
        writeln!(
            out,
            "  peak tip deflection {} m at t = {} s",
            significant(peak.max),
            seconds(peak.t_max)
        )?;
    }
    writeln!(
        out,
        "  output      {}/ ({}, {}, {})",
        dir.display(),
        output::SERIES,
        output::SUMMARY,
        output::PLOT
    )?;
    out.flush()
}

/// `t` rounded to ten significant digits.
pub(crate) fn seconds(t: f64) -> String {
    match format!("{t:.9e}").parse::<f64>() {
        Ok(rounded) => format!("{rounded}"),
        Err(_) => format!("{t}"),
    }
}

/// `x` to four significant digits: `0.02054`, `1.029`, `3.142e-7`.
pub(crate) fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let exponent = x.abs().log10().floor();
    if (-3.0..5.0).contains(&exponent) {
        let decimals = (3.0 - exponent) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

pub(crate) fn one_line(text: &str) -> String {
    text.replace(['\r', '\n'], " ")
}
