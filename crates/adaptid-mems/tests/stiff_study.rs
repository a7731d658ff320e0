//! The stiff route on the paper's study at P = 10⁴·I (the last row of
//! `p_sweep`): RODAS4 with error control against RK4 at the step `p_sweep`
//! uses there.

use adaptid_mems::{PaperStudy, StudySolver};

/// Over T = 20 (the adaptation's active phase, where the steps are
/// smallest), RODAS4 at rtol 1e-7, atol 1e-10 against RK4 at dt = 1e-5:
/// the recorded Ω̂ agrees to 5e-5 at every record (measured 1.9e-5, 1.8e-4
/// at rtol 1e-6 and 1.8e-6 at 1e-8: the gap follows the tolerance), and
/// Â(20) to 3e-6 (measured 8.3e-7). RK4's own error at dt = 1e-5 is below
/// 2e-7 (its records move by 1.6e-7 when dt is halved), so the gap is the
/// stiff method's. 5e-5 is 0.05 % of Ω = 0.1: the table's settle time (2 %
/// band) and overshoot (whole percent) are the same from either method.
#[test]
fn rodas4_agrees_with_rk4_at_p_1e4() {
    let base = PaperStudy {
        p_gain: 1e4,
        t_end: 20.0,
        ..PaperStudy::default()
    };
    let rk4 = PaperStudy { dt: 1e-5, ..base }.run().unwrap();
    let stiff = PaperStudy {
        solver: StudySolver::Rodas4 {
            rtol: 1e-7,
            atol: 1e-10,
        },
        ..base
    }
    .run()
    .unwrap();
    assert_eq!(stiff.termination, adaptid_core::Termination::Completed);
    assert_eq!(stiff.samples.len(), rk4.samples.len());
    let gap = rk4
        .samples
        .iter()
        .zip(&stiff.samples)
        .map(|(a, b)| {
            // RK4 records on its grid dt·k, RODAS4 at multiples of 0.01: a rounding apart.
            assert!((a.t - b.t).abs() < 1e-9, "{} vs {}", a.t, b.t);
            (a.omega_hat - b.omega_hat).abs()
        })
        .fold(0.0, f64::max);
    assert!(gap < 5e-5, "max |ΔΩ̂| {gap:.2e}");
    let a_gap = (rk4.a_hat - stiff.a_hat).amax();
    assert!(a_gap < 3e-6, "max |ΔÂ(20)| {a_gap:.2e}");
    // Error control, not stability, sets its steps: far fewer than RK4's 2 000 000.
    assert!(stiff.statistics.steps < 200_000, "{:?}", stiff.statistics);
}

/// The stiff solver is refused, not ignored, where the study integrates
/// with RK4 itself (the sampled loop that a noisy run uses).
#[test]
fn rodas4_is_refused_with_noise() {
    let study = PaperStudy {
        t_end: 0.1,
        noise: Some(adaptid_mems::MeasurementNoise::absolute([1e-3; 4], 7)),
        solver: StudySolver::Rodas4 {
            rtol: 1e-6,
            atol: 1e-9,
        },
        ..PaperStudy::default()
    };
    let err = study.run().unwrap_err();
    assert!(
        matches!(err, adaptid_core::Error::Unsupported { name: "solver", .. }),
        "{err}"
    );
}
