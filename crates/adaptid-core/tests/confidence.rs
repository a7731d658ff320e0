//! The confidence API (theory §8): quantiles against tables, typed errors,
//! the hard bound of noise-free least squares along a run (and a negative
//! control that breaks it), and the confidence gate online.

use adaptid_core::confidence::{
    normal_quantile, student_quantile, Band, BlockConfidence, Confidence, ConfidenceGate, Interval,
    PriorBox,
};
use adaptid_core::*;
use approx::assert_abs_diff_eq;
use nalgebra::{Matrix1, Matrix2, Matrix2x1, Matrix4, Vector1, Vector2, Vector4};

#[test]
fn normal_quantile_matches_tables() {
    // Reference values to 16 digits (Φ⁻¹ from the error function's inverse);
    // AS 241 is accurate to about 1e-16 relative, so 1e-14 absolute is its
    // accuracy with margin for the last-digit rounding.
    for (p, z) in [
        (0.5, 0.0),
        (0.9, 1.281_551_565_544_600_5),
        (0.975, 1.959_963_984_540_054),
        (0.995, 2.575_829_303_548_901),
        (0.025, -1.959_963_984_540_054),
        (0.999_999, 4.753_424_308_817_089),
    ] {
        assert_abs_diff_eq!(normal_quantile(p).unwrap(), z, epsilon = 1e-14);
    }
    // The first tail branch: Φ⁻¹(1e-10) = −6.361340902404056.
    assert_abs_diff_eq!(
        normal_quantile(1e-10).unwrap(),
        -6.361_340_902_404_056,
        epsilon = 1e-13
    );
    for p in [0.0, 1.0, -0.1, f64::NAN, 1e-12] {
        assert!(
            matches!(normal_quantile(p), Err(Error::OutOfRange { .. })),
            "{p}"
        );
    }
}

#[test]
fn student_quantile_matches_tables_within_the_stated_errors() {
    // t_{0.975, ν} from the tables; the expansion is low by the errors theory
    // §8.5 states (3.8e-3, 2.7e-4, 8e-6, 3.1e-7, 3.1e-8): checked to within
    // 10 % of each, so that a change to the series shows.
    for (nu, t, err) in [
        (3.0, 3.182_446_305_284_263, 3.829e-3),
        (5.0, 2.570_581_835_636_314, 2.736e-4),
        (10.0, 2.228_138_851_986_274, 7.955e-6),
        (19.0, 2.093_024_054_408_263, 3.094e-7),
        (30.0, 2.042_272_456_301_238, 3.102e-8),
    ] {
        let got = student_quantile(0.975, nu).unwrap();
        assert!(
            got < t && ((t - got) / err - 1.0).abs() < 0.1,
            "ν = {nu}: {got} vs {t}"
        );
    }
    assert!(student_quantile(0.975, 2.9).is_err());
    assert!(student_quantile(0.975, f64::NAN).is_err());
}

#[test]
fn bad_input_is_a_typed_error() {
    let (e, s) = (Vector2::new(1.0, 2.0), Matrix2::identity());
    for level in [0.0, 1.0, -0.5, f64::NAN] {
        assert!(matches!(
            Confidence::normal(e, s, level),
            Err(Error::OutOfRange { .. })
        ));
    }
    let negative = Matrix2::new(1.0, 0.0, 0.0, -1e-3);
    assert!(matches!(
        Confidence::normal(e, negative, 0.95),
        Err(Error::NotPositive { .. })
    ));
    let nan = Matrix2::new(1.0, f64::NAN, 0.0, 1.0);
    assert!(matches!(
        Confidence::normal(e, nan, 0.95),
        Err(Error::NonFinite { .. })
    ));
    let c = Confidence::normal(e, s, 0.95).unwrap();
    assert!(matches!(
        c.interval(2),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(Confidence::least_squares_bound(e, s, 0.0).is_err());
    assert!(ConfidenceGate::new(f64::INFINITY, Band::HalfWidth(1.0)).is_err());
    assert!(ConfidenceGate::new(0.0, Band::HalfWidth(f64::NAN)).is_err());

    let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0)).unwrap();
    assert!(BlockConfidence::new(par.clone(), -1.0, 0.01, 1.0).is_err());
    assert!(BlockConfidence::new(par.clone(), 1.0, -0.01, 1.0).is_err());
    let mut b = BlockConfidence::new(par, 1.0, 0.01, 1.0).unwrap();
    assert!(b
        .push(0.0, &Vector2::new(f64::NAN, 0.0), &Vector1::zeros())
        .is_err());
    b.push(0.0, &Vector2::new(1.0, 0.0), &Vector1::zeros())
        .unwrap();
    assert!(b
        .push(-1.0, &Vector2::new(1.0, 0.0), &Vector1::zeros())
        .is_err());
    assert!(matches!(
        b.least_squares(&Vector4::zeros(), &Matrix4::identity(), 0.95),
        Err(Error::InsufficientData {
            needed: 5,
            found: 0,
            ..
        })
    ));
}

/// A noise-free least-squares run on the oscillator, online: the plant by RK4,
/// the identifier by `update_interpolated`. Calls `each(t, identifier)` after
/// every sample.
fn noise_free_run(
    gamma0: Matrix4<f64>,
    theta0: Vector4<f64>,
    mut each: impl FnMut(
        f64,
        &SeriesParallel<f64, FullMatrix<f64, 2, 1, 4>, LeastSquares<f64, 4>, 2, 1, 4>,
    ),
) {
    let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    let law = LeastSquares::new(gamma0, 2.0, 0.01).unwrap();
    let mut id =
        SeriesParallel::builder(-2.0 * Matrix2::identity(), FullMatrix::new(b).unwrap(), law)
            .initial_estimate(theta0)
            .build()
            .unwrap();
    let u = |t: f64| Vector1::new(2.0 * t.sin() + 2.0 * (3.0 * t).sin());
    let dt = 1e-2;
    let mut x = Vector2::zeros();
    each(0.0, &id);
    for k in 0..2000 {
        let t = k as f64 * dt;
        let x1 = Rk4.step(&mut |t, x: &Vector2<f64>| a * x + b * u(t), t, &x, dt);
        id.update_interpolated(&mut Rk4, (&x, &u(t)), (&x1, &u(t + dt)), dt)
            .unwrap();
        x = x1;
        each(t + dt, &id);
    }
}

/// The bound is worst-case over the prior box, so it is loose for a given
/// θ̃(0); measured largest |θ̃ᵢ|/(ρ√Γᵢᵢ) from t = 5 on: 0.12.
const TIGHT: f64 = 0.1;

#[test]
fn the_least_squares_bound_holds_along_a_noise_free_run_and_is_tight() {
    let truth = Vector4::new(0.0, 1.0, -4.0, -0.4);
    // Prior: every entry within ±1 of θ₀; Γ₀ = c·I, so ρ = √(Σ 1²/c) = 2/√c.
    let (c, theta0) = (100.0f64, truth + Vector4::new(0.6, -0.8, 1.0, -0.5));
    let rho = 2.0 / c.sqrt();
    let (mut worst, mut tight) = (0.0f64, 0.0f64);
    noise_free_run(c * Matrix4::identity(), theta0, |t, id| {
        let bound =
            Confidence::least_squares_bound(*id.estimate(), id.state().law.gamma, rho).unwrap();
        for i in 0..4 {
            let iv = bound.interval(i).unwrap();
            let ratio = (iv.centre - truth[i]).abs() / iv.half_width;
            worst = worst.max(ratio);
            if t >= 5.0 {
                tight = tight.max(ratio);
            }
        }
    });
    println!("largest |θ̃ᵢ|/(ρ√Γᵢᵢ): {worst}, from t = 5 on: {tight}");
    // (8.3) up to the integration error of Γ⁻¹θ̃'s constancy (RK4 at h = 1e-2).
    assert!(worst <= 1.0 + 1e-6, "bound exceeded: ratio {worst}");
    // Not vacuous: once learning is under way (t ≥ 5) the error still
    // reaches a good share of the bound.
    assert!(tight > TIGHT, "bound loose: ratio at most {tight}");

    // Negative control: a radius ten times too small is exceeded.
    let mut exceeded = false;
    noise_free_run(c * Matrix4::identity(), theta0, |_, id| {
        let small =
            Confidence::least_squares_bound(*id.estimate(), id.state().law.gamma, rho / 10.0)
                .unwrap();
        exceeded |= (0..4).any(|i| !small.contains(i, truth[i]).unwrap());
    });
    assert!(exceeded);
}

#[test]
fn the_box_bound_holds_is_attained_at_a_vertex_and_is_never_wider_than_the_ellipsoid() {
    let truth = Vector4::new(0.0, 1.0, -4.0, -0.4);
    // The same prior as above, taken as the box it is: |θ̃ⱼ(0)| ≤ 1 for every
    // j. The ball of radius ρ = 2/√c in the Γ₀⁻¹ norm is the smallest one
    // through the box's corners.
    let c = 100.0f64;
    let gamma0 = c * Matrix4::identity();
    let prior = PriorBox::new(gamma0, Vector4::repeat(1.0)).unwrap();
    let rho = 2.0 / c.sqrt();
    let theta0 = truth + Vector4::new(0.6, -0.8, 1.0, -0.5);
    let (mut worst, mut sharpest, mut widest) = (0.0f64, f64::INFINITY, 0.0f64);
    let mut sensitivity_at_5 = None;
    noise_free_run(gamma0, theta0, |t, id| {
        let gamma = id.state().law.gamma;
        let ellipsoid = Confidence::least_squares_bound(*id.estimate(), gamma, rho).unwrap();
        for i in 0..4 {
            let b = prior.interval(id.estimate(), &gamma, i).unwrap();
            let e = ellipsoid.interval(i).unwrap();
            worst = worst.max((b.centre - truth[i]).abs() / b.half_width);
            // Box ⊂ ellipsoid: the box's worst case cannot exceed the ellipsoid's.
            widest = widest.max(b.half_width / e.half_width);
            if t >= 1.0 {
                sharpest = sharpest.min(b.half_width / e.half_width);
            }
        }
        if (t - 5.0).abs() < 1e-9 {
            sensitivity_at_5 = Some(gamma0.try_inverse().unwrap() * gamma.column(2));
        }
    });
    println!("box bound: largest |θ̃ᵢ|/bound {worst}; box/ellipsoid from {sharpest} to {widest}");
    // (8.3b) is exact on the continuous model, and θ̃₂(0) = 1 starts on the
    // box's face, so the ratio starts at 1: what it gains beyond is the
    // model error of the run, whose identifier sees x linearly interpolated
    // between samples 10⁻² apart (z = Φ_fθ to O(h²)). Measured 1.6·10⁻⁴;
    // a wrong bound (Γ instead of Γ₀⁻¹Γ, or √ of it) is off by factors.
    assert!(worst <= 1.0 + 1e-3, "box bound exceeded: ratio {worst}");
    assert!(
        widest <= 1.0 + 1e-12,
        "box bound wider than the ellipsoid: {widest}"
    );
    // It is sharper, not equal: the ellipsoid also counts directions the box excludes.
    assert!(
        sharpest < 0.9,
        "box bound no sharper than the ellipsoid: {sharpest}"
    );

    // Attained: Γ(t) does not depend on θ̂, so starting at the box vertex
    // θ̃ⱼ(0) = sign((Γ₀⁻¹Γ(5)e₂)ⱼ) makes |θ̃₂(5)| equal to the bound at t = 5.
    let s = sensitivity_at_5.expect("t = 5 is a sample time");
    let vertex = truth + s.map(f64::signum);
    let mut at_5 = None;
    noise_free_run(gamma0, vertex, |t, id| {
        if (t - 5.0).abs() < 1e-9 {
            let b = prior
                .interval(id.estimate(), &id.state().law.gamma, 2)
                .unwrap();
            at_5 = Some((b.centre - truth[2]).abs() / b.half_width);
        }
    });
    let ratio = at_5.unwrap();
    println!("at the vertex, |θ̃₂(5)|/bound = {ratio}");
    // Equality up to the same model error (measured 9.5·10⁻⁵).
    assert_abs_diff_eq!(ratio, 1.0, epsilon = 1e-3);
}

#[test]
fn the_gate_holds_the_prior_then_never_reports_an_error_beyond_the_band() {
    let truth = Vector4::new(0.0, 1.0, -4.0, -0.4);
    let (c, theta0) = (1e4f64, truth + Vector4::new(0.6, -0.8, 1.0, -0.5));
    let rho = 2.0 / c.sqrt();
    let w = 0.05;
    let mut gate = ConfidenceGate::new(theta0[2], Band::HalfWidth(w)).unwrap();
    let (mut held, mut worst_after, mut last) = (0usize, 0.0f64, 0.0);
    noise_free_run(c * Matrix4::identity(), theta0, |t, id| {
        let bound =
            Confidence::least_squares_bound(*id.estimate(), id.state().law.gamma, rho).unwrap();
        last = bound.interval(2).unwrap().half_width;
        let reported = gate.push(t, &bound.interval(2).unwrap()).unwrap();
        if gate.trusted() {
            worst_after = worst_after.max((reported - truth[2]).abs());
        } else {
            assert_eq!(reported, theta0[2]);
            held += 1;
        }
    });
    assert!(
        held > 0 && gate.trusted(),
        "held {held} samples, last half-width {last}"
    );
    // Theory §8.4: after opening, |θ̃| ≤ ρ√Γ ≤ w (plus the integration error).
    assert!(worst_after <= w * (1.0 + 1e-6), "{worst_after}");
    let opened = gate.trusted_since().unwrap();
    assert!(opened > 0.0 && opened < 20.0, "opened at {opened}");
}

#[test]
fn intervals_and_combinations_follow_the_covariance() {
    let cov = Matrix2::new(4e-4, -1e-4, -1e-4, 9e-4);
    let c = Confidence::normal(Vector2::new(1.0, 2.0), cov, 0.95).unwrap();
    let q = normal_quantile(0.975).unwrap();
    let i = c.interval(1).unwrap();
    assert_abs_diff_eq!(i.half_width, q * 0.03, epsilon = 1e-15);
    // Var(θ₀ − θ₁) = 4e-4 + 9e-4 + 2e-4
    let d = c.combination(&Vector2::new(1.0, -1.0)).unwrap();
    assert_abs_diff_eq!(d.standard_error, 15e-4f64.sqrt(), epsilon = 1e-15);
    assert_eq!(d.centre, -1.0);
    let one = Confidence::normal(Vector1::new(0.0), Matrix1::new(1.0), 0.5).unwrap();
    assert_abs_diff_eq!(one.quantile(), 0.674_489_750_196_081_7, epsilon = 1e-14);
    let band = Interval {
        centre: -0.1,
        half_width: 0.002,
        standard_error: 0.001,
    };
    assert!(band.within(Band::Relative(0.02)) && !band.within(Band::Relative(0.01)));
}

#[test]
fn as_a_simulation_observer_it_takes_every_step_once() {
    let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    let par = FullMatrix::<f64, 2, 1, 4>::new(b).unwrap();
    let law = LeastSquares::new(1e4 * Matrix4::identity(), 2.0, 0.01).unwrap();
    let id = SeriesParallel::builder(-2.0 * Matrix2::identity(), par.clone(), law)
        .build()
        .unwrap();
    let u = PerChannel([SumOfSinusoids([
        Sinusoid::new(2.0, 1.0),
        Sinusoid::new(2.0, 3.0),
    ])]);
    let sim = Simulation::new(LinearPlant::new(a, b).unwrap(), u, id)
        .dt(1e-2)
        .t_end(30.0);
    // As observer (records every 1.0 are ignored, steps are taken) …
    let mut observed = BlockConfidence::new(par.clone(), 2.0, 0.01, 5.0).unwrap();
    sim.clone()
        .record_every(1.0)
        .run_observed(&mut observed)
        .unwrap();
    // … against pushing every recorded step by hand.
    let out = sim.run().unwrap();
    let mut pushed = BlockConfidence::new(par, 2.0, 0.01, 5.0).unwrap();
    for r in out.trajectory.records.iter() {
        pushed.push(r.t, &r.x, &r.u).unwrap();
    }
    assert!(observed.fault().is_none());
    assert_eq!(observed.block_count(), 6);
    assert_abs_diff_eq!(observed.elapsed(), 30.0, epsilon = 1e-9);
    assert_eq!(observed.information(), pushed.information());
}
