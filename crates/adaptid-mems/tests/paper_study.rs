//! The paper's study (Section 4): the accuracy the README promises, and the
//! integration error behaving as RK4's fourth order says it should.

use adaptid_core::Termination;
use adaptid_mems::{rates, PaperStudy, StudyResult};
use approx::assert_abs_diff_eq;

fn run(dt: f64) -> StudyResult {
    let result = PaperStudy {
        dt,
        ..PaperStudy::default()
    }
    .run()
    .expect("the paper's scenario is valid");
    assert_eq!(result.termination, Termination::Completed);
    result
}

/// With P = 100·I, T = 60 and RK4 at dt = 1e-4, Â matches A to 1e-5 and Ω̂ matches
/// 0.1 to 1e-5.
#[test]
fn default_study_identifies_a_and_the_rate() {
    let r = run(1e-4);
    assert_abs_diff_eq!(r.a_hat, r.a_true, epsilon = 1e-5);
    assert_abs_diff_eq!(rates::omega_z(&r.a_hat), 0.1, epsilon = 1e-5);
    assert_abs_diff_eq!(r.summary.omega_hat_final, 0.1, epsilon = 1e-5);
    // The observer property: ε → 0.
    assert!(
        r.summary.max_abs_eps_final < 1e-6,
        "{}",
        r.summary.max_abs_eps_final
    );
    // Theory §6: about 30 time units to the 2 % band at p = 100.
    let settle = r.summary.settle_time_2pct.expect("Ω̂ settles by T = 60");
    assert!((20.0..40.0).contains(&settle), "settle time {settle}");
    // Statistics: 600 000 RK4 steps of four evaluations each.
    assert_eq!(r.statistics.steps, 600_000);
    assert_eq!(r.statistics.rhs_evaluations, 2_400_000);
    // V = εᵀPε + tr(ÃᵀÃ) never increases beyond rounding (3.14).
    let v: Vec<f64> = r.samples.iter().map(|s| s.lyapunov).collect();
    let worst_rise = v.windows(2).map(|w| w[1] - w[0]).fold(f64::MIN, f64::max);
    assert!(worst_rise <= 1e-9 * v[0], "V rose by {worst_rise}");
    assert!(v[v.len() - 1] < 1e-6 * v[0]);
}

/// Halving dt shrinks the change in the result sixteenfold: the recorded Ω̂
/// trajectory is a property of the RK4 method, not of the chosen step.
#[test]
fn halving_dt_changes_the_result_by_a_sixteenth() {
    let coarse = run(2e-4);
    let medium = run(1e-4);
    let fine = run(5e-5);
    let max_gap = |a: &StudyResult, b: &StudyResult| {
        assert_eq!(a.samples.len(), b.samples.len());
        a.samples
            .iter()
            .zip(&b.samples)
            .map(|(x, y)| {
                assert_abs_diff_eq!(x.t, y.t, epsilon = 1e-9);
                (x.omega_hat - y.omega_hat).abs()
            })
            .fold(0.0, f64::max)
    };
    let (first, second) = (max_gap(&coarse, &medium), max_gap(&medium, &fine));
    let ratio = first / second;
    println!("max |ΔΩ̂| 2e-4→1e-4: {first:e}, 1e-4→5e-5: {second:e}, ratio {ratio:.3}");
    // 2⁴ = 16 for a fourth-order method; the band allows the next-order term
    // and the rounding that the finest pair starts to feel.
    assert!((14.0..18.0).contains(&ratio), "ratio {ratio}");
}

#[test]
fn bad_configuration_is_a_typed_error() {
    for bad in [
        PaperStudy {
            dt: 0.0,
            ..PaperStudy::default()
        },
        PaperStudy {
            t_end: -1.0,
            ..PaperStudy::default()
        },
        PaperStudy {
            p_gain: f64::NAN,
            ..PaperStudy::default()
        },
        PaperStudy {
            record_interval: 0.0,
            ..PaperStudy::default()
        },
    ] {
        let err = bad.run().unwrap_err();
        assert!(
            matches!(err, adaptid_core::Error::NotPositive { .. }),
            "{err}"
        );
    }
}

/// A step beyond RK4's stability limit (the plant's modes at ±23.6i and
/// A_m = −20 I need dt ≲ 2.6/(20 + 23.6)) is refused before the first step,
/// naming dt and the limit, instead of diverging.
#[test]
fn a_step_beyond_the_stability_limit_is_refused() {
    let err = PaperStudy {
        p_gain: 100.0,
        dt: 0.25,
        t_end: 600.0,
        record_interval: 0.25,
        ..PaperStudy::default()
    }
    .run()
    .unwrap_err();
    match err {
        adaptid_core::Error::StepUnstable {
            name: "dt",
            step,
            limit,
            time,
        } => {
            assert_eq!((step, time), (0.25, 0.0));
            assert!(limit > 0.05 && limit < 0.25, "{limit}");
        }
        other => panic!("{other:?}"),
    }
}

/// The summary's settle time, peak and overshoot are of Ω̂ at every step, so
/// they are the same whatever the record interval (records every 0.01, every
/// 0.1 and every 0.37), with and without noise. At P = 300·I Ω̂ settles in
/// about 13, within T = 20.
#[test]
fn the_summary_does_not_depend_on_the_record_interval() {
    for noise in [
        None,
        Some(adaptid_mems::MeasurementNoise::absolute([1e-5; 4], 3)),
    ] {
        let summary = |record_interval: f64| {
            let r = PaperStudy {
                p_gain: 300.0,
                dt: 1e-3,
                t_end: 20.0,
                record_interval,
                noise,
                ..PaperStudy::default()
            }
            .run()
            .unwrap();
            assert_eq!(r.termination, Termination::Completed);
            (r.summary, r.samples)
        };
        let (fine, _) = summary(0.01);
        assert!(fine.settle_time_2pct.is_some(), "{noise:?}: {fine:?}");
        for interval in [0.1, 0.37] {
            let (coarse, records) = summary(interval);
            assert_eq!(fine, coarse, "{noise:?}, record interval {interval}");
            // Not vacuous: the records alone miss the peak.
            let recorded_peak = records.iter().map(|s| s.omega_hat).fold(f64::MIN, f64::max);
            assert!(recorded_peak < fine.peak_omega_hat, "{noise:?}, {interval}");
        }
    }
}
