//! Excitation signals: fixed-seed value stability, the defining properties of
//! each signal, the combinators and the sufficient-richness count (theory §5).

use adaptid_core::signals::PRBS_ORDERS;
use adaptid_core::*;
use approx::assert_abs_diff_eq;
use std::f64::consts::{FRAC_PI_2, TAU};

fn bits(prbs: &Prbs<f64>, n: usize) -> String {
    (0..n)
        .map(|k| if prbs.bit(k) { '1' } else { '0' })
        .collect()
}

/// A seed gives the same sequence on every platform and in every release: a
/// change here breaks users' reproducible experiments.
#[test]
fn prbs_is_value_stable_for_a_fixed_seed() {
    let p7 = Prbs::new(1.0, 1.0, 7, 42).unwrap();
    assert_eq!(
        bits(&p7, 64),
        "0000110000101000111100100010110011101010011111010000111000100100"
    );
    let p16 = Prbs::new(1.0, 1.0, 16, 2024).unwrap();
    assert_eq!(
        bits(&p16, 64),
        "0010100011011010100101101101011001101011011111100000011000010011"
    );
}

/// The phases are exact functions of the seed (no transcendental call is
/// involved); the values go through `sin`, whose last-bit rounding may differ
/// between platforms' math libraries, so they are compared to 1e-12.
#[test]
fn band_limited_noise_is_value_stable_for_a_fixed_seed() {
    let n = BandLimitedNoise::<f64, 16>::new(1.0, 1.0, 10.0, 7).unwrap();
    assert_eq!(n.0 .0[0].phase, 0.0031853297622145456);
    assert_eq!(n.0 .0[15].phase, 0.5427905412296162);
    for (t, v) in [
        (0.0, -0.3323090332915528),
        (1.0, 0.8746387127412034),
        (2.5, -1.083763203298641),
        (100.0, -0.516502022755116),
    ] {
        assert_abs_diff_eq!(n.value(t), v, epsilon = 1e-12);
    }
    let other = BandLimitedNoise::<f64, 16>::new(1.0, 1.0, 10.0, 8).unwrap();
    assert!((other.value(1.0) - n.value(1.0)).abs() > 1e-3);
}

/// A maximal-length sequence has 2ⁿ⁻¹ ones per period and a two-valued
/// autocorrelation: L at shift 0, −1 at every other shift. Together they
/// show the register runs through all 2ⁿ − 1 nonzero states.
#[test]
fn prbs_is_a_maximal_length_sequence_for_every_order() {
    for order in PRBS_ORDERS {
        let p = Prbs::new(1.0, 1.0, order, u64::from(order)).unwrap();
        let len = p.period();
        assert_eq!(len, (1 << order) - 1);
        let ones = (0..len).filter(|&k| p.bit(k)).count();
        assert_eq!(ones, 1 << (order - 1), "order {order}");
        let sign = |k: usize| if p.bit(k) { 1i64 } else { -1 };
        // Every shift for short registers, a spread of shifts for long ones.
        let shifts: Vec<usize> = if order <= 10 {
            (1..len).collect()
        } else {
            (1..6).map(|i| i * len / 6 + i).collect()
        };
        for shift in shifts {
            let r: i64 = (0..len).map(|k| sign(k) * sign(k + shift)).sum();
            assert_eq!(r, -1, "order {order}, shift {shift}");
        }
    }
}

#[test]
fn prbs_holds_each_bit_for_a_clock_period() {
    let p = Prbs::new(0.5, 0.2, 5, 1).unwrap();
    for k in 0..40usize {
        let expected = if p.bit(k) { 0.5 } else { -0.5 };
        let t0 = 0.2 * k as f64;
        assert_eq!(p.value(t0 + 0.01), expected);
        assert_eq!(p.value(t0 + 0.19), expected);
    }
    assert!(Prbs::new(1.0, 1.0, 1, 0).is_err());
    assert!(Prbs::new(1.0, 0.0, 7, 0).is_err());
}

/// The chirp's phase is the integral of its frequency: compare φ̇ by central
/// differences (error O(d²·φ⃛) ≈ 1e-8 here) over the up and down sweeps and
/// across the turning points, where the phase must stay continuous.
#[test]
fn chirp_phase_integrates_its_frequency() {
    for chirp in [
        Chirp::linear(1.0, 1.0, 8.0, 5.0).unwrap(),
        Chirp::logarithmic(1.0, 0.5, 50.0, 5.0).unwrap(),
    ] {
        let d = 1e-5;
        for i in 1..400 {
            let t = f64::from(i) * 0.0625 + 0.003;
            let rate = (chirp.phase_at(t + d) - chirp.phase_at(t - d)) / (2.0 * d);
            assert_abs_diff_eq!(rate, chirp.frequency_at(t), epsilon = 1e-5);
        }
        // Continuity of the value at the turning points t = 5, 10, 15.
        for t in [5.0, 10.0, 15.0] {
            let jump = (chirp.value(t + 1e-9) - chirp.value(t - 1e-9)).abs();
            assert!(jump < 1e-6, "jump {jump} at {t}");
        }
    }
    let log = Chirp::logarithmic(1.0, 1.0, 16.0, 4.0).unwrap();
    // Equal time per octave: 1 → 2 → 4 → 8 → 16 at t = 0, 1, 2, 3, 4.
    for (t, w) in [(1.0, 2.0), (2.0, 4.0), (3.0, 8.0)] {
        assert_abs_diff_eq!(log.frequency_at(t), w, epsilon = 1e-12);
    }
    assert!(Chirp::logarithmic(1.0, 0.0, 1.0, 1.0).is_err());
    assert!(Chirp::linear(1.0, 1.0, 2.0, -1.0).is_err());
}

/// Schroeder phases keep the peak of a flat multi-sine low: for K = 16 the
/// sum of cosines (all in phase at t = 0) peaks at K·a = 16, Schroeder's
/// stays below 40 % of it (measured 5.4).
#[test]
fn schroeder_phases_lower_the_crest_factor() {
    let schroeder = MultiSine::<f64, 16>::schroeder(1.0, 1.0);
    let zero_phase = SumOfSinusoids(core::array::from_fn::<_, 16, _>(|k| {
        Sinusoid::new(1.0, (k + 1) as f64).with_phase(FRAC_PI_2)
    }));
    let peak = |s: &dyn Signal<f64>| {
        (0..20_000)
            .map(|i| s.value(f64::from(i) * TAU / 20_000.0).abs())
            .fold(0.0, f64::max)
    };
    let rms = (16.0_f64 / 2.0).sqrt();
    let (p_s, p_0) = (peak(&schroeder), peak(&zero_phase));
    assert!(p_0 > 15.0, "{p_0}");
    assert!(p_s < 0.4 * 16.0, "{p_s}");
    // Crest factor = peak/RMS: 1.91 measured for Schroeder's phases, 5.66 (√32) in phase.
    assert!(p_s / rms < 2.1, "crest factor {}", p_s / rms);
}

/// The noise has its power on its band only: its correlation with a sinusoid
/// outside the band vanishes as the window grows, inside it is of order a/2.
#[test]
fn band_limited_noise_stays_in_its_band() {
    let noise = BandLimitedNoise::<f64, 32>::new(1.0, 2.0, 6.0, 11).unwrap();
    // Over T = 2π·100, the projection on sin ωt of a line at ω' ≠ ω is O(1/(T|ω−ω'|)).
    let t_end = TAU * 100.0;
    let n = 100_000;
    let project = |w: f64| {
        let dt = t_end / n as f64;
        let (mut s, mut c) = (0.0, 0.0);
        for i in 0..n {
            let t = i as f64 * dt;
            s += noise.value(t) * (w * t).sin() * dt;
            c += noise.value(t) * (w * t).cos() * dt;
        }
        (s * s + c * c).sqrt() * 2.0 / t_end
    };
    let a = (2.0_f64 / 32.0).sqrt();
    let inside = project(noise.0 .0[5].frequency);
    assert_abs_diff_eq!(inside, a, epsilon = 0.05 * a);
    assert!(project(10.0) < 0.02 * a);
    assert!(project(0.5) < 0.02 * a);
    assert!(BandLimitedNoise::<f64, 4>::new(1.0, 3.0, 2.0, 0).is_err());
}

#[test]
fn combinators_add_scale_and_split_channels() {
    let s = Sinusoid::new(1.0, 2.0).scaled(3.0).plus(Step {
        time: 1.0,
        before: 0.0,
        after: 0.5,
    });
    assert_abs_diff_eq!(s.value(0.5), 3.0 * 1.0_f64.sin(), epsilon = 1e-15);
    assert_abs_diff_eq!(s.value(1.5), 3.0 * 3.0_f64.sin() + 0.5, epsilon = 1e-15);
    let mut lines = Vec::new();
    s.lines(&mut |w, a| lines.push((w, a)));
    assert_eq!(lines, vec![(2.0, 3.0), (0.0, 0.5)]);
    let u = PerChannel::<Box<dyn Signal<f64>>, 2>([
        Box::new(s),
        Box::new(Prbs::new(1.0, 0.1, 6, 3).unwrap()),
    ]);
    assert_eq!(u.input(0.5)[0], s.value(0.5));
    assert_eq!(u.input(0.5)[1].abs(), 1.0);
}

/// Theory §5: an n-th order LTI plant needs n/2 distinct nonzero frequencies;
/// a sinusoid counts 2 towards the order of richness, a constant 1.
#[test]
fn richness_counts_distinct_nonzero_frequencies() {
    let tol = 1e-9;
    let one = richness(&Sinusoid::new(1.0, 2.0), tol);
    assert_eq!(
        one,
        Richness {
            frequencies: 1,
            constant: false,
            broadband: false
        }
    );
    assert!(one.is_sufficient_for(2));
    assert!(!one.is_sufficient_for(3));
    // Repeated and sign-flipped frequencies count once; zero amplitudes not at all.
    let repeated = SumOfSinusoids([
        Sinusoid::new(1.0, 2.0),
        Sinusoid::new(0.5, -2.0),
        Sinusoid::new(0.0, 7.0),
        Sinusoid::new(1.0, 2.0 * (1.0 + 1e-12)),
    ]);
    assert_eq!(richness(&repeated, tol).frequencies, 1);
    // A step adds a constant: order 3 with one sinusoid.
    let with_dc = Sinusoid::new(1.0, 2.0).plus(Step {
        time: 0.0,
        before: 0.0,
        after: 1.0,
    });
    let r = richness(&with_dc, tol);
    assert_eq!(r.order(), Some(3));
    assert_eq!(r.missing_frequencies(4), 1);
    assert_eq!(r.missing_frequencies(6), 2);
    // Schroeder multi-sines: K frequencies, order 2K.
    let multisine = MultiSine::<f64, 5>::schroeder(1.0, 0.3);
    assert_eq!(richness(&multisine, tol).order(), Some(10));
    assert!(richness(&multisine, tol).is_sufficient_for(10));
    assert!(!richness(&multisine, tol).is_sufficient_for(11));
    assert_eq!(Richness::required_frequencies(10), 5);
    // Band-limited noise is its K lines; chirps and PRBS are broadband.
    assert_eq!(
        richness(
            &BandLimitedNoise::<f64, 12>::new(1.0, 1.0, 4.0, 0).unwrap(),
            tol
        )
        .frequencies,
        12
    );
    assert!(richness(&Prbs::new(1.0, 0.1, 9, 0).unwrap(), tol).broadband);
    assert!(richness(&Chirp::linear(1.0, 1.0, 2.0, 3.0).unwrap(), tol).is_sufficient_for(40));
    // A zero-gain chirp carries nothing.
    assert_eq!(
        richness(&Chirp::linear(1.0, 1.0, 2.0, 3.0).unwrap().scaled(0.0), tol).order(),
        Some(0)
    );
}

/// The gyroscope (n = 4): the paper's two frequencies suffice, one sinusoid
/// on one axis leaves one frequency missing.
#[test]
fn richness_of_the_papers_input() {
    let paper = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 10.0)]);
    let r = paper.richness(1e-9);
    assert_eq!(r.frequencies, 2);
    assert!(r.is_sufficient_for(4));
    let one_axis = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(0.0, 10.0)]);
    assert_eq!(one_axis.richness(1e-9).missing_frequencies(4), 1);
    let same = PerChannel([Sinusoid::new(400.0, 2.0), Sinusoid::new(400.0, 2.0)]);
    assert!(!same.richness(1e-9).is_sufficient_for(4));
    assert_eq!(same.channel_richness(1e-9)[1].frequencies, 1);
}

/// The phasor fast path is exact to rounding over a whole run: along a
/// solver-like sequence of times (DOP853's stage nodes on steps of varying
/// length, with the dense output's look-backs), over 600 time units (ten
/// times the paper's run), every value agrees with the direct
/// a·sin(ωt + φ) to the rounding of the angle in the two forms (half an ulp
/// of ωt + φ each, so ε·|ωt + φ| together) plus 8 ulps of the amplitude.
/// No error accumulates: the deviations of the last tenth are held to the
/// same bound as those of the first.
#[test]
fn phasor_sinusoids_agree_with_the_direct_form_to_rounding() {
    let channels = [
        Sinusoid::new(400.0, 2.0),
        Sinusoid::new(400.0, 10.0),
        Sinusoid::new(3.0, 37.0).with_phase(0.7),
    ];
    let (direct, phasor) = (PerChannel(channels), PhasorSinusoids::new(channels));
    let nodes = [
        0.0, 0.0526, 0.0789, 0.118, 0.282, 0.333, 0.25, 0.308, 0.651, 0.6, 0.857, 1.0, 0.1, 0.2,
        0.778,
    ];
    let (mut t, mut k, mut late_worst) = (0.0_f64, 0u32, 0.0_f64);
    while t < 600.0 {
        // Steps between 0.002 and 0.03, varying like an adaptive method's.
        let h = 0.002 + 0.028 * (0.5 + 0.5 * (0.37 * f64::from(k)).sin());
        for c in nodes {
            let at = t + c * h;
            let (a, b) = (direct.input(at), phasor.input(at));
            for (i, s) in channels.iter().enumerate() {
                let angle = (s.frequency * at + s.phase).abs();
                let bound = s.amplitude * f64::EPSILON * (angle + 8.0);
                let error = (a[i] - b[i]).abs();
                assert!(
                    error <= bound,
                    "t = {at}, channel {i}: {error:e} > {bound:e}"
                );
                if at > 540.0 {
                    late_worst = late_worst.max(error / bound);
                }
            }
        }
        t += h;
        k += 1;
    }
    assert!(late_worst > 0.0 && late_worst <= 1.0);
}

/// Re-synchronisation on a jump: a time far from the anchor, before or after
/// it, is computed afresh, not rotated through a large angle.
#[test]
fn phasor_sinusoids_resynchronise_on_a_jump() {
    let s = Sinusoid::new(1.0, 10.0).with_phase(0.3);
    let phasor = PhasorSinusoids::new([s]);
    for t in [5.0, 100.0, 3.0, 3.01, 2.99, 1e4, 0.0] {
        assert_abs_diff_eq!(
            phasor.input(t)[0],
            s.value(t),
            epsilon = 1e-15 * (10.0 * t + 8.0)
        );
    }
    // A zero-frequency channel is a constant a·sin φ.
    let constant = PhasorSinusoids::new([Sinusoid::new(2.0, 0.0).with_phase(FRAC_PI_2)]);
    assert_eq!(constant.input(123.0)[0], 2.0);
    // A clone carries the anchor and gives the same values.
    assert_eq!(phasor.clone().input(0.001), phasor.input(0.001));
}
