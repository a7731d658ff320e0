//! The end-of-run checks of the prediction error ε = x − x̂ against the data.
//!
//! Two failures pass every other check of a run:
//!
//! - **A numerically unstable run.** Euler and Heun are unstable on the
//!   oscillatory modes that a high gain gives the joint (ε, θ̃) dynamics, and
//!   the step guard (theory §7) bounds the step by a radius, not by the shape
//!   of those methods' stability regions. Such a run can end finite, with θ̂
//!   of order 10⁵ where the plant's entries are of order 10. Its ε then far
//!   exceeds anything measured: the series-parallel ε obeys ε̇ = A_m ε + Φθ̃,
//!   so |ε| stays of order |x|·|θ̃|/|A_m| while the method is stable.
//! - **An estimate that has not converged** (a gain too small for the
//!   record, or a dead zone wider than the error): θ̂ hardly moves, so the
//!   drift test passes, and the Gram matrix does not depend on θ̂. Its ε stays
//!   far above the measurement noise, which a converged identifier's ε
//!   comes down to (x̂ is a filtered copy of x, so ε keeps x's noise).
//!
//! The noise is estimated from the data: for a signal sampled fast against
//! its bandwidth the second difference xₖ₊₁ − 2xₖ + xₖ₋₁ is the noise's, of
//! variance 6σ², and so are the third and fourth, of variance 20σ² and 70σ²
//! (the central binomial coefficients). A smooth signal adds its curvature,
//! a sinusoid sampled at ωΔt a share (2 sin(ωΔt/2))ᵏ of its amplitude to the
//! k-th difference, so the estimate is the smallest of the three: at ten
//! samples per period the fourth difference's is ten times below the
//! second's, which alone took a converged-looking ε for noise and hid a θ̂
//! that never left θ̂(0). Sampled more coarsely still the estimate grows,
//! so the check then warns less, never more.

use serde::Serialize;

use crate::identifiability::DRIFT_WINDOW;

/// max |ε| beyond this many times max |x| (over all states and the whole
/// run) marks the run as numerically unstable. While the method is stable
/// |ε| ≲ |x|·|θ̃|/|A_m|, so a stable run reaches it only with |θ̃| a thousand
/// times A_m's rate; the unstable runs met reach 10³ to 10⁴.
pub const UNSTABLE_FACTOR: f64 = 1e3;

/// A state's RMS ε over the end window beyond this many times its noise
/// estimate counts as not converged (a converged run's ratio is about 1).
pub const NOISE_FACTOR: f64 = 10.0;

/// …and beyond this many times the estimate from the second differences
/// alone: on smooth data that one is the sampling's curvature, which sets
/// the error a linear interpolation between samples leaves in a converged
/// ε (about 0.2 of it on the oscillator at 10 to 60 samples per period),
/// while the smaller estimate of the higher differences no longer does.
pub const CURVATURE_FACTOR: f64 = 1.0;

/// The same factor under held (zero-order-hold) updates, whose ε keeps an
/// error of order Δt where the curvature estimate is of order Δt²: the rule
/// before the higher differences, which stayed silent on the noise-free
/// oscillator held at 20 and 10 samples a period (Â within 0.6 % of ‖A‖).
pub const HELD_CURVATURE_FACTOR: f64 = 10.0;

/// …and beyond this share of the RMS of the largest state over the window,
/// so that noise-free data, whose noise estimate is only the sampling's
/// curvature, warn only for an error a user would see.
pub const RELATIVE_FLOOR: f64 = 1e-3;

/// A state's RMS ε over the end window below this share of its noise
/// estimate marks an x̂ that follows the measurements, noise included: the
/// gain is so large that θ̂ adapts to the noise itself. A converged run's
/// ratio is about 1. Only states whose second differences look like noise
/// ([`NOISE_LIKE`]) count: on a noise-free record the estimate is the
/// sampling's curvature, which a converged ε may fall far below.
pub const NOISE_FOLLOWED: f64 = 1e-3;

/// Second differences whose lag-one correlation is below this look like
/// noise: white noise gives −2/3, a smooth signal's curvature about +1.
pub const NOISE_LIKE: f64 = -1.0 / 3.0;

/// Samples per block of the sums; the end window is a whole number of blocks.
const BLOCK: usize = 64;

/// The sums over one block of samples.
#[derive(Debug, Clone)]
struct Block {
    /// Time of the block's first sample.
    t0: f64,
    /// Σ εᵢ² per state.
    eps2: Vec<f64>,
    /// Σ xᵢ² per state.
    x2: Vec<f64>,
    /// Σ (Δ²xᵢ)² per state.
    d2: Vec<f64>,
    /// Σ Δ²xᵢ,ₖ·Δ²xᵢ,ₖ₋₁ per state: white noise makes the second differences'
    /// lag-one correlation −2/3, a smooth signal's curvature about +1.
    d_lag: Vec<f64>,
    /// Samples in the block.
    samples: usize,
    /// Σ (Δ³xᵢ)² per state.
    d3: Vec<f64>,
    /// Σ (Δ⁴xᵢ)² per state.
    d4: Vec<f64>,
    /// Second differences in the block.
    differences: usize,
    /// Pairs of successive second differences in the block (and third
    /// differences: one a pair).
    lagged: usize,
    /// Fourth differences in the block.
    fourth: usize,
}

impl Block {
    fn new(n: usize, t0: f64) -> Self {
        Self {
            t0,
            eps2: vec![0.0; n],
            x2: vec![0.0; n],
            d2: vec![0.0; n],
            d_lag: vec![0.0; n],
            d3: vec![0.0; n],
            d4: vec![0.0; n],
            samples: 0,
            differences: 0,
            lagged: 0,
            fourth: 0,
        }
    }

    /// State i's noise σ: the smallest of the k-th differences' estimates,
    /// k = 2, 3, 4, of those there are (each is σ for white noise, and a
    /// smooth signal's curvature shrinks with k: the module's notes);
    /// `None` without a second difference.
    fn noise(&self, i: usize) -> Option<f64> {
        let mean = |sum: f64, count: usize| (sum / count.max(1) as f64).sqrt();
        if self.differences == 0 {
            return None;
        }
        let mut sigma = self.curvature(i);
        if self.lagged > 0 {
            sigma = sigma.min(mean(self.d3[i], self.lagged) / 20f64.sqrt());
        }
        if self.fourth > 0 {
            sigma = sigma.min(mean(self.d4[i], self.fourth) / 70f64.sqrt());
        }
        Some(sigma)
    }

    /// State i's σ read off its second differences alone.
    fn curvature(&self, i: usize) -> f64 {
        (self.d2[i] / self.differences.max(1) as f64).sqrt() / 6f64.sqrt()
    }

    /// Whether state i's second differences are the noise's (their lag-one
    /// correlation near −2/3, below [`NOISE_LIKE`]), not a smooth signal's
    /// curvature (near +1).
    fn noise_like(&self, i: usize) -> bool {
        self.lagged > 0
            && self.d2[i] > 0.0
            && (self.d_lag[i] / self.lagged as f64)
                < NOISE_LIKE * self.d2[i] / self.differences.max(1) as f64
    }

    fn add(&mut self, other: &Block) {
        for (a, b) in self.eps2.iter_mut().zip(&other.eps2) {
            *a += b;
        }
        for (a, b) in self.x2.iter_mut().zip(&other.x2) {
            *a += b;
        }
        for (a, b) in self.d2.iter_mut().zip(&other.d2) {
            *a += b;
        }
        for (a, b) in self.d_lag.iter_mut().zip(&other.d_lag) {
            *a += b;
        }
        for (a, b) in self.d3.iter_mut().zip(&other.d3) {
            *a += b;
        }
        for (a, b) in self.d4.iter_mut().zip(&other.d4) {
            *a += b;
        }
        self.samples += other.samples;
        self.differences += other.differences;
        self.lagged += other.lagged;
        self.fourth += other.fourth;
    }
}

/// ε and x along a run, summed in blocks, for [`PredictionReport`].
#[derive(Debug, Clone)]
pub struct PredictionTrack {
    n: usize,
    blocks: Vec<Block>,
    current: Option<Block>,
    /// x at the two samples before, for the second differences.
    before: Vec<f64>,
    last: Vec<f64>,
    /// The last second difference, for their lag-one products.
    last_d: Vec<f64>,
    /// The last third difference.
    last_d3: Vec<f64>,
    /// Samples since the start or the last restart (up to 4).
    run_in: usize,
    max_abs_x: f64,
    max_abs_eps: f64,
    max_abs_eps_at: f64,
    t_first: Option<f64>,
    t_last: f64,
    /// Whether the updates hold x and u over each interval: the curvature
    /// factor is then [`HELD_CURVATURE_FACTOR`], and the advice names the update.
    held: bool,
}

impl PredictionTrack {
    /// A track of `n` states.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            blocks: Vec::new(),
            current: None,
            before: vec![0.0; n],
            last: vec![0.0; n],
            last_d: vec![0.0; n],
            last_d3: vec![0.0; n],
            run_in: 0,
            max_abs_x: 0.0,
            max_abs_eps: 0.0,
            max_abs_eps_at: 0.0,
            t_first: None,
            t_last: 0.0,
            held: false,
        }
    }

    /// The track of a run whose updates hold x and u over each interval.
    pub fn for_held_updates(mut self) -> Self {
        self.held = true;
        self
    }

    /// Adds the sample at `t`: the measured `x` and the identifier's `x_hat`
    /// there (after it was advanced to `t`).
    pub fn push(&mut self, t: f64, x: &[f64], x_hat: &[f64]) {
        self.t_first.get_or_insert(t);
        self.t_last = t;
        let n = self.n;
        let block = match &mut self.current {
            Some(b) if b.samples < BLOCK => b,
            slot => {
                if let Some(full) = slot.take() {
                    self.blocks.push(full);
                }
                slot.insert(Block::new(n, t))
            }
        };
        block.samples += 1;
        let difference = self.run_in >= 2;
        let lagged = self.run_in >= 3;
        let fourth = self.run_in >= 4;
        if difference {
            block.differences += 1;
        }
        if lagged {
            block.lagged += 1;
        }
        if fourth {
            block.fourth += 1;
        }
        // Every slice cut to n first, so that the loop indexes without checks.
        let (x, x_hat) = (&x[..n], &x_hat[..n]);
        let (eps2, x2, d2) = (&mut block.eps2[..n], &mut block.x2[..n], &mut block.d2[..n]);
        let d_lag = &mut block.d_lag[..n];
        let (d3, d4) = (&mut block.d3[..n], &mut block.d4[..n]);
        let (last, before) = (&mut self.last[..n], &mut self.before[..n]);
        let (last_d, last_d3) = (&mut self.last_d[..n], &mut self.last_d3[..n]);
        for i in 0..n {
            let (xi, e) = (x[i], x[i] - x_hat[i]);
            eps2[i] += e * e;
            x2[i] += xi * xi;
            if difference {
                let d = xi - 2.0 * last[i] + before[i];
                d2[i] += d * d;
                if lagged {
                    d_lag[i] += d * last_d[i];
                    let third = d - last_d[i];
                    d3[i] += third * third;
                    if fourth {
                        let f = third - last_d3[i];
                        d4[i] += f * f;
                    }
                    last_d3[i] = third;
                }
                last_d[i] = d;
            }
            self.max_abs_x = self.max_abs_x.max(xi.abs());
            if e.abs() > self.max_abs_eps {
                self.max_abs_eps = e.abs();
                self.max_abs_eps_at = t;
            }
            before[i] = last[i];
            last[i] = xi;
        }
        self.run_in = (self.run_in + 1).min(4);
    }

    /// The identifier restarted after a gap: a jump across it is not noise,
    /// so the second differences start again.
    pub fn restart(&mut self) {
        self.run_in = 0;
    }

    /// The states that carry nothing above their measurement noise anywhere
    /// in the run. Over the blocks of [`NOISE_ONLY_BLOCK`] or more second
    /// differences, pooled, the mean square of xᵢ is at most [`NOISE_ONLY`]
    /// times the noise variance and the second differences look like noise
    /// ([`NOISE_LIKE`]); and no one block has a mean square beyond
    /// [`NOISE_ONLY_BLOCK_FACTOR`] times its own noise variance, so that a
    /// short excited stretch of a long quiet record (a step response, a test
    /// after a lead-in) counts as signal. The noise is read off the second
    /// differences, unbiased for white noise (the smallest of the three
    /// estimates runs low, and a test every block must pass would miss more
    /// the longer the record). A state exactly zero has no noise to judge
    /// by and is not listed (the Gram matrix's null direction speaks for it).
    pub fn noise_only(&self) -> Vec<NoiseOnly> {
        let blocks: Vec<&Block> = self
            .blocks
            .iter()
            .chain(self.current.as_ref())
            .filter(|b| b.differences >= NOISE_ONLY_BLOCK)
            .collect();
        let Some((first, rest)) = blocks.split_first() else {
            return Vec::new();
        };
        let mut pooled = (*first).clone();
        for b in rest {
            pooled.add(b);
        }
        let mean_square = |b: &Block, i: usize| b.x2[i] / b.samples.max(1) as f64;
        (0..self.n)
            .filter(|&i| {
                let sigma = pooled.curvature(i);
                pooled.noise_like(i)
                    && mean_square(&pooled, i) <= NOISE_ONLY * sigma * sigma
                    && blocks.iter().all(|b| {
                        let s = b.curvature(i);
                        mean_square(b, i) <= NOISE_ONLY_BLOCK_FACTOR * s * s
                    })
            })
            .map(|i| NoiseOnly {
                state: i,
                rms: mean_square(&pooled, i).sqrt(),
                noise: pooled.curvature(i),
            })
            .collect()
    }

    /// The report over the run, with its end window the last
    /// [`DRIFT_WINDOW`] of the time (whole blocks, at least the last one);
    /// `None` before any sample.
    pub fn report(&self, names: &[String]) -> Option<PredictionReport> {
        let first = self.t_first?;
        let current = self.current.as_ref()?;
        let from = self.t_last - DRIFT_WINDOW * (self.t_last - first);
        let mut window = current.clone();
        for b in self.blocks.iter().rev().take_while(|b| b.t0 >= from) {
            window.add(b);
            window.t0 = b.t0;
        }
        let mean = |sum: f64, count: usize| (sum / count.max(1) as f64).sqrt();
        let rms_eps: Vec<f64> = window
            .eps2
            .iter()
            .map(|&s| mean(s, window.samples))
            .collect();
        let rms_x: Vec<f64> = window.x2.iter().map(|&s| mean(s, window.samples)).collect();
        let curvature: Vec<f64> = (0..self.n).map(|i| window.curvature(i)).collect();
        let curvature_factor = if self.held {
            HELD_CURVATURE_FACTOR
        } else {
            CURVATURE_FACTOR
        };
        let noise: Option<Vec<f64>> = (0..self.n).map(|i| window.noise(i)).collect();
        let scale = rms_x.iter().fold(0.0f64, |a, &v| a.max(v));
        let name = |i: usize| names.get(i).cloned().unwrap_or_else(|| format!("x{i}"));
        let unconverged: Vec<Unconverged> = match &noise {
            Some(noise) => (0..self.n)
                .filter(|&i| {
                    rms_eps[i] > NOISE_FACTOR * noise[i]
                        && rms_eps[i] > curvature_factor * curvature[i]
                        && rms_eps[i] > RELATIVE_FLOOR * scale
                })
                .map(|i| Unconverged {
                    state: name(i),
                    rms_eps: rms_eps[i],
                    noise: noise[i],
                })
                .collect(),
            None => Vec::new(),
        };
        // A state counts only where its second differences are the noise's
        // (their lag-one correlation near −2/3), not a smooth signal's
        // curvature (near +1): on a noise-free record the "noise" is the
        // sampling's curvature, which ε may well fall far below.
        let noise_like: Vec<bool> = (0..self.n).map(|i| window.noise_like(i)).collect();
        let follows_noise = noise.as_ref().is_some_and(|noise| {
            (0..self.n).any(|i| noise_like[i] && rms_eps[i] < NOISE_FOLLOWED * noise[i])
        });
        // With every measured state zero (inputs only) the ratio means
        // nothing: the check needs a scale to compare ε with.
        let unstable = (self.max_abs_x > 0.0
            && self.max_abs_eps > UNSTABLE_FACTOR * self.max_abs_x)
            || !self.max_abs_eps.is_finite();
        let mut parts = Vec::new();
        if unstable {
            parts.push(format!(
                "the prediction error ε = x − x̂ reached {:.3e} at t = {} while no measured state exceeded {:.3e}: the run is numerically unstable (Euler and Heun do not damp the oscillatory error modes a high gain brings: with them, use rk4; with rk4, a smaller gain, shorter steps or a θ̂(0) nearer the plant), and θ̂ is not an estimate",
                self.max_abs_eps, self.max_abs_eps_at, self.max_abs_x
            ));
        }
        // An unstable run has not converged either, but the fix is the
        // stability one above, not the larger gain said here.
        if !unconverged.is_empty() && !unstable {
            let worst: Vec<String> = unconverged
                .iter()
                .map(|u| {
                    format!(
                        "{} RMS ε {:.3e}, {} its noise {:.3e}",
                        u.state,
                        u.rms_eps,
                        times(u.rms_eps, u.noise),
                        u.noise
                    )
                })
                .collect();
            // Under held updates the error of order Δt a converged θ̂ keeps
            // can be the cause: the fix is then the update, not the gain.
            let held = if self.held {
                "; but under run.update = \"held\" the held x alone leaves an error of order Δt in ε however good θ̂ is: use \"held_inputs\" for inputs held between samples, \"interpolated\" for smooth ones, and see whether it stays"
            } else {
                ""
            };
            parts.push(format!(
                "over the last {:.0} % of the run the prediction error stays far above the measurement noise estimated from the data ({}): θ̂ has not converged to a model of these data (a larger gain, a longer record, a narrower dead zone, or a model that fits the plant){held}",
                100.0 * DRIFT_WINDOW,
                worst.join("; ")
            ));
        }
        if let (true, Some(noise)) = (follows_noise, &noise) {
            let ratios: Vec<String> = (0..self.n)
                .filter(|&i| noise_like[i] && noise[i] > 0.0)
                .map(|i| format!("{} {:.1e}", name(i), rms_eps[i] / noise[i]))
                .collect();
            parts.push(format!(
                "over the last {:.0} % of the run x̂ follows the measurements to far within their noise (RMS ε over the noise estimated from the data: {}): the identifier adapts to the noise itself, as a gain this large does, and θ̂ fits the noise rather than the plant (a smaller gain)",
                100.0 * DRIFT_WINDOW,
                ratios.join(", ")
            ));
        }
        Some(PredictionReport {
            window_start: window.t0,
            rms_eps,
            noise,
            follows_noise,
            max_abs_x: self.max_abs_x,
            max_abs_eps: self.max_abs_eps,
            max_abs_eps_at: self.max_abs_eps_at,
            unstable,
            unconverged,
            warning: (!parts.is_empty()).then(|| parts.join("; ")),
        })
    }
}

/// A state's block counts toward [`PredictionTrack::noise_only`] with at
/// least this many second differences in it (of the 64 samples of a full
/// block): fewer give too rough a noise estimate.
pub const NOISE_ONLY_BLOCK: usize = 32;

/// A state whose mean square over the run is at most this many times its
/// noise variance carries no signal of its own: white noise alone gives 1,
/// a signal as large as the noise (in RMS) 2.
pub const NOISE_ONLY: f64 = 2.0;

/// …provided no block of it has a mean square beyond this many times its
/// own noise variance: for white noise a 64-sample block's ratio is about
/// 1 ± 0.3, and beyond 8 it is signal (the first block of a transient
/// released at ten times the noise has about 50).
pub const NOISE_ONLY_BLOCK_FACTOR: f64 = 8.0;

/// A state that carries nothing above its noise ([`PredictionTrack::noise_only`]).
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseOnly {
    /// Its index among the states.
    pub state: usize,
    /// The RMS of x over the blocks judged.
    pub rms: f64,
    /// Its noise σ over those blocks, from their second differences.
    pub noise: f64,
}

/// A state whose ε stays far above its noise at the end of the run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Unconverged {
    /// The state's column.
    pub state: String,
    /// Its RMS ε over the end window.
    pub rms_eps: f64,
    /// Its noise estimate over the end window.
    pub noise: f64,
}

/// The prediction error over a run against the data (`summary.json`'s
/// `prediction`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PredictionReport {
    /// Time of the first sample of the end window.
    pub window_start: f64,
    /// RMS εᵢ over the end window.
    pub rms_eps: Vec<f64>,
    /// The noise σᵢ estimated from xᵢ's second, third and fourth
    /// differences over the end window, the smallest of the three (`null`
    /// with fewer than three samples since a restart).
    pub noise: Option<Vec<f64>>,
    /// max |xᵢ| over the run and the states.
    pub max_abs_x: f64,
    /// max |εᵢ| over the run and the states.
    pub max_abs_eps: f64,
    /// When max |εᵢ| was reached.
    pub max_abs_eps_at: f64,
    /// max |ε| is beyond [`UNSTABLE_FACTOR`]·max |x|.
    pub unstable: bool,
    /// The states whose ε stayed far above their noise.
    pub unconverged: Vec<Unconverged>,
    /// A state whose second differences look like noise has its RMS ε below
    /// [`NOISE_FOLLOWED`] times its noise: x̂ follows the noise, and θ̂ fits it.
    pub follows_noise: bool,
    /// The warning, when the run is unstable, has not converged, or follows
    /// the noise.
    pub warning: Option<String>,
}

/// The text report's lines.
pub fn print(r: &PredictionReport) {
    println!(
        "  prediction: max |ε| {:.3e} (max |x| {:.3e}); RMS ε over the last {:.0} %: {}",
        r.max_abs_eps,
        r.max_abs_x,
        100.0 * DRIFT_WINDOW,
        r.rms_eps
            .iter()
            .map(|v| format!("{v:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(w) = &r.warning {
        println!("  WARNING: {w}");
    }
}

/// `a` as a multiple of `b` for a message: "37×", "4.2e9×", or "far above"
/// when `b` is 0 (noise-free data), not a 300-digit integer.
fn times(a: f64, b: f64) -> String {
    let r = a / b;
    if !(b > 0.0 && r.is_finite()) {
        "far above".to_string()
    } else if r < 1e6 {
        format!("{r:.0}×")
    } else {
        format!("{r:.1e}×")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("x{i}")).collect()
    }

    /// A deterministic stand-in for white noise of standard deviation `s`:
    /// a uniform variate of that deviation from SplitMix64 of `k`.
    fn noise(k: u64, s: f64) -> f64 {
        let mut z = k.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        let u = (z >> 11) as f64 / (1u64 << 53) as f64;
        (u - 0.5) * s * 12f64.sqrt()
    }

    fn track(eps: impl Fn(usize, f64) -> f64, sigma: f64) -> PredictionTrack {
        let mut t = PredictionTrack::new(1);
        for k in 0..5000 {
            let time = k as f64 * 0.01;
            let x = time.sin() + noise(k as u64, sigma);
            t.push(time, &[x], &[x - eps(k, time)]);
        }
        t
    }

    #[test]
    fn a_converged_noisy_run_does_not_warn() {
        // ε is the noise itself: ratio about 1.
        let t = track(|k, _| noise(k as u64, 1e-3), 1e-3);
        let r = t.report(&names(1)).unwrap();
        assert!(r.warning.is_none(), "{r:?}");
        let noise = r.noise.as_ref().unwrap()[0];
        // The estimate of σ = 1e-3 (the sine's curvature adds at most
        // h²|ẍ| ≈ 1e-4, the sampling error of 500 differences ~4 %).
        assert!((noise - 1e-3).abs() < 0.15e-3, "{noise}");
        assert!(!r.unstable);
    }

    #[test]
    fn an_estimate_that_did_not_converge_warns() {
        // ε of 0.1 on a signal of 1 with noise 1e-3: a stuck θ̂.
        let t = track(|_, time| 0.1 * (2.0 * time).cos(), 1e-3);
        let r = t.report(&names(1)).unwrap();
        assert_eq!(r.unconverged.len(), 1, "{r:?}");
        assert!(r.warning.as_ref().unwrap().contains("has not converged"));
        assert!(!r.unstable);
    }

    #[test]
    fn noise_free_data_warn_only_above_the_relative_floor() {
        // A converged noise-free run: ε 1e-7 against x of order 1.
        let r = track(|_, time| 1e-7 * time.cos(), 0.0)
            .report(&names(1))
            .unwrap();
        assert!(r.warning.is_none(), "{r:?}");
        // The same with ε 1e-2: beyond the floor and the curvature.
        let r = track(|_, time| 1e-2 * time.cos(), 0.0)
            .report(&names(1))
            .unwrap();
        assert_eq!(r.unconverged.len(), 1, "{r:?}");
    }

    #[test]
    fn an_estimate_that_follows_the_noise_warns() {
        // ε a ten-thousandth of the noise: x̂ tracks x, noise and all.
        let t = track(|k, _| 1e-4 * noise(k as u64 + 7, 1e-3), 1e-3);
        let r = t.report(&names(1)).unwrap();
        assert!(r.follows_noise, "{r:?}");
        assert!(r.warning.as_ref().unwrap().contains("fits the noise"));
        // A converged run (ε the noise) does not; nor does a noise-free one
        // with ε far below the estimate: its differences are the sine's,
        // correlated, not noise.
        let converged = track(|k, _| noise(k as u64, 1e-3), 1e-3);
        assert!(!converged.report(&names(1)).unwrap().follows_noise);
        let clean = track(|_, time| 1e-12 * time.cos(), 0.0)
            .report(&names(1))
            .unwrap();
        // The estimate is the fourth differences', h⁴·RMS(sin)/√70 ≈ 8.5e-10
        // at h = 0.01, where the second differences give h²·RMS(sin)/√6 ≈
        // 2.9e-5: the higher orders see through a smooth signal's curvature.
        let estimate = clean.noise.as_ref().unwrap()[0];
        assert!((0.5e-9..2e-9).contains(&estimate), "{estimate}");
        let ratio = clean.rms_eps[0] / estimate;
        assert!(ratio < 1e-2 && !clean.follows_noise, "{ratio} {clean:?}");
    }

    #[test]
    fn an_error_far_beyond_the_states_is_unstable() {
        let mut t = track(|_, _| 0.0, 1e-3);
        t.push(50.0, &[0.5], &[0.5 - 2e3]);
        let r = t.report(&names(1)).unwrap();
        assert!(r.unstable, "{r:?}");
        assert_eq!(r.max_abs_eps, 2e3);
        assert_eq!(r.max_abs_eps_at, 50.0);
        assert!(r.warning.unwrap().contains("numerically unstable"));
        // 900 times max |x| is not.
        let mut t = track(|_, _| 0.0, 1e-3);
        let max_x = t.max_abs_x;
        t.push(50.0, &[0.5], &[0.5 - 900.0 * max_x]);
        assert!(!t.report(&names(1)).unwrap().unstable);
    }

    #[test]
    fn the_window_is_the_end_of_the_run() {
        // A large ε early on, none at the end: converged.
        let t = track(|k, _| if k < 2500 { 0.3 } else { 0.0 }, 1e-3);
        let r = t.report(&names(1)).unwrap();
        assert!(r.unconverged.is_empty(), "{r:?}");
        // The first block (of 64 samples, 0.64 s) starting in the last 10 %
        // of [0, 49.99], from 44.99 on.
        assert!(
            (44.99..45.63).contains(&r.window_start),
            "{}",
            r.window_start
        );
        // No report before a sample.
        assert!(PredictionTrack::new(2).report(&names(2)).is_none());
    }

    #[test]
    fn a_restart_does_not_count_the_jump_as_noise() {
        let mut t = PredictionTrack::new(1);
        for k in 0..200 {
            let time = k as f64 * 0.01;
            // A jump of 10 at k = 100, after a restart.
            let x = if k < 100 { 0.0 } else { 10.0 };
            if k == 100 {
                t.restart();
            }
            t.push(time, &[x], &[x]);
        }
        let r = t.report(&names(1)).unwrap();
        assert_eq!(r.noise.unwrap()[0], 0.0);
    }

    #[test]
    fn a_multiple_of_zero_noise_is_words_not_digits() {
        assert_eq!(super::times(37.2, 1.0), "37×");
        assert_eq!(super::times(4.2e9, 1.0), "4.2e9×");
        assert_eq!(super::times(1e-3, 0.0), "far above");
    }
}
