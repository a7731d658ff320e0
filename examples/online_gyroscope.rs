//! Online identification from sampled data, one update per sensor sample.
//!
//! A gyroscope is simulated once to produce "recorded" samples (x_k, u_k) at a
//! fixed sample interval, as a data logger would; then the identifier is fed
//! those samples one at a time with `SeriesParallel::update`, never seeing the
//! plant. The normalised law is used, as one would with inputs that come from
//! feedback and so are not bounded a priori.
//!
//! Run with `cargo run --release --example online_gyroscope`.

use adaptid::mems::{rates, GyroFullMatrix, Nondimensional};
use adaptid::nalgebra::{Matrix4, Vector4};
use adaptid::{
    AdaptationGain, Excitation, Integrator, NormalisedLyapunov, PerChannel, Plant, Rk4,
    SeriesParallel, Sinusoid,
};

fn main() -> Result<(), adaptid::Error> {
    let gyro = Nondimensional::paper();
    let plant = gyro.plant()?;
    let a = gyro.system_matrix();
    let u = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)]);
    // One sample every 1e-4 time units (0.1 µs of real time, since one unit is
    // 1/ω₀ = 1 ms), 400 000 samples: T = 40.
    let dt = 1e-4;
    let samples = 400_000;

    // The "recording": x_k and u_k at t_k = k·dt.
    let mut x = Vector4::zeros();
    let mut log = Vec::with_capacity(samples);
    for k in 0..samples {
        let t = k as f64 * dt;
        log.push((x, u.input(t)));
        x = Rk4.step(
            &mut |t, x: &Vector4<f64>| plant.derivative(t, x, &u.input(t)),
            t,
            &x,
            dt,
        );
    }

    // Normalised law: n_s² = α(xᵀx + uᵀu) adds damping n_s²ε to the identifier.
    let build = || -> Result<_, adaptid::Error> {
        let law = NormalisedLyapunov::new(AdaptationGain::scalar(1.0)?, 1e-5)?;
        SeriesParallel::builder(
            -20.0 * Matrix4::identity(),
            GyroFullMatrix::new(Nondimensional::input_matrix())?,
            law,
        )
        .p(300.0 * Matrix4::identity())
        .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
        .build()
    };
    // Two ways to feed the samples: x_k held over each interval (zero-order
    // hold, usable the moment x_k arrives), and x interpolated between x_k and
    // x_{k+1} (first-order hold, one sample later).
    let mut held = build()?;
    let mut interpolated = build()?;
    let relative = |theta: &_| {
        let omega_hat = rates::omega_z(&GyroFullMatrix::decode(theta));
        (omega_hat, (omega_hat - gyro.omega_z).abs() / gyro.omega_z)
    };

    println!(
        "{:>6}  {:>12}  {:>12}  {:>12}  {:>12}",
        "t", "Ω̂ (held)", "rel. error", "Ω̂ (interp.)", "rel. error"
    );
    for (k, pair) in log.windows(2).enumerate() {
        let ((x0, u0), (x1, u1)) = (&pair[0], &pair[1]);
        held.update(&mut Rk4, x0, u0, dt)?;
        interpolated.update_interpolated(&mut Rk4, (x0, u0), (x1, u1), dt)?;
        if (k + 1) % 50_000 == 0 {
            let (h, he) = relative(held.estimate());
            let (i, ie) = relative(interpolated.estimate());
            println!(
                "{:>6.1}  {h:>12.8}  {he:>12.3e}  {i:>12.8}  {ie:>12.3e}",
                (k + 1) as f64 * dt
            );
        }
    }
    println!(
        "max |Â − A|: held {:.3e}, interpolated {:.3e}",
        (held.matrices().0 - a).amax(),
        (interpolated.matrices().0 - a).amax()
    );
    Ok(())
}
