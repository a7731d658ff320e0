//! Bad input is a typed error that names what was wrong, never a panic, and a
//! failed online update loses nothing.

use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};

type Par = FullMatrix<f64, 2, 1, 4>;

fn par() -> Par {
    Par::new(Matrix2x1::new(0.0, 1.0)).unwrap()
}

fn law() -> Lyapunov<f64, 4> {
    Lyapunov::new(AdaptationGain::scalar(1.0).unwrap())
}

fn plant() -> LinearPlant<f64, 2, 1> {
    LinearPlant::new(Matrix2::new(0.0, 1.0, -1.0, -1.0), Matrix2x1::new(0.0, 1.0)).unwrap()
}

fn identifier() -> SeriesParallel<f64, Par, Lyapunov<f64, 4>, 2, 1, 4> {
    SeriesParallel::builder(-Matrix2::identity(), par(), law())
        .build()
        .unwrap()
}

#[test]
fn reference_model_must_be_hurwitz() {
    let err = SeriesParallel::builder(Matrix2::new(0.5, 0.0, 0.0, -1.0), par(), law())
        .build()
        .unwrap_err();
    match err {
        Error::NotHurwitz {
            name,
            max_real_part,
        } => {
            assert_eq!(name, "A_m");
            assert!((max_real_part - 0.5).abs() < 1e-12);
        }
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn p_given_directly_is_validated_with_the_q_it_implies() {
    let a_m = -Matrix2::identity();
    let not_pd = SeriesParallel::builder(a_m, par(), law())
        .p(Matrix2::new(1.0, 0.0, 0.0, -1.0))
        .build()
        .unwrap_err();
    assert!(
        matches!(not_pd, Error::NotPositiveDefinite { name: "P", .. }),
        "{not_pd}"
    );
    let asym = SeriesParallel::builder(a_m, par(), law())
        .p(Matrix2::new(1.0, 0.1, 0.0, 1.0))
        .build()
        .unwrap_err();
    assert!(
        matches!(asym, Error::NotSymmetric { name: "P", .. }),
        "{asym}"
    );
    // A Hurwitz A_m with a P > 0 whose Q = −(A_mᵀP + PA_m) is indefinite:
    // A_m = [[−1, 10], [0, −1]], P = I gives Q = [[2, −10], [−10, 2]].
    let q_bad = SeriesParallel::builder(Matrix2::new(-1.0, 10.0, 0.0, -1.0), par(), law())
        .p(Matrix2::identity())
        .build()
        .unwrap_err();
    assert!(
        matches!(q_bad, Error::NotPositiveDefinite { name, .. } if name.starts_with('Q')),
        "{q_bad}"
    );
}

#[test]
fn q_must_be_symmetric_positive_definite() {
    let err = SeriesParallel::builder(-Matrix2::identity(), par(), law())
        .q(Matrix2::new(1.0, 0.0, 0.0, 0.0))
        .build()
        .unwrap_err();
    assert!(
        matches!(err, Error::NotPositiveDefinite { name: "Q", .. }),
        "{err}"
    );
}

#[test]
fn non_finite_initial_values_are_rejected() {
    let err = SeriesParallel::builder(-Matrix2::identity(), par(), law())
        .initial_estimate(Vector4::new(0.0, f64::INFINITY, 0.0, 0.0))
        .build()
        .unwrap_err();
    assert_eq!(
        err,
        Error::NonFinite {
            name: "θ̂(0)",
            index: 1
        }
    );
    assert!(Par::new(Matrix2x1::new(f64::NAN, 0.0)).is_err());
    assert!(LinearPlant::new(Matrix2::new(0.0, f64::NAN, 0.0, 0.0), Matrix2x1::zeros()).is_err());
}

#[test]
fn gains_are_validated() {
    assert!(AdaptationGain::<f64, 4>::scalar(0.0).is_err());
    assert!(AdaptationGain::<f64, 4>::scalar(f64::NAN).is_err());
    assert!(AdaptationGain::<f64, 2>::diagonal(Vector2::new(1.0, -1.0)).is_err());
    assert!(NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0).unwrap(), -1.0).is_err());
}

#[test]
fn a_failed_online_update_leaves_the_state_as_it_was() {
    let mut id = identifier();
    let u = Vector1::new(1.0);
    id.update(&mut Rk4, &Vector2::new(1.0, 0.5), &u, 1e-2)
        .unwrap();
    let before = *id.state();
    let t_before = id.time();
    let err = id
        .update(&mut Rk4, &Vector2::new(f64::NAN, 0.0), &u, 1e-2)
        .unwrap_err();
    assert_eq!(
        err,
        Error::NonFinite {
            name: "x",
            index: 0
        }
    );
    assert!(matches!(
        id.update(&mut Rk4, &Vector2::new(1.0, 0.0), &u, 0.0),
        Err(Error::NotPositive { name: "dt", .. })
    ));
    // A sample so large that no step is stable (the step guard's ω² overflows),
    // or, unguarded, the step overflows: reported, not stored.
    let err = id
        .update(&mut Rk4, &Vector2::new(1e200, 1e200), &u, 1.0)
        .unwrap_err();
    assert!(
        matches!(err, Error::StepUnstable { name: "dt", .. }),
        "{err}"
    );
    assert_eq!(*id.state(), before);
    let err = id
        .update(
            &mut adaptid_core::testing::Unguarded(Rk4),
            &Vector2::new(1e200, 1e200),
            &u,
            1.0,
        )
        .unwrap_err();
    assert!(matches!(err, Error::Diverged { .. }), "{err}");
    assert_eq!(*id.state(), before);
    assert_eq!(id.time(), t_before);
}

#[test]
fn simulation_settings_are_validated() {
    let u = PerChannel([Sinusoid::new(1.0, 1.0)]);
    let dt = Simulation::new(plant(), u, identifier())
        .dt(-1.0)
        .run()
        .unwrap_err();
    assert!(matches!(dt, Error::NotPositive { name: "dt", .. }));
    let t = Simulation::new(plant(), u, identifier())
        .t_end(f64::NAN)
        .run()
        .unwrap_err();
    assert!(matches!(t, Error::NotPositive { name: "t_end", .. }));
    let x0 = Simulation::new(plant(), u, identifier())
        .initial_plant_state(Vector2::new(0.0, f64::NAN))
        .run()
        .unwrap_err();
    assert_eq!(
        x0,
        Error::NonFinite {
            name: "x(0)",
            index: 1
        }
    );
}

/// The step count lands exactly on t_end, with records at whole multiples of
/// the interval and at the final instant.
#[test]
fn steps_and_records_land_on_the_requested_times() {
    let out = Simulation::new(plant(), PerChannel([Sinusoid::new(1.0, 1.0)]), identifier())
        .integrator(Heun)
        .dt(0.1)
        .t_end(1.05)
        .record_every(0.5)
        .run()
        .unwrap();
    assert_eq!(out.statistics.steps, 11);
    assert_eq!(out.statistics.rhs_evaluations, 22);
    let times: Vec<f64> = out.trajectory.records.iter().map(|r| r.t).collect();
    assert_eq!(times.len(), 4);
    approx::assert_abs_diff_eq!(times[1], 0.5, epsilon = 1e-12);
    approx::assert_abs_diff_eq!(times[2], 1.0, epsilon = 1e-12);
    assert_eq!(times[3], 1.05);
    assert_eq!(out.final_time, 1.05);
    assert_eq!(out.termination, Termination::Completed);
}

/// The online update and the simulator integrate the same right-hand side:
/// feeding the simulated plant's samples to `update` with Euler reproduces the
/// simulator's Euler run exactly.
#[test]
fn online_update_matches_the_simulator() {
    let u = PerChannel([Sinusoid::new(1.0, 1.0)]);
    let out = Simulation::new(plant(), u, identifier())
        .integrator(Euler)
        .dt(0.01)
        .t_end(2.0)
        .run()
        .unwrap();
    let mut online = identifier();
    for pair in out.trajectory.records.windows(2) {
        online
            .update(&mut Euler, &pair[0].x, &pair[0].u, 0.01)
            .unwrap();
        approx::assert_relative_eq!(
            online.state().theta_hat,
            pair[1].theta_hat,
            max_relative = 1e-12
        );
    }
    approx::assert_relative_eq!(
        online.estimate(),
        out.identifier.estimate(),
        max_relative = 1e-12
    );
}
