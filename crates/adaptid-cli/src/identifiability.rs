//! Whether the data determined the parameters: the regressor Gram matrix
//! G = Σ ΦᵀΦ·Δt accumulated over a run, and whether θ̂ still drifts at its end.
//!
//! θ̃ converges along the directions G excites and is left where it started
//! along those it does not; a small eigenvalue of G names a combination of
//! parameters the run did not determine, whatever θ̂ reads at the end.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// G is ill-conditioned beyond this condition number λ_max/λ_min: the
/// directions with λ < λ_max / [`MAX_CONDITION`] are reported as poorly
/// excited. Measured: `examples/scenarios/oscillator.toml` gives cond(G) = 3.1;
/// `three_state_full_ab.toml`, whose two inputs of two sinusoids each barely
/// excite all 15 directions of (A, B), gives 3.3·10³ (see docs/cli.md).
pub const MAX_CONDITION: f64 = 1e3;

/// A parameter loads on a direction when its share vᵢ² of the unit
/// eigenvector is at least this.
pub const MIN_SHARE: f64 = 0.1;

/// Eigenvalues of G within this fraction of λ_max of their neighbour (in
/// ascending order) are one repeated eigenvalue: rounding separates exact
/// repeats by about p·ε·λ_max, and directions that close are not told apart
/// by any run.
pub const CLUSTER: f64 = 1e-8;

/// The runs of `sorted` (indices, ascending by `value`) whose consecutive
/// values differ by at most `tol`.
fn clusters(sorted: &[usize], value: impl Fn(usize) -> f64, tol: f64) -> Vec<&[usize]> {
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..=sorted.len() {
        if k == sorted.len() || value(sorted[k]) - value(sorted[k - 1]) > tol {
            out.push(&sorted[start..k]);
            start = k;
        }
    }
    out
}

/// The ratio of the largest to the smallest RMS of the entries of z = (x, u)
/// from which a poorly excited run's warning names the units as a likely
/// cause ([`Identifiability::note_scales`]).
pub const SCALE_SPREAD: f64 = 100.0;

/// The part of the run, at its end, over which θ̂ must have settled.
pub const DRIFT_WINDOW: f64 = 0.1;

/// θ̂ᵢ drifts when it moved over the last [`DRIFT_WINDOW`] of the run by more
/// than this fraction of max(|θ̂ᵢ|, [`DRIFT_FLOOR`]·max|θ̂|).
pub const DRIFT_TOLERANCE: f64 = 0.01;

/// The floor of a parameter's scale, relative to max|θ̂|. Measured: with
/// 10⁻³ the noisy oscillator log (A₀₀ = 0 truly, θ̂ = 1.6·10⁻⁴) wanders by
/// 6.8·10⁻⁴ over its last 12 s, 17 times that floor's tolerance: noise, not drift.
pub const DRIFT_FLOOR: f64 = 0.1;

/// [`Trail`] keeps between this many and twice this many points of θ̂: the
/// start of the drift window ([`DRIFT_WINDOW`], a tenth of the run) is then
/// found to within 1/256 of the run, with 25 or more points inside it.
pub const TRAIL_POINTS: usize = 256;

/// θ̂ along a run at a cadence of its own, for the drift test: the recorded
/// rows follow `record_every`, and an output setting must not decide whether
/// θ̂ has settled (two rows, at the start and the end, showed no drift at
/// all). The points are evenly spaced in samples (or steps); when there are
/// twice [`TRAIL_POINTS`], every other one goes and the spacing doubles.
#[derive(Debug, Clone, Default)]
pub struct Trail {
    /// Samples between two points, minus one (0: every sample).
    spacing: u64,
    /// Samples offered so far.
    count: u64,
    points: Vec<(f64, Vec<f64>)>,
}

impl Trail {
    /// Offers the sample at `t`; `theta` (θ̂ there) is called only for a
    /// sample the trail keeps.
    #[inline]
    pub fn take(&mut self, t: f64, theta: impl FnOnce() -> Vec<f64>) {
        let spacing = self.spacing + 1;
        if self.count % spacing == 0 {
            self.points.push((t, theta()));
            if self.points.len() >= 2 * TRAIL_POINTS {
                // Point i is sample i·spacing: the even ones are the
                // multiples of the doubled spacing.
                let mut i = 0;
                self.points.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.spacing = 2 * spacing - 1;
            }
        }
        self.count += 1;
    }

    /// The points kept, (t, θ̂), in time order.
    #[cfg(test)]
    fn points(&self) -> &[(f64, Vec<f64>)] {
        &self.points
    }

    /// The last point at or before `t`, if any.
    pub fn at_or_before(&self, t: f64) -> Option<&(f64, Vec<f64>)> {
        self.points.iter().rev().find(|(s, _)| *s <= t)
    }

    /// The history for [`Gram::report`]: the points, then θ̂ at the run's
    /// end `t_end` if that is later than the last of them.
    pub fn history<'a>(&'a self, t_end: f64, theta_end: &'a [f64]) -> Vec<(f64, &'a [f64])> {
        let mut history: Vec<(f64, &[f64])> = self
            .points
            .iter()
            .map(|(t, v)| (*t, v.as_slice()))
            .collect();
        if history.last().is_none_or(|(t, _)| *t < t_end) {
            history.push((t_end, theta_end));
        }
        history
    }
}

/// An eigenvector of G with a small eigenvalue, and the parameters on it (on
/// its eigenspace, for a repeated eigenvalue: every eigenvector of the
/// repeat then lists the same parameters).
#[derive(Debug, Clone, Serialize)]
pub struct Direction {
    /// Its eigenvalue.
    pub eigenvalue: f64,
    /// The parameters with a share ≥ [`MIN_SHARE`], largest first, with their
    /// share: vᵢ² of the unit eigenvector, or for a repeated eigenvalue the
    /// squared length of eᵢ's projection onto its eigenspace ([`CLUSTER`]).
    pub parameters: Vec<(String, f64)>,
    /// Which repeated eigenvalue (cluster) it belongs to, counted from the
    /// smallest: the text report prints one line per cluster.
    #[serde(skip)]
    pub cluster: usize,
}

/// A parameter still moving at the end of the run.
#[derive(Debug, Clone, Serialize)]
pub struct Drift {
    /// The parameter.
    pub name: String,
    /// Its change over the last 10 % of the run.
    pub change: f64,
    /// Whether it moves back and forth about a level rather than on
    /// ([`wander`]): its change over the last tenth is fluctuation, which a
    /// longer run at the same gain does not settle. `false` where the run's
    /// θ̂ along the way is not at hand (`montecarlo`).
    pub wanders: bool,
    /// The RMS of θ̂ᵢ about its line over the last half, when it wanders.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spread: Option<f64>,
    /// The parameter's index in θ̂, and the change beyond which it drifts.
    #[serde(skip)]
    index: usize,
    #[serde(skip)]
    tolerance: f64,
}

/// A drifting parameter can wander only when its line over the run's last
/// half crosses it in at least this many of the half's five tenths: a
/// fluctuation all along, not one late jump.
pub const WANDER_TENTHS: usize = 3;

/// The identifiability report of `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Identifiability {
    /// The time G was accumulated over.
    pub duration: f64,
    /// Smallest eigenvalue of G.
    pub lambda_min: f64,
    /// Largest eigenvalue of G.
    pub lambda_max: f64,
    /// λ_max/λ_min (`null` when λ_min ≤ 0).
    pub condition: Option<f64>,
    /// Eigenvalues above p·ε·λ_max.
    pub rank: usize,
    /// Parameters.
    pub p: usize,
    /// The condition number beyond which G counts as ill-conditioned.
    pub max_condition: f64,
    /// Directions with λ < λ_max / max_condition, smallest first.
    pub poorly_excited: Vec<Direction>,
    /// Parameters that moved by more than 1 % over the last 10 % of the run.
    pub drifting: Vec<Drift>,
    /// Excitation that died out before the end of a run whose whole Gram
    /// matrix is well conditioned (absent when it did not, or not checked).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub faded: Option<Faded>,
    /// The warning, when some parameter is not identified or still drifts.
    pub warning: Option<String>,
}

/// The excitation of the last [`DRIFT_WINDOW`] of a run, when it is poor
/// though the run's as a whole is not (a step or a constant input held to
/// the end): θ̂ then stops moving whether or not it has reached the plant,
/// and a law that forgets, or that converges only under persistent
/// excitation, has not necessarily reached it.
#[derive(Debug, Clone, Serialize)]
pub struct Faded {
    /// The start of the window.
    pub from: f64,
    /// The least excited direction's excitation per unit time in the
    /// window, over the run's average in that direction (below 10⁻³).
    pub ratio: f64,
    /// The parameters on that direction (share ≥ [`MIN_SHARE`]).
    pub parameters: Vec<String>,
}

impl Identifiability {
    /// The parameters this run did not identify: those on a poorly excited
    /// direction of G or still drifting, sorted, each once.
    pub fn not_identified(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self
            .poorly_excited
            .iter()
            .flat_map(|d| d.parameters.iter().map(|(n, _)| n.as_str()))
            .chain(self.drifting.iter().map(|d| d.name.as_str()))
            .collect();
        names.sort_unstable();
        names.dedup();
        names
    }
}

/// The second moments S = Σ z zᵀ·Δt of z = (x, u) over a run, from which
/// the regressor Gram matrix G = Σ ΦᵀΦ·Δt follows at its end.
///
/// Every parameterisation of the command line has a regressor linear in z,
/// Φ(z) = Σₐ zₐ Φₐ with Φₐ = Φ(eₐ) (an LTI plant A(θ)x + B(θ)u, affine in θ),
/// so ΦᵀΦ = Σₐ,ᵦ zₐ z_b ΦₐᵀΦ_b and G = Σₐ,ᵦ Sₐᵦ ΦₐᵀΦ_b. A sample then costs
/// the (n + m)(n + m + 1)/2 products of S's upper triangle instead of a
/// regressor and its n·p² (or Σ nnz²) products; G is formed once, from the
/// basis Φₐ the run's parameterisation gives (`Online::regressor_basis`).
#[derive(Debug, Clone)]
pub struct Moments {
    /// The dimension of z.
    d: usize,
    /// S, row-major; only its upper triangle (a ≤ b) is summed.
    s: Vec<f64>,
    duration: f64,
    /// The samples added (finite ones).
    samples: usize,
    /// The samples not yet in S, by entry: `pending[a·BATCH + k]` is zₐ of
    /// the k-th, and `weights[k]` its dt.
    pending: Vec<f64>,
    weights: Vec<f64>,
}

/// Samples summed into S at a time. One by one, the 21 products of a six-entry
/// z are loops of one to six that cost more than their arithmetic (about 600
/// instructions a sample); by blocks, each entry of S takes one sum over the
/// block, contiguous in k.
const BATCH: usize = 16;

impl Moments {
    /// Zero moments for z of `d` entries.
    pub fn new(d: usize) -> Self {
        Self {
            d,
            s: vec![0.0; d * d],
            duration: 0.0,
            samples: 0,
            pending: vec![0.0; d * BATCH],
            weights: Vec::with_capacity(BATCH),
        }
    }

    /// Adds z zᵀ·dt for z = (x, u); a non-finite z or dt adds nothing.
    pub fn add(&mut self, x: &[f64], u: &[f64], dt: f64) {
        assert_eq!(x.len() + u.len(), self.d, "z = (x, u) has d entries");
        // Without a branch per entry: the samples are almost always finite.
        let all_finite = |v: &[f64]| v.iter().fold(true, |ok, v| ok & v.is_finite());
        if !(dt.is_finite() & all_finite(x) & all_finite(u)) {
            return;
        }
        let k = self.weights.len();
        let mut columns = self.pending.chunks_exact_mut(BATCH);
        // x first in each zip: zip takes from its first side first, and a
        // column taken after x's end would be lost to u.
        for (&v, column) in x.iter().zip(columns.by_ref()) {
            column[k] = v;
        }
        for (&v, column) in u.iter().zip(columns) {
            column[k] = v;
        }
        self.weights.push(dt);
        self.duration += dt;
        self.samples += 1;
        if self.weights.len() == BATCH {
            self.flush();
        }
    }

    /// Sums the pending samples into S: Sₐᵦ += Σₖ (zₐ·dt)ₖ·z_bₖ, each block's
    /// sum formed from zero, then added.
    fn flush(&mut self) {
        let (d, count) = (self.d, self.weights.len());
        let w = &self.weights[..];
        for a in 0..d {
            let za: [f64; BATCH] = std::array::from_fn(|k| {
                if k < count {
                    self.pending[a * BATCH + k] * w[k]
                } else {
                    0.0
                }
            });
            for b in a..d {
                // Four running sums, independent, so that they can share a
                // vector register; the entries past `count` add 0·z.
                let zb = &self.pending[b * BATCH..(b + 1) * BATCH];
                let mut acc = [0.0; 4];
                for (p, q) in za.chunks_exact(4).zip(zb.chunks_exact(4)) {
                    for j in 0..4 {
                        acc[j] += p[j] * q[j];
                    }
                }
                self.s[a * d + b] += (acc[0] + acc[1]) + (acc[2] + acc[3]);
            }
        }
        self.weights.clear();
    }

    /// S (with the pending samples), the time summed and the samples, as
    /// one vector: a point of the run that [`Moments::since`] measures from.
    pub fn snapshot(&self) -> Vec<f64> {
        let mut v = self.settled().into_owned();
        v.extend([self.duration, self.samples as f64]);
        v
    }

    /// The RMS of each entry of z over the time summed, √(Sₐₐ/T); NaN
    /// before any time is.
    pub fn rms(&self) -> Vec<f64> {
        let settled = self.settled();
        (0..self.d)
            .map(|a| (settled[a * self.d + a] / self.duration).sqrt())
            .collect()
    }

    /// The samples added.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The dimension d of z.
    pub fn dimension(&self) -> usize {
        self.d
    }

    /// The moments of the samples added after `snapshot` was taken. The
    /// difference loses about ε·S of S: far below what decides a direction
    /// poorly excited (λ_max/[`MAX_CONDITION`]) unless the window holds
    /// less than 10⁻¹⁰ of the run's energy, and then it is poorly excited.
    pub fn since(&self, snapshot: &[f64]) -> Moments {
        let mut late = Moments::new(self.d);
        let settled = self.settled();
        for ((l, now), then) in late.s.iter_mut().zip(settled.iter()).zip(snapshot) {
            *l = now - then;
        }
        let at = |k: usize| snapshot.get(self.d * self.d + k).copied().unwrap_or(0.0);
        late.duration = self.duration - at(0);
        late.samples = self.samples.saturating_sub(at(1) as usize);
        late
    }

    /// S with the pending samples in (S itself when none are).
    fn settled(&self) -> std::borrow::Cow<'_, [f64]> {
        if self.weights.is_empty() {
            return std::borrow::Cow::Borrowed(&self.s);
        }
        let mut all = self.clone();
        all.flush();
        std::borrow::Cow::Owned(all.s)
    }

    /// G = Σₐ,ᵦ Sₐᵦ ΦₐᵀΦ_b from the regressor basis Φₐ = Φ(eₐ) (each n × p,
    /// `d` of them), exactly symmetric.
    ///
    /// Formed as G = Σₐ Φₐᵀ Wₐ with Wₐ = Σ_b Sₐᵦ Φ_b, through the nonzero
    /// entries of the Φₐ only: the structured forms have n nonzeros in each
    /// (Φ = I ⊗ xᵀ), so G costs d·nnz·p products instead of the d²·n·p² of
    /// the d² dense products ΦₐᵀΦ_b, which at 32 states and 16 inputs (p =
    /// 1024) were 4·10¹⁰ and took most of the run.
    pub fn gram(&self, basis: &[DMatrix<f64>]) -> Gram {
        let d = self.d.min(basis.len());
        let nonzeros = basis_nonzeros(&basis[..d]);
        let settled = self.settled();
        let s = |a: usize, b: usize| settled[a.min(b) * self.d + a.max(b)];
        let g = weighted_gram(&nonzeros, s, shape_of(basis), None);
        // Symmetric in exact arithmetic; made so to the bit.
        let g = (&g + g.transpose()) * 0.5;
        Gram::from_matrix(g, self.duration)
    }
}

/// (n, p) of a regressor basis, (0, 0) for none.
fn shape_of(basis: &[DMatrix<f64>]) -> (usize, usize) {
    basis.first().map_or((0, 0), DMatrix::shape)
}

/// The nonzero entries (row i, column k, value) of each Φₐ.
fn basis_nonzeros(basis: &[DMatrix<f64>]) -> Vec<Vec<(usize, usize, f64)>> {
    basis
        .iter()
        .map(|phi| {
            let mut entries = Vec::new();
            for k in 0..phi.ncols() {
                for i in 0..phi.nrows() {
                    let v = phi[(i, k)];
                    if v != 0.0 {
                        entries.push((i, k, v));
                    }
                }
            }
            entries
        })
        .collect()
}

/// Σₐ,ᵦ s(a, b)·Φₐᵀ W Φ_b (p × p) for W = diag(`weights`) over Φ's n rows
/// (W = I for `None`), through the nonzeros of the Φₐ: formed as
/// Σₐ Φₐᵀ W Wₐ with Wₐ = Σ_b s(a, b) Φ_b. `s` need not be symmetric.
fn weighted_gram(
    nonzeros: &[Vec<(usize, usize, f64)>],
    s: impl Fn(usize, usize) -> f64,
    (n, p): (usize, usize),
    weights: Option<&[f64]>,
) -> DMatrix<f64> {
    let mut g = DMatrix::zeros(p, p);
    let mut w = DMatrix::zeros(n, p);
    for (a, own) in nonzeros.iter().enumerate() {
        if own.is_empty() {
            continue;
        }
        w.fill(0.0);
        for (b, entries) in nonzeros.iter().enumerate() {
            let sab = s(a, b);
            if sab == 0.0 {
                continue;
            }
            for &(i, k, v) in entries {
                w[(i, k)] += sab * v;
            }
        }
        // G[k, :] += v·wᵢ · Wₐ[i, :] for each nonzero (i, k, v) of Φₐ.
        for &(i, k, v) in own {
            let v = weights.map_or(v, |wt| v * wt[i]);
            for j in 0..p {
                g[(k, j)] += v * w[(i, j)];
            }
        }
    }
    g
}

/// G = Σ ΦᵀΦ·Δt over a run, and the time it was summed over.
#[derive(Debug, Clone)]
pub struct Gram {
    g: DMatrix<f64>,
    duration: f64,
}

impl Gram {
    /// G from a sum already made.
    pub fn from_matrix(g: DMatrix<f64>, duration: f64) -> Self {
        Self { g, duration }
    }

    /// The report, with the drift of θ̂ read from `history` (time, θ̂) rows.
    pub fn report(&self, names: &[String], history: &[(f64, &[f64])]) -> Identifiability {
        self.report_with_drift(names, drift(names, history))
    }

    /// The report, with the drift of θ̂ read from its value at the end and its
    /// change over the last [`DRIFT_WINDOW`] of the run.
    pub fn report_change(&self, names: &[String], end: &[f64], change: &[f64]) -> Identifiability {
        self.report_with_drift(names, drift_of_change(names, end, change))
    }

    fn report_with_drift(&self, names: &[String], drifting: Vec<Drift>) -> Identifiability {
        let p = self.g.nrows();
        if !self.is_finite() {
            return self.overflowed(drifting);
        }
        let sym = (&self.g + self.g.transpose()) * 0.5;
        let eig = sym.symmetric_eigen();
        let mut order: Vec<usize> = (0..p).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let lambda_min = order.first().map_or(0.0, |&i| eig.eigenvalues[i]);
        let lambda_max = order.last().map_or(0.0, |&i| eig.eigenvalues[i]);
        let tol = p as f64 * f64::EPSILON * lambda_max.abs();
        let rank = eig.eigenvalues.iter().filter(|&&l| l > tol).count();
        let condition = (lambda_min > 0.0).then(|| lambda_max / lambda_min);
        let weak: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&i| eig.eigenvalues[i] * MAX_CONDITION < lambda_max || lambda_max <= 0.0)
            .collect();
        let mut poorly_excited = Vec::with_capacity(weak.len());
        for (index, cluster) in clusters(&weak, |i| eig.eigenvalues[i], CLUSTER * lambda_max.abs())
            .into_iter()
            .enumerate()
        {
            // A repeated eigenvalue (the full (A, B) form's G is n copies of
            // one block) has no one eigenvector: the solver returns some basis
            // of its eigenspace, which the rounding of G turns. A parameter's
            // share is the squared length of its unit vector's projection onto
            // the eigenspace, the same in every basis (vᵢ² for a simple one).
            let share = |j: usize| -> f64 {
                cluster
                    .iter()
                    .map(|&i| eig.eigenvectors[(j, i)] * eig.eigenvectors[(j, i)])
                    .sum()
            };
            let mut parameters: Vec<(String, f64)> = (0..p)
                .map(|j| (j, share(j)))
                .filter(|&(_, s)| s >= MIN_SHARE)
                .map(|(j, s)| (names.get(j).cloned().unwrap_or_else(|| format!("θ{j}")), s))
                .collect();
            parameters.sort_by(|a, b| b.1.total_cmp(&a.1));
            for &i in cluster {
                poorly_excited.push(Direction {
                    eigenvalue: eig.eigenvalues[i],
                    parameters: parameters.clone(),
                    cluster: index,
                });
            }
        }
        let mut parts = Vec::new();
        if !poorly_excited.is_empty() {
            let mut weak: Vec<String> = Vec::new();
            for d in &poorly_excited {
                for (name, _) in &d.parameters {
                    if !weak.contains(name) {
                        weak.push(name.clone());
                    }
                }
            }
            let why = match condition {
                _ if rank < p => format!("the regressor Gram matrix has rank {rank} of {p}"),
                Some(c) => format!(
                    "the regressor Gram matrix is ill-conditioned (condition number {c:.3e} > {MAX_CONDITION:e})"
                ),
                None => "the regressor Gram matrix is singular".to_string(),
            };
            parts.push(format!(
                "{why}: {} poorly excited direction{}, on {}; these parameters are not identified by this run, whatever θ̂ reads (excite the plant more richly)",
                poorly_excited.len(),
                if poorly_excited.len() == 1 { "" } else { "s" },
                if weak.is_empty() { "no single parameter".to_string() } else { weak.join(", ") }
            ));
        }
        parts.extend(drift_warning(&drifting));
        Identifiability {
            duration: self.duration,
            lambda_min,
            lambda_max,
            condition,
            rank,
            p,
            max_condition: MAX_CONDITION,
            poorly_excited,
            drifting,
            faded: None,
            warning: (!parts.is_empty()).then(|| parts.join("; ")),
        }
    }
}

/// The warning of parameters still drifting, if any.
fn drift_warning(drifting: &[Drift]) -> Option<String> {
    let (wandering, trending): (Vec<&Drift>, Vec<&Drift>) =
        drifting.iter().partition(|d| d.wanders);
    let mut parts = Vec::new();
    if !trending.is_empty() {
        let names: Vec<&str> = trending.iter().map(|d| d.name.as_str()).collect();
        parts.push(format!(
            "the estimate is still drifting over the last 10 % of the run ({}): run longer",
            names.join(", ")
        ));
    }
    if !wandering.is_empty() {
        let listed: Vec<String> = wandering
            .iter()
            .map(|d| format!("{} ±{:.1e}", d.name, d.spread.unwrap_or(f64::NAN)))
            .collect();
        parts.push(format!(
            "the estimate moves over the last 10 % of the run, but back and forth about a level it has reached, with no trend over the run's last half ({}, the RMS about that level): at this gain it follows the noise or the data's own variation, and a longer run will not settle it; a smaller gain will (under least squares, less forgetting: a smaller beta, or none), or a law that averages, least squares without forgetting",
            listed.join(", ")
        ));
    }
    (!parts.is_empty()).then(|| parts.join("; "))
}

impl Gram {
    /// Whether every entry of G is finite.
    fn is_finite(&self) -> bool {
        self.g.iter().all(|v| v.is_finite())
    }

    /// The report of a G whose sums overflowed: data beyond about 10¹⁵⁴
    /// square past the largest double. Nothing can be read off such a G, so
    /// its eigenvalues are NaN (`null` in JSON) and the warning says why.
    fn overflowed(&self, drifting: Vec<Drift>) -> Identifiability {
        let mut parts = vec![format!(
            "the regressor Gram matrix G = Σ ΦᵀΦ·Δt overflowed (an entry is not finite): the data are too large for its sums (x or u beyond about 1e154, as the log of an unstable plant grows), so whether this run identifies θ cannot be judged, and the estimate is not to be trusted; rescale the data, or cut the log before it grows without bound"
        )];
        parts.extend(drift_warning(&drifting));
        Identifiability {
            duration: self.duration,
            lambda_min: f64::NAN,
            lambda_max: f64::NAN,
            condition: None,
            rank: 0,
            p: self.g.nrows(),
            max_condition: MAX_CONDITION,
            poorly_excited: Vec::new(),
            drifting,
            faded: None,
            warning: Some(parts.join("; ")),
        }
    }
}

impl Identifiability {
    /// When some direction is poorly excited and an entry of z = (x, u) has
    /// an RMS [`SCALE_SPREAD`] or more times the median entry's (`rms`, named
    /// `columns`), adds to the warning that the units may be the cause (a
    /// column far smaller than the rest may as well be one the run does not
    /// excite, and is not taken for a unit): G's condition
    /// follows them (for the full forms G = I ⊗ Σ z zᵀ, so a column a
    /// thousand times smaller makes its directions a million times weaker),
    /// and rescaling is then the remedy rather than richer excitation. A log
    /// whose input was written in mV had 4 directions poorly excited at a
    /// condition of 1.5·10⁷ (15 in V), though the fit pinned every entry to 10⁻⁴.
    pub fn note_scales(&mut self, rms: &[f64], columns: &[String]) {
        if self.poorly_excited.is_empty() {
            return;
        }
        let mut sized: Vec<usize> = (0..rms.len())
            .filter(|&i| rms[i].is_finite() && rms[i] > 0.0)
            .collect();
        if sized.len() < 2 {
            return;
        }
        sized.sort_by(|a, b| rms[*a].total_cmp(&rms[*b]));
        let (median, large) = (sized[(sized.len() - 1) / 2], sized[sized.len() - 1]);
        let spread = rms[large] / rms[median];
        if spread < SCALE_SPREAD {
            return;
        }
        let name = |i: usize| columns.get(i).map_or("?", String::as_str);
        let note = format!(
            "column {} is {spread:.1e} times the size of the median column (RMS {:.3e} against {:.3e} of {}), and the Gram matrix's condition follows the units: rescale it to a size comparable with the rest (the model's units with it) before asking for richer excitation",
            name(large),
            rms[large],
            rms[median],
            name(median)
        );
        self.warning = Some(match self.warning.take() {
            Some(w) => format!("{w}; {note}"),
            None => note,
        });
    }

    /// Adds the check of `late`, the Gram matrix of the window from `from`
    /// to the end, against `whole`, the run's, for the law `law`: when the
    /// run as a whole excites every direction but the window excites one of
    /// them less than 1/[`MAX_CONDITION`] as much per unit time as the run
    /// does on average, [`Faded`] and a warning.
    pub fn check_window(
        &mut self,
        (whole, late): (&Gram, &Gram),
        from: f64,
        law: &str,
        names: &[String],
    ) {
        if !(self.poorly_excited.is_empty()
            && late.duration > 0.0
            && whole.duration > 0.0
            && whole.is_finite()
            && late.is_finite())
        {
            return;
        }
        let p = whole.g.nrows();
        // G = LLᵀ, well conditioned here; the window's excitation per unit
        // time relative to the run's is L⁻¹ G_w L⁻ᵀ · T/T_w, whose smallest
        // eigenvalue is the least excited direction's ratio.
        let Some(chol) = whole.g.clone().cholesky() else {
            return;
        };
        let l = chol.l();
        let Some(l_inv) = l.clone().try_inverse() else {
            return;
        };
        let m = &l_inv * &late.g * l_inv.transpose() * (whole.duration / late.duration);
        let eig = ((&m + m.transpose()) * 0.5).symmetric_eigen();
        let Some(k) = (0..p).min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
        else {
            return;
        };
        let ratio = eig.eigenvalues[k];
        if ratio * MAX_CONDITION >= 1.0 {
            return;
        }
        // The direction in θ: v = L⁻ᵀ y, and the parameters on it by share.
        let v = l_inv.transpose() * eig.eigenvectors.column(k);
        let norm2 = v.norm_squared();
        let mut on: Vec<(String, f64)> = (0..p)
            .map(|j| (j, v[j] * v[j] / norm2))
            .filter(|&(_, share)| share >= MIN_SHARE)
            .map(|(j, share)| {
                (
                    names.get(j).cloned().unwrap_or_else(|| format!("θ{j}")),
                    share,
                )
            })
            .collect();
        on.sort_by(|a, b| b.1.total_cmp(&a.1));
        let parameters: Vec<String> = on.into_iter().map(|(n, _)| n).collect();
        let text = format!(
            "the excitation died out: from t = {from} to the end the data excite {} {:.1e} times as much per unit time as the run does on average, so θ̂ stopped moving there whether or not it had reached the plant; law {law} converges only while excited and has not necessarily reached it (excite the plant to the end of the record, or use law.type = \"least_squares\" without forgetting or resetting, which keeps what the earlier data showed)",
            if parameters.is_empty() { "one direction".to_string() } else { parameters.join(", ") },
            ratio.max(0.0)
        );
        self.warning = Some(match self.warning.take() {
            Some(w) => format!("{w}; {text}"),
            None => text,
        });
        self.faded = Some(Faded {
            from,
            ratio: ratio.max(0.0),
            parameters,
        });
    }
}

/// The parameters whose θ̂ moved by more than [`DRIFT_TOLERANCE`] of their
/// scale over the last [`DRIFT_WINDOW`] of `history`.
fn drift(names: &[String], history: &[(f64, &[f64])]) -> Vec<Drift> {
    let (Some(first), Some(last)) = (history.first(), history.last()) else {
        return Vec::new();
    };
    let from = last.0 - DRIFT_WINDOW * (last.0 - first.0);
    let Some(start) = history.iter().find(|(t, _)| *t >= from) else {
        return Vec::new();
    };
    let change: Vec<f64> = last.1.iter().zip(start.1).map(|(e, b)| e - b).collect();
    let mut drifting = drift_of_change(names, last.1, &change);
    for d in &mut drifting {
        if let Some(spread) = wander(history, d.index, d.tolerance) {
            d.wanders = true;
            d.spread = Some(spread);
        }
    }
    drifting
}

/// Whether θ̂ᵢ, which changed by more than `tolerance` over the last tenth
/// of `history`, wanders: over the run's last half (fit by a line), the
/// line's own change over a tenth is within `tolerance` (no trend), the
/// scatter about the line keeps its size (its RMS over the half's second
/// half within a factor 2 of that over its first: not a ringing that dies
/// away, nor a late jump), and
/// θ̂ᵢ crosses the line in at least [`WANDER_TENTHS`] of the half's five
/// tenths (not one late jump). Then the change is fluctuation, as noise at
/// a fixed gain, or a large gain's following of the data, keeps up: a
/// longer run does not settle it. Returns the RMS about the line; `None`
/// otherwise, or with fewer than 20 points in the half to say.
fn wander(history: &[(f64, &[f64])], i: usize, tolerance: f64) -> Option<f64> {
    let (t0, t1) = (history.first()?.0, history.last()?.0);
    let half = 0.5 * (t0 + t1);
    let late: Vec<(f64, f64)> = history
        .iter()
        .filter(|(t, _)| *t >= half)
        .filter_map(|(t, v)| v.get(i).map(|v| (*t, *v)))
        .collect();
    if late.len() < 20 || t1.partial_cmp(&half) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let k = late.len() as f64;
    let (tm, vm) = late
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, v)| (a + t / k, b + v / k));
    let (stt, stv) = late.iter().fold((0.0, 0.0), |(a, b), (t, v)| {
        (a + (t - tm) * (t - tm), b + (t - tm) * (v - vm))
    });
    let slope = if stt > 0.0 { stv / stt } else { return None };
    // A trend (or a NaN) over a tenth beyond the tolerance: a drift.
    let trend = slope.abs() * DRIFT_WINDOW * (t1 - t0);
    if !matches!(
        trend.partial_cmp(&tolerance),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    ) {
        return None;
    }
    let off = |(t, v): &(f64, f64)| v - vm - slope * (t - tm);
    let rms = |part: &[(f64, f64)]| {
        (part.iter().map(|p| off(p).powi(2)).sum::<f64>() / part.len().max(1) as f64).sqrt()
    };
    let (early, later) = late.split_at(late.len() / 2);
    let (early, later) = (rms(early), rms(later));
    if !(0.5 * early <= later && later <= 2.0 * early) {
        return None;
    }
    let mut tenths = [false; 5];
    for w in late.windows(2) {
        if off(&w[0]) * off(&w[1]) < 0.0 {
            let at = ((w[1].0 - half) / (t1 - half) * 5.0) as usize;
            tenths[at.min(4)] = true;
        }
    }
    let crossed = tenths.iter().filter(|c| **c).count();
    (crossed >= WANDER_TENTHS).then(|| rms(&late))
}

/// The parameters whose `change` exceeds [`DRIFT_TOLERANCE`] of their scale
/// max(|θ̂ᵢ|, [`DRIFT_FLOOR`]·max|θ̂|), θ̂ = `end`.
fn drift_of_change(names: &[String], end: &[f64], change: &[f64]) -> Vec<Drift> {
    let scale = end.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    end.iter()
        .zip(change)
        .enumerate()
        .filter_map(|(i, (end, &change))| {
            let tol = DRIFT_TOLERANCE * end.abs().max(DRIFT_FLOOR * scale);
            (change.abs() > tol).then(|| Drift {
                name: names.get(i).cloned().unwrap_or_else(|| format!("θ{i}")),
                change,
                wanders: false,
                spread: None,
                index: i,
                tolerance: tol,
            })
        })
        .collect()
}

/// The lines of the text report.
pub fn print(r: &Identifiability) {
    for line in report_lines(r) {
        println!("{line}");
    }
}

/// The text report's lines: the Gram matrix's summary, one line per poorly
/// excited eigenspace, the warning.
fn report_lines(r: &Identifiability) -> Vec<String> {
    let cond = r.condition.map_or("∞".to_string(), |c| format!("{c:.3e}"));
    let mut lines = vec![format!(
        "  identifiability: Gram λ_min {:.3e}, λ_max {:.3e}, condition {cond}, rank {} of {}",
        r.lambda_min, r.lambda_max, r.rank, r.p
    )];
    // The directions of one repeated eigenvalue share their parameters (the
    // shares are the eigenspace's): one line for them, not one each.
    for group in r.poorly_excited.chunk_by(|a, b| a.cluster == b.cluster) {
        let on: Vec<String> = group[0]
            .parameters
            .iter()
            .map(|(n, s)| format!("{n} {:.0} %", 100.0 * s))
            .collect();
        let lambda = match group {
            [one] => format!("λ {:.3e}", one.eigenvalue),
            [first, .., last] => format!(
                "{} directions, λ {:.3e} to {:.3e},",
                group.len(),
                first.eigenvalue,
                last.eigenvalue
            ),
            [] => continue,
        };
        lines.push(format!("    poorly excited: {lambda} on {}", on.join(", ")));
    }
    if let Some(w) = &r.warning {
        lines.push(format!("  WARNING: {w}"));
    }
    lines
}

/// θ̂ against an independent fit of the same data: the equation-error least
/// squares of ẋ = f₀(z) + Φ(z)θ over every interval the identifier crossed,
/// ẋ read as (xₖ₊₁ − xₖ)/Δt against Φ at the interval's midpoint
/// z̄ = (zₖ + zₖ₊₁)/2. The midpoint keeps the measurement noise of z̄
/// uncorrelated with that of the difference, so the fit is not biased by it;
/// it does not depend on the law, its gain, A_m or θ̂(0). A θ̂ far from it, by
/// many of its standard errors and by a share of the parameter's size, has
/// not reached what the data say: a gain too small for the record (θ̂ never
/// left θ̂(0) while a fast A_m kept ε at the noise), a projection that
/// excludes the plant, or a gain so large that θ̂ follows the noise.
///
/// Every parameterisation of the files has f₀ and Φ linear in z = (x, u)
/// (f₀ = [A₀ B₀]·z, Φ(z) = Σₐ zₐΦ(eₐ)), so the sums are moments of z̄ and of
/// z̄ with the residual r = Δx − f₀(z̄)Δt, (n + m)·(n + m + n) products an
/// interval, and as many again for the same moments one interval apart.
///
/// Those lag-one moments are for the standard errors. Measurement noise n
/// enters each residual as nₖ₊₁ − nₖ, so residuals one interval apart are
/// correlated (by −½ for white noise), and the white-residual formula
/// σ²(ΣΦᵀΦ)⁻¹ misses that Σ Φₖᵀ(nₖ₊₁ − nₖ) nearly cancels over a smooth Φ:
/// it came out 70 times the actual spread on a noisy one-state record. The
/// standard errors are instead the sandwich G⁻¹ M G⁻¹ with the residuals'
/// variance and lag-one covariance per state (a Newey–West estimate with
/// one lag at full weight, exact for the moving average of order one that
/// white measurement noise and white equation noise give; the correlation
/// is held to [−½, ½], the range of such a process, which also keeps M
/// positive semi-definite).
#[derive(Debug, Clone)]
pub struct EquationError {
    n: usize,
    /// u over an interval read as its value at the start (held, as a
    /// zero-order hold applies it) instead of the midpoint.
    held_inputs: bool,
    /// [A₀ B₀], n × d.
    known: DMatrix<f64>,
    /// Its nonzero entries (row i, column a, value): the full forms have
    /// few (B₀ alone, or none).
    known_nonzeros: Vec<(usize, usize, f64)>,
    /// Σ z̄ z̄ᵀ Δt².
    zz: Moments,
    /// Σ z̄ₐ Δt rᵢ, d × n (column-major: entry (a, i) at a + d·i).
    zr: Vec<f64>,
    /// Σ rᵢ², per state.
    rr: Vec<f64>,
    /// The lag-one moments over consecutive intervals k, k + 1 (ζ = z̄Δt):
    /// Σ ζₖ ζₖ₊₁ᵀ (d × d, row-major), Σ ζₖ₊₁,ₐ rₖ,ᵢ and Σ ζₖ,ₐ rₖ₊₁,ᵢ (both
    /// d × n as `zr`), Σ rₖ,ᵢ rₖ₊₁,ᵢ, and the pairs summed.
    zz1: Vec<f64>,
    rz1: Vec<f64>,
    zr1: Vec<f64>,
    rr1: Vec<f64>,
    pairs: usize,
    /// ζ and r of the last interval added, while the next one follows it
    /// (`None` after a gap, a restart or a skipped interval).
    last: Option<Vec<f64>>,
    /// Σ r and Σ ζ over consecutive blocks of `block_len` intervals, n + d
    /// values a block (the last block filling): the residuals' long-run
    /// variance is read off their sums at the end. Between [`FIT_BLOCKS`]
    /// and twice that many blocks; when full, neighbours merge and the
    /// length doubles.
    blocks: Vec<f64>,
    block_len: usize,
    in_block: usize,
    /// Per state: Σ x, Σ x², Σ (Δx)² and Σ Δxₖ Δxₖ₊₁ (over the `pairs`),
    /// for the sampling's share of the fit's own error.
    x1: Vec<f64>,
    x2: Vec<f64>,
    dx2: Vec<f64>,
    dx_lag: Vec<f64>,
    /// Σ Δt² over the intervals added.
    dt2: f64,
    /// Per input: Σ u, Σ u², Σ (Δu)².
    u1: Vec<f64>,
    u2: Vec<f64>,
    du2: Vec<f64>,
    /// Intervals added.
    intervals: usize,
    /// z̄ and r of the interval being added (no allocation an interval).
    z: Vec<f64>,
    r: Vec<f64>,
}

/// An equation-error least-squares solution ([`EquationError::solve`]).
struct Solved {
    /// G's Cholesky factor.
    chol: nalgebra::linalg::Cholesky<f64, nalgebra::Dyn>,
    theta: DVector<f64>,
    /// Equations less parameters.
    dof: usize,
    /// Σ|r − ΦθΔt|².
    ss: f64,
}

/// The equation-error fit twice, with the inputs read at each interval's
/// midpoint and as held at its start, of which the report takes the one with
/// the smaller residual sum of squares: what u does between samples is not
/// in the log, and the wrong reading biases the fit. A smooth u is the
/// midpoint's (its error is O(Δt²)); a held one (a PRBS, a value set per
/// sample, a step) jumps at a sample and is constant before it, which the
/// midpoint halves: on an oscillator under a PRBS the midpoint fit put the
/// damping 16 % off while θ̂ was within 2 % of the plant, and blamed θ̂.
///
/// Both are summed only until one fits clearly better: from 1024 intervals
/// on, at every doubling of their count, the two are solved and one whose
/// residual sum of squares is more than [`FIT_READING_MARGIN`] times the
/// other's is dropped (with p above [`FIT_READING_CHECK_P`] the solves are
/// left to the end). Each keeps its sums from the first interval, so the one
/// kept is what it would have been alone.
#[derive(Debug, Clone)]
pub struct LeastSquaresFit {
    /// `None` once dropped.
    midpoint: Option<EquationError>,
    /// `None` without inputs, where the two readings are one, or once dropped.
    held: Option<EquationError>,
    /// The regressor basis Φₐ, for the solves along the run.
    basis: Vec<DMatrix<f64>>,
    /// The count of intervals at which the two are next compared.
    next_check: usize,
}

/// A reading of the inputs is dropped along the run when its residual sum of
/// squares is more than this many times the other's ([`LeastSquaresFit`]).
pub const FIT_READING_MARGIN: f64 = 1.25;

/// Above this many parameters the two readings are compared only at the end
/// (a solve costs p³/3).
pub const FIT_READING_CHECK_P: usize = 512;

impl LeastSquaresFit {
    /// The fits of a model whose known part is `known` = [A₀ B₀], with the
    /// regressor basis Φₐ = Φ(eₐ) of its parameterisation.
    pub fn new(known: DMatrix<f64>, basis: Vec<DMatrix<f64>>) -> Self {
        let held =
            (known.ncols() > known.nrows()).then(|| EquationError::with_held_inputs(known.clone()));
        Self {
            midpoint: Some(EquationError::new(known)),
            held,
            basis,
            next_check: 1024,
        }
    }

    /// [`EquationError::add`] to each reading still kept.
    pub fn add(&mut self, start: (&[f64], &[f64]), end: (&[f64], &[f64]), dt: f64) {
        for fit in [&mut self.midpoint, &mut self.held].into_iter().flatten() {
            fit.add(start, end, dt);
        }
        if let (Some(mid), Some(_)) = (&self.midpoint, &self.held) {
            if mid.intervals >= self.next_check {
                self.next_check = self.next_check.saturating_mul(2);
                self.compare();
            }
        }
    }

    /// Drops the reading that fits clearly worse, if one does.
    fn compare(&mut self) {
        let p = self.basis.first().map_or(0, DMatrix::ncols);
        if p > FIT_READING_CHECK_P {
            return;
        }
        let ss = |f: &Option<EquationError>| {
            f.as_ref()
                .and_then(|f| f.solve(&self.basis, p, false))
                .map(|s| s.ss)
        };
        match (ss(&self.midpoint), ss(&self.held)) {
            (Some(mid), Some(held)) if held > FIT_READING_MARGIN * mid => self.held = None,
            (Some(mid), Some(held)) if mid > FIT_READING_MARGIN * held => self.midpoint = None,
            _ => {}
        }
    }

    /// [`EquationError::interrupt`] to each reading still kept.
    pub fn interrupt(&mut self) {
        for fit in [&mut self.midpoint, &mut self.held].into_iter().flatten() {
            fit.interrupt();
        }
    }

    /// The report of the reading that fits better ([`EquationError::report`]).
    pub fn report(
        &self,
        basis: &[DMatrix<f64>],
        theta_hat: &[f64],
        names: &[String],
    ) -> Option<FitReport> {
        let p = theta_hat.len();
        // The residuals as they are: the noise correction, the same for both
        // readings, would only blur their comparison.
        let ss = |f: &EquationError| f.solve(basis, p, false).map(|s| s.ss);
        // Held only when it fits clearly better: a smooth input read as held
        // biases the fit by O(Δt), and one step in an otherwise smooth input
        // (an input switched off) had tipped a near tie that way.
        let chosen = match (&self.midpoint, &self.held) {
            (Some(mid), Some(held)) => match (ss(mid), ss(held)) {
                (Some(a), Some(b)) if a > FIT_READING_MARGIN * b => held,
                (None, Some(_)) => held,
                _ => mid,
            },
            (Some(only), None) | (None, Some(only)) => only,
            (None, None) => return None,
        };
        chosen.report(basis, theta_hat, names)
    }
}

/// The warning for states that carry nothing above their measurement noise
/// (`quiet`, from [`crate::prediction::PredictionTrack::noise_only`]) and
/// the parameters only they multiply (each Φ(eₐ) of `basis`, one per entry of
/// z = (x, u), is zero in a parameter's column for every other entry):
/// neither the identifier nor a least-squares fit can learn those parameters
/// from the record, yet θ̂ and the fit can both look settled and agree (noise
/// regressed on its own differences gives about 0, whatever the plant's
/// value). `None` when no such state multiplies a parameter alone.
pub fn noise_only_warning(
    quiet: &[crate::prediction::NoiseOnly],
    basis: &[DMatrix<f64>],
    (states, names): (&[String], &[String]),
) -> Option<String> {
    let carried_by = |a: usize, k: usize| basis[a].column(k).iter().any(|v| *v != 0.0);
    let mut lines = Vec::new();
    for q in quiet.iter().filter(|q| q.state < basis.len()) {
        let a = q.state;
        let alone: Vec<&str> = (0..basis[a].ncols())
            .filter(|&k| carried_by(a, k) && (0..basis.len()).all(|b| b == a || !carried_by(b, k)))
            .filter_map(|k| names.get(k).map(String::as_str))
            .collect();
        if !alone.is_empty() {
            lines.push(format!(
                "{} (RMS {:.3e}, noise {:.3e}): {}",
                states.get(a).map_or("?", String::as_str),
                q.rms,
                q.noise,
                alone.join(", ")
            ));
        }
    }
    (!lines.is_empty()).then(|| {
        format!(
            "states that carry no signal above their measurement noise estimated from the data, and the parameters only they multiply: {}; the record does not identify those parameters, whatever θ̂ and the least-squares fit say (an input or a start that excites those states)",
            lines.join("; ")
        )
    })
}

/// The fit is corrected for the noise in its regressors only on data that
/// change by at most this share ρ² of their spread from sample to sample
/// (ωΔt ≤ 0.3): beyond, the differences do not tell noise from signal.
pub const FIT_SMOOTH: f64 = 0.1;

/// The most the share allowed for the fit's comparison widens by for noise
/// in the regressors it did not take out.
pub const FIT_NOISE_SHARE_CAP: f64 = 0.25;

/// The fit's residual sums are kept over this many blocks of the run, up to
/// twice as many (`EquationError`): their scatter is the residuals'
/// long-run variance, to within about 1/√16 = 25 % of itself.
pub const FIT_BLOCKS: usize = 16;

/// θ̂ᵢ disagrees with the fit when it is more than this many of the fit's
/// standard errors from it…
pub const FIT_STANDARD_ERRORS: f64 = 5.0;

/// …and more than this share of the parameter's size, max(|θᵢ|, 0.1·max|θ|)
/// of the fit, or more than ρ²/3 of it for data that change by a share ρ of
/// their spread from sample to sample (ρ = RMS Δx / RMS(x − x̄), about ωΔt
/// for a signal of frequency ω): the midpoint difference biases the fit by
/// about (ωΔt)²/12, 12 % of an entry on the oscillator at ωΔt = 1.2.
pub const FIT_SHARE: f64 = 0.05;

/// The fit and its comparison with θ̂ (`summary.json`'s `least_squares_fit`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FitReport {
    /// The equation-error least-squares estimate of θ.
    pub theta: Vec<f64>,
    /// Its standard errors, from the residuals' variance, lag-one covariance
    /// and long-run variance by state (see [`EquationError`]).
    pub standard_errors: Vec<f64>,
    /// How the fit read the inputs over an interval: `"midpoint"` (a
    /// smooth u) or `"held"` (u at the interval's start, as a zero-order
    /// hold or a step between samples applies it), whichever fits the data
    /// better: at the end of the run, or along it once one fits clearly
    /// worse ([`LeastSquaresFit`]).
    pub inputs: &'static str,
    /// The parameters whose θ̂ is far from the fit.
    pub disagree: Vec<String>,
    /// The parameters the record determines only to a standard error above
    /// [`FIT_RESOLUTION`] of their size: whatever θ̂ is, the data do not
    /// pin it down.
    pub poorly_determined: Vec<String>,
    /// The warning, when some disagree or are poorly determined.
    pub warning: Option<String>,
}

/// A parameter whose fit has a standard error above this share of its size
/// max(|θᵢ|, [`DRIFT_FLOOR`]·max|θ|) is poorly determined by the record:
/// its interval at two standard errors spans its own size.
pub const FIT_RESOLUTION: f64 = 0.5;

impl EquationError {
    /// The fit of a model whose known part is `known` = [A₀ B₀] (n × (n + m)).
    pub fn new(known: DMatrix<f64>) -> Self {
        let (n, d) = known.shape();
        let mut known_nonzeros = Vec::new();
        for a in 0..d {
            for i in 0..n {
                if known[(i, a)] != 0.0 {
                    known_nonzeros.push((i, a, known[(i, a)]));
                }
            }
        }
        Self {
            n,
            held_inputs: false,
            known,
            known_nonzeros,
            zz: Moments::new(d),
            zr: vec![0.0; d * n],
            rr: vec![0.0; n],
            zz1: vec![0.0; d * d],
            rz1: vec![0.0; d * n],
            zr1: vec![0.0; d * n],
            rr1: vec![0.0; n],
            pairs: 0,
            last: None,
            blocks: Vec::new(),
            block_len: 1,
            in_block: 0,
            x1: vec![0.0; n],
            x2: vec![0.0; n],
            dx2: vec![0.0; n],
            dx_lag: vec![0.0; n],
            dt2: 0.0,
            u1: vec![0.0; d - n],
            u2: vec![0.0; d - n],
            du2: vec![0.0; d - n],
            intervals: 0,
            z: vec![0.0; d],
            r: vec![0.0; n],
        }
    }

    /// Adds the interval of `dt` from (x₀, u₀) to (x₁, u₁); a non-finite one adds nothing.
    pub fn add(&mut self, (x0, u0): (&[f64], &[f64]), (x1, u1): (&[f64], &[f64]), dt: f64) {
        let (n, d) = (self.n, self.known.ncols());
        if x0.len() != n || x1.len() != n || u0.len() + n != d || u1.len() + n != d {
            self.last = None;
            return;
        }
        let (z, r) = (&mut self.z, &mut self.r);
        for (k, v) in z.iter_mut().enumerate() {
            *v = if k < n {
                0.5 * (x0[k] + x1[k])
            } else if self.held_inputs {
                u0[k - n]
            } else {
                0.5 * (u0[k - n] + u1[k - n])
            };
        }
        for ((ri, a), b) in r.iter_mut().zip(x0).zip(x1) {
            *ri = b - a;
        }
        for &(i, a, v) in &self.known_nonzeros {
            r[i] -= v * z[a] * dt;
        }
        let all_finite = |v: &[f64]| v.iter().fold(true, |ok, v| ok & v.is_finite());
        if !(dt.is_finite() & all_finite(z) & all_finite(r)) {
            self.last = None;
            return;
        }
        self.zz.add(&z[..n], &z[n..], dt * dt);
        for (column, &ri) in self.zr.chunks_exact_mut(d).zip(r.iter()) {
            let w = ri * dt;
            for (c, &za) in column.iter_mut().zip(z.iter()) {
                *c += za * w;
            }
        }
        for (s, v) in self.rr.iter_mut().zip(r.iter()) {
            *s += v * v;
        }
        // ζ = z̄Δt in place: z is rewritten on the next interval.
        z.iter_mut().for_each(|v| *v *= dt);
        let mut last = self.last.take().unwrap_or_default();
        if last.len() == d + 2 * n {
            let (z0, rest) = last.split_at(d);
            let (r0, dx0) = rest.split_at(n);
            for ((s, &a), (&b0, &b1)) in self.dx_lag.iter_mut().zip(dx0).zip(x0.iter().zip(x1)) {
                *s += a * (b1 - b0);
            }
            for (row, &a) in self.zz1.chunks_exact_mut(d).zip(z0) {
                for (c, &b) in row.iter_mut().zip(z.iter()) {
                    *c += a * b;
                }
            }
            for (i, (&ri0, &ri1)) in r0.iter().zip(r.iter()).enumerate() {
                let (rz1, zr1) = (
                    &mut self.rz1[d * i..d * (i + 1)],
                    &mut self.zr1[d * i..d * (i + 1)],
                );
                for a in 0..d {
                    rz1[a] += z[a] * ri0;
                    zr1[a] += z0[a] * ri1;
                }
                self.rr1[i] += ri0 * ri1;
            }
            self.pairs += 1;
        }
        last.clear();
        last.extend_from_slice(z);
        last.extend_from_slice(r);
        last.extend(x0.iter().zip(x1).map(|(a, b)| b - a));
        self.last = Some(last);
        self.add_to_block(n, d);
        for (((s1, s2), sd), (&a, &b)) in self
            .x1
            .iter_mut()
            .zip(self.x2.iter_mut())
            .zip(self.dx2.iter_mut())
            .zip(x0.iter().zip(x1))
        {
            *s1 += b;
            *s2 += b * b;
            *sd += (b - a) * (b - a);
        }
        self.dt2 += dt * dt;
        for (((s1, s2), sd), (&a, &b)) in self
            .u1
            .iter_mut()
            .zip(self.u2.iter_mut())
            .zip(self.du2.iter_mut())
            .zip(u0.iter().zip(u1))
        {
            *s1 += b;
            *s2 += b * b;
            *sd += (b - a) * (b - a);
        }
        self.intervals += 1;
    }

    /// M, the covariance of the fit's score Σₖ Φₖᵀ eₖ Δt at `theta` (eₖ
    /// the residuals r − Φ(z̄)θΔt), summed over the states i (φₖᵢ = row i of
    /// ΦₖΔt, Gᵢ = Σₖ φₖᵢφₖᵢᵀ, Hᵢ = Σₖ (φₖᵢφₖ₊₁,ᵢᵀ + φₖ₊₁,ᵢφₖᵢᵀ)/2):
    ///
    /// M = Σᵢ λᵢ Gᵢ + 2δᵢ (Gᵢ − Hᵢ),
    ///
    /// for residuals whose correlation is short against the regressor's
    /// variation (λᵢ their long-run variance, Σ over all lags) plus the
    /// difference of white noise of variance δᵢ (measurement noise, which
    /// gives residuals one interval apart a covariance of −δᵢ and Gᵢ − Hᵢ =
    /// Σ (φₖ₊₁ − φₖ)(φₖ₊₁ − φₖ)ᵀ/2 and the ends, the small sum it leaves).
    ///
    /// λᵢ has two estimates: γ₀ + 2γ₁ from the residuals' variance γ₀ and
    /// lag-one covariance γ₁ (exact for white equation noise plus white
    /// measurement noise, δ = −γ₁ with ρ held to [−½, ½]; its own error
    /// about γ₀√(6/K) over K intervals), and one from the residuals' sums
    /// over the blocks, whose neighbours' cross terms cancel the shared
    /// noise at the boundaries (error about 2(λ/√B + 2δ√B/K) over B
    /// blocks). Under measurement noise λ is small against γ₀ and only the
    /// blocks resolve it; under white equation noise γ₀ + 2γ₁ is the
    /// sharper. The one with the smaller error is taken. Both come from the
    /// moments: eᵢ = rᵢ − Cᵢζ with Cᵢₐ = (Φₐθ)ᵢ.
    fn score_covariance(
        &self,
        basis: &[DMatrix<f64>],
        theta: &DVector<f64>,
        dof: usize,
    ) -> DMatrix<f64> {
        let (n, d) = (self.n, self.known.ncols());
        let p = theta.len();
        let c: Vec<DVector<f64>> = basis[..d].iter().map(|phi| phi * theta).collect();
        let zz = self.zz.settled();
        let zz = |a: usize, b: usize| zz[a.min(b) * d + a.max(b)];
        let zz1 = |a: usize, b: usize| self.zz1[a * d + b];
        let intervals = self.intervals as f64;
        // Each state's share of the degrees of freedom.
        let per_state = (dof as f64 / n as f64).max(1.0);
        let width = n + d;
        let count = self.blocks.len() / width;
        // (λᵢ, δᵢ) by state; M = Σ (λᵢ + 2δᵢ)Gᵢ − 2δᵢHᵢ below.
        let mut on_g = vec![0.0; n];
        let mut on_h = vec![0.0; n];
        for i in 0..n {
            let ci = |a: usize| c[a][i];
            let (mut ss, mut lag) = (self.rr[i], self.rr1[i]);
            for a in 0..d {
                ss -= 2.0 * ci(a) * self.zr[a + d * i];
                lag -= ci(a) * (self.rz1[a + d * i] + self.zr1[a + d * i]);
                for b in 0..d {
                    ss += ci(a) * ci(b) * zz(a, b);
                    lag += ci(a) * ci(b) * zz1(a, b);
                }
            }
            let gamma0 = (ss / per_state).max(0.0);
            let gamma1 = if self.pairs > 0 {
                lag / self.pairs as f64
            } else {
                0.0
            };
            let gamma1 = gamma1.clamp(-0.5 * gamma0, 0.5 * gamma0);
            let (mut lambda, mut delta) = (gamma0 + 2.0 * gamma1, -gamma1);
            let error_lag = gamma0 * (6.0 / intervals).sqrt();
            if count >= 2 {
                let sum = |b: usize| {
                    let block = &self.blocks[b * width..(b + 1) * width];
                    block[i] - (0..d).map(|a| ci(a) * block[n + a]).sum::<f64>()
                };
                let sums: Vec<f64> = (0..count).map(sum).collect();
                let squares: f64 = sums.iter().map(|e| e * e).sum();
                let cross: f64 = sums.windows(2).map(|w| w[0] * w[1]).sum();
                // Each run of consecutive intervals leaves its two end
                // samples' noise uncancelled: 2δ a run, and the runs are
                // the intervals that do not follow another.
                let noise = delta.max(0.0);
                let runs = self.intervals.saturating_sub(self.pairs);
                let ends = 2.0 * noise * runs as f64;
                let blocked = ((squares + 2.0 * cross - ends) / intervals).max(0.0);
                // The blocks' error from the lag-one λ, not from their own
                // value: an estimate that came out low by chance would
                // otherwise look the sharper and be taken.
                let error_blocks = 2.0
                    * (lambda / (count as f64).sqrt()
                        + 2.0 * noise * (count as f64).sqrt() / intervals);
                if error_blocks < error_lag {
                    (lambda, delta) = (blocked, noise);
                }
            }
            on_g[i] = lambda + 2.0 * delta;
            on_h[i] = -2.0 * delta;
        }
        let nonzeros = basis_nonzeros(&basis[..d]);
        let mut m = weighted_gram(&nonzeros, zz, (n, p), Some(&on_g));
        // Hᵢ weighted: the lag-one moments and their transpose, halved.
        let lagged = weighted_gram(&nonzeros, zz1, (n, p), Some(&on_h));
        m += (&lagged + lagged.transpose()) * 0.5;
        m
    }

    /// Adds the interval's r and ζ (in `self.r`, `self.z`) to the last block,
    /// opening a new one when it is full.
    fn add_to_block(&mut self, n: usize, d: usize) {
        let width = n + d;
        if self.blocks.is_empty() || self.in_block == self.block_len {
            if self.blocks.len() == 2 * FIT_BLOCKS * width {
                // Neighbours merged: FIT_BLOCKS blocks of twice the length.
                for b in 0..FIT_BLOCKS {
                    for j in 0..width {
                        self.blocks[b * width + j] =
                            self.blocks[2 * b * width + j] + self.blocks[(2 * b + 1) * width + j];
                    }
                }
                self.blocks.truncate(FIT_BLOCKS * width);
                self.block_len *= 2;
            }
            self.blocks.resize(self.blocks.len() + width, 0.0);
            self.in_block = 0;
        }
        let at = self.blocks.len() - width;
        let block = &mut self.blocks[at..];
        for (s, v) in block.iter_mut().zip(self.r.iter().chain(self.z.iter())) {
            *s += v;
        }
        self.in_block += 1;
    }

    /// Ends the run of consecutive intervals: the next one added is not one
    /// interval after the last (a gap, a restart, an interval not added).
    pub fn interrupt(&mut self) {
        if let Some(mut last) = self.last.take() {
            // Kept for its allocation; empty means "no last interval".
            last.clear();
            self.last = Some(last);
        }
    }

    /// The fit with u read as held over each interval (see
    /// [`LeastSquaresFit`]).
    fn with_held_inputs(known: DMatrix<f64>) -> Self {
        Self {
            held_inputs: true,
            ..Self::new(known)
        }
    }

    /// The least-squares solution of p parameters from the regressor basis:
    /// G's Cholesky factor, θ, the degrees of freedom and the residual sum
    /// of squares Σ|r − ΦθΔt|², `corrected` for the noise in the regressors
    /// ([`Self::noise_in_regressors`]) or not; `None` where the data do not determine it
    /// (fewer intervals than parameters, a singular Gram matrix, sums that
    /// overflowed).
    fn solve(&self, basis: &[DMatrix<f64>], p: usize, corrected: bool) -> Option<Solved> {
        let d = self.known.ncols();
        let dof = (self.intervals * self.n).checked_sub(p)?;
        if dof == 0 || basis.len() < d {
            return None;
        }
        let mut g = self.zz.gram(basis).g;
        // b = Σₐ Φ(eₐ)ᵀ wₐ, wₐ = Σ z̄ₐ Δt r.
        let mut b = DVector::zeros(p);
        for (a, phi) in basis[..d].iter().enumerate() {
            let w = DVector::from_iterator(self.n, (0..self.n).map(|i| self.zr[a + d * i]));
            b += phi.transpose() * w;
        }
        if !(g.iter().all(|v| v.is_finite()) && b.iter().all(|v| v.is_finite())) {
            return None;
        }
        // The measurement noise in z̄ adds cₐ = ΣΔt²·σₐ²/2 to S's diagonal
        // (and, through the known part of r, −K₀ᵢₐcₐ to wₐ): taken out,
        // the fit is not pulled towards 0 by it (the bias-corrected least
        // squares). σ = 0.2 on an oscillator of RMS 0.34 had put A[1][0]
        // at −7.0 where the plant has −9 and θ̂ had −8.85, and blamed θ̂.
        let noise = self.noise_in_regressors();
        if corrected && noise.iter().any(|c| *c > 0.0) {
            let nonzeros = basis_nonzeros(&basis[..d]);
            let diagonal = |a: usize, b: usize| if a == b { noise[a] } else { 0.0 };
            let corrected = &g - weighted_gram(&nonzeros, diagonal, shape_of(basis), None);
            let mut shifted = b.clone();
            for (a, phi) in basis[..d].iter().enumerate() {
                if noise[a] > 0.0 {
                    shifted += phi.transpose() * (self.known.column(a) * noise[a]);
                }
            }
            // Kept only where the correction leaves G positive definite.
            if corrected.clone().cholesky().is_some() {
                g = (&corrected + corrected.transpose()) * 0.5;
                b = shifted;
            }
        }
        let chol = g.clone().cholesky()?;
        let theta = chol.solve(&b);
        // Σ|r|² − 2θ·b + θᵀGθ cancels to rounding on a fit that is good and
        // ill-conditioned, and may come out below 0: held at a floor of
        // 10⁻¹²·Σ|r|², so that two such fits compare as equal.
        let rr = self.rr.iter().sum::<f64>();
        let ss = (rr - 2.0 * theta.dot(&b) + theta.dot(&(&g * &theta))).max(1e-12 * rr);
        Some(Solved {
            chol,
            theta,
            dof,
            ss,
        })
    }

    /// (ρ², ρᵤ²): the largest share ρ² = mean (Δs)²/var(x) by which a
    /// state's signal changes from one sample to the next, and the same of
    /// the inputs, about (ωΔt)² for a signal of frequency ω.
    ///
    /// The signal's mean (Δs)² is without the noise's: with a = mean (Δx)²
    /// and b = mean Δxₖ Δxₖ₊₁, a = (Δs)² + 2σ² and b ≈ (Δs)² − σ² for a
    /// smooth s under white noise, so (Δs)² ≈ (a + 2b)/3. Taken whole, a
    /// state of noise alone gave ρ² = 2 and held the share at 67 %, so a θ̂
    /// at 40 % of the plant's A[1][0] passed as agreeing. An input's
    /// differences are taken whole: a held input (a PRBS, a value per sample)
    /// changes within the interval in a way the midpoint does not follow,
    /// and its jumps are no noise (a random input held per sample biased the
    /// midpoint fit of an oscillator's damping by 16 %).
    fn sampling(&self) -> (f64, f64) {
        let count = self.intervals as f64;
        let share = |spread: f64, signal: f64| {
            if spread > 0.0 {
                signal * count / spread
            } else {
                0.0
            }
        };
        let states = (0..self.n)
            .map(|i| {
                let spread = self.x2[i] - self.x1[i] * self.x1[i] / count;
                let a = self.dx2[i] / count;
                let b = if self.pairs > 0 {
                    self.dx_lag[i] / self.pairs as f64
                } else {
                    a
                };
                share(spread, ((a + 2.0 * b) / 3.0).max(0.0))
            })
            .fold(0.0f64, f64::max);
        let inputs = (0..self.u1.len())
            .map(|j| {
                share(
                    self.u2[j] - self.u1[j] * self.u1[j] / count,
                    self.du2[j] / count,
                )
            })
            .fold(0.0f64, f64::max);
        (states, inputs)
    }

    /// cₐ = ΣΔt²·σₐ²/2 for each entry of z: the variance the measurement
    /// noise of the states gives the midpoints z̄ (σₐ² = (a − b)/3 from the
    /// mean (Δx)² a and the mean Δxₖ Δxₖ₊₁ b, exact for white noise on a
    /// smooth signal), at most half of Sₐₐ (a state of noise alone is
    /// another warning's); 0 for the inputs, which are taken as set, not
    /// measured. All 0 on data that change by more than [`FIT_SMOOTH`] of
    /// their spread from sample to sample (ρ², [`Self::sampling`]): there a
    /// signal's fast part looks like noise to the differences (a 1.6 rad a
    /// sample input had the correction put a fit further off).
    fn noise_in_regressors(&self) -> Vec<f64> {
        if self.corrects_noise() {
            self.noise_estimate()
        } else {
            vec![0.0; self.known.ncols()]
        }
    }

    /// Whether the data are smooth enough against their sampling for the
    /// noise correction ([`FIT_SMOOTH`]).
    fn corrects_noise(&self) -> bool {
        let (states, inputs) = self.sampling();
        states.max(inputs) <= FIT_SMOOTH
    }

    /// cₐ of [`Self::noise_in_regressors`] whether or not the data are
    /// smooth enough to take it out.
    fn noise_estimate(&self) -> Vec<f64> {
        let d = self.known.ncols();
        let count = self.intervals as f64;
        let zz = self.zz.settled();
        (0..d)
            .map(|a| {
                if a >= self.n || self.pairs == 0 || count == 0.0 {
                    return 0.0;
                }
                let mean_sq = self.dx2[a] / count;
                let lag = self.dx_lag[a] / self.pairs as f64;
                let sigma2 = ((mean_sq - lag) / 3.0).max(0.0);
                let c = self.dt2 * sigma2 / 2.0;
                c.min(0.5 * zz[a * d + a]).max(0.0)
            })
            .collect()
    }

    /// The fit against θ̂ (`theta_hat`, named `names`), from the regressor
    /// basis Φₐ = Φ(eₐ); `None` where the data do not determine it (fewer
    /// intervals than parameters, a singular Gram matrix, sums that overflowed).
    pub fn report(
        &self,
        basis: &[DMatrix<f64>],
        theta_hat: &[f64],
        names: &[String],
    ) -> Option<FitReport> {
        let p = theta_hat.len();
        let Solved {
            chol, theta, dof, ..
        } = self.solve(basis, p, true)?;
        let inverse = chol.inverse();
        let m = self.score_covariance(basis, &theta, dof);
        // diag(G⁻¹ M G⁻¹): row i of G⁻¹ against column i of M G⁻¹.
        let mg = &m * &inverse;
        let se: Vec<f64> = (0..p)
            .map(|i| {
                inverse
                    .row(i)
                    .dot(&mg.column(i).transpose())
                    .max(0.0)
                    .sqrt()
            })
            .collect();
        if !theta.iter().chain(&se).all(|v| v.is_finite()) {
            return None;
        }
        let largest = theta.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let (rho2, rho2_inputs) = self.sampling();
        // Read as held, the inputs' jumps are followed exactly.
        let rho2_inputs = if self.held_inputs { 0.0 } else { rho2_inputs };
        // Where the noise in the regressors was not taken out (data too fast
        // for their sampling to tell it), the share it pulls the fit by:
        // cₐ/Sₐₐ, its part of a state's second moment (σ = 0.2 under a
        // random input per sample had the fit at −3.5 for −4, and θ̂ at −3.81
        // was blamed).
        let uncorrected = if self.corrects_noise() {
            0.0
        } else {
            let zz = self.zz.settled();
            let d = self.known.ncols();
            self.noise_estimate()
                .iter()
                .enumerate()
                .map(|(a, c)| {
                    let s = zz[a * d + a];
                    if s > 0.0 {
                        c / s
                    } else {
                        0.0
                    }
                })
                .fold(0.0f64, f64::max)
        };
        // Capped: on data too fast for their sampling the estimate also
        // takes the signal's fast part for noise.
        let share = FIT_SHARE
            .max(rho2.max(rho2_inputs) / 3.0)
            .max((2.0 * uncorrected).min(FIT_NOISE_SHARE_CAP));
        let name = |i: usize| names.get(i).cloned().unwrap_or_else(|| format!("θ{i}"));
        let far: Vec<usize> = (0..p)
            .filter(|&i| {
                let gap = (theta_hat[i] - theta[i]).abs();
                let size = theta[i].abs().max(DRIFT_FLOOR * largest);
                gap > FIT_STANDARD_ERRORS * se[i] && gap > share * size
            })
            .collect();
        let loose: Vec<usize> = (0..p)
            .filter(|&i| se[i] > FIT_RESOLUTION * theta[i].abs().max(DRIFT_FLOOR * largest))
            .collect();
        let loose_warning = (!loose.is_empty()).then(|| {
            let listed: Vec<String> = loose
                .iter()
                .take(6)
                .map(|&i| format!("{} {:.4e} ± {:.1e}", name(i), theta[i], se[i]))
                .collect();
            format!(
                "the record determines some parameters only to a standard error above half their size ({}{}, least-squares fit): θ̂ is not pinned down there, however settled it looks (more excitation, less noise or a longer record)",
                listed.join("; "),
                if loose.len() > 6 { format!("; {} more", loose.len() - 6) } else { String::new() }
            )
        });
        let far_warning = (!far.is_empty()).then(|| {
            let listed: Vec<String> = far
                .iter()
                .take(6)
                .map(|&i| {
                    format!(
                        "{} = {:.4e} where the fit gives {:.4e} ± {:.1e}",
                        name(i),
                        theta_hat[i],
                        theta[i],
                        se[i]
                    )
                })
                .collect();
            format!(
                "θ̂ disagrees with a least-squares fit of the same data ({}{}): the identifier has not reached what the data say (a gain too small for the record, a projection, dead zone or leakage (σ, e-modification) that keeps θ̂ from the plant, or a gain so large that θ̂ follows the noise), or the plant is not in the model; compare with `adaptid validate`",
                listed.join("; "),
                if far.len() > 6 { format!("; {} more", far.len() - 6) } else { String::new() }
            )
        });
        let warning = match (far_warning, loose_warning) {
            (Some(a), Some(b)) => Some(format!("{a}; {b}")),
            (a, b) => a.or(b),
        };
        Some(FitReport {
            theta: theta.iter().copied().collect(),
            standard_errors: se,
            inputs: if self.held_inputs { "held" } else { "midpoint" },
            disagree: far.into_iter().map(name).collect(),
            poorly_determined: loose.into_iter().map(name).collect(),
            warning,
        })
    }
}

#[cfg(test)]
mod gram_tests {
    use super::*;

    /// The trail keeps evenly spaced points, at most twice TRAIL_POINTS of
    /// them, from the first sample on; the drift read off it does not depend
    /// on how often rows are recorded: θ̂ moving over the last tenth shows.
    #[test]
    fn the_trail_keeps_evenly_spaced_points_and_shows_late_drift() {
        let mut trail = Trail::default();
        let samples = 100_000;
        // θ̂ constant until 95 % of the run, then rising by 10 %.
        let theta = |k: usize| {
            let late = (k as f64 / samples as f64 - 0.95).max(0.0);
            vec![1.0 + 2.0 * late, 2.0]
        };
        for k in 0..samples {
            trail.take(k as f64, || theta(k));
        }
        let points = trail.points();
        assert!(points.len() >= TRAIL_POINTS && points.len() < 2 * TRAIL_POINTS);
        assert_eq!(points[0].0, 0.0);
        let spacing = points[1].0 - points[0].0;
        assert!(points.windows(2).all(|w| w[1].0 - w[0].0 == spacing));
        let end = theta(samples - 1);
        let names = vec!["a".to_string(), "b".to_string()];
        let history = trail.history((samples - 1) as f64, &end);
        let drifting = drift(&names, &history);
        assert_eq!(drifting.len(), 1);
        assert_eq!(drifting[0].name, "a");
        // Two rows only (a coarse record_every) would have shown nothing.
        let first = theta(0);
        assert!(drift(&names, &[(0.0, &first), ((samples - 1) as f64, &end)]).is_empty());
    }

    /// The directions of a repeated small eigenvalue are one line of the
    /// text report (they had been one line each, the same parameters and
    /// shares repeated); summary.json keeps one entry per eigenvalue.
    #[test]
    fn a_repeated_small_eigenvalue_is_one_line_of_the_report() {
        let names: Vec<String> = (0..4).map(|j| format!("θ{j}")).collect();
        let g = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 1.0, 1e-12, 1e-12]));
        let report = Gram::from_matrix(g, 1.0).report(&names, &[]);
        assert_eq!(report.poorly_excited.len(), 2);
        let lines = report_lines(&report);
        let weak: Vec<&String> = lines
            .iter()
            .filter(|l| l.contains("poorly excited:"))
            .collect();
        assert_eq!(weak.len(), 1, "{lines:?}");
        assert!(
            weak[0].contains("2 directions") && weak[0].contains("θ2 100 %, θ3 100 %"),
            "{}",
            weak[0]
        );
        // Two distinct small eigenvalues on distinct parameters: two lines.
        let g = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 1.0, 1e-12, 1e-5]));
        let lines = report_lines(&Gram::from_matrix(g, 1.0).report(&names, &[]));
        assert_eq!(
            lines
                .iter()
                .filter(|l| l.contains("poorly excited: λ"))
                .count(),
            2,
            "{lines:?}"
        );
    }

    /// A poorly excited run whose one column is 2000 times the median's is
    /// told the units may be the cause; one whose odd column is small (as a
    /// state the run leaves unexcited is) is not, nor a well excited run.
    #[test]
    fn a_poorly_excited_run_with_one_column_far_larger_names_the_units() {
        let names: Vec<String> = (0..2).map(|j| format!("θ{j}")).collect();
        let columns: Vec<String> = ["x0", "x1", "u0"].iter().map(|c| c.to_string()).collect();
        let weak = Gram::from_matrix(DMatrix::from_row_slice(2, 2, &[1e6, 0.0, 0.0, 1.0]), 1.0);
        let mut report = weak.report(&names, &[]);
        assert!(!report.poorly_excited.is_empty());
        report.note_scales(&[1.0, 0.9, 2000.0], &columns);
        let warning = report.warning.clone().unwrap();
        assert!(warning.contains("column u0 is 2.0e3 times"), "{warning}");
        let mut small = weak.report(&names, &[]);
        small.note_scales(&[1.0, 0.9, 1e-4], &columns);
        assert!(!small.warning.unwrap().contains("times the size"));
        let fine = Gram::from_matrix(DMatrix::identity(2, 2), 1.0);
        let mut fine = fine.report(&names, &[]);
        fine.note_scales(&[1.0, 0.9, 2000.0], &columns);
        assert!(fine.warning.is_none());
    }

    /// G = I₃ ⊗ G_z, the full (A, B) form's structure, with G_z's smallest
    /// eigenvalue on z's third entry: that eigenvalue is repeated three times,
    /// and every one of its directions names the third entry of every row
    /// (θ₂, θ₅, θ₈, each with share 1), also when G is rotated within the
    /// eigenspace by a perturbation at the rounding level, which makes the
    /// solver return another basis of it.
    #[test]
    fn a_repeated_eigenvalue_names_its_whole_eigenspace() {
        let names: Vec<String> = (0..9).map(|j| format!("θ{j}")).collect();
        let gz = DMatrix::from_row_slice(3, 3, &[10.0, 1.0, 0.0, 1.0, 8.0, 0.0, 0.0, 0.0, 1e-4]);
        let mut g = DMatrix::zeros(9, 9);
        for b in 0..3 {
            g.view_mut((3 * b, 3 * b), (3, 3)).copy_from(&gz);
        }
        let mut turned = g.clone();
        for (i, j) in [(2, 5), (5, 8), (2, 8)] {
            turned[(i, j)] = 1e-13;
            turned[(j, i)] = 1e-13;
        }
        for g in [g, turned] {
            let report = Gram::from_matrix(g, 1.0).report_change(&names, &[1.0; 9], &[0.0; 9]);
            assert_eq!(report.poorly_excited.len(), 3);
            for d in &report.poorly_excited {
                let mut on: Vec<&str> = d.parameters.iter().map(|(n, _)| n.as_str()).collect();
                on.sort_unstable();
                assert_eq!(on, ["θ2", "θ5", "θ8"], "{:?}", d.parameters);
                for (_, share) in &d.parameters {
                    assert!((share - 1.0).abs() < 1e-9, "{share}");
                }
            }
        }
    }

    /// G from the moments is Σ ΦᵀΦ·dt summed sample by sample, for a
    /// regressor linear in z = (x, u) with zeros in every pattern (a zero
    /// basis matrix, a lone entry, an input that feeds no parameter), to
    /// rounding: each entry sums 40 samples of products of at most n = 3
    /// terms in another order, so 64 ulps of the largest entry covers it;
    /// and exactly symmetric.
    #[test]
    fn the_gram_of_the_moments_is_the_sum_of_the_products() {
        let (n, m, p) = (3, 2, 5);
        let mut basis: Vec<DMatrix<f64>> = (0..n + m)
            .map(|a| DMatrix::from_fn(n, p, |i, j| ((3 * a + 5 * i + 7 * j) % 11) as f64 - 5.0))
            .collect();
        basis[1] = DMatrix::zeros(n, p);
        basis[4] = DMatrix::from_fn(n, p, |i, j| if (i, j) == (2, 4) { 0.5 } else { 0.0 });
        let phi = |z: &[f64]| -> DMatrix<f64> {
            basis
                .iter()
                .zip(z)
                .fold(DMatrix::zeros(n, p), |acc, (b, &za)| acc + b * za)
        };
        let mut moments = Moments::new(n + m);
        let mut expected = DMatrix::<f64>::zeros(p, p);
        for k in 0..40 {
            let t = k as f64 * 0.37;
            let (x, u) = (
                [t.sin(), (2.0 * t).cos(), 0.5 - t * 0.01],
                [(0.3 * t).sin(), 0.0],
            );
            let dt = 0.01 + 0.001 * (k % 3) as f64;
            moments.add(&x, &u, dt);
            let z = [x[0], x[1], x[2], u[0], u[1]];
            let f = phi(&z);
            expected += f.transpose() * &f * dt;
        }
        // A non-finite sample adds nothing, not even to the duration.
        moments.add(&[f64::NAN, 0.0, 0.0], &[0.0, 0.0], 0.01);
        let gram = moments.gram(&basis);
        let scale = expected.amax();
        for (a, b) in gram.g.iter().zip(expected.iter()) {
            assert!(
                (a - b).abs() <= 64.0 * f64::EPSILON * scale,
                "{a} against {b}"
            );
        }
        assert_eq!(gram.g, gram.g.transpose());
        assert!((gram.duration - 0.4 - 0.001 * 39.0).abs() < 1e-12);
    }
}

#[cfg(test)]
mod wander_tests {
    use super::*;
    use adaptid_core::noise::GaussianNoise;

    /// The drift report of one parameter whose value at t ∈ [0, 100] (400
    /// points) is `value(t, noise)`, `noise` a fresh N(0, 1) draw.
    fn drifting(seed: u64, value: impl Fn(f64, f64) -> f64) -> Vec<Drift> {
        let mut g = GaussianNoise::new(seed);
        let rows: Vec<(f64, Vec<f64>)> = (0..400)
            .map(|k| {
                let t = 100.0 * k as f64 / 399.0;
                (t, vec![value(t, g.sample())])
            })
            .collect();
        let history: Vec<(f64, &[f64])> = rows.iter().map(|(t, v)| (*t, v.as_slice())).collect();
        drift(&["a".to_string()], &history)
    }

    /// A level with correlated noise (an AR(1) of RMS 0.02 about 1, ten
    /// points' memory) wanders; a drift test that reads only the last
    /// tenth's change calls it drifting, and a longer run would not settle
    /// it. A trend of 0.02 a tenth under the same noise, an approach to the
    /// level that is still on its way, a ringing that dies away and one late
    /// jump are each still a drift.
    #[test]
    fn noise_about_a_level_wanders_and_a_trend_a_ringing_or_a_jump_do_not() {
        let ar = |seed: u64| {
            let mut g = GaussianNoise::new(seed);
            let mut e = 0.0;
            (0..400)
                .map(|_| {
                    e = 0.9 * e + 0.02 * (1.0f64 - 0.81).sqrt() * g.sample();
                    e
                })
                .collect::<Vec<f64>>()
        };
        let mut wandered = 0;
        let mut listed = 0;
        for seed in 0..20 {
            let e = ar(seed);
            let d = drifting(0, |t, _| 1.0 + e[(t / 100.0 * 399.0).round() as usize]);
            if let Some(d) = d.first() {
                listed += 1;
                wandered += usize::from(d.wanders);
                if d.wanders {
                    let spread = d.spread.unwrap();
                    assert!((0.01..0.03).contains(&spread), "{spread}");
                }
            }
        }
        // Drifting by the old test in most records, and then wandering in
        // nearly all of them.
        assert!(listed >= 10, "{listed} of 20 listed");
        assert!(wandered + 2 >= listed, "{wandered} of {listed} wander");
        type Case = (&'static str, Box<dyn Fn(f64, f64) -> f64>);
        let cases: [Case; 4] = [
            ("trend", Box::new(|t, n| 1.0 + 0.002 * t + 0.005 * n)),
            (
                "approach",
                Box::new(|t, n| 1.0 - (-t / 60.0).exp() + 0.002 * n),
            ),
            (
                "ringing",
                Box::new(|t, _| 1.0 + 0.5 * (-t / 30.0).exp() * (2.0 * t - 2.0).sin()),
            ),
            (
                "jump",
                Box::new(|t, n| 1.0 + if t > 97.0 { 0.05 } else { 0.0 } + 0.002 * n),
            ),
        ];
        for (case, value) in cases {
            let d = drifting(1, value);
            assert_eq!(d.len(), 1, "{case}: drifting");
            assert!(!d[0].wanders, "{case}: called wandering");
        }
    }
}

#[cfg(test)]
mod fit_tests {
    use super::*;
    use adaptid_core::noise::GaussianNoise;

    /// ẋ = A x + B u with A = [[0, 1], [−4, −0.2]], B = (0, 1), u = sin 1.3t.
    const A: [[f64; 2]; 2] = [[0.0, 1.0], [-4.0, -0.2]];
    const DT: f64 = 0.01;
    const INTERVALS: usize = 20_000;
    const SEEDS: u64 = 100;

    fn u(t: f64) -> f64 {
        (1.3 * t).sin()
    }

    /// A record of the plant from x(0) = (1, 0): the Crank–Nicolson
    /// recursion (I − hA/2)xₖ₊₁ = (I + hA/2)xₖ + hBūₖ + wₖ, for which the
    /// fit's midpoint equation holds exactly but for the white equation
    /// noise w (σ_w), with white measurement noise (σ_n) added to x.
    fn record(seed: u64, sigma_w: f64, sigma_n: f64) -> Vec<[f64; 3]> {
        let mut g = GaussianNoise::new(seed);
        let h = DT;
        // (I − hA/2)⁻¹ of the 2 × 2 matrix, by its adjugate.
        let m = [
            [1.0 - 0.5 * h * A[0][0], -0.5 * h * A[0][1]],
            [-0.5 * h * A[1][0], 1.0 - 0.5 * h * A[1][1]],
        ];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let solve = |r: [f64; 2]| {
            [
                (m[1][1] * r[0] - m[0][1] * r[1]) / det,
                (m[0][0] * r[1] - m[1][0] * r[0]) / det,
            ]
        };
        let mut x = [1.0, 0.0];
        let mut rows = Vec::with_capacity(INTERVALS + 1);
        for k in 0..=INTERVALS {
            let t = k as f64 * h;
            rows.push([
                x[0] + sigma_n * g.sample(),
                x[1] + sigma_n * g.sample(),
                u(t),
            ]);
            let ubar = 0.5 * (u(t) + u(t + h));
            let rhs = [
                x[0] + 0.5 * h * (A[0][0] * x[0] + A[0][1] * x[1]) + sigma_w * g.sample(),
                x[1] + 0.5 * h * (A[1][0] * x[0] + A[1][1] * x[1])
                    + h * ubar
                    + sigma_w * g.sample(),
            ];
            x = solve(rhs);
        }
        rows
    }

    /// θ = A row by row; Φ(eₐ) for z = (x₀, x₁, u), B known.
    fn basis() -> Vec<DMatrix<f64>> {
        (0..3)
            .map(|a| {
                let mut phi = DMatrix::zeros(2, 4);
                if a < 2 {
                    for i in 0..2 {
                        phi[(i, 2 * i + a)] = 1.0;
                    }
                }
                phi
            })
            .collect()
    }

    /// The fit of `rows`; with `gap`, every gap-th interval is left out
    /// (as `identify` leaves out one across a gap), breaking the run of
    /// consecutive intervals there.
    fn fit(rows: &[[f64; 3]], gap: Option<usize>) -> FitReport {
        let known = DMatrix::from_row_slice(2, 3, &[0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let mut fit = EquationError::new(known);
        for (k, w) in rows.windows(2).enumerate() {
            if gap.is_some_and(|g| k % g == g - 1) {
                fit.interrupt();
                continue;
            }
            fit.add((&w[0][..2], &w[0][2..]), (&w[1][..2], &w[1][2..]), DT);
        }
        let names: Vec<String> = (0..4).map(|j| format!("θ{j}")).collect();
        fit.report(&basis(), &[0.0; 4], &names)
            .expect("the record determines the fit")
    }

    /// Over `SEEDS` records: per parameter, the RMS of the reported standard
    /// errors over the spread of the fits about their mean.
    fn se_over_spread(sigma_w: f64, sigma_n: f64, gap: Option<usize>) -> Vec<f64> {
        let fits: Vec<FitReport> = (0..SEEDS)
            .map(|s| fit(&record(s, sigma_w, sigma_n), gap))
            .collect();
        let k = fits.len() as f64;
        (0..4)
            .map(|j| {
                let mean = fits.iter().map(|f| f.theta[j]).sum::<f64>() / k;
                let spread = (fits
                    .iter()
                    .map(|f| (f.theta[j] - mean).powi(2))
                    .sum::<f64>()
                    / (k - 1.0))
                    .sqrt();
                let se = (fits
                    .iter()
                    .map(|f| f.standard_errors[j].powi(2))
                    .sum::<f64>()
                    / k)
                    .sqrt();
                se / spread
            })
            .collect()
    }

    /// The standard errors are what the fits' spread over independent
    /// records is, within what 100 records tell a spread from (its own
    /// relative error is about 1/√200 = 7 %, so 0.75 to 1.33 is beyond
    /// three of them), under white equation noise, where the white formula
    /// is right and the lag-one part must add nothing; and under
    /// measurement noise, whose differences make the residuals of one
    /// interval and the next correlated. Taking those as white made the
    /// standard errors about 70 times too large, and a far-off θ̂ passed as
    /// agreeing. There the residuals' long-run variance (λ, a ten-thousandth
    /// of their variance here) cannot be told from zero closer than its
    /// estimate's own error, and the estimate is held at zero or above, so
    /// the standard errors may come out up to 1.6 times the spread: on the
    /// safe side, never below it.
    #[test]
    fn the_fits_standard_errors_are_its_spread_over_records() {
        let cases = [
            ("equation noise", (1e-4, 0.0), None, 1.33),
            ("measurement noise", (0.0, 0.01), None, 1.6),
            ("both", (3e-5, 0.01), None, 1.6),
            // A break every 40 intervals: 500 runs, each leaving its two
            // ends' noise uncancelled, which the long-run estimate allows for.
            ("measurement noise, gaps", (0.0, 0.01), Some(40), 1.6),
        ];
        for (case, (sigma_w, sigma_n), gap, above) in cases {
            let ratios = se_over_spread(sigma_w, sigma_n, gap);
            for (j, r) in ratios.iter().enumerate() {
                assert!(
                    (0.75..=above).contains(r),
                    "{case}: θ{j}'s standard error over its spread is {r:.3} ({ratios:?})"
                );
            }
        }
    }
}
