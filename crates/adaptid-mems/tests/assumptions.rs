//! What the paper's identifier, which assumes (2.5)/(2.6), estimates when the
//! true plant is the fuller model (2.4) with Ω_x, Ω_y and the centrifugal terms.

use adaptid_core::{AdaptationGain, Lyapunov, PerChannel, SeriesParallel, Simulation, Sinusoid};
use adaptid_mems::{
    rates, FullPlant, GyroFullMatrix, Nondimensional, Nondimensionalised, Physical, RateProfile,
    Scales,
};
use nalgebra::Matrix4;

/// The centrifugal terms are linear in the state, so the full-matrix estimate
/// still converges, to the effective A: ω̂_x² = ω_x² − (Ω_y² + Ω_z²)/ω₀²,
/// ω̂_y² = ω_y² − (Ω_x² + Ω_z²)/ω₀², ω̂_xy = ω_xy + Ω_xΩ_y/ω₀², while Ω̂ and the
/// damping are unaffected. With Ω_x = 300, Ω_y = 200 rad/s the shifts are 0.05,
/// 0.1 and 0.06 in units of ω₀²; the estimates land on them to 1e-6 (P = 300·I,
/// T = 60, where the undisturbed estimate is accurate to 1e-10).
#[test]
fn the_identifier_estimates_the_effective_stiffness_of_the_fuller_model() {
    let scales = Scales::paper();
    let paper = Nondimensional::paper();
    let mass = 1.8e-7;
    let si = Physical {
        omega_x: 300.0,
        omega_y: 200.0,
        ..Physical::from_nondimensional(&paper, mass, &scales)
    };
    let plant = Nondimensionalised::new(
        FullPlant::new(si, RateProfile::Constant(si.omega_z)).unwrap(),
        mass,
        scales,
    )
    .unwrap();
    let a = paper.system_matrix();
    let b = Nondimensional::input_matrix();
    let identifier = SeriesParallel::builder(
        -20.0 * Matrix4::identity(),
        GyroFullMatrix::new(b).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
    )
    .p(300.0 * Matrix4::identity())
    .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
    .build()
    .unwrap();
    let u = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)]);
    let out = Simulation::new(plant, u, identifier)
        .dt(3.125e-4)
        .t_end(60.0)
        .record_every(1.0)
        .run()
        .unwrap();
    let est = rates::parameters(&out.identifier.matrices().0);
    let w0 = scales.omega0();
    let (wx, wy, wz) = (si.omega_x / w0, si.omega_y / w0, si.omega_z / w0);
    let expected = [
        ("wx2", est.wx2, paper.wx2 - (wy * wy + wz * wz)),
        ("wy2", est.wy2, paper.wy2 - (wx * wx + wz * wz)),
        ("wxy", est.wxy, paper.wxy + wx * wy),
        ("dxx", est.dxx, paper.dxx),
        ("dyy", est.dyy, paper.dyy),
        ("dxy", est.dxy, paper.dxy),
        ("omega_z", est.omega_z, paper.omega_z),
    ];
    for (name, got, want) in expected {
        assert!((got - want).abs() < 1e-6, "{name}: {got} vs {want}");
    }
    // The shift is visible: the estimate is not the (2.6) value.
    assert!((est.wxy - paper.wxy - 0.06).abs() < 1e-6);
}
