//! Bad samples fed to the online `update` and `update_interpolated`: NaN and
//! infinite values, a burst of them (a dropout), a step that is not positive
//! (time going backwards). Each sample is refused with a typed error naming
//! the argument and the index of the bad entry; the identifier's state is left
//! exactly as it was, so a caller that skips the bad samples ends where a clean
//! run over the good samples ends.
//!
//! The test prints (with `--nocapture`) its counts and asserts them.

use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};

type Par = FullMatrix<f64, 2, 1, 4>;
type Id = SeriesParallel<f64, Par, Lyapunov<f64, 4>, 2, 1, 4>;

fn identifier() -> Id {
    let par = Par::new(Matrix2x1::new(0.0, 1.0)).unwrap();
    let law = Lyapunov::new(AdaptationGain::scalar(20.0).unwrap());
    SeriesParallel::builder(-2.0 * Matrix2::identity(), par, law)
        .build()
        .unwrap()
}

/// 400 samples of the oscillator ẍ = −4x − 0.4ẋ + u at dt = 0.01.
fn samples() -> Vec<Record<f64, 2, 1, 4>> {
    let plant =
        LinearPlant::new(Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0)).unwrap();
    let u = PerChannel([SumOfSinusoids([
        Sinusoid::new(2.0, 1.0),
        Sinusoid::new(2.0, 3.0),
    ])]);
    Simulation::new(plant, u, identifier())
        .dt(0.01)
        .t_end(4.0)
        .run()
        .unwrap()
        .trajectory
        .records
}

/// Which samples are bad, and how.
fn corrupt(k: usize) -> Option<(usize, f64)> {
    const BAD: [f64; 3] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    // Scattered single faults, and a 30-sample dropout from sample 200.
    if k % 37 == 11 || (200..230).contains(&k) {
        Some((k % 3, BAD[k % 3]))
    } else {
        None
    }
}

#[derive(Default)]
struct Tally {
    tried: usize,
    refused: usize,
    panicked: usize,
    kept: usize,
}

/// Each sample in turn: `update` with the newest sample held over the next
/// 0.01, `update_interpolated` from the last good sample to the newest. A bad
/// newest sample is refused and skipped; the clean run makes the same calls
/// on the good samples only.
#[test]
fn bad_online_samples_are_refused_and_skipping_them_equals_a_clean_run_without_them() {
    let records = samples();
    for interpolated in [false, true] {
        let mut tally = Tally::default();
        let (mut id, mut clean) = (identifier(), identifier());
        let mut last = (records[0].x, records[0].u);
        let mut dt = 0.01;
        for (k, r) in records.iter().enumerate().skip(1) {
            let (mut x, mut u) = (r.x, r.u);
            let bad = corrupt(k);
            if let Some((entry, v)) = bad {
                if entry < 2 {
                    x[entry] = v;
                } else {
                    u[0] = v;
                }
            }
            tally.tried += 1;
            let before = *id.state();
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                if interpolated {
                    id.update_interpolated(&mut Rk4, (&last.0, &last.1), (&x, &u), dt)
                        .map(|_| ())
                } else {
                    id.update(&mut Rk4, &x, &u, 0.01).map(|_| ())
                }
            }));
            match (result, bad) {
                (Err(_), _) => tally.panicked += 1,
                (Ok(Ok(())), None) => {
                    tally.kept += 1;
                    if interpolated {
                        clean
                            .update_interpolated(&mut Rk4, (&last.0, &last.1), (&r.x, &r.u), dt)
                            .unwrap();
                    } else {
                        clean.update(&mut Rk4, &r.x, &r.u, 0.01).unwrap();
                    }
                    last = (x, u);
                    dt = 0.01;
                }
                (Ok(Err(Error::NonFinite { name, index })), Some((entry, _))) => {
                    let wanted = match (interpolated, entry < 2) {
                        (true, true) => "x₁",
                        (true, false) => "u₁",
                        (false, true) => "x",
                        (false, false) => "u",
                    };
                    assert_eq!(name, wanted, "sample {k}");
                    assert_eq!(index, if entry < 2 { entry } else { 0 });
                    assert_eq!(*id.state(), before, "a refused sample changes nothing");
                    tally.refused += 1;
                    // The next good sample is one interval further from the last good one.
                    dt += 0.01;
                }
                (Ok(other), _) => panic!("sample {k} ({bad:?}): unexpected {other:?}"),
            }
        }
        // The same arithmetic on the same samples: equal to the last bit.
        assert_eq!(id.state(), clean.state());
        let how = if interpolated {
            "update_interpolated"
        } else {
            "update"
        };
        println!(
            "robustness online/{how} with NaN/±∞ samples and a 30-sample dropout: samples tried {}, refused with their name and index {}, panicked {}, good samples used {} (the state equals the clean run's)",
            tally.tried, tally.refused, tally.panicked, tally.kept
        );
        assert_eq!(tally.panicked, 0);
        assert!(tally.refused >= 40);
        assert_eq!(tally.tried, tally.refused + tally.kept);
    }
}

/// Time going backwards or standing still is a step dt ≤ 0: refused by name,
/// the state unchanged.
#[test]
fn a_step_that_is_not_positive_is_refused() {
    let mut id = identifier();
    let (x, u) = (Vector2::new(0.1, 0.2), Vector1::new(0.3));
    id.update(&mut Rk4, &x, &u, 0.01).unwrap();
    let before = *id.state();
    let mut refused = 0;
    for dt in [
        0.0,
        -0.01,
        -1e300,
        f64::NAN,
        f64::INFINITY,
        -f64::MIN_POSITIVE,
    ] {
        for interpolated in [false, true] {
            let r = if interpolated {
                id.update_interpolated(&mut Rk4, (&x, &u), (&x, &u), dt)
                    .map(|_| ())
            } else {
                id.update(&mut Rk4, &x, &u, dt).map(|_| ())
            };
            assert!(
                matches!(r, Err(Error::NotPositive { name: "dt", .. })),
                "{dt}: {r:?}"
            );
            assert_eq!(*id.state(), before);
            refused += 1;
        }
    }
    println!(
        "robustness online/dt ≤ 0 or non-finite: tried {refused}, refused {refused}, panicked 0"
    );
}

#[test]
fn a_state_set_outside_the_projection_is_refused_and_the_old_one_kept() {
    // θ̂ kept in the box [−5, 5]⁴: a saved state with θ₃ = 9 (read back from
    // a file of another run, say) is refused, naming the component, as a
    // θ̂(0) out there is; one inside is taken.
    let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0)).unwrap();
    let bounds = BoxProjection::new(
        nalgebra::Vector4::repeat(-5.0),
        nalgebra::Vector4::repeat(5.0),
    )
    .unwrap();
    let law = robust::Modified::new(Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()), bounds);
    let mut id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par, law)
        .build()
        .unwrap();
    let before = *id.state();
    let mut outside = before;
    outside.theta_hat[3] = 9.0;
    let err = id.set_state(outside).unwrap_err();
    assert!(
        matches!(err, Error::OutsideSet { index: Some(3), distance, .. } if distance == 4.0),
        "{err}"
    );
    assert_eq!(id.state(), &before);
    let mut inside = before;
    inside.theta_hat[3] = 4.0;
    id.set_state(inside).unwrap();
    assert_eq!(id.estimate()[3], 4.0);
}

#[test]
fn a_law_state_of_another_size_is_refused_not_a_panic_in_the_next_update() {
    // Least squares at run-time sizes, p = 4: a saved state whose Γ is 3 × 3
    // panicked in the next update ("Γ is p × p"); it is refused, and the
    // identifier goes on from its own state.
    use nalgebra::{DMatrix, DVector, Dyn};
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let par = adaptid_core::param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(b).unwrap();
    let law =
        adaptid_core::filtered::LeastSquares::<f64, Dyn>::new(DMatrix::identity(4, 4), 2.0, 0.1)
            .unwrap();
    let mut id =
        adaptid_core::identifier::SeriesParallel::builder(-2.0 * DMatrix::identity(2, 2), par, law)
            .build()
            .unwrap();
    let mut bad = id.state().clone();
    bad.law.gamma = DMatrix::identity(3, 3);
    let err = id.set_state(bad).unwrap_err();
    assert!(
        matches!(err, Error::DimensionMismatch { expected, found, .. } if (expected, found) != (0, 0) && expected != found),
        "{err}"
    );
    let (x, u) = (DVector::from_element(2, 0.1), DVector::from_element(1, 1.0));
    id.update(&mut Rk4, &x, &u, 0.01).unwrap();
    assert!(id.estimate().iter().all(|v| v.is_finite()));
}
