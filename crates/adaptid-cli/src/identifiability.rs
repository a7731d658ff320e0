//! Whether the data determined the parameters: the regressor Gram matrix
//! G = Σ ΦᵀΦ·Δt accumulated over a run, and whether θ̂ still drifts at its end.
//!
//! θ̃ converges along the directions G excites and is left where it started
//! along those it does not; a small eigenvalue of G names a combination of
//! parameters the run did not determine, whatever θ̂ reads at the end.

use nalgebra::{DMatrix, DMatrixView};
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

/// The part of the run, at its end, over which θ̂ must have settled.
pub const DRIFT_WINDOW: f64 = 0.1;

/// θ̂ᵢ drifts when it moved over the last [`DRIFT_WINDOW`] of the run by more
/// than this fraction of max(|θ̂ᵢ|, [`DRIFT_FLOOR`]·max|θ̂|).
pub const DRIFT_TOLERANCE: f64 = 0.01;

/// The floor of a parameter's scale, relative to max|θ̂|. Measured: with
/// 10⁻³ the noisy oscillator log (A₀₀ = 0 truly, θ̂ = 1.6·10⁻⁴) wanders by
/// 6.8·10⁻⁴ over its last 12 s, 17 times that floor's tolerance: noise, not drift.
pub const DRIFT_FLOOR: f64 = 0.1;

/// An eigenvector of G with a small eigenvalue, and the parameters on it.
#[derive(Debug, Clone, Serialize)]
pub struct Direction {
    /// Its eigenvalue.
    pub eigenvalue: f64,
    /// The parameters with a share ≥ [`MIN_SHARE`], largest first, with their share.
    pub parameters: Vec<(String, f64)>,
}

/// A parameter still moving at the end of the run.
#[derive(Debug, Clone, Serialize)]
pub struct Drift {
    /// The parameter.
    pub name: String,
    /// Its change over the last 10 % of the run.
    pub change: f64,
}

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
    /// The warning, when some parameter is not identified or still drifts.
    pub warning: Option<String>,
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

/// G += ΦᵀΦ·dt in place, as Σₖ φₖᵀφₖ·dt over the rows φₖ of Φ, each over its
/// nonzero entries only. It runs at every sample of a log; a regressor is
/// mostly zeros (Φ = I ⊗ xᵀ for θ = vec A has n of its n² entries per row
/// nonzero), so this costs Σₖ nnz(φₖ)² products instead of n·p² (64 against
/// 1024 at n = 4). Each product is added to both (i, j) and (j, i), so G stays
/// exactly symmetric.
pub fn add_gram(g: &mut DMatrix<f64>, phi: DMatrixView<'_, f64>, dt: f64) {
    // The nonzero entries of a row, on the stack for every size the command
    // runs (p ≤ 96), on the heap beyond.
    const ON_STACK: usize = 128;
    let mut stack = [(0usize, 0.0f64); ON_STACK];
    let mut heap = Vec::new();
    let nonzero: &mut [(usize, f64)] = if phi.ncols() <= ON_STACK {
        &mut stack[..phi.ncols()]
    } else {
        heap.resize(phi.ncols(), (0, 0.0));
        &mut heap
    };
    for row in phi.row_iter() {
        let mut count = 0;
        for (j, &v) in row.iter().enumerate() {
            if v != 0.0 {
                nonzero[count] = (j, v);
                count += 1;
            }
        }
        let nonzero = &nonzero[..count];
        for (a, &(i, vi)) in nonzero.iter().enumerate() {
            for &(j, vj) in &nonzero[a..] {
                let w = vi * vj * dt;
                g[(i, j)] += w;
                if i != j {
                    g[(j, i)] += w;
                }
            }
        }
    }
}

/// The running G = Σ ΦᵀΦ·Δt.
#[derive(Debug, Clone)]
pub struct Gram {
    g: DMatrix<f64>,
    duration: f64,
}

impl Gram {
    /// A zero G for p parameters.
    pub fn new(p: usize) -> Self {
        Self {
            g: DMatrix::zeros(p, p),
            duration: 0.0,
        }
    }

    /// G from a sum already made.
    pub fn from_matrix(g: DMatrix<f64>, duration: f64) -> Self {
        Self { g, duration }
    }

    /// Adds ΦᵀΦ·dt (Φ is n × p; a non-finite Φ or dt adds nothing).
    pub fn add(&mut self, phi: DMatrixView<'_, f64>, dt: f64) {
        if phi.iter().all(|v| v.is_finite()) && dt.is_finite() {
            add_gram(&mut self.g, phi, dt);
            self.duration += dt;
        }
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
        let sym = (&self.g + self.g.transpose()) * 0.5;
        let eig = sym.symmetric_eigen();
        let mut order: Vec<usize> = (0..p).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let lambda_min = order.first().map_or(0.0, |&i| eig.eigenvalues[i]);
        let lambda_max = order.last().map_or(0.0, |&i| eig.eigenvalues[i]);
        let tol = p as f64 * f64::EPSILON * lambda_max.abs();
        let rank = eig.eigenvalues.iter().filter(|&&l| l > tol).count();
        let condition = (lambda_min > 0.0).then(|| lambda_max / lambda_min);
        let poorly_excited: Vec<Direction> = order
            .iter()
            .filter(|&&i| eig.eigenvalues[i] * MAX_CONDITION < lambda_max || lambda_max <= 0.0)
            .map(|&i| {
                let v = eig.eigenvectors.column(i);
                let mut parameters: Vec<(String, f64)> = (0..p)
                    .filter(|&j| v[j] * v[j] >= MIN_SHARE)
                    .map(|j| {
                        (
                            names.get(j).cloned().unwrap_or_else(|| format!("θ{j}")),
                            v[j] * v[j],
                        )
                    })
                    .collect();
                parameters.sort_by(|a, b| b.1.total_cmp(&a.1));
                Direction {
                    eigenvalue: eig.eigenvalues[i],
                    parameters,
                }
            })
            .collect();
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
        if !drifting.is_empty() {
            let names: Vec<&str> = drifting.iter().map(|d| d.name.as_str()).collect();
            parts.push(format!(
                "the estimate is still drifting over the last 10 % of the run ({}): run longer",
                names.join(", ")
            ));
        }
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
            warning: (!parts.is_empty()).then(|| parts.join("; ")),
        }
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
    drift_of_change(names, last.1, &change)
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
            })
        })
        .collect()
}

/// The lines of the text report.
pub fn print(r: &Identifiability) {
    let cond = r.condition.map_or("∞".to_string(), |c| format!("{c:.3e}"));
    println!(
        "  identifiability: Gram λ_min {:.3e}, λ_max {:.3e}, condition {cond}, rank {} of {}",
        r.lambda_min, r.lambda_max, r.rank, r.p
    );
    for d in &r.poorly_excited {
        let on: Vec<String> = d
            .parameters
            .iter()
            .map(|(n, s)| format!("{n} {:.0} %", 100.0 * s))
            .collect();
        println!(
            "    poorly excited: λ {:.3e} on {}",
            d.eigenvalue,
            on.join(", ")
        );
    }
    if let Some(w) = &r.warning {
        println!("  WARNING: {w}");
    }
}

#[cfg(test)]
mod gram_tests {
    use super::*;

    /// The sparse update is ΦᵀΦ·dt: against the dense product on a
    /// regressor with zeros in every pattern (a full row, a row of zeros, a
    /// lone entry), to rounding (each entry is a sum of at most n = 3 products,
    /// so 4 ulps of the largest covers any order), and exactly symmetric.
    #[test]
    fn the_sparse_update_is_the_dense_product() {
        let phi = DMatrix::from_row_slice(
            3,
            5,
            &[
                1.5, -2.0, 0.25, 3.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 7.0, 0.0, 0.0,
            ],
        );
        let mut g = DMatrix::from_element(5, 5, 0.125);
        let expected = &g + phi.transpose() * &phi * 0.01;
        add_gram(&mut g, phi.as_view(), 0.01);
        let scale = expected.amax();
        for (a, b) in g.iter().zip(expected.iter()) {
            assert!(
                (a - b).abs() <= 4.0 * f64::EPSILON * scale,
                "{a} against {b}"
            );
        }
        assert_eq!(g, g.transpose());
    }
}
