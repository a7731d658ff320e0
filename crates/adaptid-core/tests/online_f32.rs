//! Online identification in f32: sample by sample from measured (x_k, u_k), the
//! plant not simulated by the identifier, the same code as in f64.

use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};

/// Identifies A of a damped oscillator from `samples` samples at spacing `dt`,
/// the samples generated in f64 (the "sensor") and handed to an identifier in `T`.
fn identify<T: Scalar>(dt: f64, samples: usize) -> Matrix2<T> {
    let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0));
    let u = |t: f64| Vector1::new(2.0 * t.sin() + 2.0 * (3.0 * t).sin());
    let c = |v: f64| -> T { scalar::constant(v) };
    let mut id = SeriesParallel::builder(
        Matrix2::identity() * c(-2.0),
        FullMatrix::<T, 2, 1, 4>::new(b.cast::<T>()).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(c(20.0)).unwrap()),
    )
    .build()
    .unwrap();
    let mut x = Vector2::new(0.0, 0.0);
    for k in 0..samples {
        let t = k as f64 * dt;
        let x_next = Rk4.step(&mut |s, y: &Vector2<f64>| a * y + b * u(s), t, &x, dt);
        id.update_interpolated(
            &mut Rk4,
            (&x.cast::<T>(), &u(t).cast::<T>()),
            (&x_next.cast::<T>(), &u(t + dt).cast::<T>()),
            c(dt),
        )
        .unwrap();
        x = x_next;
    }
    id.matrices().0
}

#[test]
fn f32_online_identification_converges_like_f64() {
    let a = Matrix2::new(0.0, 1.0, -4.0, -0.4);
    // 200 time units at dt = 1e-2: the f64 run identifies A to about 1e-8 (the
    // interpolated update's O(dt²) hold error, averaged by the slow adaptation).
    let a64 = identify::<f64>(1e-2, 20_000);
    let a32 = identify::<f32>(1e-2, 20_000);
    assert!((a64 - a).amax() < 1e-6, "f64: {a64}");
    // f32 keeps 7 digits: entries of size ≤ 4 are stored to ε_f32·4 ≈ 5e-7, and
    // increments below that are lost, so the f32 estimate settles at that level
    // (about 3e-7 here). The bound is ten times that rounding floor.
    let floor = 10.0 * f64::from(f32::EPSILON) * 4.0;
    assert!((a32.cast::<f64>() - a).amax() < floor, "f32: {a32}");
    assert!((a32.cast::<f64>() - a64).amax() < floor);
}
