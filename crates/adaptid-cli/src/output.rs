//! The files every command writes: rows of estimates as CSV, the summary as
//! JSON, figures as SVG; and the one progress bar of every command.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use adaptid_plot::{Figure, Legend, Panel, PlotError};
use indicatif::{ProgressBar, ProgressStyle};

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

/// Numbers as CSV fields: the shortest decimal that parses back to the same
/// f64 (Ryū, as the csv crate's own serializer writes them: `1e-7`, `1.0`),
/// formatted in one reused buffer. `{}` on each value had allocated a
/// `String` per field and, for small and large values, printed every zero
/// (1e-300 as 302 characters); it was most of the time after a long run.
#[derive(Default)]
struct Floats(ryu::Buffer);

impl Floats {
    /// Writes `v` as the next field of the record being written.
    fn field<W: std::io::Write>(&mut self, w: &mut csv::Writer<W>, v: f64) -> csv::Result<()> {
        w.write_field(self.0.format(v))
    }

    /// Writes each of `values` as a field.
    fn fields<W: std::io::Write>(
        &mut self,
        w: &mut csv::Writer<W>,
        values: &[f64],
    ) -> csv::Result<()> {
        values.iter().try_for_each(|&v| self.field(w, v))
    }
}

/// Writes `rows` as CSV: t, one column per parameter, one ε column per state.
///
/// `extra` adds columns after the estimates (see [`ExtraColumns`]).
pub fn write_estimates(
    path: &Path,
    names: &[String],
    states: &[String],
    rows: &[Row],
    extra: &ExtraColumns,
) -> Result<(), CliError> {
    let sd = extra.sd;
    let err = |e: csv::Error| CliError::write(path, e);
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    let mut header = vec!["t".to_string()];
    header.extend(names.iter().cloned());
    if sd.is_some() {
        header.extend(names.iter().map(|n| format!("sd_{n}")));
    }
    if let Some((name, _)) = extra.gated {
        header.push(format!("gated_{name}"));
    }
    header.extend(states.iter().map(|s| format!("eps_{s}")));
    w.write_record(&header).map_err(err)?;
    let mut floats = Floats::default();
    for (k, r) in rows.iter().enumerate() {
        floats.field(&mut w, r.t).map_err(err)?;
        floats.fields(&mut w, &r.theta).map_err(err)?;
        if let Some(sd) = sd {
            match sd.get(k).and_then(Option::as_ref) {
                Some(s) => floats.fields(&mut w, s).map_err(err)?,
                None => {
                    for _ in names {
                        w.write_field("").map_err(err)?;
                    }
                }
            }
        }
        if let Some((_, gated)) = extra.gated {
            match gated.get(k) {
                Some(&v) => floats.field(&mut w, v).map_err(err)?,
                None => w.write_field("").map_err(err)?,
            }
        }
        floats.fields(&mut w, &r.eps).map_err(err)?;
        w.write_record(None::<&[u8]>).map_err(err)?;
    }
    w.flush().map_err(|e| CliError::write(path, e))
}

/// Columns of `estimates.csv` beyond t, θ̂ and ε, one entry per row each.
#[derive(Debug, Clone, Copy, Default)]
pub struct ExtraColumns<'a> {
    /// A `sd_<name>` column per parameter: the standard errors at that row,
    /// empty where there were too few blocks of data for them.
    pub sd: Option<&'a [Option<Vec<f64>>]>,
    /// A `gated_<name>` column: the gated parameter as reported at that row.
    pub gated: Option<(&'a str, &'a [f64])>,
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
    let mut floats = Floats::default();
    for k in 0..t.len() {
        floats.field(&mut w, t[k]).map_err(err)?;
        floats.fields(&mut w, &x[k]).map_err(err)?;
        floats.fields(&mut w, &u[k]).map_err(err)?;
        w.write_record(None::<&[u8]>).map_err(err)?;
    }
    w.flush().map_err(|e| CliError::write(path, e))
}

/// Rows of a matrix, for JSON.
pub fn rows_of(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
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
    /// A band around the curve, (t, lower, upper); empty for none.
    pub band: Vec<(f64, f64, f64)>,
}

/// Keeps at most `max` evenly spaced points, always the last one, so that a
/// long run still gives a small SVG.
pub fn thin<T: Copy>(points: impl ExactSizeIterator<Item = T>, max: usize) -> Vec<T> {
    let len = points.len();
    let every = len.div_ceil(max.max(1)).max(1);
    let mut out: Vec<T> = Vec::with_capacity(len / every + 2);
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
/// lines at the `references` (true values). Non-finite points are dropped; with
/// no finite point at all the chart is drawn as empty axes.
pub fn line_chart(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[Series<'_>],
    references: &[f64],
) -> Result<(), CliError> {
    // More entries than this would cover the chart.
    const MAX_LEGEND: usize = 16;
    let mut panel = Panel::new("", "t", y_label).legend(if series.len() <= MAX_LEGEND {
        Legend::UpperRight
    } else {
        Legend::Hidden
    });
    for s in series {
        panel =
            panel.series(adaptid_plot::Series::new(s.name, s.points.clone()).band(s.band.clone()));
    }
    for &r in references {
        panel = panel.reference(r);
    }
    let finite = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite();
    if !series.iter().any(|s| s.points.iter().any(finite)) {
        panel = panel.x_range(0.0, 1.0);
        if !references.iter().any(|r| r.is_finite()) {
            panel = panel.y_range(-1.0, 1.0);
        }
    }
    Figure::new(title)
        .size(900, 500)
        .panel(panel)
        .write_svg(path)
        .map_err(|e| match e {
            PlotError::Draw { message, .. } => CliError::write(path, message),
            e => CliError::write(path, e),
        })
}

/// The two figures of a run: θ̂ over time (with the true values if known,
/// and the bands θ̂ ± half-width where `half_widths`, one entry per row, has
/// intervals) and ε over time.
pub fn plot_run(
    out: &Path,
    names: &[String],
    states: &[String],
    rows: &[Row],
    truth: Option<&[f64]>,
    half_widths: Option<&[Option<Vec<f64>>]>,
) -> Result<Vec<PathBuf>, CliError> {
    const MAX_POINTS: usize = 2000;
    let estimates = out.join("estimates.svg");
    let series: Vec<Series<'_>> = names
        .iter()
        .enumerate()
        .map(|(i, name)| Series {
            name,
            points: thin(rows.iter().map(|r| (r.t, r.theta[i])), MAX_POINTS),
            band: half_widths.map_or_else(Vec::new, |h| {
                let band: Vec<(f64, f64, f64)> = rows
                    .iter()
                    .zip(h)
                    .filter_map(|(r, h)| {
                        let w = h.as_ref()?.get(i)?;
                        Some((r.t, r.theta[i] - w, r.theta[i] + w))
                    })
                    .collect();
                thin(band.into_iter(), MAX_POINTS)
            }),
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
            band: Vec::new(),
        })
        .collect();
    line_chart(&errors, "estimation error ε = x − x̂", "ε", &series, &[])?;
    Ok(vec![estimates, errors])
}

/// The one look of every command's progress bar.
const PROGRESS_TEMPLATE: &str = "{msg} [{bar:40}] {percent}% ({eta} left)";

/// The progress bar of every command: `total` units of work named `what`,
/// drawn on stderr only when stderr is a terminal and the run is long enough
/// to need one (`total ≥ long`); otherwise hidden, at no cost.
pub fn progress_bar(total: u64, long: u64, what: &str) -> ProgressBar {
    if total < long || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    if let Ok(style) = ProgressStyle::with_template(PROGRESS_TEMPLATE) {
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
