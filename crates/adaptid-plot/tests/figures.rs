//! Line figures and histograms are written as well-formed SVG with their labels, lines and bars.

use adaptid_plot::{Figure, Histogram, Legend, Panel, PlotError, Series};

/// Parses an SVG file as XML and returns its text and the number of line elements.
fn read_svg(path: &std::path::Path) -> (String, usize) {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let lines = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline") || n.has_tag_name("path"))
        .count();
    let labels: String = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .collect::<Vec<_>>()
        .join("\n");
    (labels, lines)
}

#[test]
fn a_panel_without_finite_data_is_a_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.svg");
    let fig = Figure::new("nothing")
        .panel(Panel::new("all NaN", "x", "y").series(Series::new("s", vec![(0.0, f64::NAN)])));
    match fig.write_svg(&path) {
        Err(PlotError::NoData { panel, .. }) => assert_eq!(panel, "all NaN"),
        other => panic!("expected NoData, got {other:?}"),
    }
    // A log axis drops x ≤ 0: only x > 0 counts as data.
    let fig = Figure::new("log").panel(
        Panel::new("x ≤ 0", "x", "y")
            .log_x()
            .series(Series::new("s", vec![(0.0, 1.0), (-1.0, 2.0)])),
    );
    assert!(matches!(
        fig.write_svg(&path),
        Err(PlotError::NoData { .. })
    ));
}

#[test]
fn a_line_figure_has_its_titles_labels_series_and_references() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lines.svg");
    let estimate = Series::new("θ̂ a", vec![(0.0, 0.0), (1.0, 0.5), (2.0, 0.9)]);
    let other = Series::new("θ̂ b", vec![(0.0, 1.0), (2.0, f64::NAN), (3.0, 2.0)]);
    Figure::new("the caption")
        .size(900, 500)
        .panel(
            Panel::new("", "t", "θ̂")
                .series(estimate)
                .series(other)
                .reference(1.0)
                .reference(f64::NAN)
                .legend(Legend::UpperRight),
        )
        .write_svg(&path)
        .unwrap();
    let (text, lines) = read_svg(&path);
    for label in ["the caption", "t", "θ̂", "θ̂ a", "θ̂ b"] {
        assert!(text.contains(label), "lacks {label:?}: {text}");
    }
    // Two series, their two legend marks and the dashes of one reference line.
    assert!(lines >= 5, "{lines} lines");
    // An empty panel title draws no empty text element.
    let doc = std::fs::read_to_string(&path).unwrap();
    assert!(!doc.contains("></text>"), "an empty <text>");
}

#[test]
fn many_series_without_a_legend_and_fixed_ranges_without_data() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("many.svg");
    let mut panel = Panel::new("many", "t", "y").legend(Legend::Hidden);
    for k in 0..20 {
        panel = panel.series(Series::new(
            format!("s{k}"),
            vec![(0.0, k as f64), (1.0, 0.0)],
        ));
    }
    Figure::new("twenty").panel(panel).write_svg(&path).unwrap();
    let (text, _) = read_svg(&path);
    assert!(!text.contains("s19"), "a hidden legend has no entries");

    // Fixed x and y ranges: empty axes rather than an error.
    let empty = Panel::new("nothing", "t", "y")
        .series(Series::new("nan", vec![(0.0, f64::NAN)]))
        .x_range(0.0, 1.0)
        .y_range(-1.0, 1.0);
    Figure::new("empty").panel(empty).write_svg(&path).unwrap();
    read_svg(&path);
}

#[test]
fn a_histogram_is_svg_with_bars_in_proportion() {
    // 3 bins over [0, 3]: counts 1, 2, 3; the largest value falls in the last bin.
    let values = vec![0.0, 1.5, 1.2, 2.1, 2.9, 3.0, f64::NAN];
    let hist = Histogram::new("a sample", "x (m)", values)
        .bins(3)
        .y_label("runs");
    assert_eq!(hist.counts().unwrap().counts, vec![1, 2, 3]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hist.svg");
    hist.write_svg(&path).unwrap();
    let (text, _) = read_svg(&path);
    for label in ["a sample", "x (m)", "runs"] {
        assert!(text.contains(label), "lacks {label:?}");
    }
    let svg = std::fs::read_to_string(&path).unwrap();
    assert_eq!(svg, hist.to_svg_string().unwrap());
    let heights: Vec<f64> = svg
        .split("<rect")
        .filter(|r| r.contains("opacity=\"0.6\" fill=\"#0000FF\""))
        .map(|r| {
            let h = r.split("height=\"").nth(1).unwrap();
            h[..h.find('"').unwrap()].parse().unwrap()
        })
        .collect();
    assert_eq!(heights.len(), 3, "{svg}");
    assert!((heights[1] - 2.0 * heights[0]).abs() <= 2.0, "{heights:?}");
    assert!((heights[2] - 3.0 * heights[0]).abs() <= 3.0, "{heights:?}");
}

#[test]
fn bad_histograms_are_typed_errors() {
    assert!(matches!(
        Histogram::new("c", "x", vec![1.0]).bins(0).to_svg_string(),
        Err(PlotError::NoBins { .. })
    ));
    assert!(matches!(
        Histogram::new("c", "x", vec![f64::NAN, f64::INFINITY]).to_svg_string(),
        Err(PlotError::EmptyHistogram { .. })
    ));
    // All values equal is drawable.
    let bins = Histogram::new("c", "x", vec![2.0, 2.0])
        .bins(4)
        .counts()
        .unwrap();
    assert_eq!(bins.counts.iter().sum::<u32>(), 2);
    assert!(Histogram::new("c", "x", vec![0.0]).to_svg_string().is_ok());
    // A file in a missing folder.
    let dir = tempfile::tempdir().unwrap();
    let err = Histogram::new("c", "x", vec![1.0])
        .write_svg(&dir.path().join("missing/h.svg"))
        .unwrap_err();
    assert!(matches!(err, PlotError::Io { .. }), "{err}");
}

#[test]
fn a_band_is_a_shaded_polygon_per_finite_run_and_no_band_draws_none() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("band.svg");
    let line = vec![
        (0.0, 1.2),
        (1.0, 1.1),
        (2.0, 1.05),
        (3.0, 1.02),
        (4.0, 1.01),
    ];
    // A non-finite value splits the band in two; a lone point draws nothing.
    let band = vec![
        (0.0, 1.0, 1.4),
        (1.0, 1.0, 1.2),
        (2.0, f64::NAN, 1.1),
        (3.0, 0.99, 1.05),
        (4.0, 1.0, 1.02),
    ];
    let count = |path: &std::path::Path| {
        let text = std::fs::read_to_string(path).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        doc.descendants()
            .filter(|n| n.has_tag_name("polygon"))
            .count()
    };
    Figure::new("bands")
        .panel(Panel::new("", "t", "θ̂").series(Series::new("θ̂", line.clone()).band(band)))
        .write_svg(&path)
        .unwrap();
    assert_eq!(count(&path), 2);
    Figure::new("no band")
        .panel(Panel::new("", "t", "θ̂").series(Series::new("θ̂", line)))
        .write_svg(&path)
        .unwrap();
    assert_eq!(count(&path), 0);
}
