//! The first samples of a run, screened for gross spikes before the run
//! takes them.
//!
//! The innovation check tests a sample's ε against the last [`WINDOW`]
//! samples' ε, so it starts only once that many are in, and the jump test
//! needs as many intervals to know a state's rates: a glitch among the first
//! samples (a sensor's start-up, a dropped bit) went in unchecked. On the
//! oscillator's log a spike of 10³ at its tenth row left θ̂ as it was (the
//! adaptation forgot it), but the least-squares fit and the Gram matrix,
//! which take every sample, were wrecked: the run warned that θ̂ disagreed
//! with the fit and that two parameters were not identified, both false,
//! and it named no outlier.
//!
//! An ε-based test cannot help there: x̂ follows a spike, θ̂ with it, and
//! the ε of every later sample of the window is then as far out. The screen
//! reads the data alone. Each state's value is compared with the median of
//! the five samples around it: r = x − median(x₋₂, …, x₊₂) is zero on a
//! stretch where the state moves one way, small at its turns, and the
//! spike's size at a spike of one or two samples. The state's scale is the larger
//! of its spread over the first samples (from its 10 % to its 90 % quantile,
//! which a few spikes do not move) and its largest change from one sample
//! to the next away from the [`SUSPECTS`] samples of largest |r| (so that a
//! state at rest that starts to move late in the window has the scale of
//! its motion). A sample whose r is more than [`SPREAD_TIMES`] times that
//! scale and more than k robust standard deviations of the r's, for
//! k = max(the run's k, [`GROSS_THRESHOLD`]), is a gross fault; the first
//! sample, and the last of a log that ends among them, whose median is of
//! values on one side, need [`END_TIMES`] times more. A sampled sine's r
//! at its turns is below its spread down to six samples a period; a state
//! held by a `hold` policy is left out where it was held; a state with no
//! spread and no motion away from the suspects (at rest but for a few
//! samples) has no scale, and is not screened. A run's k above
//! [`GROSS_THRESHOLD`] makes the first term coarser in proportion too. In a log of ten rows or
//! fewer one spike moves the 90 % quantile, and is missed; three spiked
//! samples in a row move the median. On the data alone
//! a state that leaves its rest for one sample and is back at the next (a
//! mode faster than the sampling, struck by a one-sample pulse) cannot be
//! told from a spike, and is one.

use std::collections::HashMap;

use adaptid_core::outlier::{Outlier, GROSS_THRESHOLD, WINDOW};

use super::data::Sample;

/// The samples the screen reads: the first, the [`WINDOW`] after it, which
/// the run's own check cannot judge, a few more for the samples the run may
/// drop among them (which delay the check's window), and one more as the
/// last one's neighbour.
pub const SAMPLES: usize = WINDOW + 10;

/// A sample's r against the state's scale: beyond this many times it is a
/// spike far larger than the signal.
pub const SPREAD_TIMES: f64 = 10.0;

/// How many times more an end sample's r must be: its median is of itself
/// and samples on one side, which a fast first interval also moves.
pub const END_TIMES: f64 = 10.0;

/// The samples of largest |r| whose changes to and from their neighbours
/// are kept out of the state's motion.
const SUSPECTS: usize = 8;

/// 1.4826·MAD is the standard deviation of Gaussian values.
const MAD_TO_SIGMA: f64 = 1.4826;

/// What the screen found: the samples that are faults, by line, each with
/// its states that are out (`value` is r, `scale` the threshold it
/// exceeded, `ratio` their quotient).
#[derive(Debug, Default)]
pub struct Early {
    pub flagged: HashMap<u64, Vec<Outlier>>,
    /// The threshold k of the screen.
    pub k: f64,
}

impl Early {
    /// The states out of the sample at `line`, once: a test of emptiness
    /// for every later sample of the run, not a hash.
    #[inline]
    pub fn take(&mut self, line: u64) -> Option<Vec<Outlier>> {
        if self.flagged.is_empty() {
            return None;
        }
        self.flagged.remove(&line)
    }
}

/// The gross spikes among `samples`, the run's first, for the run's `k`;
/// with `complete` (the log ends there, or the reading stops) every sample
/// is judged, else the last is only a neighbour.
pub fn screen(samples: &[Sample], k: f64, complete: bool) -> Early {
    let k = k.max(GROSS_THRESHOLD);
    let mut early = Early {
        k,
        ..Early::default()
    };
    let Some(first) = samples.first() else {
        return early;
    };
    for j in 0..first.x.len() {
        for (i, out) in screen_state(samples, j, k, complete) {
            early.flagged.entry(samples[i].line).or_default().push(out);
        }
    }
    early
}

/// State `j`'s faults among `samples`: (index, its outlier) for each.
fn screen_state(samples: &[Sample], j: usize, k: f64, complete: bool) -> Vec<(usize, Outlier)> {
    // The samples whose state j is the data's, not a held repeat.
    let kept: Vec<usize> = (0..samples.len())
        .filter(|&i| !samples[i].held.contains(&j))
        .collect();
    if kept.len() < 3 {
        return Vec::new();
    }
    let v: Vec<f64> = kept.iter().map(|&i| samples[i].x[j]).collect();
    let r: Vec<f64> = (0..v.len()).map(|i| residual(&v, i)).collect();
    let mut sorted = v.clone();
    sorted.sort_by(f64::total_cmp);
    let spread = quantile(&sorted, 0.9) - quantile(&sorted, 0.1);
    let scale = spread.max(motion(&v, &r));
    if !(scale.is_finite() && scale > 0.0) {
        return Vec::new();
    }
    // A coarser check (k above the gross threshold) is coarser here too,
    // in proportion: the way to quiet the screen on data it misreads.
    let coarser = k / GROSS_THRESHOLD;
    let threshold = (SPREAD_TIMES * coarser * scale).max(k * MAD_TO_SIGMA * mad(&r));
    let judged = if complete { v.len() } else { v.len() - 1 };
    r.iter()
        .enumerate()
        .take(judged)
        .filter_map(|(at, &ri)| {
            let end = at == 0 || at == v.len() - 1;
            let least = if end {
                END_TIMES * threshold
            } else {
                threshold
            };
            let ratio = ri.abs() / least;
            (ratio > 1.0).then_some((
                kept[at],
                Outlier {
                    index: j,
                    value: ri,
                    scale: least,
                    ratio,
                    floored: false,
                },
            ))
        })
        .collect()
}

/// The largest change of `v` from one value to the next, leaving out those
/// to and from the [`SUSPECTS`] values of largest |r|.
fn motion(v: &[f64], r: &[f64]) -> f64 {
    let mut order: Vec<usize> = (0..r.len()).collect();
    order.sort_by(|&a, &b| r[b].abs().total_cmp(&r[a].abs()));
    let suspect = |i: usize| order[..SUSPECTS.min(order.len())].contains(&i);
    v.windows(2)
        .enumerate()
        .filter(|&(i, _)| !(suspect(i) || suspect(i + 1)))
        .map(|(_, w)| (w[1] - w[0]).abs())
        .fold(0.0, f64::max)
}

/// The q-quantile of ascending `sorted` (not empty), between its two
/// nearest values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let at = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (at - lo as f64)
}

/// r = vᵢ − the median of the five values around it, vᵢ₋₂ … vᵢ₊₂ (at the
/// ends the five nearest; of three for fewer than five values): a median
/// that one or two spiked samples in a row do not move.
fn residual(v: &[f64], i: usize) -> f64 {
    let w = if v.len() >= 5 { 2 } else { 1 };
    let c = i.clamp(w, v.len() - 1 - w);
    let mut window = [0.0; 5];
    let window = &mut window[..2 * w + 1];
    window.copy_from_slice(&v[c - w..=c + w]);
    window.sort_by(f64::total_cmp);
    v[i] - window[w]
}

/// The median absolute deviation of `r` from its median (0 for none).
fn mad(r: &[f64]) -> f64 {
    let median = |v: &mut Vec<f64>| -> f64 {
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(f64::total_cmp);
        let h = v.len() / 2;
        if v.len() % 2 == 1 {
            v[h]
        } else {
            0.5 * (v[h - 1] + v[h])
        }
    };
    let mut v = r.to_vec();
    let m = median(&mut v);
    let mut d: Vec<f64> = r.iter().map(|x| (x - m).abs()).collect();
    median(&mut d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(xs: &[f64]) -> Vec<Sample> {
        xs.iter()
            .enumerate()
            .map(|(i, &x)| Sample {
                line: i as u64 + 2,
                t: i as f64 * 0.02,
                x: vec![x, (i as f64 * 0.1).cos()],
                u: vec![],
                held: vec![],
            })
            .collect()
    }

    #[test]
    fn a_spike_among_the_first_samples_is_found_and_its_neighbours_are_not() {
        // The first sample's median is of samples on one side: it must be
        // END_TIMES further out.
        for (at, size) in [(0, 1e3), (1, 1e2), (9, 1e2), (40, 1e2), (SAMPLES - 2, 1e2)] {
            let mut xs: Vec<f64> = (0..SAMPLES).map(|i| (i as f64 * 0.1).sin()).collect();
            xs[at] += size;
            let early = screen(&samples(&xs), 1000.0, false);
            let lines: Vec<u64> = early.flagged.keys().copied().collect();
            assert_eq!(lines, [at as u64 + 2], "spike at {at}");
            let out = &early.flagged[&(at as u64 + 2)];
            assert_eq!(out.len(), 1);
            assert_eq!(out[0].index, 0);
            assert!((out[0].value - size).abs() < 1.0, "{out:?}");
        }
    }

    #[test]
    fn a_burst_of_two_spiked_samples_is_found() {
        let mut xs: Vec<f64> = (0..SAMPLES).map(|i| (i as f64 * 0.1).sin()).collect();
        xs[20] += 100.0;
        xs[21] += 90.0;
        let mut lines: Vec<u64> = screen(&samples(&xs), 1000.0, false)
            .flagged
            .keys()
            .copied()
            .collect();
        lines.sort_unstable();
        assert_eq!(lines, [22, 23]);
    }

    /// A coarser check is a coarser screen: k = 10⁴ asks ten times more.
    #[test]
    fn a_coarser_k_makes_a_coarser_screen() {
        let mut xs: Vec<f64> = (0..SAMPLES).map(|i| (i as f64 * 0.1).sin()).collect();
        xs[20] += 100.0;
        assert_eq!(screen(&samples(&xs), 1000.0, false).flagged.len(), 1);
        assert_eq!(screen(&samples(&xs), 6.0, false).flagged.len(), 1);
        assert!(screen(&samples(&xs), 1e4, false).flagged.is_empty());
    }

    #[test]
    fn two_spikes_are_both_found() {
        let mut xs: Vec<f64> = (0..SAMPLES).map(|i| (i as f64 * 0.1).sin()).collect();
        xs[5] -= 50.0;
        xs[30] += 1e4;
        let early = screen(&samples(&xs), 1000.0, false);
        let mut lines: Vec<u64> = early.flagged.keys().copied().collect();
        lines.sort_unstable();
        assert_eq!(lines, [7, 32]);
    }

    #[test]
    fn smooth_and_coarsely_sampled_signals_have_no_faults() {
        // Down to six samples a period, a step, a state at rest that starts
        // to move at the last samples, and rounding-level noise.
        for w in [0.01, 0.3, 0.8, 1.0] {
            let xs: Vec<f64> = (0..SAMPLES).map(|i| 3.0 * (w * i as f64).sin()).collect();
            assert!(
                screen(&samples(&xs), 1000.0, false).flagged.is_empty(),
                "ω·Δt = {w}"
            );
        }
        let step: Vec<f64> = (0..SAMPLES)
            .map(|i| if i < 30 { 0.0 } else { 1.0 })
            .collect();
        assert!(screen(&samples(&step), 1000.0, false).flagged.is_empty());
        let ramp: Vec<f64> = (0..SAMPLES)
            .map(|i| (i as f64 - 60.0).max(0.0) * 1e-3)
            .collect();
        assert!(screen(&samples(&ramp), 1000.0, false).flagged.is_empty());
        let noisy: Vec<f64> = (0..SAMPLES)
            .map(|i| 1.0 + 1e-12 * ((i * 7919) % 13) as f64)
            .collect();
        assert!(screen(&samples(&noisy), 1000.0, false).flagged.is_empty());
        // A quantised sensor at rest: one level, and a few samples a step
        // above it (5 % to 15 % of them), each a lone sample.
        for every in [7, 9, 13, 20] {
            let levels: Vec<f64> = (0..SAMPLES)
                .map(|i| if i % every == 3 { 1e-3 } else { 0.0 })
                .collect();
            assert!(
                screen(&samples(&levels), 1000.0, false).flagged.is_empty(),
                "every {every}"
            );
        }
    }

    /// A quantised state at rest that starts to move late in the window
    /// (after an input step): its motion, not its spread at rest, is the
    /// scale.
    #[test]
    fn a_state_that_starts_to_move_late_is_not_taken_for_spikes() {
        let q = 1e-3;
        let xs: Vec<f64> = (0..SAMPLES)
            .map(|i| {
                let v = if i < 56 {
                    if i % 4 == 0 {
                        q
                    } else {
                        0.0
                    }
                } else {
                    let tau = (i - 56) as f64;
                    0.2 * (-0.1 * tau).exp() * tau.sin()
                };
                (v / q).round() * q
            })
            .collect();
        assert!(screen(&samples(&xs), 1000.0, false).flagged.is_empty());
    }

    /// A spike on a state at rest but for a few quantisation steps, a spike
    /// followed by a value a `hold` policy repeated (a plateau the median
    /// of three would not see), a spike at the first sample, and one at the
    /// last of a log that ends there.
    #[test]
    fn spikes_at_rest_before_a_held_value_and_at_the_ends_are_found() {
        let q = 1e-3;
        let mut xs: Vec<f64> = (0..SAMPLES)
            .map(|i| if i % 6 == 0 { q } else { 0.0 })
            .collect();
        xs[20] = 5.0;
        let early = screen(&samples(&xs), 1000.0, false);
        assert_eq!(early.flagged.keys().copied().collect::<Vec<_>>(), [22]);

        let mut xs: Vec<f64> = (0..SAMPLES).map(|i| (i as f64 * 0.1).sin()).collect();
        xs[30] = 100.0;
        xs[31] = 100.0;
        let mut s = samples(&xs);
        s[31].held.push(0);
        let early = screen(&s, 1000.0, false);
        assert_eq!(early.flagged.keys().copied().collect::<Vec<_>>(), [32]);

        let mut xs: Vec<f64> = (0..SAMPLES).map(|i| (i as f64 * 0.1).sin()).collect();
        xs[0] = 300.0;
        *xs.last_mut().unwrap() = -300.0;
        let at_end = |complete| {
            let mut lines: Vec<u64> = screen(&samples(&xs), 1000.0, complete)
                .flagged
                .keys()
                .copied()
                .collect();
            lines.sort_unstable();
            lines
        };
        assert_eq!(at_end(false), [2]);
        assert_eq!(at_end(true), [2, SAMPLES as u64 + 1]);
    }
}
