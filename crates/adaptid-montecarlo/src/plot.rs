//! Histogram plots as SVG documents.

use plotters::prelude::*;

use crate::MonteCarloError;

/// A histogram of `values` with `bins` equal-width bins between the smallest and
/// largest finite value, as an SVG document of 720 × 420 px.
///
/// Non-finite values (a run that never settled, say) are left out and counted
/// in the caption. Text is emitted as SVG `<text>` elements, so no font library
/// is needed to draw it.
///
/// # Errors
/// [`MonteCarloError::OutOfRange`] for `bins = 0`,
/// [`MonteCarloError::EmptySample`] if no value is finite,
/// [`MonteCarloError::Plot`] if drawing fails.
///
/// ```
/// use adaptid_montecarlo::histogram_svg;
/// let svg = histogram_svg(&[1.0, 2.0, 2.5, 3.0, f64::INFINITY], 4, "settle time", "t")?;
/// assert!(svg.starts_with("<svg") && svg.contains("settle time"));
/// assert!(svg.contains("1 not finite"));
/// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
/// ```
pub fn histogram_svg(
    values: &[f64],
    bins: usize,
    caption: &str,
    x_label: &str,
) -> Result<String, MonteCarloError> {
    if bins == 0 {
        return Err(MonteCarloError::OutOfRange {
            name: "bins",
            value: 0.0,
            expected: "at least 1",
        });
    }
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return Err(MonteCarloError::EmptySample { name: "histogram" });
    }
    let (mut lo, mut hi) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if hi <= lo {
        // All values equal: a bin of unit width (or of relative width 1e-3) around them.
        let half = if lo == 0.0 { 0.5 } else { 5e-4 * lo.abs() };
        lo -= half;
        hi += half;
    }
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in &finite {
        // The largest value belongs to the last bin.
        let k = (((v - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(0) + 1;
    let left_out = values.len() - finite.len();
    let title = if left_out > 0 {
        format!(
            "{caption} ({} runs, {left_out} not finite, not shown)",
            values.len()
        )
    } else {
        format!("{caption} ({} runs)", values.len())
    };

    let mut svg = String::new();
    {
        let plot_error = |e: &dyn std::fmt::Display| MonteCarloError::Plot(e.to_string());
        let root = SVGBackend::with_string(&mut svg, (720, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(lo..hi, 0u32..top)
            .map_err(|e| plot_error(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("runs")
            .disable_x_mesh()
            .draw()
            .map_err(|e| plot_error(&e))?;
        chart
            .draw_series(counts.iter().enumerate().map(|(k, &c)| {
                let x0 = lo + k as f64 * width;
                Rectangle::new([(x0, 0), (x0 + width, c)], BLUE.mix(0.6).filled())
            }))
            .map_err(|e| plot_error(&e))?;
        root.present().map_err(|e| plot_error(&e))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bars_count_the_finite_values() {
        // 3 bins over [0, 3]: counts 1, 2, 3; the largest value falls in the last bin.
        let values = [0.0, 1.5, 1.2, 2.1, 2.9, 3.0, f64::NAN];
        let svg = histogram_svg(&values, 3, "test", "x").unwrap();
        assert!(svg.contains("1 not finite"));
        // Bars are the rectangles in the bar colour (blue at 0.6 opacity).
        let heights: Vec<f64> = svg
            .split("<rect")
            .filter(|r| r.contains("opacity=\"0.6\" fill=\"#0000FF\""))
            .map(|r| {
                let h = r.split("height=\"").nth(1).unwrap();
                h[..h.find('"').unwrap()].parse().unwrap()
            })
            .collect();
        assert_eq!(heights.len(), 3, "{svg}");
        // Heights in proportion 1 : 2 : 3, to the pixel rounding of the backend.
        assert!((heights[1] - 2.0 * heights[0]).abs() <= 2.0, "{heights:?}");
        assert!((heights[2] - 3.0 * heights[0]).abs() <= 3.0, "{heights:?}");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(matches!(
            histogram_svg(&[1.0], 0, "c", "x"),
            Err(MonteCarloError::OutOfRange { name: "bins", .. })
        ));
        assert!(matches!(
            histogram_svg(&[f64::NAN], 4, "c", "x"),
            Err(MonteCarloError::EmptySample { .. })
        ));
        // All values equal is drawable.
        assert!(histogram_svg(&[2.0, 2.0], 4, "c", "x").is_ok());
    }
}
