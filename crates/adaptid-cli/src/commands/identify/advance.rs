//! The identifier side of `identify`: the online identifier advanced from
//! sample to sample, with the gap policy, the integrator's stability limit,
//! the innovation (outlier) check, the recorded rows and the Gram matrix.

use std::path::Path;

use adaptid_core::outlier::{Outlier, GROSS_THRESHOLD, WINDOW};

use crate::confidence::{ConfidencePlan, GateModel, GateTrack, IntervalTrack, IntervalsFinished};
use crate::config::{GapPolicy, IdentifyConfig, IntegratorKind, OutlierSpec, Policy, Update};
use crate::error::CliError;
use crate::identifiability::{LeastSquaresFit, Moments, Trail, DRIFT_WINDOW};
use crate::model::{IdentifierModel, MAX_STEPS};
use crate::output;
use crate::prediction::PredictionTrack;
use crate::sized::{Innovation, Online, Row};

use super::bootstrap::{Link, Replay};
use super::checks::{Checks, Sums};
use super::data::Sample;
use super::screen::{Early, END_TIMES, SPREAD_TIMES};
use super::summary::{IdentifySummary, Incident};
use super::IdentifyOutcome;

/// The most integrator steps a held gap is crossed in: beyond it the gap is
/// refused, so that a gap of 10⁹ max_gaps cannot hang the run.
const MAX_HOLD_STEPS: f64 = 1e5;

/// The excitation of a run's last part is judged only from this many
/// samples per entry of z = (x, u) or more: fewer cannot span z anyway.
const WINDOW_SAMPLES_PER_ENTRY: usize = 4;

/// The most sub-steps an interval is split into when a least-squares
/// covariance Γ loses positive definiteness in it (8 times more each try).
/// The stability guard reads Γ's rate at the interval's start, where the
/// filtered regressor may still be 0 (the first interval) or Γ as large as
/// Γ₀: Γ₀ = 10⁸ on a 10 Hz log failed at the first interval, and nothing
/// was identified.
const MAX_SPLIT: usize = 1 << 15;

/// A state that changes in one interval at more than this many times the
/// fastest rate |Δx|/Δt of the run so far, in an interval the stability
/// guard would split (or refuse), is a fault in the sample, not the plant
/// (`Identification::jump`). The innovation check, run after the identifier
/// has crossed the interval, does not see it: sub-stepped towards a sample
/// of 10⁵ on a signal of 1, x̂ followed it, and the next good samples were
/// flagged instead until the run stopped.
const GROSS_JUMP: f64 = 1e3;

/// Intervals seen before the jump test has a rate to compare with.
const JUMP_INTERVALS: usize = 64;

/// A jump must have cut the identifier's stable step to below this share of
/// its value at the last sample.
const JUMP_STIFFENING: f64 = 0.1;

/// Samples in a row the jump test may take for faults; the next is the
/// plant's.
const MAX_JUMPS_IN_ROW: usize = 2;

/// The innovation check measures ε against a scale of at least this share of
/// each state's range over the samples it has passed so far. On data without
/// noise the MAD of ε is rounding (10⁻⁸ on a signal of 1), and the first
/// samples after an input step scored 10³ to 10⁵ robust deviations:
/// 32 good samples in a row were skipped and θ̂ wrecked, or the skipped rows
/// made a gap that stopped the run. With the floor, the check at k = 1000
/// flags, on clean data, an ε beyond a tenth of the state's range: faults of
/// the data still, and a spike of 10⁴ times the signal as before.
pub const OUTLIER_RANGE_FLOOR: f64 = 1e-4;

/// The longest step at which the integrator is stable for ε̇ = A_m ε along
/// the real axis: |hλ| ≤ 2 for Euler and Heun, ≤ 2.785 for RK4 (where
/// |R(z)| = 1 on the negative real axis), λ the eigenvalue of A_m of largest
/// modulus. It covers the observer's own dynamics only: a large Γ·|x|² can make
/// shorter steps unstable too, which then ends in a non-finite state.
pub fn stable_step(a_m: &nalgebra::DMatrix<f64>, integrator: IntegratorKind) -> f64 {
    let rho = a_m
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    let limit = match integrator {
        IntegratorKind::Euler | IntegratorKind::Heun => 2.0,
        IntegratorKind::Rk4 => 2.785,
    };
    if rho > 0.0 && rho.is_finite() {
        limit / rho
    } else {
        f64::INFINITY
    }
}

/// The step of an interval of `dt` crossed in `pieces`: dt itself for one
/// (the same number, x / 1 = x), without the division the sample would
/// otherwise wait on.
#[inline]
fn per_piece(dt: f64, pieces: usize) -> f64 {
    if pieces == 1 {
        dt
    } else {
        dt / pieces as f64
    }
}

/// The message of a [`CliError::Data`] without its location.
fn incident_message(err: &CliError) -> String {
    match err {
        CliError::Data { message, .. } => message.clone(),
        other => other.to_string(),
    }
}

/// Whether the run goes on after a sample.
pub enum Flow {
    /// On to the next row.
    Go,
    /// Stopped at the sample, for this reason.
    Stop(CliError),
}

/// How an interval between two samples is crossed.
enum Crossing {
    /// In `pieces` steps, with this update.
    Steps { update: Update, pieces: usize },
    /// Not at all: the identifier restarts at the new sample (a gap skipped or reset).
    Restart,
    /// The run stops at the sample.
    Stop(CliError),
}

/// The fixed settings of a run: files, columns and checks.
pub struct Settings<'a> {
    /// The data file.
    pub data: &'a Path,
    /// The configuration file.
    pub config_path: &'a Path,
    /// The configuration.
    pub cfg: &'a IdentifyConfig,
    /// 0-based field of the time column.
    pub time_column: usize,
    /// 0-based fields of the state columns.
    pub state_columns: Vec<usize>,
    /// The innovation check in force.
    pub outliers: &'a OutlierSpec,
    /// [`stable_step`] of A_m.
    pub stable_step: f64,
    /// Whether P was given (for the wording of model errors).
    pub p_given: bool,
    /// Every how many samples used a row is recorded.
    pub every: usize,
    /// Whether the law keeps what all earlier data showed (least squares
    /// without forgetting or resetting), so that excitation dying out before
    /// the end does not leave θ̂ short of it.
    pub keeps_information: bool,
}

/// The online identifier over the samples, and what it has recorded.
pub struct Identification<'a> {
    settings: Settings<'a>,
    id: Box<dyn Online>,
    check: Innovation,
    /// The sums of the end-of-run checks: the Gram moments, the least-squares
    /// fit θ̂ is compared with, their trail and the prediction error.
    checks: Checks,
    rows: Vec<Row>,
    last: Option<Sample>,
    /// Intervals between two samples the identifier was advanced across.
    intervals: usize,
    /// Integrator steps taken so far, held to [`MAX_STEPS`] in all, and
    /// whether a sample interval has yet been split for stability (said once).
    steps: f64,
    split_said: bool,
    /// Of `steps`, those beyond one an interval (splits for stability or gaps).
    extra_steps: f64,
    /// The confidence intervals along the run, or why there are none.
    confidence: IntervalTrack,
    /// The gated parameter along the run.
    gate: Option<GateTrack>,
    /// The used samples for the bootstrap, and the identifier its replicates
    /// build, when `confidence.method = "bootstrap"`.
    bootstrap: Option<(Replay, IdentifierModel)>,
    /// The sample the last [`Identification::take`] was done with, for its buffers.
    spare: Option<Sample>,
    /// θ̂ along the run for the drift test, whatever rows are recorded.
    trail: Trail,
    /// The longest interval and run of outliers, for the end-of-run warnings.
    trust: super::trust::Trust,
    /// Per state, the fastest |Δx|/Δt over the intervals crossed, for the
    /// jump test.
    peak_rate: Vec<f64>,
    /// Per state, the least and the largest value of the samples the
    /// innovation check passed on a full window (none held or flagged; empty
    /// before the first): the check's floor is [`OUTLIER_RANGE_FLOOR`] of it.
    range: Vec<(f64, f64)>,
    /// Samples in a row the jump test took for faults.
    jumps_in_row: usize,
    /// Whether the sample being advanced to had a jump, or a fault the
    /// screen of the first samples found, held before the step (for the
    /// outlier bookkeeping, as a held outlier).
    held_before_step: bool,
    /// The outliers among the first samples, found before the run
    /// ([`super::screen`]).
    early: Early,
}

impl<'a> Identification<'a> {
    /// The identifier `id` before the first sample, with its innovation check
    /// and the moments of z = (x, u), `d` = n + m entries, its Gram matrix follows from.
    pub fn new(
        settings: Settings<'a>,
        id: Box<dyn Online>,
        check: Innovation,
        known: nalgebra::DMatrix<f64>,
        confidence: ConfidencePlan,
        gate: Option<GateModel>,
        bootstrap: Option<(Replay, IdentifierModel)>,
    ) -> Self {
        let gate = gate.map(|model| {
            let held = id.theta()[model.index];
            GateTrack::new(model, held)
        });
        let settings_states = settings.state_columns.len();
        let prediction = PredictionTrack::new(settings_states);
        // A held update keeps an error of order Δt in ε (`prediction`).
        let prediction = if settings.cfg.run.update == Update::Held {
            prediction.for_held_updates()
        } else {
            prediction
        };
        let shape = (settings_states, known.ncols() - settings_states);
        let sums = Sums {
            gram: Moments::new(known.ncols()),
            fit: LeastSquaresFit::new(known, id.regressor_basis()),
            moments_trail: Trail::default(),
            prediction,
        };
        Self {
            settings,
            id,
            check,
            checks: Checks::new(sums, shape),
            rows: Vec::new(),
            last: None,
            intervals: 0,
            steps: 0.0,
            split_said: false,
            extra_steps: 0.0,
            confidence: IntervalTrack::new(confidence),
            gate,
            bootstrap,
            spare: None,
            trail: Trail::default(),
            trust: super::trust::Trust::default(),
            peak_rate: vec![0.0; settings_states],
            range: Vec::new(),
            jumps_in_row: 0,
            held_before_step: false,
            early: Early::default(),
        }
    }

    /// The outliers among the first samples, which the run's own check
    /// cannot see: their policy applies when the run reaches them.
    pub fn set_early(&mut self, early: Early) {
        self.early = early;
    }

    /// The sample the identifier no longer needs (the one before the last
    /// used), whose buffers the data reader can reuse.
    pub fn spare(&mut self) -> Option<Sample> {
        self.spare.take()
    }

    /// Keeps `sample`, reached by `link`, for the bootstrap's replicates.
    fn log(&mut self, link: Link, sample: &Sample) {
        if let Some((replay, _)) = &mut self.bootstrap {
            replay.push(link, sample);
        }
    }

    /// The last sample used.
    pub fn last(&self) -> Option<&Sample> {
        self.last.as_ref()
    }

    /// The row of `s`: its time, θ̂ and ε = x − x̂.
    fn row_of(&self, s: &Sample) -> Row {
        Row {
            t: s.t,
            theta: self.id.theta(),
            eps: s
                .x
                .iter()
                .zip(self.id.x_hat())
                .map(|(x, xh)| x - xh)
                .collect(),
        }
    }

    /// Counts `sample` as used, records it if it is due, and keeps it as the last.
    fn used(&mut self, sample: Sample, summary: &mut IdentifySummary) {
        summary.samples_used += 1;
        summary.t_last = Some(sample.t);
        self.trail.take(sample.t, || self.id.theta());
        self.feed(&sample);
        // Sample k of those used (the first is sample 0) is recorded when every | k.
        if (summary.samples_used - 1) % self.settings.every == 0 {
            self.record(&sample);
        }
        self.last = Some(sample);
    }

    /// Gives a used `sample` to the intervals' regression and the gate; a
    /// bound the gate cannot take freezes it with the reason, so that the
    /// summary still reports it, as void.
    fn feed(&mut self, sample: &Sample) {
        self.push_confidence(sample);
        if let Some(g) = self.gate.as_mut().filter(|g| g.statistical()) {
            // The interval the gate waits for, as of this sample.
            let id = &self.id;
            self.confidence
                .refresh(id.blocks(), |level| id.intervals(level));
            g.interval(self.confidence.half_width(g.index()));
        }
        if let Err(e) = self.push_gate(sample) {
            self.void_gate(format!("the sample at line {} ({e})", sample.line));
        }
    }

    /// Feeds the gate the bound at `sample` (after the identifier reached it).
    fn push_gate(&mut self, sample: &Sample) -> Result<(), adaptid_core::Error> {
        let Some(g) = self.gate.as_mut() else {
            return Ok(());
        };
        let Some(index) = g.taking() else {
            return Ok(());
        };
        match self.id.gate_bound(index) {
            Some(bound) => g.push(sample.t, &bound?),
            None => Ok(()),
        }
    }

    /// Adds `sample` to the regression behind the intervals, if they are on;
    /// a sample the regression refuses turns them off with its reason.
    fn push_confidence(&mut self, sample: &Sample) {
        if self.confidence.is_on() {
            if let Err(e) = self.id.push_sample(sample.t, &sample.x, &sample.u) {
                self.confidence_off(format!(
                    "the sample at line {} did not enter their regression: {e}",
                    sample.line
                ));
            }
        }
    }

    /// Freezes the gate at a gap (`at`): across it the data are not the
    /// plant's, and the noise-free bound no longer holds.
    fn void_gate(&mut self, at: String) {
        if let Some(g) = &mut self.gate {
            g.void(at);
        }
    }

    /// Turns the intervals off for `reason`, dropping the standard errors so far.
    fn confidence_off(&mut self, reason: String) {
        if let Some(g) = &mut self.gate {
            g.intervals_off(&reason);
        }
        self.confidence.off(reason);
    }

    /// Records the row of `sample`, with its standard errors when intervals are on.
    fn record(&mut self, sample: &Sample) {
        let row = self.row_of(sample);
        self.rows.push(row);
        let id = &self.id;
        self.confidence
            .record(id.blocks(), |level| id.intervals(level));
        if let Some(g) = &mut self.gate {
            g.record();
        }
    }

    /// A located data error at `line` in the time column.
    fn time_error(&self, line: u64, message: String) -> CliError {
        CliError::Data {
            path: self.settings.data.to_path_buf(),
            line,
            column: self.settings.time_column + 1,
            message,
        }
    }

    /// A model error of the core at `line`.
    fn model_error(&self, line: u64, source: adaptid_core::Error) -> CliError {
        CliError::Model {
            context: format!("{}:{}", self.settings.data.display(), line),
            source,
        }
    }

    /// The identifier's `advance_in` over `dt` in `pieces` steps, and in 8, 64, …
    /// times as many up to [`MAX_SPLIT`] while a covariance loses positive
    /// definiteness (each failed try leaves the state as it was); returns the
    /// last try's result and its pieces.
    fn advance_split(
        &mut self,
        start: (&[f64], &[f64]),
        end: (&[f64], &[f64]),
        dt: f64,
        update: Update,
        mut pieces: usize,
    ) -> (Result<(), adaptid_core::Error>, usize) {
        let planned = pieces;
        loop {
            let result = self
                .id
                .advance_in(start, end, per_piece(dt, pieces), update, pieces);
            match result {
                Err(adaptid_core::Error::LostDefiniteness { .. }) if pieces < MAX_SPLIT => {
                    // The failed try's steps count against the run's budget
                    // too (`within_budget` counted the planned ones).
                    let tried = if pieces == planned { 0 } else { pieces };
                    self.steps += tried as f64;
                    self.extra_steps += tried as f64;
                    pieces = (pieces * 8).min(MAX_SPLIT);
                }
                other => {
                    if pieces != planned {
                        self.steps += pieces as f64;
                        self.extra_steps += pieces as f64;
                    }
                    return (other, pieces);
                }
            }
        }
    }

    /// Takes the next clean sample: the first starts the identifier, each
    /// later one advances it across the interval from the last.
    ///
    /// # Errors
    ///
    /// When the identifier cannot go back to its state before a rejected
    /// outlier; a sample that stops the run is a [`Flow::Stop`].
    pub fn take(
        &mut self,
        sample: Sample,
        summary: &mut IdentifySummary,
    ) -> Result<Flow, CliError> {
        let Some(prev) = self.last.take() else {
            if let Some(err) = self.first_fault(&sample, summary) {
                // Nothing to hold it from: skipped under `hold` too.
                if self.settings.outliers.policy == Policy::Stop {
                    return Ok(Flow::Stop(err));
                }
                eprintln!("warning: {err} (skipped)");
                self.spare = Some(sample);
                return Ok(Flow::Go);
            }
            // The first sample only starts the identifier.
            summary.t_first = Some(sample.t);
            summary.samples_used += 1;
            self.checks
                .first(sample.t, (&sample.x, &sample.u), self.id.x_hat());
            self.trail.take(sample.t, || self.id.theta());
            self.log(Link::First, &sample);
            self.feed(&sample);
            self.record(&sample);
            self.last = Some(sample);
            return Ok(Flow::Go);
        };
        let mut sample = sample;
        let (mut prev, early_held) = match self.early_outlier(prev, &mut sample, summary) {
            Ok(kept) => kept,
            Err(flow) => return Ok(flow),
        };
        let dt = sample.t - prev.t;
        let (update, pieces) = match self.cross(&prev, &sample, dt, summary) {
            Crossing::Steps { update, pieces } => {
                if update == Update::Held && self.settings.cfg.run.update != Update::Held {
                    // A gap held across: the identifier saw x held, not the
                    // line the regression behind the intervals assumes.
                    self.confidence_off(format!(
                        "the gap before line {} was held across, and the regression behind the intervals takes samples linear between them",
                        sample.line
                    ));
                }
                if pieces > 1 || update == Update::Held {
                    self.void_gate(format!("the gap before line {}", sample.line));
                }
                (update, pieces)
            }
            Crossing::Restart => {
                self.confidence_off(format!(
                    "the gap before line {} restarted the identifier, and the regression behind the intervals does not cross gaps",
                    sample.line
                ));
                self.void_gate(format!("the gap before line {}", sample.line));
                let reset = matches!(self.settings.cfg.data.gap, GapPolicy::Reset);
                self.checks
                    .restart(sample.t, (&sample.x, &sample.u), self.id.x_hat());
                // Outliers before the gap and after it are not one run.
                self.trust.passed();
                self.log(Link::Restart { reset }, &sample);
                self.used(sample, summary);
                self.spare = Some(prev);
                return Ok(Flow::Go);
            }
            Crossing::Stop(err) => {
                self.last = Some(prev);
                return Ok(Flow::Stop(err));
            }
        };
        self.held_before_step = early_held;
        // A gross fault in the sample, caught before x̂ follows it; under
        // `hold` every state that jumps is held, one by one.
        // After MAX_JUMPS_IN_ROW samples in a row taken for jumps, the next
        // is not: a change that stays is the plant's (a state that truly
        // moved), and comparing every later sample with a frozen one would
        // reject the rest of the run.
        let in_row = self.jumps_in_row;
        let mut jumped = false;
        while let Some((index, err)) = (in_row < MAX_JUMPS_IN_ROW)
            .then(|| self.jump(&prev, &sample, dt, summary))
            .flatten()
        {
            // Samples in a row, not states: each state of this one is held.
            jumped = true;
            self.jumps_in_row = in_row + 1;
            prev = match self.reject(prev, err) {
                Ok(flow) => return Ok(flow),
                Err(prev) => prev,
            };
            sample.x[index] = prev.x[index];
            sample.held.push(index);
            self.held_before_step = true;
        }
        if !jumped {
            // A sample without a jump (or the one let in after a row of
            // them) ends the row, whatever else of it was held.
            self.jumps_in_row = 0;
        }
        let stable = self
            .stable_pieces(&prev, &sample, dt, pieces)
            .and_then(|p| self.within_budget(&prev, &sample, dt, p));
        let pieces = match stable {
            Ok(pieces) => pieces,
            Err(err) => {
                self.last = Some(prev);
                return Ok(Flow::Stop(err));
            }
        };
        self.advance(prev, sample, dt, update, pieces, summary)
    }

    /// A fault the screen of the first samples found in `sample`, under its
    /// policy, before the step to it and before the gap test (a skipped
    /// sample makes no gap of its own): `Err` with the flow under `stop` and
    /// `skip`, and under `hold` after a gap the run restarts at (there is
    /// nothing before the gap to hold it from, and `gap = "reset"` would set
    /// x̂ to what it held); else `prev` back, and whether states were held.
    fn early_outlier(
        &mut self,
        prev: Sample,
        sample: &mut Sample,
        summary: &mut IdentifySummary,
    ) -> Result<(Sample, bool), Flow> {
        let Some(out) = self.early.take(sample.line) else {
            return Ok((prev, false));
        };
        let data = &self.settings.cfg.data;
        let restarts = data.max_gap.is_some_and(|g| sample.t - prev.t > g)
            && matches!(data.gap, GapPolicy::Skip | GapPolicy::Reset);
        if restarts && self.settings.outliers.policy == Policy::Hold {
            if let Some(o) = out.first() {
                let err = self.outlier_error(sample, o, true, summary);
                eprintln!("warning: {err} (skipped: the run restarts after the gap before it, and there is nothing to hold it from)");
                self.trust.flagged(prev.line);
                self.last = Some(prev);
                return Err(Flow::Go);
            }
        }
        Ok((self.reject_each(prev, sample, &out, true, summary)?, true))
    }

    /// The outlier policy on each state of `sample` in `out` (`early`: found
    /// by the screen of the first samples): `Err` with the flow under `stop`
    /// and `skip`, where the first decides; under `hold` each is held from
    /// `prev`, which is given back.
    fn reject_each(
        &mut self,
        mut prev: Sample,
        sample: &mut Sample,
        out: &[Outlier],
        early: bool,
        summary: &mut IdentifySummary,
    ) -> Result<Sample, Flow> {
        for o in out {
            let err = self.outlier_error(sample, o, early, summary);
            prev = match self.reject(prev, err) {
                Ok(flow) => return Err(flow),
                Err(prev) => prev,
            };
            sample.x[o.index] = prev.x[o.index];
            sample.held.push(o.index);
        }
        Ok(prev)
    }

    /// The outlier policy on `err`, the sample after `prev`: under `stop`
    /// and `skip` the flow to return (`prev` stays the last sample used);
    /// under `hold`, `prev` back, to hold the component from.
    fn reject(&mut self, prev: Sample, err: CliError) -> Result<Flow, Sample> {
        match self.settings.outliers.policy {
            Policy::Stop => {
                self.last = Some(prev);
                Ok(Flow::Stop(err))
            }
            Policy::Skip => {
                eprintln!("warning: {err} (skipped)");
                self.trust.flagged(prev.line);
                self.last = Some(prev);
                Ok(Flow::Go)
            }
            Policy::Hold => {
                eprintln!("warning: {err} (holding the last value)");
                Err(prev)
            }
        }
    }

    /// The first state of `sample` (not yet held) whose change from `prev`
    /// over `dt` is beyond [`GROSS_JUMP`] times the run's fastest rate of
    /// that state (once [`JUMP_INTERVALS`] intervals have set it), where the
    /// sample has made the adaptation stiff (the identifier's stable step
    /// there, A_m and the law's stiffness, below `dt` and below
    /// [`JUMP_STIFFENING`] of the step at `prev`), as an outlier incident
    /// with its error. A plant's state does not change a thousand times
    /// faster than ever before within one interval; a quiet record that
    /// starts to move leaves the stable step about as it was.
    fn jump(
        &mut self,
        prev: &Sample,
        sample: &Sample,
        dt: f64,
        summary: &mut IdentifySummary,
    ) -> Option<(usize, CliError)> {
        if self.intervals < JUMP_INTERVALS
            || dt.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return None;
        }
        // |Δx| against the limit's change over dt: no division a sample.
        let limit = GROSS_JUMP * dt;
        let index = sample
            .x
            .iter()
            .zip(&prev.x)
            .zip(&self.peak_rate)
            .enumerate()
            .position(|(i, ((b, a), &peak))| {
                peak > 0.0 && (b - a).abs() > limit * peak && !sample.held.contains(&i)
            })?;
        let rate = (sample.x[index] - prev.x[index]).abs() / dt;
        // Rare: only a change that large asks for the stable steps. The
        // sample must have made the adaptation stiff, its stable step below
        // the interval and below JUMP_STIFFENING of the last sample's: an
        // interval A_m alone already splits (coarse sampling, a large Γ₀)
        // says nothing of the sample.
        let here = self.id.stable_step(&sample.x, &sample.u);
        let before = self.id.stable_step(&prev.x, &prev.u);
        let stiff = match (here, before) {
            (Some(h), Some(b)) => h < dt && h < JUMP_STIFFENING * b,
            (Some(h), None) => h < dt,
            _ => false,
        };
        if !stiff {
            return None;
        }
        let s = &self.settings;
        let column = s.state_columns[index] + 1;
        let message = format!(
            "column `{}`: outlier, a change of {:.4e} in {dt:.4e} from line {} ({:.3e}/unit time) is {:.3e} times the fastest change of this state so far in the run ({:.3e}): a fault in the sample, not the plant",
            s.cfg.data.states[index],
            sample.x[index] - prev.x[index],
            prev.line,
            rate,
            rate / self.peak_rate[index],
            self.peak_rate[index]
        );
        Some((
            index,
            self.outlier_incident(sample.line, column, message, summary),
        ))
    }

    /// An outlier at `line`, `column` (1-based) of the data file, said by
    /// `message`: counted in the summary, and as the error its policy acts on.
    fn outlier_incident(
        &self,
        line: u64,
        column: usize,
        message: String,
        summary: &mut IdentifySummary,
    ) -> CliError {
        summary.outliers.push(Incident {
            line,
            column,
            message: message.clone(),
        });
        CliError::Data {
            path: self.settings.data.to_path_buf(),
            line,
            column,
            message,
        }
    }

    /// The gap policy on the interval `dt` from `prev` to `sample`: the steps
    /// to cross it in (one, or for a held gap enough that none is longer
    /// than `max_gap`), a restart after it, or a stop.
    fn cross(
        &mut self,
        prev: &Sample,
        sample: &Sample,
        dt: f64,
        summary: &mut IdentifySummary,
    ) -> Crossing {
        let cfg = self.settings.cfg;
        let line = sample.line;
        let Some(max_gap) = cfg.data.max_gap.filter(|g| dt > *g) else {
            return Crossing::Steps {
                update: cfg.run.update,
                pieces: 1,
            };
        };
        let message = format!(
            "gap of {dt} in column `{}` from t = {} (line {}) to t = {} (max_gap = {max_gap})",
            cfg.data.time, prev.t, prev.line, sample.t
        );
        let err = self.time_error(line, message.clone());
        summary.gaps.push(Incident {
            line,
            column: self.settings.time_column + 1,
            message,
        });
        match cfg.data.gap {
            // Counted like the gaps a lenient policy passes over.
            GapPolicy::Stop => Crossing::Stop(err),
            GapPolicy::Skip => {
                eprintln!("warning: {err} (restarting after it)");
                Crossing::Restart
            }
            GapPolicy::Hold => {
                let needed = (dt / max_gap).ceil();
                if needed > MAX_HOLD_STEPS {
                    return Crossing::Stop(self.time_error(
                        line,
                        format!(
                            "{}: too long to hold across, it needs {needed:e} steps of max_gap (the limit is {MAX_HOLD_STEPS:e}); use gap = \"skip\" or \"reset\"",
                            incident_message(&err)
                        ),
                    ));
                }
                eprintln!(
                    "warning: {err} (holding the last sample across it, in {needed} or more steps)"
                );
                Crossing::Steps {
                    update: Update::Held,
                    pieces: needed as usize,
                }
            }
            GapPolicy::Reset => {
                eprintln!("warning: {err} (restarting after it with x̂ reset to x)");
                // `x` is finite (checked when read), so the reset cannot fail on it.
                match self.id.reset_observer(&sample.x) {
                    Ok(()) => Crossing::Restart,
                    Err(source) => Crossing::Stop(self.model_error(line, source)),
                }
            }
        }
    }

    /// `pieces`, raised so that no step is beyond the stability limit of the
    /// observer's own dynamics. One RK4 step across a gap far beyond the
    /// identifier's time constants is unstable yet can stay finite
    /// (θ̂ ~ 1e22), garbage no later check would catch.
    fn stable_pieces(
        &self,
        prev: &Sample,
        sample: &Sample,
        dt: f64,
        pieces: usize,
    ) -> Result<usize, CliError> {
        let stable_step = self.settings.stable_step;
        if per_piece(dt, pieces) > stable_step {
            // Half the limit: the method then damps the fastest mode instead of
            // sitting at its margin (RK4's |R(−1.39)| = 0.28).
            let needed = (dt / (0.5 * stable_step)).ceil();
            if needed > MAX_HOLD_STEPS {
                return Err(self.time_error(
                    sample.line,
                    format!(
                        "column `{}`: the step of {dt} from t = {} is beyond the integrator's stability limit {stable_step:.3e} for A_m and would need {needed:e} steps (the limit is {MAX_HOLD_STEPS:e}); set max_gap with gap = \"skip\" or \"reset\"",
                        self.settings.cfg.data.time, prev.t
                    ),
                ));
            }
            return Ok(pieces.max(needed as usize));
        }
        Ok(pieces)
    }

    /// `pieces` if the run's steps stay within [`MAX_STEPS`] with them. Each
    /// interval is held to [`MAX_HOLD_STEPS`], but a time column in a unit far
    /// smaller than A_m's (µs for a plant in s) splits every one of 10⁶
    /// intervals, and the run would take hours; it stops with what to change,
    /// its rows so far kept. The first split of an ordinary interval is said
    /// at once, so that the cause is on screen long before the limit.
    fn within_budget(
        &mut self,
        prev: &Sample,
        sample: &Sample,
        dt: f64,
        pieces: usize,
    ) -> Result<usize, CliError> {
        let stable_step = self.settings.stable_step;
        let split = dt > stable_step && self.settings.cfg.data.max_gap.is_none_or(|g| dt <= g);
        if split && !self.split_said {
            self.split_said = true;
            eprintln!(
                "warning: line {}: the interval of {dt} from t = {} is {:.1}× the integrator's stable step {stable_step:.3e} for A_m, so it is crossed in {pieces} steps; if column `{}` is in a unit much smaller than A_m's (µs for a plant in s), rescale one of them",
                sample.line,
                prev.t,
                dt / stable_step,
                self.settings.cfg.data.time
            );
        }
        self.steps += pieces as f64;
        self.extra_steps += pieces.saturating_sub(1) as f64;
        if self.steps > MAX_STEPS && self.extra_steps < 0.5 * self.steps {
            // Mostly one step a sample: the record itself is that long.
            return Err(self.time_error(
                sample.line,
                format!(
                    "the run needs more than {MAX_STEPS:e} integrator steps by t = {}, most of them one a sample: split the record into parts of fewer samples",
                    sample.t
                ),
            ));
        }
        if self.steps > MAX_STEPS {
            return Err(self.time_error(
                sample.line,
                format!(
                    "the run needs more than {MAX_STEPS:e} integrator steps by t = {} (the interval from t = {} is crossed in {pieces}, its length {dt} against the stable step {stable_step:.3e} for A_m); rescale column `{}` or A_m to one time unit, or use a slower A_m",
                    sample.t, prev.t, self.settings.cfg.data.time
                ),
            ));
        }
        Ok(pieces)
    }

    /// Advances the identifier from `prev` to `sample` in `pieces` steps, all
    /// or nothing (a failure part way across a held gap keeps the state
    /// before it), with the innovation check of `sample`.
    fn advance(
        &mut self,
        mut prev: Sample,
        mut sample: Sample,
        dt: f64,
        update: Update,
        pieces: usize,
        summary: &mut IdentifySummary,
    ) -> Result<Flow, CliError> {
        let line = sample.line;
        let mut flagged = false;
        self.id.save();
        let (mut advanced, mut pieces) = self.advance_split(
            (&prev.x, &prev.u),
            (&sample.x, &sample.u),
            dt,
            update,
            pieces,
        );
        if advanced.is_ok() {
            let out = self.outliers(&sample);
            if !out.is_empty() {
                let s = &self.settings;
                self.id
                    .restore()
                    .map_err(|source| CliError::model(s.config_path, source, s.p_given))?;
                // Under `hold` every component that is out is held, not
                // only the first: a second bad state of the same sample
                // would otherwise go into the identifier unchecked. Under
                // `stop` and `skip` the first decides.
                prev = match self.reject_each(prev, &mut sample, &out, false, summary) {
                    Ok(prev) => prev,
                    Err(flow) => return Ok(flow),
                };
                flagged = true;
                (advanced, pieces) = self.advance_split(
                    (&prev.x, &prev.u),
                    (&sample.x, &sample.u),
                    dt,
                    update,
                    pieces,
                );
                // The second crossing's steps count too.
                self.steps += pieces as f64;
            }
        }
        if let Err(source) = advanced {
            if matches!(source, adaptid_core::Error::LostDefiniteness { .. }) {
                eprintln!(
                    "  even in {pieces} steps: Γ shrinks too fast for this interval (a smaller gamma0, or the data rescaled to values near 1)"
                );
            }
            let err = self.model_error(line, source);
            self.last = Some(prev);
            return Ok(Flow::Stop(err));
        }
        let step = per_piece(dt, pieces);
        self.intervals += 1;
        let any_held = !(sample.held.is_empty() && prev.held.is_empty());
        for (i, (peak, (b, a))) in self
            .peak_rate
            .iter_mut()
            .zip(sample.x.iter().zip(&prev.x))
            .enumerate()
        {
            // Held values are not the plant's change; a division only for a
            // new fastest rate.
            let change = (b - a).abs();
            if change > *peak * dt
                && !(any_held && (sample.held.contains(&i) || prev.held.contains(&i)))
            {
                *peak = change / dt;
            }
        }
        let held_before_step = std::mem::take(&mut self.held_before_step);
        // The range behind the check's floor takes only samples the check
        // has passed on a full window, nothing held or flagged in them: a
        // glitch among the first samples, before the window is full, would
        // otherwise widen it for good and raise the floor under every later
        // sample (a spike of 10³ would have set it at 0.1).
        if self.intervals > WINDOW && !(flagged || held_before_step || any_held) {
            if self.range.is_empty() {
                self.range = sample.x.iter().map(|&v| (v, v)).collect();
            }
            for (i, ((lo, hi), &v)) in self.range.iter_mut().zip(&sample.x).enumerate() {
                if v < *lo || v > *hi {
                    *lo = lo.min(v);
                    *hi = hi.max(v);
                    self.check.set_floor(i, OUTLIER_RANGE_FLOOR * (*hi - *lo));
                }
            }
        }
        self.trust.crossed(dt, line);
        if flagged || held_before_step {
            self.trust.held(prev.line);
        } else {
            self.trust.passed();
        }
        // Not across a gap held in an interpolated run: no measurement
        // spans it, and its difference is no derivative. Nor across rows
        // left out (skipped as outliers or bad values), nor from or to a
        // value a `hold` policy repeated: the difference there is not the
        // plant's either (a step's onset skipped as 27 outliers had put the
        // fit's damping 13 % off, and θ̂, right, was blamed).
        let contiguous = sample.line == prev.line + 1;
        let measured = sample.held.is_empty() && prev.held.is_empty();
        let fit = contiguous
            && measured
            && !(update == Update::Held && self.settings.cfg.run.update != Update::Held);
        self.checks
            .advance((sample.t, dt), (&sample.x, &sample.u), self.id.x_hat(), fit);
        let gap = self.settings.cfg.data.max_gap.is_some_and(|g| dt > g);
        self.log(
            Link::Advance {
                step,
                update,
                pieces,
                gap,
            },
            &sample,
        );
        self.used(sample, summary);
        self.spare = Some(prev);
        Ok(Flow::Go)
    }

    /// The innovation check of `sample`: ε = x − x̂ at its time, before the
    /// step that took x̂ there is kept; every component that is out, in
    /// order (none, without an allocation, almost always).
    fn outliers(&mut self, sample: &Sample) -> Vec<Outlier> {
        let mut out = Vec::new();
        self.check
            .push_each(&sample.x, self.id.x_hat(), |o| out.push(o));
        out
    }

    /// The first sample as the fault the screen found it to be, its first
    /// state out counted in `summary`; `None` for a first sample that is not.
    fn first_fault(&mut self, sample: &Sample, summary: &mut IdentifySummary) -> Option<CliError> {
        let out = self.early.take(sample.line)?;
        Some(self.outlier_error(sample, out.first()?, true, summary))
    }

    /// The outlier `out` of `sample` (`early`: found by the screen of the
    /// first samples), counted in `summary` and returned as the error its
    /// policy acts on.
    fn outlier_error(
        &self,
        sample: &Sample,
        out: &Outlier,
        early: bool,
        summary: &mut IdentifySummary,
    ) -> CliError {
        let s = &self.settings;
        let column = s.state_columns[out.index] + 1;
        let name = &s.cfg.data.states[out.index];
        let message = if early {
            format!(
                "column `{name}`: outlier among the first samples, {:.4e} from the median of the five samples around it, {:.3e} times the least taken for a fault there ({:.3e}: {:e} times the state's scale over those samples, its spread or its largest change between samples, or k = {:e} robust standard deviations of such differences if more, and {END_TIMES:e} times that at the first or the last sample): far larger than the signal",
                out.value, out.ratio, out.scale, SPREAD_TIMES * self.early.k / GROSS_THRESHOLD, self.early.k
            )
        } else if out.floored {
            format!(
                "column `{name}`: outlier, ε = x − x̂ = {:.4e} is {:.3e} times the check's least scale ({:.3e}, {OUTLIER_RANGE_FLOOR:e} of the state's range so far, above the robust standard deviation of the last 64 samples) from their median (k = {})",
                out.value, out.ratio, out.scale, s.outliers.k
            )
        } else {
            format!(
                "column `{name}`: outlier, ε = x − x̂ = {:.4e} is {:.3e} robust standard deviations ({:.3e}) from the median of the last 64 samples (k = {})",
                out.value, out.ratio, out.scale, s.outliers.k
            )
        };
        self.outlier_incident(sample.line, column, message, summary)
    }

    /// Ends the run: a run that never advanced the identifier has no
    /// estimate; the final state always gets a row; θ̂, Â, B̂ and the
    /// identifiability report go into `summary`.
    pub fn finish(
        mut self,
        mut summary: IdentifySummary,
        mut error: Option<CliError>,
    ) -> IdentifyOutcome {
        if error.is_none() && self.intervals == 0 {
            // θ̂ is still θ̂(0): printed as a result it would look like one.
            summary.completed = false;
            let err = CliError::NoEstimate {
                path: self.settings.data.to_path_buf(),
                rows_read: summary.rows_read,
                samples_used: summary.samples_used,
            };
            error = Some(super::summary::stop_at(&mut summary, None, err));
        }
        let mut rows = std::mem::take(&mut self.rows);
        if let Some(s) = &self.last {
            let row = self.row_of(s);
            summary.max_abs_eps_final = Some(row.eps.iter().fold(0.0, |a: f64, e| a.max(e.abs())));
            // The final state always gets a row, whatever the recording interval.
            if rows.last().map(|r| r.t) != Some(row.t) {
                rows.push(row);
            }
        }
        // The last row's standard errors are the summary's.
        let id = &self.id;
        let confidence = std::mem::replace(
            &mut self.confidence,
            IntervalTrack::new(ConfidencePlan::Off(String::new())),
        )
        .finish(rows.len(), id.blocks(), |level| id.intervals(level));
        summary.confidence = confidence.report;
        summary.confidence_note = confidence.note;
        summary.theta_hat_final = self.id.theta();
        let (mut sd_rows, mut half_rows) = (confidence.sd_rows, confidence.half_rows);
        if self.bootstrap.is_some() && self.intervals == 0 {
            summary.confidence_note =
                Some("no sample was advanced to: no estimate to bootstrap".into());
        }
        if let Some((replay, model)) = self.bootstrap.take().filter(|_| self.intervals > 0) {
            match replay.run(&model, &summary.theta_hat_final) {
                Ok(report) => {
                    // Only the end has intervals: the replicates give θ̂(T).
                    let end = IntervalsFinished::at_end(rows.len(), report);
                    (sd_rows, half_rows) = (end.sd_rows, end.half_rows);
                    summary.confidence = end.report;
                    summary.confidence_note = None;
                }
                Err(why) => {
                    eprintln!("warning: no confidence intervals: {why}");
                    summary.confidence_note = Some(why);
                }
            }
        }
        let sums = self.checks.finish();
        // Φ(eₐ) for each entry of z: the Gram matrix's, the fit's and the
        // noise-only check's.
        let basis = self.id.regressor_basis();
        if self.intervals > 0 {
            let t_end = summary.t_last.unwrap_or_default();
            let history = self.trail.history(t_end, &summary.theta_hat_final);
            let whole = sums.gram.gram(&basis);
            let mut report = whole.report(&summary.names, &history);
            if !self.settings.keeps_information {
                // Every direction is compared with the run's own excitation
                // per unit time, so a short window of few samples or a slow
                // input is not mistaken for excitation that died out.
                // The window the drift test reads, and no shorter.
                let t_first = summary.t_first.unwrap_or_default();
                let from = t_end - DRIFT_WINDOW * (t_end - t_first);
                if let Some((from, snapshot)) = sums.moments_trail.at_or_before(from) {
                    let late = sums.gram.since(snapshot);
                    // Too few samples in the window to span z say nothing.
                    if late.samples() >= WINDOW_SAMPLES_PER_ENTRY * late.dimension() {
                        let late = late.gram(&basis);
                        report.check_window((&whole, &late), *from, summary.law, &summary.names);
                    }
                }
            }
            let columns: Vec<String> = self
                .settings
                .cfg
                .data
                .states
                .iter()
                .chain(&self.settings.cfg.data.inputs)
                .cloned()
                .collect();
            report.note_scales(&sums.gram.rms(), &columns);
            summary.identifiability = Some(report);
        }
        summary.prediction = sums.prediction.report(&self.settings.cfg.data.states);
        summary.data_warnings = self.trust.warnings(
            summary.rows_read,
            summary.samples_used,
            summary.held.count,
            self.intervals,
        );
        if let Some(p) = summary.prediction.as_ref().filter(|p| p.unstable) {
            if error.is_none() {
                // Finite but not an estimate: not a completed identification.
                summary.completed = false;
                let err = CliError::Unstable {
                    path: self.settings.data.to_path_buf(),
                    message: p.warning.clone().unwrap_or_default(),
                };
                error = Some(super::summary::stop_at(&mut summary, None, err));
            }
        }
        if error.is_none() {
            let names = (&self.settings.cfg.data.states[..], &summary.names[..]);
            let quiet = sums.prediction.noise_only();
            if let Some(w) = crate::identifiability::noise_only_warning(&quiet, &basis, names) {
                summary.data_warnings.push(w);
            }
            summary.least_squares_fit =
                sums.fit
                    .report(&basis, &summary.theta_hat_final, &summary.names);
            let reads_inputs_held = self.settings.cfg.run.update == Update::HeldInputs;
            if let Some(fit) = summary.least_squares_fit.as_mut() {
                // Inputs held between samples, read otherwise by the
                // identifier: its θ̂ is O(Δt) off there (a PRBS at Δt = 0.1
                // put the damping at −0.369 for −0.4; read as held, −0.401).
                if let (Some(w), false, "held") =
                    (fit.warning.as_mut(), reads_inputs_held, fit.inputs)
                {
                    w.push_str("; the inputs fit as held between samples: run.update = \"held_inputs\" reads them so in the identifier too");
                }
            }
            if let Some(w) = summary
                .least_squares_fit
                .as_ref()
                .and_then(|f| f.warning.clone())
            {
                summary.data_warnings.push(w);
            }
        }
        let (a, b) = self.id.matrices();
        if let Some(dt) = self.trust.mean_interval(self.intervals) {
            let held = self.settings.cfg.run.update == Update::Held;
            summary
                .data_warnings
                .extend(super::trust::sampling_warning(&a, dt, held));
        }
        summary.a_hat_final = output::rows_of(&a);
        summary.b_hat_final = output::rows_of(&b);
        let gated_rows = self.gate.take().map(|g| {
            let (report, column) = g.finish(rows.len());
            summary.gate = Some(report);
            column
        });
        IdentifyOutcome {
            summary,
            rows,
            sd_rows,
            half_rows,
            gated_rows,
            error,
        }
    }
}
