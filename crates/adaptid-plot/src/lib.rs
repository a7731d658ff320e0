//! # adaptid-plot
//!
//! Generic SVG figures, drawn with `plotters` (SVG backend only: text is
//! written as SVG `<text>`, so no font library is needed). The crate knows
//! nothing of any plant: it draws lines and bars.
//!
//! - [`Figure`], [`Panel`], [`Series`]: line charts, one or more panels stacked
//!   top to bottom, each with its title, axis labels, lines, dashed horizontal
//!   reference lines ([`Panel::reference`]), a linear or logarithmic x axis,
//!   fixed or fitted ranges and a legend ([`Legend`]).
//! - [`Histogram`]: the bars of equal-width bins over the finite values of a
//!   sample, as an SVG string ([`Histogram::to_svg_string`]) or file.
//!
//! The MEMS gyroscope paper's Figures 3, 4 and 5 (`PaperFigures`,
//! `write_paper_figures`) used to live here; they moved next to the study, into
//! `adaptid_mems::figures` (default feature `plot` of `adaptid-mems`), so that
//! this crate does not depend on the gyroscope.
//!
//! ```
//! use adaptid_plot::{Figure, Histogram, Panel, Series};
//! let dir = tempfile::tempdir()?;
//! let line = Series::new("x̂", vec![(0.0, 0.0), (1.0, 0.8), (2.0, 1.0)]);
//! Figure::new("an estimate")
//!     .panel(Panel::new("x̂ against x", "t (s)", "x").series(line).reference(1.0))
//!     .write_svg(&dir.path().join("estimate.svg"))?;
//! let svg = Histogram::new("settle time", "t (s)", vec![1.0, 2.0, 2.5]).bins(3).to_svg_string()?;
//! assert!(svg.starts_with("<svg") && svg.contains("settle time"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

use std::path::{Path, PathBuf};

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
    /// A folder or file could not be created or written.
    #[error("cannot create {path}: {source}")]
    Io {
        /// The folder or file.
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
    /// A histogram was asked for zero bins.
    #[error("histogram {caption:?} needs at least one bin")]
    NoBins {
        /// The histogram's caption.
        caption: String,
    },
    /// A histogram has no finite value to count.
    #[error("histogram {caption:?} has no finite value")]
    EmptyHistogram {
        /// The histogram's caption.
        caption: String,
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
    /// A band around the line, (x, lower, upper), drawn as a shaded area in
    /// the line's colour (a confidence interval, say); empty for none. A
    /// point with a non-finite value breaks the area in two.
    pub band: Vec<(f64, f64, f64)>,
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
            band: Vec::new(),
        }
    }

    /// Shades the band between `lower` and `upper` of each (x, lower, upper)
    /// behind the line, in its colour at a fifth of its opacity. The band
    /// does not widen the fitted y range (an early, wide interval would
    /// flatten the line); its parts outside the range are drawn at the edge.
    ///
    /// ```
    /// use adaptid_plot::{Figure, Panel, Series};
    /// let dir = tempfile::tempdir()?;
    /// let path = dir.path().join("band.svg");
    /// let theta = Series::new("θ̂", vec![(0.0, 1.2), (1.0, 1.05), (2.0, 1.01)])
    ///     .band(vec![(1.0, 0.95, 1.15), (2.0, 0.98, 1.04)]);
    /// assert_eq!(theta.band.len(), 2);
    /// Figure::new("θ̂ ± half-width").panel(Panel::new("", "t", "θ̂").series(theta)).write_svg(&path)?;
    /// // The band is one shaded polygon.
    /// assert_eq!(std::fs::read_to_string(&path)?.matches("<polygon").count(), 1);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn band(mut self, band: Vec<(f64, f64, f64)>) -> Self {
        self.band = band;
        self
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
    /// A fixed x range; points outside it are cut off by the chart. `None`: fit the data.
    pub x_range: Option<(f64, f64)>,
    /// Values drawn as dashed horizontal lines across the chart (true values,
    /// say); a fitted y range includes them. Non-finite ones are left out.
    pub references: Vec<f64>,
    /// Where the legend goes, if anywhere.
    pub legend: Legend,
}

/// Where a panel's legend is drawn.
///
/// ```
/// use adaptid_plot::{Legend, Panel};
/// // The default: lower right, below estimates that converge upwards.
/// assert_eq!(Panel::new("a", "x", "y").legend, Legend::LowerRight);
/// assert_eq!(Panel::new("a", "x", "y").legend(Legend::Hidden).legend, Legend::Hidden);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Legend {
    /// In the lower right corner.
    #[default]
    LowerRight,
    /// In the upper right corner.
    UpperRight,
    /// No legend (many series would cover the chart).
    Hidden,
}

impl Panel {
    /// An empty panel with linear axes fitted to the data. An empty title
    /// draws no title line (for a one-panel figure whose caption says it all).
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
            x_range: None,
            references: Vec::new(),
            legend: Legend::default(),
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

    /// Fixes the x range to [lo, hi]. With a fixed y range too, a panel
    /// without data is drawn as empty axes instead of being an error.
    ///
    /// ```
    /// use adaptid_plot::{Figure, Panel};
    /// let dir = tempfile::tempdir()?;
    /// let empty = Panel::new("no data yet", "t", "y").x_range(0.0, 1.0).y_range(-1.0, 1.0);
    /// assert_eq!(empty.x_range, Some((0.0, 1.0)));
    /// Figure::new("empty axes").panel(empty).write_svg(&dir.path().join("empty.svg"))?;
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }

    /// Adds a dashed horizontal line at `y` (a true value, say).
    ///
    /// ```
    /// use adaptid_plot::{Figure, Panel, Series};
    /// let dir = tempfile::tempdir()?;
    /// let path = dir.path().join("reference.svg");
    /// let estimate = Series::new("θ̂", vec![(0.0, 0.0), (1.0, 0.9)]);
    /// let panel = Panel::new("θ̂ against θ", "t", "θ").series(estimate).reference(1.0);
    /// assert_eq!(panel.references, vec![1.0]);
    /// Figure::new("convergence").panel(panel).write_svg(&path)?;
    /// // The line, its legend mark, and the dashes of the reference.
    /// assert!(std::fs::read_to_string(&path)?.matches("<polyline").count() > 2);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn reference(mut self, y: f64) -> Self {
        self.references.push(y);
        self
    }

    /// Places the legend (or hides it).
    ///
    /// ```
    /// use adaptid_plot::{Legend, Panel};
    /// let p = Panel::new("θ̂", "t", "θ̂").legend(Legend::UpperRight);
    /// assert_eq!(p.legend, Legend::UpperRight);
    /// ```
    pub fn legend(mut self, legend: Legend) -> Self {
        self.legend = legend;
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

/// Line colours of the first series in order (then `plotters`' 99-colour palette).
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

    /// Sets the width and the height of each panel, in pixels.
    ///
    /// ```
    /// use adaptid_plot::Figure;
    /// let f = Figure::new("one big panel").size(900, 500);
    /// assert_eq!((f.width, f.panel_height), (900, 500));
    /// ```
    pub fn size(mut self, width: u32, panel_height: u32) -> Self {
        self.width = width;
        self.panel_height = panel_height;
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
                draw_panel(area, panel, (x.0..x.1).log_scale(), x, y)
            } else {
                draw_panel(area, panel, x.0..x.1, x, y)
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

/// The x range (fixed, or the data's), and the y range (fixed, or that of the
/// data and the references with 5 % padding); a flat signal gets a band of ±1
/// (or ±10 % of its value).
fn data_range(panel: &Panel) -> Option<Range2> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in &panel.series {
        for (x, y) in drawable(panel, s) {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
    }
    let x = match panel.x_range {
        Some(r) => r,
        None if x0 > x1 => return None,
        None if x0 == x1 && panel.log_x => (x0 / 2.0, x1 * 2.0),
        None if x0 == x1 => (x0 - 1.0, x1 + 1.0),
        None => (x0, x1),
    };
    for &r in panel.references.iter().filter(|r| r.is_finite()) {
        (y0, y1) = (y0.min(r), y1.max(r));
    }
    let y = match panel.y_range {
        Some(r) => r,
        None if y0 > y1 => return None,
        None if y0 == y1 => {
            let pad = if y0 == 0.0 { 1.0 } else { 0.1 * y0.abs() };
            (y0 - pad, y1 + pad)
        }
        None => {
            let pad = 0.05 * (y1 - y0);
            (y0 - pad, y1 + pad)
        }
    };
    Some((x, y))
}

/// The parts of a series' band that can be drawn: runs of two or more
/// consecutive points with finite values (and x > 0 on a log axis).
fn band_parts(panel: &Panel, s: &Series) -> Vec<Vec<(f64, f64, f64)>> {
    let mut parts = vec![Vec::new()];
    for &(x, l, u) in &s.band {
        let ok = x.is_finite() && l.is_finite() && u.is_finite() && (!panel.log_x || x > 0.0);
        match parts.last_mut() {
            Some(part) if ok => part.push((x, l, u)),
            _ => parts.push(Vec::new()),
        }
    }
    parts.retain(|p| p.len() >= 2);
    parts
}

/// The colour of the `k`-th series.
fn colour(k: usize) -> RGBAColor {
    match COLOURS.get(k) {
        Some(c) => c.to_rgba(),
        None => Palette99::pick(k).to_rgba(),
    }
}

fn draw_panel<X>(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    panel: &Panel,
    x: X,
    (x_lo, x_hi): (f64, f64),
    (y_lo, y_hi): (f64, f64),
) -> Result<(), Box<dyn std::error::Error>>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut builder = ChartBuilder::on(area);
    if !panel.title.is_empty() {
        builder.caption(&panel.title, ("sans-serif", 16));
    }
    let mut chart = builder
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
    let (lo, hi) = (y_lo.min(y_hi), y_lo.max(y_hi));
    for &r in panel
        .references
        .iter()
        .filter(|r| r.is_finite() && (lo..=hi).contains(*r))
    {
        chart.draw_series(DashedLineSeries::new(
            vec![(x_lo, r), (x_hi, r)],
            6,
            4,
            BLACK.mix(0.4).stroke_width(1),
        ))?;
    }
    // The bands first, behind every line.
    for (k, s) in panel.series.iter().enumerate() {
        let fill = colour(k).mix(0.2).filled();
        for part in band_parts(panel, s) {
            let outline: Vec<(f64, f64)> = part
                .iter()
                .map(|&(x, _, up)| (x, up.clamp(lo, hi)))
                .chain(
                    part.iter()
                        .rev()
                        .map(|&(x, down, _)| (x, down.clamp(lo, hi))),
                )
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(outline, fill)))?;
        }
    }
    for (k, s) in panel.series.iter().enumerate() {
        let colour = colour(k);
        // Values outside a fixed range are drawn at its edge.
        let points = drawable(panel, s)
            .into_iter()
            .map(|(x, y)| (x, y.clamp(lo, hi)));
        chart
            .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
            .label(s.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
    }
    let position = match panel.legend {
        Legend::Hidden => return Ok(()),
        Legend::LowerRight => SeriesLabelPosition::LowerRight,
        Legend::UpperRight => SeriesLabelPosition::UpperRight,
    };
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(position)
        .draw()?;
    Ok(())
}

/// A histogram: the finite values of a sample counted in equal-width bins
/// between the smallest and the largest of them, drawn as bars.
///
/// Non-finite values are left out (say so in the caption if it matters: the
/// caption is drawn as given). Default: 30 bins, y label `count`, 720 × 420 px.
///
/// ```
/// use adaptid_plot::Histogram;
/// let h = Histogram::new("settle time (40 runs)", "t (ms)", vec![1.0, 2.0, f64::NAN]).bins(4).y_label("runs");
/// let svg = h.to_svg_string()?;
/// assert!(svg.starts_with("<svg") && svg.contains("settle time (40 runs)") && svg.contains("runs"));
/// # Ok::<(), adaptid_plot::PlotError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// The caption above the chart.
    pub caption: String,
    /// The x-axis label (with units).
    pub x_label: String,
    /// The y-axis label: what is counted.
    pub y_label: String,
    /// The sample; non-finite values are left out.
    pub values: Vec<f64>,
    /// The number of bins, at least 1.
    pub bins: usize,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

/// The bins of a [`Histogram`]: `counts[k]` values lie in
/// `[lo + k·width, lo + (k+1)·width)`, the largest value in the last bin.
///
/// ```
/// use adaptid_plot::Histogram;
/// let bins = Histogram::new("h", "x", vec![0.0, 1.5, 3.0]).bins(3).counts()?;
/// assert_eq!((bins.lo, bins.width, bins.counts), (0.0, 1.0, vec![1, 1, 1]));
/// # Ok::<(), adaptid_plot::PlotError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Bins {
    /// The left edge of the first bin.
    pub lo: f64,
    /// The width of every bin.
    pub width: f64,
    /// The number of values in each bin.
    pub counts: Vec<u32>,
}

impl Histogram {
    /// A histogram of `values` with 30 bins, 720 × 420 px, y label `count`.
    ///
    /// ```
    /// use adaptid_plot::Histogram;
    /// let h = Histogram::new("Ω̂ error", "Ω̂ − Ω", vec![0.1, -0.2]);
    /// assert_eq!((h.bins, h.y_label.as_str(), h.width, h.height), (30, "count", 720, 420));
    /// ```
    pub fn new(caption: impl Into<String>, x_label: impl Into<String>, values: Vec<f64>) -> Self {
        Self {
            caption: caption.into(),
            x_label: x_label.into(),
            y_label: "count".into(),
            values,
            bins: 30,
            width: 720,
            height: 420,
        }
    }

    /// Sets the number of bins.
    ///
    /// ```
    /// use adaptid_plot::Histogram;
    /// assert_eq!(Histogram::new("h", "x", vec![1.0]).bins(8).bins, 8);
    /// ```
    pub fn bins(mut self, bins: usize) -> Self {
        self.bins = bins;
        self
    }

    /// Sets the y-axis label (what is counted: runs, trials, …).
    ///
    /// ```
    /// use adaptid_plot::Histogram;
    /// assert_eq!(Histogram::new("h", "x", vec![1.0]).y_label("runs").y_label, "runs");
    /// ```
    pub fn y_label(mut self, y_label: impl Into<String>) -> Self {
        self.y_label = y_label.into();
        self
    }

    /// Sets the size in pixels.
    ///
    /// ```
    /// use adaptid_plot::Histogram;
    /// let h = Histogram::new("h", "x", vec![1.0]).size(400, 300);
    /// assert_eq!((h.width, h.height), (400, 300));
    /// ```
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }

    /// Counts the finite values into the bins. If all are equal, one bin of
    /// width 1 (or of relative width 1e-3) is centred on them.
    ///
    /// ```
    /// use adaptid_plot::{Histogram, PlotError};
    /// let bins = Histogram::new("h", "x", vec![0.0, 1.5, 1.2, 2.1, 2.9, 3.0, f64::NAN]).bins(3).counts()?;
    /// assert_eq!(bins.counts, vec![1, 2, 3]);
    /// assert!(matches!(Histogram::new("h", "x", vec![f64::NAN]).counts(), Err(PlotError::EmptyHistogram { .. })));
    /// # Ok::<(), PlotError>(())
    /// ```
    ///
    /// # Errors
    /// [`PlotError::NoBins`] for zero bins, [`PlotError::EmptyHistogram`] if no
    /// value is finite.
    pub fn counts(&self) -> Result<Bins, PlotError> {
        if self.bins == 0 {
            return Err(PlotError::NoBins {
                caption: self.caption.clone(),
            });
        }
        let finite = || self.values.iter().copied().filter(|v| v.is_finite());
        let (mut lo, mut hi) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        if lo > hi {
            return Err(PlotError::EmptyHistogram {
                caption: self.caption.clone(),
            });
        }
        if hi <= lo {
            // All values equal: a bin of unit width (or of relative width 1e-3) around them.
            let half = if lo == 0.0 { 0.5 } else { 5e-4 * lo.abs() };
            lo -= half;
            hi += half;
        }
        let width = (hi - lo) / self.bins as f64;
        let mut counts = vec![0u32; self.bins];
        for v in finite() {
            // The largest value belongs to the last bin.
            let k = (((v - lo) / width) as usize).min(self.bins - 1);
            counts[k] += 1;
        }
        Ok(Bins { lo, width, counts })
    }

    /// Draws the histogram as an SVG document.
    ///
    /// ```
    /// use adaptid_plot::Histogram;
    /// let svg = Histogram::new("a sample", "x (m)", vec![1.0, 2.0, 2.0]).bins(2).to_svg_string()?;
    /// assert!(svg.starts_with("<svg") && svg.contains("x (m)"));
    /// # Ok::<(), adaptid_plot::PlotError>(())
    /// ```
    ///
    /// # Errors
    /// As for [`Histogram::counts`]; [`PlotError::Draw`] if drawing fails.
    pub fn to_svg_string(&self) -> Result<String, PlotError> {
        let Bins { lo, width, counts } = self.counts()?;
        let hi = lo + width * counts.len() as f64;
        let top = counts.iter().copied().max().unwrap_or(0) + 1;
        let mut svg = String::new();
        let draw = |e: &dyn std::fmt::Display| PlotError::Draw {
            path: PathBuf::new(),
            message: e.to_string(),
        };
        {
            let root =
                SVGBackend::with_string(&mut svg, (self.width, self.height)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| draw(&e))?;
            let mut chart = ChartBuilder::on(&root)
                .caption(&self.caption, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(lo..hi, 0u32..top)
                .map_err(|e| draw(&e))?;
            chart
                .configure_mesh()
                .x_desc(self.x_label.as_str())
                .y_desc(self.y_label.as_str())
                .disable_x_mesh()
                .draw()
                .map_err(|e| draw(&e))?;
            chart
                .draw_series(counts.iter().enumerate().map(|(k, &c)| {
                    let x0 = lo + k as f64 * width;
                    Rectangle::new([(x0, 0), (x0 + width, c)], BLUE.mix(0.6).filled())
                }))
                .map_err(|e| draw(&e))?;
            root.present().map_err(|e| draw(&e))?;
        }
        Ok(svg)
    }

    /// Writes the histogram as an SVG file.
    ///
    /// ```
    /// use adaptid_plot::Histogram;
    /// let dir = tempfile::tempdir()?;
    /// let path = dir.path().join("spread.svg");
    /// Histogram::new("spread", "x", vec![0.5, 1.0, 1.5]).bins(3).write_svg(&path)?;
    /// assert!(std::fs::read_to_string(&path)?.contains("spread"));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As for [`Histogram::to_svg_string`]; [`PlotError::Io`] if the file cannot be written.
    pub fn write_svg(&self, path: &Path) -> Result<(), PlotError> {
        let svg = self.to_svg_string().map_err(|e| match e {
            PlotError::Draw { message, .. } => PlotError::Draw {
                path: path.to_path_buf(),
                message,
            },
            e => e,
        })?;
        std::fs::write(path, svg).map_err(|source| PlotError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}
