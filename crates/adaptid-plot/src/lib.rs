//! # adaptid-plot
//!
//! SVG figures of adaptid runs, drawn with `plotters` (SVG backend only: text is
//! written as SVG `<text>`, so no font library is needed).
//!
//! - [`write_paper_figures`]: the source paper's Figure 3 (the four estimation
//!   errors), Figure 4 (Ω̂ against the true Ω) and Figure 5 (ω̂_x², ω̂_y², ω̂_xy
//!   against their true values) from a [`StudyResult`], axes labelled with the
//!   nondimensional units and their SI size.
//! - [`Figure`], [`Panel`], [`Series`]: stacked line charts for anything else
//!   (the P sweep's settle time and overshoot, for instance).
//!
//! ```
//! use adaptid_mems::{PaperStudy, Scales};
//! let result = PaperStudy { t_end: 1.0, ..PaperStudy::default() }.run()?;
//! let dir = std::env::temp_dir().join("adaptid-plot-doc");
//! let files = adaptid_plot::write_paper_figures(&result, &Scales::paper(), &dir)?;
//! let svg = std::fs::read_to_string(&files.figure4)?;
//! assert!(svg.starts_with("<svg") && svg.contains("1/ω₀ = 1 ms"));
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

use std::path::{Path, PathBuf};

use adaptid_mems::{Scales, StudyResult};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use thiserror::Error;

/// What can go wrong when writing a figure.
///
/// ```
/// use adaptid_plot::{Figure, Panel, PlotError, Series};
/// let dir = tempfile::tempdir()?;
/// // A panel whose only point is NaN has no axis range: a typed error, no file.
/// let fig = Figure::new("empty").panel(Panel::new("nothing", "t", "y").series(Series::new("nan", vec![(0.0, f64::NAN)])));
/// let path = dir.path().join("empty.svg");
/// assert!(matches!(fig.write_svg(&path), Err(PlotError::NoData { .. })));
/// assert!(!path.exists());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PlotError {
    /// The output folder could not be created.
    #[error("cannot create {path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Drawing or writing the SVG failed.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
    /// A panel has no finite point to draw, so it has no axis range.
    #[error("panel {panel:?} of {path} has no finite data point")]
    NoData {
        /// The file being drawn.
        path: PathBuf,
        /// The panel's title.
        panel: String,
    },
}

/// One line of a panel.
///
/// ```
/// use adaptid_plot::Series;
/// let s = Series::new("Ω̂", vec![(0.0, 1.0), (1.0, 2.0)]);
/// assert_eq!(s.points.len(), 2);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend entry.
    pub name: String,
    /// The points (x, y); non-finite points are left out when drawing.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from its legend entry and points.
    ///
    /// ```
    /// use adaptid_plot::Series;
    /// let s = Series::new(String::from("ε₁"), (0..3).map(|i| (i as f64, 0.0)).collect());
    /// assert_eq!((s.name.as_str(), s.points[2]), ("ε₁", (2.0, 0.0)));
    /// ```
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
        }
    }
}

/// One chart of a figure: a title, axis labels and lines.
///
/// ```
/// use adaptid_plot::{Panel, Series};
/// let p = Panel::new("settle time", "p", "t (ms)").log_x().series(Series::new("P = p·I", vec![(10.0, 3.0)]));
/// assert!(p.log_x && p.series.len() == 1);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// The x-axis label (with units).
    pub x_label: String,
    /// The y-axis label (with units).
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// A logarithmic x axis (points with x ≤ 0 are left out).
    pub log_x: bool,
    /// A fixed y range; values outside it are drawn at its edge. `None`: fit the data.
    pub y_range: Option<(f64, f64)>,
}

impl Panel {
    /// An empty panel with linear axes fitted to the data.
    ///
    /// ```
    /// use adaptid_plot::Panel;
    /// let p = Panel::new("Ω̂", "t (ms)", "Ω̂ (rad/ms)");
    /// assert!(p.series.is_empty() && !p.log_x && p.y_range.is_none());
    /// ```
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            log_x: false,
            y_range: None,
        }
    }

    /// Adds a line.
    ///
    /// ```
    /// use adaptid_plot::{Panel, Series};
    /// let p = Panel::new("a", "x", "y").series(Series::new("one", vec![])).series(Series::new("two", vec![]));
    /// assert_eq!(p.series[1].name, "two");
    /// ```
    pub fn series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Makes the x axis logarithmic.
    ///
    /// ```
    /// use adaptid_plot::Panel;
    /// assert!(Panel::new("settle time", "p", "t").log_x().log_x);
    /// ```
    pub fn log_x(mut self) -> Self {
        self.log_x = true;
        self
    }

    /// Fixes the y range to [lo, hi].
    ///
    /// ```
    /// use adaptid_plot::Panel;
    /// // A ±50 % band around Ω = 0.1, as in Figure 4's lower panel.
    /// assert_eq!(Panel::new("Ω̂", "t", "Ω̂").y_range(0.05, 0.15).y_range, Some((0.05, 0.15)));
    /// ```
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }
}

/// A figure: a caption and panels stacked top to bottom.
///
/// ```
/// use adaptid_plot::{Figure, Panel, Series};
/// let fig = Figure::new("demo").panel(
///     Panel::new("a line", "t (s)", "v (m/s)").series(Series::new("v", vec![(0.0, 0.0), (1.0, 1.0)])),
/// );
/// let path = std::env::temp_dir().join("adaptid-plot-figure-doc.svg");
/// fig.write_svg(&path)?;
/// assert!(std::fs::read_to_string(&path)?.contains("v (m/s)"));
/// # std::fs::remove_file(&path)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The caption above all panels.
    pub caption: String,
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
    /// Width in pixels.
    pub width: u32,
    /// Height of each panel in pixels.
    pub panel_height: u32,
}

/// Line colours, one per series in order (then repeated).
const COLOURS: [RGBColor; 6] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x00, 0x00, 0x00),
];

impl Figure {
    /// An empty figure, 900 pixels wide, 300 pixels per panel.
    ///
    /// ```
    /// use adaptid_plot::Figure;
    /// let f = Figure::new("P sweep");
    /// assert_eq!((f.width, f.panel_height, f.panels.len()), (900, 300, 0));
    /// ```
    pub fn new(caption: impl Into<String>) -> Self {
        Self {
            caption: caption.into(),
            panels: Vec::new(),
            width: 900,
            panel_height: 300,
        }
    }

    /// Adds a panel below the others.
    ///
    /// ```
    /// use adaptid_plot::{Figure, Panel};
    /// let f = Figure::new("two panels").panel(Panel::new("top", "x", "y")).panel(Panel::new("bottom", "x", "y"));
    /// assert_eq!(f.panels[1].title, "bottom");
    /// ```
    pub fn panel(mut self, panel: Panel) -> Self {
        self.panels.push(panel);
        self
    }

    /// Writes the figure as an SVG file.
    ///
    /// ```
    /// use adaptid_plot::{Figure, Panel, Series};
    /// let dir = tempfile::tempdir()?;
    /// let path = dir.path().join("sweep.svg");
    /// let settle = Series::new("2 % settle", vec![(100.0, 30.7), (250.0, 8.97), (1000.0, 13.6)]);
    /// Figure::new("settle time against p").panel(Panel::new("settle", "p", "t").log_x().series(settle)).write_svg(&path)?;
    /// let svg = std::fs::read_to_string(&path)?;
    /// assert!(svg.starts_with("<svg") && svg.contains("2 % settle"));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// [`PlotError::NoData`] for a panel without a finite point;
    /// [`PlotError::Draw`] if drawing or writing fails.
    pub fn write_svg(&self, path: &Path) -> Result<(), PlotError> {
        let draw = |e: &dyn std::fmt::Display| PlotError::Draw {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        // Ranges first: a panel with nothing to show is an error before any drawing.
        let mut ranges = Vec::with_capacity(self.panels.len());
        for panel in &self.panels {
            ranges.push(data_range(panel).ok_or_else(|| PlotError::NoData {
                path: path.to_path_buf(),
                panel: panel.title.clone(),
            })?);
        }
        let height = 40 + self.panel_height * self.panels.len().max(1) as u32;
        let root = SVGBackend::new(path, (self.width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw(&e))?;
        let root = root
            .titled(&self.caption, ("sans-serif", 22))
            .map_err(|e| draw(&e))?;
        let areas = root.split_evenly((self.panels.len().max(1), 1));
        for ((area, panel), &(x, y)) in areas.iter().zip(&self.panels).zip(&ranges) {
            let result = if panel.log_x {
                draw_panel(area, panel, (x.0..x.1).log_scale(), y)
            } else {
                draw_panel(area, panel, x.0..x.1, y)
            };
            result.map_err(|e| draw(&e))?;
        }
        root.present().map_err(|e| draw(&e))?;
        Ok(())
    }
}

/// The points of a panel that can be drawn: finite, and x > 0 on a log axis.
fn drawable(panel: &Panel, s: &Series) -> Vec<(f64, f64)> {
    s.points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!panel.log_x || *x > 0.0))
        .collect()
}

type Range2 = ((f64, f64), (f64, f64));

/// The x range of the data, and the y range (fixed, or the data's with 5 %
/// padding); a flat signal gets a band of ±1 (or ±10 % of its value).
fn data_range(panel: &Panel) -> Option<Range2> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in &panel.series {
        for (x, y) in drawable(panel, s) {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
    }
    if x0 > x1 {
        return None;
    }
    if x0 == x1 {
        (x0, x1) = if panel.log_x {
            (x0 / 2.0, x1 * 2.0)
        } else {
            (x0 - 1.0, x1 + 1.0)
        };
    }
    let y = match panel.y_range {
        Some(r) => r,
        None if y0 == y1 => {
            let pad = if y0 == 0.0 { 1.0 } else { 0.1 * y0.abs() };
            (y0 - pad, y1 + pad)
        }
        None => {
            let pad = 0.05 * (y1 - y0);
            (y0 - pad, y1 + pad)
        }
    };
    Some(((x0, x1), y))
}

fn draw_panel<X>(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    panel: &Panel,
    x: X,
    (y_lo, y_hi): (f64, f64),
) -> Result<(), Box<dyn std::error::Error>>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 16))
        .margin(8)
        .margin_right(30)
        .x_label_area_size(42)
        .y_label_area_size(80)
        .build_cartesian_2d(x, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .draw()?;
    for (k, s) in panel.series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        // Values outside a fixed range are drawn at its edge.
        let points = drawable(panel, s)
            .into_iter()
            .map(|(x, y)| (x, y.clamp(y_lo, y_hi)));
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
            .label(s.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        // Lower right: the estimates converge upwards onto true values near the top.
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    Ok(())
}

/// The three files [`write_paper_figures`] writes.
///
/// ```
/// use adaptid_mems::{PaperStudy, Scales};
/// let dir = tempfile::tempdir()?;
/// let result = PaperStudy { t_end: 0.5, ..PaperStudy::default() }.run()?;
/// let files = adaptid_plot::write_paper_figures(&result, &Scales::paper(), dir.path())?;
/// assert!(files.figure3.ends_with("figure3_errors.svg") && files.figure5.exists());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PaperFigures {
    /// `figure3_errors.svg`: the estimation errors ε₁ … ε₄.
    pub figure3: PathBuf,
    /// `figure4_omega.svg`: Ω̂ against Ω.
    pub figure4: PathBuf,
    /// `figure5_stiffness.svg`: ω̂_x², ω̂_y², ω̂_xy against their true values.
    pub figure5: PathBuf,
}

/// A number for a label: integers without decimals, small numbers as printed by `{}`.
fn num(v: f64) -> String {
    if v == v.round() && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

/// Writes the paper's Figures 3, 4 and 5 for `result` into `dir` (created if
/// needed), labelling time as nondimensional with its SI size from `scales`.
///
/// Figure 4 has two panels: the whole swing of Ω̂, and a band of ±50 % around Ω
/// (values outside the band drawn at its edge), where the paper's "about 49 %"
/// overshoot would be visible.
///
/// ```
/// use adaptid_mems::{PaperStudy, Scales};
/// let dir = tempfile::tempdir()?;
/// let result = PaperStudy { t_end: 0.5, ..PaperStudy::default() }.run()?;
/// // The folder is created if needed.
/// let out = dir.path().join("figures");
/// let files = adaptid_plot::write_paper_figures(&result, &Scales::paper(), &out)?;
/// assert!(std::fs::read_to_string(&files.figure3)?.contains("ε"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// [`PlotError::Io`] if `dir` cannot be created; otherwise as for [`Figure::write_svg`].
pub fn write_paper_figures(
    result: &StudyResult,
    scales: &Scales,
    dir: &Path,
) -> Result<PaperFigures, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let ms = scales.time_unit() * 1e3;
    let t_label = format!("t (nondimensional; 1 unit = 1/ω₀ = {} ms)", num(ms));
    let q0_um = scales.q0() * 1e6;
    let v0_mm_s = scales.q0() * scales.omega0() * 1e3;
    let w0 = scales.omega0();
    let samples = &result.samples;
    let line = |name: &str, f: &dyn Fn(&adaptid_mems::StudySample) -> f64| {
        Series::new(name, samples.iter().map(|s| (s.t, f(s))).collect())
    };

    let names = [
        (
            "Error (1): x-axis position",
            format!("ε₁ (units of q₀ = {} µm)", num(q0_um)),
        ),
        (
            "Error (2): x-axis velocity",
            format!("ε₂ (units of q₀ω₀ = {} mm/s)", num(v0_mm_s)),
        ),
        (
            "Error (3): y-axis position",
            format!("ε₃ (units of q₀ = {} µm)", num(q0_um)),
        ),
        (
            "Error (4): y-axis velocity",
            format!("ε₄ (units of q₀ω₀ = {} mm/s)", num(v0_mm_s)),
        ),
    ];
    let mut fig3 = Figure::new("Figure 3: the estimation errors ε = x − x̂");
    for (i, (title, y_label)) in names.into_iter().enumerate() {
        fig3 = fig3.panel(
            Panel::new(title, &t_label, y_label)
                .series(line(&format!("ε{}", i + 1), &|s| s.eps[i])),
        );
    }

    let omega_label = format!("Ω_z (units of ω₀ = {} rad/s)", num(w0));
    let omega = result.summary.omega_true;
    let omega_lines = || {
        [
            line("Ω̂_z (estimate)", &|s| s.omega_hat),
            line("Ω_z (true)", &|s| s.omega_true),
        ]
    };
    let [hat, truth] = omega_lines();
    let [hat_zoom, truth_zoom] = omega_lines();
    let fig4 = Figure::new("Figure 4: adaptation of the angular rate")
        .panel(
            Panel::new("Ω̂_z, whole run", &t_label, &omega_label)
                .series(hat)
                .series(truth),
        )
        .panel(
            Panel::new("Ω̂_z within ±50 % of Ω_z", &t_label, &omega_label)
                .series(hat_zoom)
                .series(truth_zoom)
                .y_range(0.5 * omega, 1.5 * omega),
        );

    let truth = result.a_true;
    let stiffness_label = format!("units of ω₀² = {} rad²/s²", num(w0 * w0));
    let fig5 = Figure::new("Figure 5: adaptation of ω_x², ω_y², ω_xy")
        .panel(
            Panel::new("ω̂_x²", &t_label, format!("ω_x² ({stiffness_label})"))
                .series(line("ω̂_x² (estimate)", &|s| s.wx2_hat))
                .series(line("ω_x² (true)", &|_| -truth[(1, 0)])),
        )
        .panel(
            Panel::new("ω̂_y²", &t_label, format!("ω_y² ({stiffness_label})"))
                .series(line("ω̂_y² (estimate)", &|s| s.wy2_hat))
                .series(line("ω_y² (true)", &|_| -truth[(3, 2)])),
        )
        .panel(
            Panel::new("ω̂_xy", &t_label, format!("ω_xy ({stiffness_label})"))
                .series(line("ω̂_xy (estimate)", &|s| s.wxy_hat))
                .series(line("ω_xy (true)", &|_| -truth[(1, 2)])),
        );

    let files = PaperFigures {
        figure3: dir.join("figure3_errors.svg"),
        figure4: dir.join("figure4_omega.svg"),
        figure5: dir.join("figure5_stiffness.svg"),
    };
    fig3.write_svg(&files.figure3)?;
    fig4.write_svg(&files.figure4)?;
    fig5.write_svg(&files.figure5)?;
    Ok(files)
}
