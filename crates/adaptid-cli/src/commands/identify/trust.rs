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
}
