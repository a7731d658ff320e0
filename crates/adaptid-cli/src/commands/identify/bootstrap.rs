//! The noise-perturbation bootstrap of `identify` and of a noisy `simulate`
//! (theory §8.6): the samples
//! the run used, and how it crossed from each to the next, kept so that K
//! replicates can run the same identification again on the states with fresh
//! white noise added. The statistics are the core's
//! (`adaptid_core::confidence`: `noise_level_of_rows`, `NoiseBootstrap`,
//! `replicate_covariance`).

use rayon::prelude::*;

use adaptid_core::confidence::{
    noise_level_of_rows, replicate_covariance, student_quantile, NoiseBootstrap,
};

use crate::confidence::{BootstrapModel, ConfidenceReport, Intervals};
use crate::config::Update;
use crate::model::IdentifierModel;
use crate::sized::{self, Beside, Online};

use super::data::Sample;

/// How the run reached a used sample from the one before.
#[derive(Debug, Clone, Copy)]
pub enum Link {
    /// The first sample: it only starts the identifier.
    First,
    /// Advanced across in `pieces` steps of `step`; `gap`: across a gap
    /// longer than `max_gap`, held.
    Advance {
        step: f64,
        update: Update,
        pieces: usize,
        gap: bool,
    },
    /// Restarted at the sample after a gap, x̂ reset to it (`reset`) or not.
    Restart { reset: bool },
}

/// The used samples of a run and their links, for the replicates.
#[derive(Debug, Clone)]
pub struct Replay {
    model: BootstrapModel,
    n: usize,
    m: usize,
    /// The data file's line of each sample (`identify`), or none (`simulate`).
    lines: Vec<Option<u64>>,
    times: Vec<f64>,
    states: Vec<Vec<f64>>,
    inputs: Vec<Vec<f64>>,
    held: Vec<Vec<usize>>,
    links: Vec<Link>,
}

impl Replay {
    /// An empty record for the bootstrap `model` of an identifier with `n`
    /// states and `m` inputs.
    pub fn new(model: BootstrapModel, n: usize, m: usize) -> Self {
        Self {
            model,
            n,
            m,
            lines: Vec::new(),
            times: Vec::new(),
            states: Vec::new(),
            inputs: Vec::new(),
            held: Vec::new(),
            links: Vec::new(),
        }
    }

    /// The measured samples of a sampled `simulate` run (times `t`, states
    /// `x`, inputs `u`), each reached from the last by one interpolated step.
    pub fn from_samples(model: BootstrapModel, t: &[f64], x: &[Vec<f64>], u: &[Vec<f64>]) -> Self {
        let (n, m) = (x.first().map_or(0, Vec::len), u.first().map_or(0, Vec::len));
        let mut replay = Self::new(model, n, m);
        for k in 0..t.len() {
            let link = if k == 0 {
                Link::First
            } else {
                Link::Advance {
                    step: t[k] - t[k - 1],
                    update: Update::Interpolated,
                    pieces: 1,
                    gap: false,
                }
            };
            replay.keep(link, None, t[k], &x[k], &u[k], &[]);
        }
        replay
    }

    /// Keeps `sample` (as the identifier was given it), reached by `link`.
    pub fn push(&mut self, link: Link, sample: &Sample) {
        let s = sample;
        self.keep(link, Some(s.line), s.t, &s.x, &s.u, &s.held);
    }

    /// Keeps one sample: its line (if read from a file), time, states,
    /// inputs, held states, and how it was reached.
    fn keep(
        &mut self,
        link: Link,
        line: Option<u64>,
        t: f64,
        x: &[f64],
        u: &[f64],
        held: &[usize],
    ) {
        self.lines.push(line);
        self.times.push(t);
        self.states.push(x.to_vec());
        self.inputs.push(u.to_vec());
        self.held.push(held.to_vec());
        self.links.push(link);
    }

    /// The samples that start a new segment of the record: after a restart
    /// or a held gap, where the record need not be continuous, so that the
    /// noise estimate's second differences do not span them.
    fn breaks(&self) -> Vec<usize> {
        self.links
            .iter()
            .enumerate()
            .filter(|(_, l)| matches!(l, Link::Restart { .. } | Link::Advance { gap: true, .. }))
            .map(|(j, _)| j)
            .collect()
    }

    /// Runs the K replicates of the identifier `id_model` (in parallel) and
    /// forms the intervals of `theta` (the run's estimate). A replicate that
    /// fails (the first by k, whatever the threads' order), too few samples
    /// for the noise estimate, or an estimated noise of 0 on every state give
    /// the reason instead.
    pub fn run(
        &self,
        id_model: &IdentifierModel,
        theta: &[f64],
    ) -> Result<ConfidenceReport, String> {
        let sigma = match &self.model.noise {
            Some(s) => s.clone(),
            None => {
                let sigma = noise_level_of_rows(&self.times, &self.states, self.n, &self.breaks())
                    .map_err(|e| format!("the record's noise level: {e}"))?;
                if sigma.iter().all(|s| *s == 0.0) {
                    return Err("the record's second differences are 0 on every state (noise-free or quantised data): the bootstrap has no noise to perturb it with; give `confidence.noise`".into());
                }
                sigma
            }
        };
        let boot = NoiseBootstrap::new(self.model.replicates, self.model.level, self.model.seed)
            .map_err(|e| e.to_string())?;
        eprintln!(
            "bootstrap: {} replicates of the identification over {} samples",
            self.model.replicates,
            self.times.len()
        );
        let results: Vec<Result<Vec<f64>, String>> = (0..self.model.replicates)
            .into_par_iter()
            .map(|k| self.replicate(&boot, k, &sigma, id_model))
            .collect();
        let replicates: Vec<Vec<f64>> = results.into_iter().collect::<Result<_, _>>()?;
        let covariance =
            replicate_covariance(&replicates, theta.len()).map_err(|e| e.to_string())?;
        let k = replicates.len() as f64;
        let shift: Vec<f64> = (0..theta.len())
            .map(|i| replicates.iter().map(|r| r[i]).sum::<f64>() / k - theta[i])
            .collect();
        let dof = k - 1.0;
        let q = student_quantile(0.5 * (1.0 + self.model.level), dof).map_err(|e| e.to_string())?;
        let standard_errors: Vec<f64> = (0..theta.len())
            .map(|i| covariance[(i, i)].sqrt())
            .collect();
        let intervals = Intervals {
            degrees_of_freedom: dof,
            lower: theta
                .iter()
                .zip(&standard_errors)
                .map(|(t, s)| t - q * s)
                .collect(),
            upper: theta
                .iter()
                .zip(&standard_errors)
                .map(|(t, s)| t + q * s)
                .collect(),
            standard_errors,
            covariance: covariance
                .row_iter()
                .map(|r| r.iter().copied().collect())
                .collect(),
        };
        Ok(ConfidenceReport::bootstrap(
            &self.model,
            sigma,
            shift,
            intervals,
        ))
    }

    /// Replicate `k`: a fresh identifier over the perturbed states, crossing
    /// each interval as the run did; its final θ̂.
    fn replicate(
        &self,
        boot: &NoiseBootstrap,
        k: usize,
        sigma: &[f64],
        id_model: &IdentifierModel,
    ) -> Result<Vec<f64>, String> {
        let states = boot
            .perturbed_rows(k, &self.states, sigma)
            .map_err(|e| e.to_string())?;
        let mut id: Box<dyn Online> = sized::online(self.n, self.m, id_model, Beside::default())
            .map_err(|e| e.to_string())?;
        for (j, link) in self.links.iter().enumerate() {
            let done = match *link {
                Link::First | Link::Restart { reset: false } => Ok(()),
                Link::Restart { reset: true } => id.reset_observer(&states[j]),
                Link::Advance {
                    step,
                    update,
                    pieces,
                    ..
                } => id.advance_in(
                    (&states[j - 1], &self.inputs[j - 1]),
                    (&states[j], &self.inputs[j]),
                    step,
                    update,
                    pieces,
                ),
            };
            done.map_err(|e| match self.lines[j] {
                Some(line) => format!("replicate {k} failed at line {line}: {e}"),
                None => format!("replicate {k} failed at t = {}: {e}", self.times[j]),
            })?;
        }
        Ok(id.theta())
    }
}
