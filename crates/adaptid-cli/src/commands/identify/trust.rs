//! What the row and sample policies did to a run, against what the estimate
//! can stand: a run that left much of the log unused or held, crossed one
//! interval that is a large part of the run (a recorder pause, or a time
//! that jumped forward), or flagged samples in a row as outliers (a burst,
//! or a glitch before them that the identifier followed) ends with a
//! warning in its summary, whatever its exit code.

/// Rows left unused or with held values above this share of the rows read
/// are warned of.
pub const UNUSED_SHARE: f64 = 0.05;
/// One interval crossed above this share of the time the identifier was
/// advanced across, and ten times the mean interval, is warned of.
pub const INTERVAL_SHARE: f64 = 0.05;
/// This many samples in a row flagged as outliers are warned of.
pub const OUTLIER_RUN: usize = 3;
/// A mean sample interval Δt with ω·Δt above this, ω = |Im λ| the
/// frequency of the estimated Â's fastest oscillatory mode, is warned of:
/// fewer than about 12 samples per period. Between samples the identifier
/// sees x and u interpolated linearly (or held), and that error biases θ̂ as
/// (ωΔt)² (as ωΔt under a hold). On a damped oscillator (ωₙ = 2, ζ = 0.1)
/// with RK4 and linear interpolation the worst entry of Â was off by 0.1 %
/// of ‖A‖ at ωΔt = 0.2, 1.2 % at 0.8, and past 1.5 its damping came out
/// with the wrong sign, with no other warning. A fast real mode is not
/// judged: driven by a slow input its signals are smooth, and a stiff
/// plant's Â came out within 10⁻⁴ at |λ|·Δt = 5.
pub const SAMPLING_LIMIT: f64 = 0.5;

/// The longest interval crossed and the longest run of flagged samples.
#[derive(Debug, Default)]
pub struct Trust {
    /// The longest interval crossed, and the line of the sample ending it.
    longest: Option<(f64, u64)>,
    /// The time of every interval crossed (gaps skipped or reset are not).
    crossed: f64,
    /// Samples flagged in a row so far, and the line of the sample before them.
    run: Option<(usize, u64)>,
    /// The longest such run.
    longest_run: Option<(usize, u64)>,
    /// Outliers whose component was held (`outliers.policy = "hold"`): used,
    /// with a value made up, and not among the data policies' held rows.
    held_outliers: usize,
}

impl Trust {
    /// An interval of `dt` crossed to the sample at `line`.
    pub fn crossed(&mut self, dt: f64, line: u64) {
        self.crossed += dt;
        if self.longest.is_none_or(|(d, _)| dt > d) {
            self.longest = Some((dt, line));
        }
    }

    /// A sample flagged as an outlier (skipped or held) after the sample
    /// used last, at `before`.
    pub fn flagged(&mut self, before: u64) {
        let run = match self.run {
            Some((k, at)) => (k + 1, at),
            None => (1, before),
        };
        self.run = Some(run);
        if self.longest_run.is_none_or(|(k, _)| run.0 > k) {
            self.longest_run = Some(run);
        }
    }

    /// A flagged sample used with its outlying component held.
    pub fn held(&mut self, before: u64) {
        self.flagged(before);
        self.held_outliers += 1;
    }

    /// A sample that passed the innovation check.
    pub fn passed(&mut self) {
        self.run = None;
    }

    /// The mean interval crossed over `intervals` intervals (`None` before any).
    pub fn mean_interval(&self, intervals: usize) -> Option<f64> {
        (intervals > 0 && self.crossed > 0.0).then(|| self.crossed / intervals as f64)
    }

    /// The warnings of a run that read `rows_read` rows, used
    /// `samples_used` samples (of which `held` with values held) and crossed
    /// `intervals` intervals.
    pub fn warnings(
        &self,
        rows_read: usize,
        samples_used: usize,
        held: usize,
        intervals: usize,
    ) -> Vec<String> {
        let mut out = Vec::new();
        let unused = rows_read.saturating_sub(samples_used);
        let held = held + self.held_outliers;
        let off = unused + held;
        if off >= 2 && off as f64 > UNUSED_SHARE * rows_read as f64 {
            out.push(format!(
                "{off} of {rows_read} rows ({:.0} %) were not used ({unused}) or had values held ({held}) (see skipped, held, outliers and saturated in summary.json): the estimate rests on the rest, and a time that jumped forward makes every row after it look out of order",
                100.0 * off as f64 / rows_read as f64
            ));
        }
        if let Some((dt, line)) = self.longest {
            let (span, mean) = (self.crossed, self.crossed / intervals.max(1) as f64);
            if span > 0.0 && dt > INTERVAL_SHARE * span && dt > 10.0 * mean {
                out.push(format!(
                    "the interval of {dt:.4e} before line {line} is {:.0} % of the {span:.4e} the identifier was advanced across: it saw no measurement there, and under gap = \"hold\" it takes the held sample for an equilibrium; check the time there, or set max_gap with gap = \"skip\" or \"reset\"",
                    100.0 * dt / span
                ));
            }
        }
        if let Some((k, before)) = self.longest_run.filter(|&(k, _)| k >= OUTLIER_RUN) {
            out.push(format!(
                "{k} samples in a row after line {before} were flagged as outliers: a burst, or the sample at line {before} was the outlier and the identifier followed it; check those rows"
            ));
        }
        out
    }
}

/// The warning of a log sampled coarsely against the estimate's own
/// dynamics: the oscillatory eigenvalue λ of `a_hat` of largest |Im λ|, at a
/// mean sample interval `dt`, beyond [`SAMPLING_LIMIT`] in |Im λ|·Δt.
/// `None` for a finer sampling, for an Â without oscillatory modes, and for
/// an Â that is not finite or whose eigenvalues do not converge (other
/// checks speak for such a run).
pub fn sampling_warning(a_hat: &nalgebra::DMatrix<f64>, dt: f64, held: bool) -> Option<String> {
    if a_hat.is_empty() || !a_hat.iter().all(|v| v.is_finite()) || dt.is_nan() || dt <= 0.0 {
        return None;
    }
    let schur = nalgebra::linalg::Schur::try_new(a_hat.clone(), f64::EPSILON, 100_000)?;
    let lambda = schur
        .complex_eigenvalues()
        .iter()
        .copied()
        .filter(|l| l.im != 0.0)
        .max_by(|a, b| a.im.abs().total_cmp(&b.im.abs()))?;
    let ratio = lambda.im.abs() * dt;
    (ratio > SAMPLING_LIMIT).then(|| {
        let (between, order) = if held {
            ("held from one sample to the next", "ω·Δt")
        } else {
            ("interpolated linearly", "(ω·Δt)²")
        };
        format!(
            "the data are sampled coarsely for the dynamics the estimate finds: its fastest oscillatory mode, λ = {} ± {}i, has ω·Δt = {ratio:.2} at the mean sample interval Δt = {} (above {SAMPLING_LIMIT}: fewer than about {:.0} samples per period); between samples the identifier sees x and u {between}, a bias in θ̂ that grows as {order}, and a mode faster than the sampling is not resolved at all: sample faster (ω·Δt ≤ {SAMPLING_LIMIT}) or treat Â's fast entries with doubt",
            short(lambda.re),
            short(lambda.im.abs()),
            short(dt),
            std::f64::consts::TAU / ratio
        )
    })
}

/// Four significant digits, in exponent form only far from unit scale.
fn short(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clean_run_has_no_warning() {
        let mut t = Trust::default();
        for k in 0..1000 {
            t.crossed(0.01, k + 2);
            t.passed();
        }
        assert!(t.warnings(1001, 1001, 0, 1000).is_empty());
        // A few skipped rows and two outliers apart are no cause either.
        t.flagged(10);
        t.passed();
        t.flagged(20);
        t.passed();
        assert!(t.warnings(1001, 990, 3, 990).is_empty());
    }

    #[test]
    fn each_cause_is_warned_of_with_its_line() {
        // 999 intervals of 0.02 and one of 180 at line 1001.
        let mut t = Trust::default();
        for k in 0..1000 {
            t.crossed(if k == 998 { 180.0 } else { 0.02 }, k + 3);
        }
        for _ in 0..OUTLIER_RUN {
            t.flagged(5990);
        }
        t.passed();
        let w = t.warnings(6001, 1000, 0, 1000);
        assert_eq!(w.len(), 3, "{w:?}");
        assert!(w[0].starts_with("5001 of 6001 rows (83 %)"), "{}", w[0]);
        assert!(w[1].contains("before line 1001 is 90 %"), "{}", w[1]);
        assert!(
            w[2].starts_with("3 samples in a row after line 5990"),
            "{}",
            w[2]
        );
        // One fewer in a row is not a run.
        let mut t = Trust::default();
        for _ in 0..OUTLIER_RUN - 1 {
            t.flagged(7);
        }
        assert!(t.warnings(100, 100, 0, 99).is_empty());
        // Held values count: 400 held of 1000 rows, every row used.
        let w = Trust::default().warnings(1000, 1000, 400, 999);
        assert!(w[0].starts_with("400 of 1000 rows (40 %)"), "{w:?}");
        // Outliers held count with them.
        let mut t = Trust::default();
        for k in 0..60 {
            t.held(2 * k);
            t.passed();
        }
        let w = t.warnings(1000, 1000, 0, 999);
        assert!(w[0].starts_with("60 of 1000 rows (6 %)"), "{w:?}");
    }

    #[test]
    fn coarse_sampling_is_judged_by_the_fastest_oscillation_of_the_estimate() {
        // ωₙ = 2, ζ = 0.1: λ = −0.2 ± 1.99i.
        let a = nalgebra::DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.4]);
        assert!(sampling_warning(&a, 0.2, false).is_none(), "ωΔt = 0.4");
        let w = sampling_warning(&a, 0.3, false).expect("ωΔt = 0.6");
        assert!(w.contains("ω·Δt = 0.60"), "{w}");
        assert!(
            w.contains("interpolated linearly") && w.contains("(ω·Δt)²"),
            "{w}"
        );
        let held = sampling_warning(&a, 0.3, true).unwrap();
        assert!(
            held.contains("held") && held.contains("grows as ω·Δt,"),
            "{held}"
        );
        // A fast real mode is not judged: a stiff plant under a slow input
        // has smooth signals (λ = −100 at Δt = 0.05, |λ|Δt = 5).
        let stiff = nalgebra::DMatrix::from_row_slice(2, 2, &[-1.0, 1.0, 0.0, -100.0]);
        assert!(sampling_warning(&stiff, 0.05, false).is_none());
        // Nothing to judge: no interval, an Â that is not finite.
        assert!(sampling_warning(&a, 0.0, false).is_none());
        let nan = nalgebra::DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        assert!(sampling_warning(&nan, 1.0, false).is_none());
    }
}
