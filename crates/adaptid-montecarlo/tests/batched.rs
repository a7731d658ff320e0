//! The batched runner gives every run exactly its scalar result or error.

use adaptid_montecarlo::gyroscope::{GyroscopeRun, GyroscopeScenario, LANES};
use adaptid_montecarlo::physical::{ParameterSpread, PhysicalParameter, PhysicalStudy, Shape};
use adaptid_montecarlo::{run_rng, MonteCarlo, MonteCarloError, Progress};

/// Every float a run reports, as bits: equal means bit-identical (−0 and
/// NaN payloads included, which `==` on f64 would blur).
fn bits(run: &GyroscopeRun) -> Vec<u64> {
    let p = run.plant;
    let mut v: Vec<f64> = vec![
        p.wx2,
        p.wy2,
        p.wxy,
        p.dxx,
        p.dyy,
        p.dxy,
        p.omega_z,
        run.omega_hat,
        run.omega_error,
        run.a_error,
        run.settle_time.unwrap_or(f64::NAN),
    ];
    for m in [run.a_hat, run.late_change, run.state_gram] {
        v.extend(m.iter().copied());
    }
    v.iter().map(|x| x.to_bits()).collect()
}

/// The scalar runs of `batch`, one by one.
fn scalar(
    scenario: &GyroscopeScenario,
    batch: &MonteCarlo,
) -> Vec<Result<GyroscopeRun, MonteCarloError>> {
    batch.run(|i, rng| scenario.run(i, rng))
}

fn assert_same(
    batched: &[Result<GyroscopeRun, MonteCarloError>],
    scalar: &[Result<GyroscopeRun, MonteCarloError>],
) {
    assert_eq!(batched.len(), scalar.len());
    for (i, (b, s)) in batched.iter().zip(scalar).enumerate() {
        match (b, s) {
            (Ok(b), Ok(s)) => {
                assert_eq!(b, s, "run {i}");
                assert_eq!(bits(b), bits(s), "run {i}");
            }
            (b, s) => assert_eq!(b, s, "run {i}"),
        }
    }
}

#[test]
fn batched_runs_are_the_scalar_runs_bit_for_bit() {
    // 10 runs: two full chunks of four and a chunk of two.
    assert_eq!(LANES, 4);
    for seed in [1, 2024, 77] {
        let scenario = GyroscopeScenario::default();
        let batch = MonteCarlo::new(10, seed).progress(Progress::Hidden);
        let (batched, summary) = scenario.run_batch(&batch).unwrap();
        assert_eq!((summary.runs, summary.failed), (10, 0));
        assert_same(&batched, &scalar(&scenario, &batch));
    }
}

#[test]
fn every_spread_and_a_short_last_step_stay_bit_identical() {
    // Ω_z spread too, a wider noise, a horizon off the grid (last step shorter
    // than dt).
    let scenario = GyroscopeScenario {
        rate_spread: 0.2,
        coupling_spread: 0.3,
        estimate_spread: 0.3,
        noise_std: 1e-4,
        t_end: 12.3456,
        ..GyroscopeScenario::default()
    };
    let batch = MonteCarlo::new(7, 5).progress(Progress::Hidden);
    let (batched, _) = scenario.run_batch(&batch).unwrap();
    assert_same(&batched, &scalar(&scenario, &batch));
    // A fixed noise seed: every lane on the same noise, different plants.
    let fixed = GyroscopeScenario {
        noise_seed: Some(9),
        t_end: 5.0,
        ..scenario
    };
    let (batched, _) = fixed.run_batch(&batch).unwrap();
    assert_same(&batched, &scalar(&fixed, &batch));
}

#[test]
fn a_physical_study_with_unphysical_draws_gives_the_scalar_errors() {
    let mut study = PhysicalStudy::new(
        adaptid_mems::Physical::paper(),
        adaptid_mems::Scales::paper(),
    );
    study.set(
        PhysicalParameter::KYy,
        ParameterSpread {
            shape: Shape::Normal,
            relative: true,
            width: 0.01,
        },
    );
    // A mass spread this wide draws m ≤ 0 now and then: those runs fail
    // before their loop, in whichever lane they fall.
    study.set(
        PhysicalParameter::Mass,
        ParameterSpread {
            shape: Shape::Normal,
            relative: true,
            width: 0.8,
        },
    );
    let scenario = GyroscopeScenario {
        t_end: 3.0,
        ..GyroscopeScenario::of_physical(study).unwrap()
    };
    let batch = MonteCarlo::new(13, 3).progress(Progress::Hidden);
    let (batched, summary) = scenario.run_batch(&batch).unwrap();
    let expected = scalar(&scenario, &batch);
    assert_same(&batched, &expected);
    // Both kinds are in the sample.
    assert!(summary.failed > 0 && summary.failed < 13, "{summary:?}");
    assert!(batched
        .iter()
        .any(|r| matches!(r, Err(MonteCarloError::DrawnPhysical { .. }))));
}

#[test]
fn runs_that_split_or_fault_leave_the_batch_with_their_scalar_result() {
    // P = 10⁸·I: the guard splits samples into sub-steps, so the lanes leave
    // the batched loop and finish on the scalar path, as they would alone.
    let split = GyroscopeScenario {
        p_gain: 1e8,
        t_end: 1.0,
        ..GyroscopeScenario::default()
    };
    let batch = MonteCarlo::new(6, 8).progress(Progress::Hidden);
    let (batched, summary) = split.run_batch(&batch).unwrap();
    assert_eq!(summary.failed, 0);
    assert_same(&batched, &scalar(&split, &batch));
    // P = 10¹³·I: beyond the guard's most sub-steps, each run faults with
    // the scalar run's error, time and limit.
    let fault = GyroscopeScenario {
        p_gain: 1e13,
        t_end: 0.2,
        ..GyroscopeScenario::default()
    };
    let runs: Vec<_> = (0..5).map(|i| run_rng(4, i)).collect();
    let mut rngs = runs;
    let batched = fault.run_chunk(0, &mut rngs[..LANES]);
    let expected: Vec<_> = (0..LANES)
        .map(|i| fault.run(i, &mut run_rng(4, i)))
        .collect();
    assert!(expected.iter().all(|r| matches!(
        r,
        Err(MonteCarloError::Identification(
            adaptid_core::Error::StepUnstable { .. }
        ))
    )));
    assert_eq!(batched, expected);
}

#[test]
fn batched_results_do_not_depend_on_the_pool() {
    let scenario = GyroscopeScenario {
        t_end: 4.0,
        ..GyroscopeScenario::default()
    };
    let batch = MonteCarlo::new(9, 12).progress(Progress::Hidden);
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let one = pool(1).install(|| scenario.run_batch(&batch).unwrap().0);
    let two = pool(2).install(|| scenario.run_batch(&batch).unwrap().0);
    assert_same(&one, &two);
    assert_same(&one, &scalar(&scenario, &batch));
    // A shard's chunks start at the shard: the same runs again.
    let part = batch.run_range_chunked(batch.shard(1, 2), LANES, |first, rngs| {
        scenario.run_chunk(first, rngs)
    });
    assert_same(&part, &one[batch.shard(1, 2)]);
}
