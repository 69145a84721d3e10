//! `accuracy.svg`: error against time per call, log–log, one panel per model and amplitude.

use super::*;

/// Panel size, pixels.
pub(super) const PANEL: (u32, u32) = (400, 330);

/// Tableau's ten colours; the exact reference is drawn in grey.
pub(crate) const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
];
pub(super) const GREY: RGBColor = RGBColor(150, 150, 150);

/// The curve a configuration belongs to: its path, and for Magnus the order of the
/// method (the points of a curve are then its segment counts).
pub(super) fn curve(c: &Configuration) -> String {
    match c.segments {
        Some(_) => format!("{} {}", c.path, c.order),
        None => c.path.to_string(),
    }
}

/// `accuracy.svg`.
///
/// # Errors
/// A one-line message if plotting fails.
pub fn svg(m: &Measurements) -> Result<String, String> {
    let mut svg = String::new();
    draw(&mut svg, m).map_err(|e| format!("cannot draw {PLOT}: {e}"))?;
    svg.push('\n');
    Ok(svg)
}

pub(super) fn draw(svg: &mut String, m: &Measurements) -> Result<(), Box<dyn std::error::Error>> {
    let rows = m.models.len().max(1);
    let columns = m.amplitudes.len().max(1);
    let size = (PANEL.0 * columns as u32, PANEL.1 * rows as u32 + 80);
    let root = SVGBackend::with_string(svg, size).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!(
            "Median tip error against tip time, {} fields per amplitude",
            m.budget.fields
        ),
        ("sans-serif", 22),
    )?;
    let (top, grid) = root.split_vertically(40);

    let mut curves: Vec<String> = Vec::new();
    for c in m.models.iter().flat_map(|model| &model.configurations) {
        let name = curve(c);
        if !curves.contains(&name) {
            curves.push(name);
        }
    }
    let colour = |name: &str| {
        let i = curves.iter().position(|c| c == name).unwrap_or(0);
        COLOURS[i % (COLOURS.len() - 1)]
    };

    // One time axis for every panel.
    let times = m.models.iter().flat_map(|model| {
        model
            .configurations
            .iter()
            .map(|c| c.time_ns)
            .chain(model.exact.iter().map(|e| e.time_ns))
    });
    let (low, high) = times
        .filter(|t| t.is_finite() && *t > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), t| {
            (lo.min(t), hi.max(t))
        });
    let (low, high) = if low.is_finite() && high > low {
        (low / 1.5, high * 1.5)
    } else {
        (1.0, 1e6)
    };

    let panels = grid.split_evenly((rows, columns));
    for (r, model) in m.models.iter().enumerate() {
        for (k, &a) in m.amplitudes.iter().enumerate() {
            let area = &panels[r * columns + k];
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{}, ∫|K| = {} rad", model.name, number(a)),
                    ("sans-serif", 16),
                )
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(52)
                .build_cartesian_2d((low..high).log_scale(), (FLOOR..10.0).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("tip time (ns)")
                .y_desc("tip error")
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 13))
                .x_label_formatter(&|v| power_of_ten(*v))
                .y_label_formatter(&|v| power_of_ten(*v))
                .light_line_style(RGBColor(240, 240, 240))
                .bold_line_style(RGBColor(215, 215, 215))
                .draw()?;
            if let Some(e) = model.exact.iter().find(|e| e.amplitude == a)
                && e.time_ns.is_finite()
            {
                chart.draw_series(LineSeries::new(
                    [(e.time_ns, FLOOR), (e.time_ns, 10.0)],
                    ShapeStyle::from(GREY).stroke_width(1),
                ))?;
            }
            for name in &curves {
                let points: Vec<(f64, f64)> = model
                    .configurations
                    .iter()
                    .filter(|c| &curve(c) == name)
                    .filter_map(|c| {
                        let e = c.error_at(a)?;
                        (c.time_ns.is_finite() && e.median.is_finite())
                            .then(|| (c.time_ns, e.median.max(FLOOR)))
                    })
                    .collect();
                if points.is_empty() {
                    continue;
                }
                let style = ShapeStyle::from(colour(name)).stroke_width(1);
                chart.draw_series(LineSeries::new(points.iter().copied(), style))?;
                chart.draw_series(
                    points
                        .iter()
                        .map(|&p| Circle::new(p, 2, ShapeStyle::from(colour(name)).filled())),
                )?;
            }
        }
    }

    // The legend across the top.
    let mut x = 20;
    for name in curves
        .iter()
        .map(String::as_str)
        .chain(["exact (its time)"])
    {
        let c = if name.starts_with("exact") {
            GREY
        } else {
            colour(name)
        };
        top.draw(&PathElement::new(
            vec![(x, 20), (x + 24, 20)],
            c.stroke_width(2),
        ))?;
        top.draw(&Text::new(
            name.to_string(),
            (x + 30, 12),
            ("sans-serif", 15).into_font(),
        ))?;
        x += 40 + 9 * name.chars().count() as i32;
    }
    root.present()?;
    Ok(())
}

/// `1e-5` for powers of ten, else empty (log axes get light lines in between).
pub(super) fn power_of_ten(v: f64) -> String {
    let e = v.log10();
    if (e - e.round()).abs() < 1e-6 {
        let e = e.round() as i32;
        if (0..=3).contains(&e) {
            format!("{}", 10f64.powi(e))
        } else {
            format!("1e{e}")
        }
    } else {
        String::new()
    }
}
