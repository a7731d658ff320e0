//! Units, the paper's printed numbers, the three models' consistency and the
//! read-out of Ω_z from both parameterisations.

use adaptid_core::{Parameterisation, Plant};
use adaptid_mems::{
    gyro_physical, rates, DefectPlant, FullPlant, GyroFullMatrix, IdealPlant, Nondimensional,
    Nondimensionalised, Physical, PhysicalError, RateProfile, Scales,
};
use approx::assert_relative_eq;
use nalgebra::{Matrix4, Vector2, Vector4};
use proptest::prelude::*;

/// Rounds to `digits` decimals, as the paper prints its numbers.
fn round(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

/// (4.1) with q₀ = 1 µm, ω₀ = 1000 rad/s and Ω_z = 100 rad/s gives Section 4's
/// rounded values, each to the number of decimals the paper prints.
#[test]
fn paper_values_give_section_4_to_its_rounding() {
    let nd = Physical::paper()
        .nondimensionalise(&Scales::paper())
        .unwrap();
    assert_eq!(round(nd.wx2, 1), 355.3);
    assert_eq!(round(nd.wy2, 1), 532.9);
    assert_eq!(round(nd.wxy, 2), 70.99);
    assert_eq!(round(nd.dxx, 2), 0.01);
    assert_eq!(round(nd.dyy, 2), 0.01);
    assert_eq!(round(nd.dxy, 3), 0.002);
    assert_eq!(round(nd.omega_z, 1), 0.1);
    // …and they are the values of Nondimensional::paper() once rounded so.
    let paper = Nondimensional::paper();
    assert_eq!(
        (round(nd.wx2, 1), round(nd.wy2, 1), round(nd.wxy, 2)),
        (paper.wx2, paper.wy2, paper.wxy)
    );
}

/// The matrix (4.2) as printed, and the exact A from (4.1) rounded to its printed digits.
#[test]
fn matrix_4_2() {
    let printed = Matrix4::new(
        0.0, 1.0, 0.0, 0.0, //
        -355.3, -0.01, -70.99, 0.198, //
        0.0, 0.0, 0.0, 1.0, //
        -70.99, -0.202, -532.9, -0.01,
    );
    // Exact up to the rounding of 0.2 − 0.002 etc. in binary (a few ulps of 533).
    assert!((Nondimensional::paper().system_matrix() - printed).amax() < 1e-12);
    let exact = Physical::paper()
        .nondimensionalise(&Scales::paper())
        .unwrap()
        .system_matrix();
    let digits = [
        [0, 0, 0, 0], //
        [1, 2, 2, 3],
        [0, 0, 0, 0],
        [2, 3, 1, 2],
    ];
    for i in 0..4 {
        for j in 0..4 {
            assert_eq!(
                round(exact[(i, j)], digits[i][j]),
                printed[(i, j)],
                "entry ({i}, {j})"
            );
        }
    }
}

/// The eigenvalues −0.0044 ± 18.2i and −0.0056 ± 23.62i, to the printed digits
/// (4 decimals in the real parts, 1 and 2 in the imaginary parts), for (4.2)
/// and for the unrounded A of (4.1).
#[test]
fn eigenvalues_of_4_2_to_the_printed_digits() {
    let exact = Physical::paper()
        .nondimensionalise(&Scales::paper())
        .unwrap();
    for a in [
        Nondimensional::paper().system_matrix(),
        exact.system_matrix(),
    ] {
        let mut ev: Vec<_> = a.complex_eigenvalues().iter().copied().collect();
        ev.sort_by(|p, q| {
            p.im.abs()
                .total_cmp(&q.im.abs())
                .then(p.im.total_cmp(&q.im))
        });
        let printed = [(-0.0044, 18.2, 1), (-0.0056, 23.62, 2)];
        for (pair, &(re, im, d)) in ev.chunks(2).zip(&printed) {
            for z in pair {
                assert_eq!(round(z.re, 4), re, "{z}");
                assert_eq!(round(z.im.abs(), d), im, "{z}");
            }
            assert_eq!(pair[0].im.signum(), -pair[1].im.signum());
        }
    }
}

#[test]
fn bad_physical_input_is_a_typed_error_naming_the_parameter() {
    let p = Physical::paper();
    let cases = [
        (Physical { mass: 0.0, ..p }, "mass"),
        (Physical { mass: -1e-7, ..p }, "mass"),
        (Physical { d_xx: -1e-9, ..p }, "d_xx"),
        (Physical { d_yy: -1e-9, ..p }, "d_yy"),
        (
            Physical {
                k_xx: f64::NAN,
                ..p
            },
            "k_xx",
        ),
        (
            Physical {
                omega_z: f64::INFINITY,
                ..p
            },
            "omega_z",
        ),
        // k_xy² > k_xx·k_yy: a saddle, not a spring.
        (Physical { k_xy: 80.0, ..p }, "stiffness"),
        (Physical { k_xx: -1.0, ..p }, "stiffness"),
        // |d_xy| > √(d_xx d_yy): energy is created in some direction.
        (Physical { d_xy: 2e-6, ..p }, "damping"),
    ];
    for (bad, name) in cases {
        let err = bad.validate().unwrap_err();
        let got = match err {
            PhysicalError::NonFinite { name, .. }
            | PhysicalError::NotPositive { name, .. }
            | PhysicalError::NegativeDamping { name, .. }
            | PhysicalError::NotPositiveDefinite { name, .. } => name,
            other => panic!("unexpected {other}"),
        };
        assert_eq!(got, name, "{err}");
        assert!(err.to_string().contains(name));
        // Every consumer validates.
        assert!(bad.nondimensionalise(&Scales::paper()).is_err());
        assert!(DefectPlant::new(bad, RateProfile::Constant(p.omega_z)).is_err());
        assert!(FullPlant::new(bad, RateProfile::Constant(p.omega_z)).is_err());
    }
    assert!(matches!(
        Scales::new(1e-6, f64::NAN),
        Err(PhysicalError::NonFinite { name: "omega0", .. })
    ));
    assert!(matches!(
        IdealPlant::new(
            Nondimensional::paper(),
            RateProfile::Sinusoid {
                mean: 0.1,
                amplitude: f64::NAN,
                frequency: 1.0
            }
        ),
        Err(PhysicalError::NonFinite {
            name: "omega_z amplitude",
            ..
        })
    ));
}

/// A valid gyroscope near the paper's, with every parameter varied.
fn gyroscope() -> impl Strategy<Value = Physical> {
    (
        1e-8..1e-6f64,
        (10.0..200.0f64, 10.0..200.0f64, -0.5..0.5f64),
        (0.0..1e-5f64, 0.0..1e-5f64, -0.9..0.9f64),
        -500.0..500.0f64,
    )
        .prop_map(|(mass, (kx, ky, kc), (dx, dy, dc), omega_z)| Physical {
            mass,
            k_xx: kx,
            k_yy: ky,
            // |k_xy| < √(k_xx k_yy) and |d_xy| < √(d_xx d_yy): valid by construction.
            k_xy: kc * (kx * ky).sqrt(),
            d_xx: dx,
            d_yy: dy,
            d_xy: dc * (dx * dy).sqrt(),
            omega_z,
            omega_x: 0.0,
            omega_y: 0.0,
        })
}

fn scales() -> impl Strategy<Value = Scales> {
    (1e-8..1e-4f64, 1e2..1e5f64).prop_map(|(q0, w0)| Scales::new(q0, w0).unwrap())
}

fn state() -> impl Strategy<Value = Vector4<f64>> {
    prop::array::uniform4(-10.0..10.0f64).prop_map(Vector4::from)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// physical → nondimensional → physical is the identity to 1e-12 relative
    /// (each way is one multiplication or division, so a few ulps).
    #[test]
    fn round_trip_is_the_identity(g in gyroscope(), s in scales()) {
        let back = Physical::from_nondimensional(&g.nondimensionalise(&s).unwrap(), g.mass, &s);
        for (a, b) in [
            (back.mass, g.mass), (back.k_xx, g.k_xx), (back.k_yy, g.k_yy), (back.k_xy, g.k_xy),
            (back.d_xx, g.d_xx), (back.d_yy, g.d_yy), (back.d_xy, g.d_xy), (back.omega_z, g.omega_z),
        ] {
            prop_assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
        }
    }

    /// (2.5) in SI units, seen in nondimensional units, is (2.6) with the
    /// nondimensional parameters: the derivatives agree at random states,
    /// inputs and times, for a constant, stepped and sinusoidal rate (1e-10 of
    /// the derivative's size: the SI route adds a few roundings of numbers that
    /// span twelve orders of magnitude).
    #[test]
    fn model_2_5_nondimensionalised_is_model_2_6(
        g in gyroscope(), s in scales(), x in state(),
        u in prop::array::uniform2(-500.0..500.0f64), tau in 0.0..100.0f64, kind in 0..3usize,
    ) {
        let w0 = s.omega0();
        // Profiles in SI (rad/s, s): steps and periods on the time scale 1/ω₀.
        let si_rate = match kind {
            0 => RateProfile::Constant(g.omega_z),
            1 => RateProfile::Step { before: g.omega_z, after: 1.5 * g.omega_z, at: 50.0 / w0 },
            _ => RateProfile::Sinusoid { mean: g.omega_z, amplitude: 0.3 * g.omega_z, frequency: 0.2 * w0 },
        };
        let dimensional = Nondimensionalised::new(DefectPlant::new(g, si_rate).unwrap(), g.mass, s).unwrap();
        let ideal = IdealPlant::new(g.nondimensionalise(&s).unwrap(), si_rate.nondimensionalise(w0)).unwrap();
        let u = Vector2::from(u);
        let (a, b) = (dimensional.derivative(tau, &x, &u), ideal.derivative(tau, &x, &u));
        prop_assert!((a - b).amax() <= 1e-10 * b.amax().max(1.0), "{a} vs {b}");
    }

    /// The fuller model with its centrifugal and Euler terms off, or with
    /// Ω_x = Ω_y = 0 and a constant Ω_z and the centrifugal terms off, is (2.5)
    /// exactly (the same floating-point operations).
    #[test]
    fn model_2_4_without_rotation_terms_is_model_2_5(
        g in gyroscope(), x in state(), u in prop::array::uniform2(-1e-4..1e-4f64),
        t in 0.0..1.0f64, wx in -100.0..100.0f64, wy in -100.0..100.0f64,
    ) {
        let x = x * 1e-6;
        let u = Vector2::from(u);
        let rate = RateProfile::Sinusoid { mean: g.omega_z, amplitude: 10.0, frequency: 300.0 };
        let defects = DefectPlant::new(g, rate).unwrap();
        let tilted = Physical { omega_x: wx, omega_y: wy, ..g };
        let off = FullPlant::new(tilted, rate).unwrap().centrifugal(false).euler(false);
        prop_assert_eq!(off.derivative(t, &x, &u), defects.derivative(t, &x, &u));
        let constant = RateProfile::Constant(g.omega_z);
        let level = FullPlant::new(g, constant).unwrap().centrifugal(false);
        prop_assert_eq!(level.derivative(t, &x, &u), DefectPlant::new(g, constant).unwrap().derivative(t, &x, &u));
    }

    /// The Euler force of a varying rate, −m Ω̇_z × r, adds (Ω̇_z y, −Ω̇_z x) to
    /// the accelerations (1e-9 of their size: a difference of two accelerations
    /// computed through different roundings).
    #[test]
    fn euler_force_of_a_varying_rate(
        g in gyroscope(), x in state(), t in 0.0..0.1f64,
    ) {
        let x = x * 1e-6;
        let rate = RateProfile::Sinusoid { mean: g.omega_z, amplitude: 50.0, frequency: 400.0 };
        let u = Vector2::zeros();
        let with = FullPlant::new(g, rate).unwrap().centrifugal(false).derivative(t, &x, &u);
        let without = DefectPlant::new(g, rate).unwrap().derivative(t, &x, &u);
        let dw = 50.0 * 400.0 * (400.0 * t).cos();
        let scale = with.amax();
        prop_assert!(((with[1] - without[1]) - dw * x[2]).abs() <= 1e-9 * scale);
        prop_assert!(((with[3] - without[3]) + dw * x[0]).abs() <= 1e-9 * scale);
    }

    /// With k_xy = d_xy = 0 and a constant rate, the fuller model is (2.4) as
    /// printed, written out here term by term (1e-12 of the acceleration's size).
    #[test]
    fn full_model_is_2_4_as_printed(
        g in gyroscope(), x in state(), u in prop::array::uniform2(-1e-4..1e-4f64),
        wx in -100.0..100.0f64, wy in -100.0..100.0f64,
    ) {
        let g = Physical { k_xy: 0.0, d_xy: 0.0, omega_x: wx, omega_y: wy, ..g };
        let x = x * 1e-6;
        let plant = FullPlant::new(g, RateProfile::Constant(g.omega_z)).unwrap();
        let got = plant.derivative(0.0, &x, &Vector2::from(u));
        let (m, wz) = (g.mass, g.omega_z);
        let (px, vx, py, vy) = (x[0], x[1], x[2], x[3]);
        // m ẍ + d_x ẋ + [k_x − m(Ω_y² + Ω_z²)] x + m Ω_x Ω_y y = u_x + 2 m Ω_z ẏ
        let ax = (u[0] + 2.0 * m * wz * vy - g.d_xx * vx
            - (g.k_xx - m * (wy * wy + wz * wz)) * px - m * wx * wy * py) / m;
        // m ÿ + d_y ẏ + [k_y − m(Ω_x² + Ω_z²)] y + m Ω_x Ω_y x = u_y − 2 m Ω_z ẋ
        let ay = (u[1] - 2.0 * m * wz * vx - g.d_yy * vy
            - (g.k_yy - m * (wx * wx + wz * wz)) * py - m * wx * wy * px) / m;
        let scale = ax.abs().max(ay.abs()).max(1e-30);
        prop_assert!((got[1] - ax).abs() <= 1e-12 * scale && (got[3] - ay).abs() <= 1e-12 * scale);
        prop_assert_eq!((got[0], got[2]), (vx, vy));
    }

    /// Ω̂ from either parameterisation is the Ω_z that built A: from the full
    /// matrix by (Â[1][3] − Â[3][1])/4, from the physical one as θ₆; the other
    /// parameters read back too. Both give the same A for the same gyroscope.
    #[test]
    fn omega_is_read_back_from_both_parameterisations(g in gyroscope(), s in scales()) {
        let nd = g.nondimensionalise(&s).unwrap();
        let a_full = GyroFullMatrix::decode(&GyroFullMatrix::encode(&nd.system_matrix()));
        let (a_phys, _) = gyro_physical().matrices(&nd.physical_theta());
        prop_assert!((a_full - a_phys).amax() <= 1e-12 * a_full.amax());
        let tol = 1e-12 * a_full.amax();
        prop_assert!((rates::omega_z(&a_full) - nd.omega_z).abs() <= tol);
        prop_assert!((rates::omega_z(&a_phys) - nd.omega_z).abs() <= tol);
        prop_assert_eq!(Nondimensional::from_physical_theta(&nd.physical_theta()).omega_z, nd.omega_z);
        let back = rates::parameters(&a_phys);
        prop_assert!((back.dxy - nd.dxy).abs() <= tol && (back.wxy - nd.wxy).abs() <= tol);
        // And in SI units: Ω_z in rad/s.
        let si = Physical::from_nondimensional(&back, g.mass, &s);
        prop_assert!((si.omega_z - g.omega_z).abs() <= 1e-12 * s.omega0() * a_full.amax());
    }
}

/// The nondimensional time unit: with the paper's scales, 1 unit = 1 ms, and a
/// step at 10 ms sits at τ = 10.
#[test]
fn time_scale() {
    let s = Scales::paper();
    assert_relative_eq!(s.time_unit(), 1e-3);
    let step = RateProfile::Step {
        before: 100.0,
        after: 200.0,
        at: 0.01,
    }
    .nondimensionalise(s.omega0());
    assert_eq!(step.value(9.999), 0.1);
    assert_eq!(step.value(10.0), 0.2);
}
