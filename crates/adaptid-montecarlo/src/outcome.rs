//! What the statistics of a gyroscope batch are made of, one [`Outcome`] per
//! successful run, and the statistics of an SI study over them.
//!
//! An outcome is kept as a fixed-size little-endian record ([`encode`],
//! [`decode`]): a shard writes its runs' records next to its runs.csv, and a
//! merge reads them back bit for bit instead of parsing the CSV and making
//! each run's identifiability report again. The record of run i is at byte
//! i·[`record_size`] of the shard's file:
//!
//! | bytes | content |
//! |---|---|
//! | 0 | 1 for a successful run, 0 for a failed one (the rest is then zero) |
//! | 1 | flags: 1 settled, 2 the condition number exists, 4 poorly excited, 8 drifting |
//! | 2–3 | `not_identified`, u16: bit k for θₖ = `A[k/4][k%4]` |
//! | 4–7 | zero |
//! | 8–47 | f64: settle time (0 if none), (Ω̂ − Ω)/Ω, max\|Â − A\|/max\|A\|, cond G (0 if none), λ_min of G |
//! | 48–175 | f64: Â(T) row-major |
//! | 176–239 | with an SI study only: f64, the drawn value of each [`PhysicalParameter`] |

use adaptid_mems::Physical;
use rayon::prelude::*;

use crate::gyroscope::GyroscopeRun;
use crate::physical::{PhysicalParameter, PhysicalStudy};
use crate::stats::{spearman_each, standardised_regression, Quantiles};

/// The identifiability of one run as a batch counts it (the command line
/// makes it from the run's report of the regressor Gram matrix G).
///
/// ```
/// use adaptid_montecarlo::outcome::Excitation;
/// let e = Excitation { condition: Some(3.0), lambda_min: 0.5, poorly_excited: false, drifting: false, not_identified: 0 };
/// assert!(e.identified());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excitation {
    /// λ_max/λ_min of G, `None` when λ_min ≤ 0.
    pub condition: Option<f64>,
    /// λ_min of G.
    pub lambda_min: f64,
    /// Some direction of G was poorly excited.
    pub poorly_excited: bool,
    /// Some parameter still drifted at the end.
    pub drifting: bool,
    /// Bit k set: θₖ = `A[k/4][k%4]` was not identified.
    pub not_identified: u16,
}

impl Excitation {
    /// Every parameter identified: nothing poorly excited, nothing drifting.
    ///
    /// ```
    /// use adaptid_montecarlo::outcome::Excitation;
    /// let e = Excitation { condition: None, lambda_min: 0.0, poorly_excited: true, drifting: false, not_identified: 1 };
    /// assert!(!e.identified());
    /// ```
    pub fn identified(&self) -> bool {
        !self.poorly_excited && !self.drifting
    }
}

/// One successful run, as the batch statistics use it.
///
/// ```
/// use adaptid_montecarlo::gyroscope::GyroscopeScenario;
/// use adaptid_montecarlo::outcome::{Excitation, Outcome};
/// use adaptid_montecarlo::run_rng;
/// let scenario = GyroscopeScenario { t_end: 2.0, ..GyroscopeScenario::default() };
/// let run = scenario.run(0, &mut run_rng(1, 0))?;
/// let e = Excitation { condition: Some(10.0), lambda_min: 1.0, poorly_excited: false, drifting: false, not_identified: 0 };
/// let o = Outcome::of_run(&run, e);
/// assert_eq!((o.omega_error, o.a_hat[1]), (run.omega_error, run.a_hat[(0, 1)]));
/// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// When Ω̂ settled, `None` if not by T.
    pub settle_time: Option<f64>,
    /// (Ω̂ − Ω)/Ω at T.
    pub omega_error: f64,
    /// max|Â − A|/max|A| at T.
    pub a_error: f64,
    /// Â(T), row-major.
    pub a_hat: [f64; 16],
    /// The drawn SI parameters, indexed as [`PhysicalParameter::ALL`] (zero
    /// without an SI study).
    pub drawn: [f64; 8],
    /// The run's identifiability.
    pub excitation: Excitation,
}

impl Outcome {
    /// The outcome of `run`, with its identifiability.
    ///
    /// ```
    /// # use adaptid_montecarlo::{gyroscope::GyroscopeScenario, outcome::{Excitation, Outcome}, run_rng};
    /// # let run = GyroscopeScenario { t_end: 1.0, ..GyroscopeScenario::default() }.run(0, &mut run_rng(1, 0))?;
    /// # let e = Excitation { condition: None, lambda_min: 0.0, poorly_excited: true, drifting: false, not_identified: 0 };
    /// assert_eq!(Outcome::of_run(&run, e).drawn, [0.0; 8]); // no SI study
    /// # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
    /// ```
    pub fn of_run(run: &GyroscopeRun, excitation: Excitation) -> Self {
        let drawn = run.physical.as_ref().map_or([0.0; 8], |g: &Physical| {
            PhysicalParameter::ALL.map(|p| p.get(g))
        });
        Self {
            settle_time: run.settle_time,
            omega_error: run.omega_error,
            a_error: run.a_error,
            a_hat: std::array::from_fn(|k| run.a_hat[(k / 4, k % 4)]),
            drawn,
            excitation,
        }
    }
}

/// The bytes of one record: 176, and 240 with the drawn values of an SI study.
///
/// ```
/// use adaptid_montecarlo::outcome::record_size;
/// assert_eq!((record_size(false), record_size(true)), (176, 240));
/// ```
pub fn record_size(physical: bool) -> usize {
    176 + if physical { 64 } else { 0 }
}

/// Appends the record of a run (`None`: failed) to `out`.
///
/// ```
/// use adaptid_montecarlo::outcome::{decode, encode, record_size};
/// let mut bytes = Vec::new();
/// encode(None, false, &mut bytes);
/// assert_eq!(bytes.len(), record_size(false));
/// assert_eq!(decode(&bytes, false), Ok(None));
/// ```
pub fn encode(outcome: Option<&Outcome>, physical: bool, out: &mut Vec<u8>) {
    let start = out.len();
    out.resize(start + record_size(physical), 0);
    let Some(o) = outcome else {
        return;
    };
    let r = &mut out[start..];
    let e = &o.excitation;
    r[0] = 1;
    r[1] = u8::from(o.settle_time.is_some())
        | u8::from(e.condition.is_some()) << 1
        | u8::from(e.poorly_excited) << 2
        | u8::from(e.drifting) << 3;
    r[2..4].copy_from_slice(&e.not_identified.to_le_bytes());
    let values = [
        o.settle_time.unwrap_or(0.0),
        o.omega_error,
        o.a_error,
        e.condition.unwrap_or(0.0),
        e.lambda_min,
    ]
    .into_iter()
    .chain(o.a_hat)
    .chain(o.drawn.into_iter().filter(|_| physical));
    for (k, v) in values.enumerate() {
        r[8 + 8 * k..16 + 8 * k].copy_from_slice(&v.to_le_bytes());
    }
}

/// The run of one record of [`record_size`] bytes; `Err` says what is
/// wrong with it.
///
/// ```
/// use adaptid_montecarlo::outcome::decode;
/// let mut bytes = vec![0u8; 176];
/// bytes[0] = 7;
/// assert!(decode(&bytes, false).is_err());
/// ```
///
/// # Errors
/// A record of another size, or with a status, flag or padding that
/// [`encode`] does not write.
pub fn decode(record: &[u8], physical: bool) -> Result<Option<Outcome>, String> {
    if record.len() != record_size(physical) {
        return Err(format!(
            "a record of {} bytes, {} expected",
            record.len(),
            record_size(physical)
        ));
    }
    let f = |k: usize| {
        let mut b = [0; 8];
        b.copy_from_slice(&record[8 + 8 * k..16 + 8 * k]);
        f64::from_le_bytes(b)
    };
    match record[0] {
        0 if record.iter().all(|&b| b == 0) => return Ok(None),
        1 if record[1] & !0x0f == 0 && record[4..8] == [0; 4] => {}
        _ => return Err("not a record as `montecarlo` writes it".into()),
    }
    let flags = record[1];
    Ok(Some(Outcome {
        settle_time: (flags & 1 != 0).then(|| f(0)),
        omega_error: f(1),
        a_error: f(2),
        a_hat: std::array::from_fn(|k| f(5 + k)),
        drawn: std::array::from_fn(|k| if physical { f(21 + k) } else { 0.0 }),
        excitation: Excitation {
            condition: (flags & 2 != 0).then(|| f(3)),
            lambda_min: f(4),
            poorly_excited: flags & 4 != 0,
            drifting: flags & 8 != 0,
            not_identified: u16::from_le_bytes([record[2], record[3]]),
        },
    }))
}

/// The two outcomes of the sensitivity table.
pub const SENSITIVITY_OUTCOMES: [&str; 2] = ["settle_time", "omega_error"];

/// How much one spread moves one outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensitivity {
    /// One of [`SENSITIVITY_OUTCOMES`].
    pub outcome: &'static str,
    /// The spread parameter.
    pub parameter: PhysicalParameter,
    /// Spearman's ρ of the outcome and the drawn value over the successful
    /// runs (an unsettled run's settle time ranks last).
    pub spearman: Option<f64>,
    /// The standardised coefficient of the drawn value in the joint linear
    /// fit of the outcome on every spread parameter (over the settled runs
    /// for the settle time).
    pub standardised: Option<f64>,
    /// R² of that fit (the same for every parameter of the outcome).
    pub r2: Option<f64>,
    /// The runs of the fit.
    pub fit_runs: usize,
}

/// The statistics of an SI study: quantiles of what the runs found and of
/// what they drew, and the sensitivity table.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyStatistics {
    /// Quantiles of the settle time (+∞ for runs that never settled).
    pub settle_time: Option<Quantiles>,
    /// Quantiles of |Ω̂ − Ω|/|Ω| at T.
    pub omega_error: Option<Quantiles>,
    /// Quantiles of each entry of Â(T), row-major.
    pub a_hat: Vec<Quantiles>,
    /// Quantiles of each spread parameter's drawn values.
    pub drawn: Vec<(PhysicalParameter, Quantiles)>,
    /// For each outcome, each spread parameter, by |ρ| from the largest.
    pub sensitivity: Vec<Sensitivity>,
}

/// [`StudyStatistics`] of the successful runs `ok` of `study`; every
/// number depends on `ok` in its order alone (sums run in run order), so a
/// merge of shards gets the single run's bit for bit.
///
/// ```
/// use adaptid_montecarlo::gyroscope::GyroscopeScenario;
/// use adaptid_montecarlo::outcome::{study_statistics, Excitation, Outcome};
/// use adaptid_montecarlo::physical::{ParameterSpread, PhysicalParameter, PhysicalStudy, Shape};
/// use adaptid_montecarlo::{run_rng, MonteCarlo, Progress};
/// let mut study = PhysicalStudy::new(adaptid_mems::Physical::paper(), adaptid_mems::Scales::paper());
/// study.set(PhysicalParameter::KXy, ParameterSpread { shape: Shape::Uniform, relative: true, width: 0.1 });
/// let scenario = GyroscopeScenario { t_end: 1.0, ..GyroscopeScenario::of_physical(study)? };
/// let e = Excitation { condition: None, lambda_min: 0.0, poorly_excited: false, drifting: false, not_identified: 0 };
/// let ok: Vec<Outcome> = MonteCarlo::new(8, 1).progress(Progress::Hidden)
///     .run(|i, rng| scenario.run(i, rng).map(|r| Outcome::of_run(&r, e)))
///     .into_iter().collect::<Result<_, _>>()?;
/// let s = study_statistics(&ok, &study);
/// assert_eq!(s.drawn.len(), 1);
/// assert_eq!(s.sensitivity.len(), 2); // settle time and Ω̂ error on k_xy
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn study_statistics(ok: &[Outcome], study: &PhysicalStudy) -> StudyStatistics {
    let spread = study.spread_parameters();
    let settle: Vec<f64> = ok
        .iter()
        .map(|o| o.settle_time.unwrap_or(f64::INFINITY))
        .collect();
    let omega: Vec<f64> = ok.iter().map(|o| o.omega_error.abs()).collect();
    let drawn: Vec<Vec<f64>> = spread
        .iter()
        .map(|&p| ok.iter().map(|o| o.drawn[p as usize]).collect())
        .collect();
    let a_hat: Vec<Vec<f64>> = (0..16)
        .map(|k| ok.iter().map(|o| o.a_hat[k]).collect())
        .collect();
    // Each column's quantiles are independent: made in parallel, collected in order.
    let columns: Vec<&[f64]> = [settle.as_slice(), omega.as_slice()]
        .into_iter()
        .chain(a_hat.iter().map(Vec::as_slice))
        .chain(drawn.iter().map(Vec::as_slice))
        .collect();
    let quantiles: Vec<Option<Quantiles>> =
        columns.par_iter().map(|c| Quantiles::of(c).ok()).collect();
    let drawn_columns: Vec<&[f64]> = drawn.iter().map(Vec::as_slice).collect();
    let mut sensitivity = Vec::new();
    for (name, y) in SENSITIVITY_OUTCOMES.into_iter().zip([&settle, &omega]) {
        let rho = spearman_each(&drawn_columns, y);
        // The linear fit needs finite values: the settled runs only.
        let keep: Vec<usize> = (0..y.len()).filter(|&i| y[i].is_finite()).collect();
        let ys: Vec<f64> = keep.iter().map(|&i| y[i]).collect();
        let xs: Vec<Vec<f64>> = drawn
            .iter()
            .map(|c| keep.iter().map(|&i| c[i]).collect())
            .collect();
        let xs: Vec<&[f64]> = xs.iter().map(Vec::as_slice).collect();
        let fit = standardised_regression(&xs, &ys);
        let mut rows: Vec<Sensitivity> = spread
            .iter()
            .enumerate()
            .map(|(j, &parameter)| Sensitivity {
                outcome: name,
                parameter,
                spearman: rho[j],
                standardised: fit.as_ref().and_then(|(b, _)| b[j]),
                r2: fit.as_ref().map(|(_, r2)| *r2),
                fit_runs: keep.len(),
            })
            .collect();
        let size = |s: &Sensitivity| s.spearman.map_or(-1.0, f64::abs);
        rows.sort_by(|a, b| size(b).total_cmp(&size(a)));
        sensitivity.extend(rows);
    }
    StudyStatistics {
        settle_time: quantiles[0],
        omega_error: quantiles[1],
        a_hat: quantiles[2..18].iter().flatten().copied().collect(),
        drawn: spread
            .iter()
            .zip(&quantiles[18..])
            .filter_map(|(&p, q)| q.map(|q| (p, q)))
            .collect(),
        sensitivity,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physical::{ParameterSpread, Shape};
    use crate::run_rng;

    fn outcome(k: u64) -> Outcome {
        let v = |i: u64| f64::from_bits(0x3ff0_0000_0000_0000 ^ (k * 7919 + i));
        Outcome {
            settle_time: (k % 2 == 0).then(|| v(1)),
            omega_error: -v(2),
            a_error: v(3),
            a_hat: std::array::from_fn(|i| v(10 + i as u64)),
            drawn: std::array::from_fn(|i| v(40 + i as u64)),
            excitation: Excitation {
                condition: (k % 3 != 0).then_some(f64::INFINITY),
                lambda_min: -v(4),
                poorly_excited: k % 5 == 0,
                drifting: k % 7 == 0,
                not_identified: (k * 40503) as u16,
            },
        }
    }

    #[test]
    fn a_record_reads_back_bit_for_bit() {
        for physical in [false, true] {
            let mut bytes = Vec::new();
            for k in 0..40 {
                encode(
                    (k % 11 != 3).then(|| outcome(k)).as_ref(),
                    physical,
                    &mut bytes,
                );
            }
            let size = record_size(physical);
            assert_eq!(bytes.len(), 40 * size);
            for (k, r) in bytes.chunks(size).enumerate() {
                let mut expected = (k % 11 != 3).then(|| outcome(k as u64));
                if !physical {
                    if let Some(e) = expected.as_mut() {
                        e.drawn = [0.0; 8];
                    }
                }
                assert_eq!(decode(r, physical), Ok(expected), "record {k}");
            }
            // Any stray bit in the header is refused.
            let mut bad = bytes[..size].to_vec();
            bad[5] = 1;
            assert!(decode(&bad, physical).is_err());
        }
    }

    #[test]
    fn the_sensitivity_table_ranks_the_spread_that_drives_each_outcome_first() {
        // Synthetic runs: |Ω̂ error| grows with k_xy, the settle time grows
        // with d_xx (and is +∞ for the three largest d_xx, which rank last
        // but stay out of the linear fit); d_xy moves neither.
        let mut study = PhysicalStudy::new(Physical::paper(), adaptid_mems::Scales::paper());
        let uniform = |w| ParameterSpread {
            shape: Shape::Uniform,
            relative: true,
            width: w,
        };
        for p in [
            PhysicalParameter::KXy,
            PhysicalParameter::DXx,
            PhysicalParameter::DXy,
        ] {
            study.set(p, uniform(0.1));
        }
        let ok: Vec<Outcome> = (0..40)
            .map(|i| {
                let mut rng = run_rng(9, i);
                let g = study.draw(&mut rng);
                let mut o = outcome(i as u64);
                o.drawn = PhysicalParameter::ALL.map(|p| p.get(&g));
                o.omega_error = -(g.k_xy - 11.0).powi(3);
                o.settle_time = (g.d_xx < 1.95e-6).then_some(1e6 * g.d_xx);
                o
            })
            .collect();
        let s = study_statistics(&ok, &study);
        assert_eq!(
            s.drawn.iter().map(|(p, _)| *p).collect::<Vec<_>>(),
            [
                PhysicalParameter::KXy,
                PhysicalParameter::DXx,
                PhysicalParameter::DXy
            ]
        );
        let (_, q) = s.drawn[0];
        assert!(q.values.windows(2).all(|w| w[0] <= w[1]));
        assert!(q.values[0] >= 0.9 * 12.779 && q.values[4] <= 1.1 * 12.779);
        assert_eq!(s.a_hat.len(), 16);
        let rows = |name: &str| -> Vec<Sensitivity> {
            s.sensitivity
                .iter()
                .filter(|r| r.outcome == name)
                .copied()
                .collect()
        };
        let omega = rows("omega_error");
        assert_eq!(omega[0].parameter, PhysicalParameter::KXy);
        // a monotone function of k_xy alone: ρ = 1 exactly
        approx::assert_relative_eq!(omega[0].spearman.unwrap(), 1.0, epsilon = 1e-12);
        assert!(omega[0].standardised.unwrap() > 0.9, "{omega:?}");
        let settle = rows("settle_time");
        assert_eq!(settle[0].parameter, PhysicalParameter::DXx);
        // increasing in d_xx, and the unsettled (largest d_xx) rank last,
        // tied among themselves: ρ just below 1 (the ties' mean rank)
        let rho = settle[0].spearman.unwrap();
        assert!(rho > 0.99 && rho < 1.0, "{rho}");
        // the fit is exact (linear in d_xx) over the settled runs only
        let settled = ok.iter().filter(|o| o.settle_time.is_some()).count();
        assert!(settled < 40 && settled > 10, "{settled}");
        assert_eq!(settle[0].fit_runs, settled);
        approx::assert_relative_eq!(settle[0].standardised.unwrap(), 1.0, epsilon = 1e-9);
        approx::assert_relative_eq!(settle[0].r2.unwrap(), 1.0, epsilon = 1e-9);
        for name in SENSITIVITY_OUTCOMES {
            let rho: Vec<f64> = rows(name)
                .iter()
                .map(|r| r.spearman.map_or(-1.0, f64::abs))
                .collect();
            assert!(rho.windows(2).all(|w| w[0] >= w[1]), "{name}: {rho:?}");
        }
    }
}
