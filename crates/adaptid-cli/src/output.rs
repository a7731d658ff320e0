//! The files every command writes: rows of estimates as CSV, the summary as
//! JSON, figures as SVG; and the progress bar.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use plotters::prelude::*;

use crate::error::CliError;
use crate::sized::Row;

/// Creates the output folder.
pub fn create_dir(out: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(out).map_err(|source| CliError::Io {
        path: out.to_path_buf(),
        action: "cannot create the folder",
        source,
    })
}

/// Writes `rows` as CSV: t, one column per parameter, one ε column per state.
pub fn write_estimates(
    path: &Path,
    names: &[String],
    states: &[String],
    rows: &[Row],
) -> Result<(), CliError> {
    let err = |e: csv::Error| CliError::write(path, e);
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    let mut header = vec!["t".to_string()];
    header.extend(names.iter().cloned());
    header.extend(states.iter().map(|s| format!("eps_{s}")));
    w.write_record(&header).map_err(err)?;
    for r in rows {
        // `{}` prints the shortest decimal that parses back to the same f64.
        let fields = std::iter::once(r.t)
            .chain(r.theta.iter().copied())
            .chain(r.eps.iter().copied());
        w.write_record(fields.map(|v| v.to_string())).map_err(err)?;
    }
    w.flush().map_err(|e| CliError::write(path, e))
}

/// Writes measured samples as CSV: t, the state columns, the input columns.
pub fn write_samples(
    path: &Path,
    states: &[String],
    inputs: &[String],
    t: &[f64],
    x: &[Vec<f64>],
    u: &[Vec<f64>],
) -> Result<(), CliError> {
    let err = |e: csv::Error| CliError::write(path, e);
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    let header = std::iter::once("t".to_string())
        .chain(states.iter().cloned())
        .chain(inputs.iter().cloned());
    w.write_record(header).map_err(err)?;
    for k in 0..t.len() {
        let fields = std::iter::once(t[k])
            .chain(x[k].iter().copied())
            .chain(u[k].iter().copied());
        w.write_record(fields.map(|v| v.to_string())).map_err(err)?;
    }
    w.flush().map_err(|e| CliError::write(path, e))
}

/// `digits` decimals for a value of ordinary size, scientific notation beyond
/// 1e6 (a diverged run's last finite estimate would otherwise print hundreds of digits).
pub fn readable(value: f64, digits: usize) -> String {
    if value.abs() < 1e6 {
        format!("{value:.digits$}")
    } else {
        format!("{value:.digits$e}")
    }
}

/// Writes a JSON value, pretty-printed, with a final newline.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| CliError::write(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| CliError::write(path, e))
}

/// One curve of a figure.
pub struct Series<'a> {
    /// Legend entry.
    pub name: &'a str,
    /// The points.
    pub points: Vec<(f64, f64)>,
}

/// Keeps at most `max` evenly spaced points, always the last one, so that a
/// long run still gives a small SVG.
pub fn thin(points: impl ExactSizeIterator<Item = (f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    let len = points.len();
    let every = len.div_ceil(max.max(1)).max(1);
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(len / every + 2);
    let mut last = None;
    for (k, p) in points.enumerate() {
        if k % every == 0 {
            out.push(p);
        }
        last = Some((k, p));
    }
    if let Some((k, p)) = last {
        if k % every != 0 {
            out.push(p);
        }
    }
    out
}

/// Draws `series` against time as an SVG line chart, with horizontal dashed
/// lines at the `references` (true values). Non-finite points are dropped.
pub fn line_chart(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[Series<'_>],
    references: &[f64],
) -> Result<(), CliError> {
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let all = || series.iter().flat_map(|s| s.points.iter().filter(finite));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in all() {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    for &r in references.iter().filter(|r| r.is_finite()) {
        (y0, y1) = (y0.min(r), y1.max(r));
    }
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (0.0, 1.0, -1.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = if y1 > y0 {
        0.05 * (y1 - y0)
    } else {
        1.0_f64.max(y0.abs() * 0.05)
    };
    let (y0, y1) = (y0 - pad, y1 + pad);
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::new(path, (900, 540)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart.configure_mesh().x_desc("t").y_desc(y_label).draw()?;
        for &r in references.iter().filter(|r| r.is_finite()) {
            chart.draw_series(DashedLineSeries::new(
                vec![(x0, r), (x1, r)],
                6,
                4,
                BLACK.mix(0.4).stroke_width(1),
            ))?;
        }
        for (k, s) in series.iter().enumerate() {
            let colour = Palette99::pick(k).to_rgba();
            let points: Vec<(f64, f64)> = s.points.iter().filter(finite).copied().collect();
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
                .label(s.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
                });
        }
        if series.len() <= 16 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK.mix(0.3))
                .position(SeriesLabelPosition::UpperRight)
                .draw()?;
        }
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| CliError::write(path, e))
}

/// The two figures of a run: θ̂ over time (with the true values if known) and ε over time.
pub fn plot_run(
    out: &Path,
    names: &[String],
    states: &[String],
    rows: &[Row],
    truth: Option<&[f64]>,
) -> Result<Vec<PathBuf>, CliError> {
    const MAX_POINTS: usize = 2000;
    let estimates = out.join("estimates.svg");
    let series: Vec<Series<'_>> = names
        .iter()
        .enumerate()
        .map(|(i, name)| Series {
            name,
            points: thin(rows.iter().map(|r| (r.t, r.theta[i])), MAX_POINTS),
        })
        .collect();
    line_chart(
        &estimates,
        "parameter estimates θ̂",
        "θ̂",
        &series,
        truth.unwrap_or(&[]),
    )?;
    let errors = out.join("errors.svg");
    let labels: Vec<String> = states.iter().map(|s| format!("ε {s}")).collect();
    let series: Vec<Series<'_>> = labels
        .iter()
        .enumerate()
        .map(|(i, name)| Series {
            name,
            points: thin(rows.iter().map(|r| (r.t, r.eps[i])), MAX_POINTS),
        })
        .collect();
    line_chart(&errors, "estimation error ε = x − x̂", "ε", &series, &[])?;
    Ok(vec![estimates, errors])
}

/// A progress bar over `total` units, drawn only when stderr is a terminal and
/// the run is long enough to need one; otherwise hidden, at no cost.
pub fn progress(total: u64, long: u64, what: &str) -> ProgressBar {
    if total < long || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {percent}% ({eta} left)") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_the_ends_and_bounds_the_count() {
        let pts: Vec<(f64, f64)> = (0..10_001).map(|k| (k as f64, 0.0)).collect();
        let t = thin(pts.iter().copied(), 2000);
        assert!(t.len() <= 2001, "{}", t.len());
        assert_eq!(t.first(), Some(&(0.0, 0.0)));
        assert_eq!(t.last(), Some(&(10_000.0, 0.0)));
        assert_eq!(thin([(1.0, 2.0)].into_iter(), 10), vec![(1.0, 2.0)]);
    }
}
