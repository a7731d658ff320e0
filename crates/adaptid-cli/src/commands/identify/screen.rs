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
//! itself and its two neighbours: r = x − median(x₋, x, x₊) is zero on a
//! stretch where the state moves one way, small at its turns, and a
//! single-sample spike's size at the spike. A sample whose r is more than
//! [`SPREAD_TIMES`] times the spread of the state's first samples (from its
//! 10 % to its 90 % quantile, which a few spikes do not move) and more than
//! k robust standard deviations of the r's, for k = max(the run's k,
//! [`GROSS_THRESHOLD`]), is a gross fault. A sampled sine's r at its turns
//! is at most its own spread; a sensor's quantisation steps, at rest, are
//! within the spread of its levels; a state whose first samples are all
//! one value has no spread, and is not screened.

use std::collections::HashMap;

use adaptid_core::outlier::{Outlier, GROSS_THRESHOLD, WINDOW};

use super::data::Sample;

/// The samples the screen reads: the first, the [`WINDOW`] after it, which
/// the run's own check cannot judge, and one more as the last one's
/// neighbour.
pub const SAMPLES: usize = WINDOW + 2;

/// A sample's r against the spread of the state's first samples: beyond
/// this many times it is a spike far larger than the signal.
pub const SPREAD_TIMES: f64 = 10.0;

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

/// The gross spikes among `samples`, the run's first, for the run's `k`.
pub fn screen(samples: &[Sample], k: f64) -> Early {
    let k = k.max(GROSS_THRESHOLD);
    let mut early = Early {
        k,
        ..Early::default()
    };
    if samples.len() < 3 {
        return early;
    }
    // The last sample read is only a neighbour.
    let judged = samples.len() - 1;
    for j in 0..samples[0].x.len() {
        let v: Vec<f64> = samples.iter().map(|s| s.x[j]).collect();
        let r: Vec<f64> = (0..judged).map(|i| residual(&v, i)).collect();
        let mut sorted = v.clone();
        sorted.sort_by(f64::total_cmp);
        let spread = quantile(&sorted, 0.9) - quantile(&sorted, 0.1);
        let threshold = (SPREAD_TIMES * spread).max(k * MAD_TO_SIGMA * mad(&r));
        if !(threshold.is_finite() && spread > 0.0) {
            continue;
        }
        for (i, &ri) in r.iter().enumerate() {
            let ratio = ri.abs() / threshold;
            if ratio > 1.0 {
                early
                    .flagged
                    .entry(samples[i].line)
                    .or_default()
                    .push(Outlier {
                        index: j,
                        value: ri,
                        scale: threshold,
                        ratio,
                        floored: false,
                    });
            }
        }
    }
    early
}

/// The q-quantile of ascending `sorted` (not empty), between its two
/// nearest values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let at = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (at - lo as f64)
}

/// r = vᵢ − median(vᵢ₋₁, vᵢ, vᵢ₊₁); at the ends the three values nearest.
fn residual(v: &[f64], i: usize) -> f64 {
    let c = i.clamp(1, v.len() - 2);
    let (a, b, d) = (v[c - 1], v[c], v[c + 1]);
    let median = a.max(b).min(a.min(b).max(d));
    v[i] - median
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
        for at in [0, 1, 9, 40, SAMPLES - 2] {
            let mut xs: Vec<f64> = (0..SAMPLES).map(|i| (i as f64 * 0.1).sin()).collect();
            xs[at] += 100.0;
            let early = screen(&samples(&xs), 1000.0);
            let lines: Vec<u64> = early.flagged.keys().copied().collect();
            assert_eq!(lines, [at as u64 + 2], "spike at {at}");
            let out = &early.flagged[&(at as u64 + 2)];
            assert_eq!(out.len(), 1);
            assert_eq!(out[0].index, 0);
            assert!((out[0].value - 100.0).abs() < 1.0, "{out:?}");
        }
    }

    #[test]
    fn two_spikes_are_both_found() {
        let mut xs: Vec<f64> = (0..SAMPLES).map(|i| (i as f64 * 0.1).sin()).collect();
        xs[5] -= 50.0;
        xs[30] += 1e4;
        let early = screen(&samples(&xs), 1000.0);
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
                screen(&samples(&xs), 1000.0).flagged.is_empty(),
                "ω·Δt = {w}"
            );
        }
        let step: Vec<f64> = (0..SAMPLES)
            .map(|i| if i < 30 { 0.0 } else { 1.0 })
            .collect();
        assert!(screen(&samples(&step), 1000.0).flagged.is_empty());
        let ramp: Vec<f64> = (0..SAMPLES)
            .map(|i| (i as f64 - 60.0).max(0.0) * 1e-3)
            .collect();
        assert!(screen(&samples(&ramp), 1000.0).flagged.is_empty());
        let noisy: Vec<f64> = (0..SAMPLES)
            .map(|i| 1.0 + 1e-12 * ((i * 7919) % 13) as f64)
            .collect();
        assert!(screen(&samples(&noisy), 1000.0).flagged.is_empty());
        // A quantised sensor at rest: one level, and a few samples a step
        // above it (5 % to 15 % of them), each a lone sample.
        for every in [7, 9, 13, 20] {
            let levels: Vec<f64> = (0..SAMPLES)
                .map(|i| if i % every == 3 { 1e-3 } else { 0.0 })
                .collect();
            assert!(
                screen(&samples(&levels), 1000.0).flagged.is_empty(),
                "every {every}"
            );
        }
    }
}
