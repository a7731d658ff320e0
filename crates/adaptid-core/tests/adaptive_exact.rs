//! The adaptive solvers' exact results: `Dopri5`, `Dop853` and `Rodas4` on a
//! fixed set of runs (an undamped oscillator, a Van der Pol oscillator at
//! μ = 5, a stiff linear system, a blow-up, a right-hand side that turns
//! non-finite), with several tolerances, output times, step bounds, a
//! discrete correction, a stop from the step hook and a step limit. Each run
//! is compared bit for bit (final time and state, end, statistics, every
//! output, the last accepted step) with the values recorded from the solvers
//! before their adaptive driver was shared between them, so that a change
//! to that driver which alters any result, however slightly, fails here.

use core::ops::ControlFlow;

use adaptid_core::scalar::to_f64;
use adaptid_core::*;
use nalgebra::{DVector, Vector2};

/// Everything a run leaves, as bits.
#[derive(Debug, PartialEq)]
struct Fingerprint {
    t: u64,
    y: Vec<u64>,
    /// (kind, time bits, step bits or step count): 0 reached, 1 stopped,
    /// 2 non-finite, 3 step-size underflow, 4 too many steps.
    end: (u8, u64, u64),
    /// Accepted, rejected, right-hand-side evaluations, corrections.
    statistics: [usize; 4],
    /// Each output: its time and state.
    outputs: Vec<(u64, Vec<u64>)>,
    /// Calls of the accepted-step hook, and the last call's t0 and t1.
    accepted: (usize, u64, u64),
}

impl Fingerprint {
    /// The fingerprint as the `fp(...)` call that rebuilds it.
    fn literal(&self) -> String {
        let hex = |v: &[u64]| {
            v.iter()
                .map(|b| format!("0x{b:016x}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let outputs = self
            .outputs
            .iter()
            .map(|(t, y)| format!("(0x{t:016x}, &[{}])", hex(y)))
            .collect::<Vec<_>>()
            .join(", ");
        format!(
            "fp(0x{:016x}, &[{}], ({}, 0x{:016x}, 0x{:016x}), {:?}, &[{}], ({}, 0x{:016x}, 0x{:016x})),",
            self.t,
            hex(&self.y),
            self.end.0,
            self.end.1,
            self.end.2,
            self.statistics,
            outputs,
            self.accepted.0,
            self.accepted.1,
            self.accepted.2
        )
    }
}

/// Builds an expected fingerprint from its recorded bits.
fn fp(
    t: u64,
    y: &[u64],
    end: (u8, u64, u64),
    statistics: [usize; 4],
    outputs: &[(u64, &[u64])],
    accepted: (usize, u64, u64),
) -> Fingerprint {
    Fingerprint {
        t,
        y: y.to_vec(),
        end,
        statistics,
        outputs: outputs.iter().map(|(t, y)| (*t, y.to_vec())).collect(),
        accepted,
    }
}

/// A scalar's bits, through f64 (exact for f32).
fn bits<T: Scalar>(x: T) -> u64 {
    to_f64(x).to_bits()
}

fn state_bits<S: OdeState>(y: &S) -> Vec<u64> {
    let n = y.component_count().unwrap_or(0);
    let mut out = vec![nalgebra::zero::<S::Scalar>(); n];
    y.write_components(&mut out);
    out.into_iter().map(bits).collect()
}

/// The control of a run: outputs at given times, a stop after a number of
/// accepted steps, an optional correction.
struct Probe<T, S> {
    times: Vec<T>,
    outputs: Vec<(T, S)>,
    accepted: (usize, T, T),
    stop_after: Option<usize>,
    correction: Option<fn(T, &mut S) -> bool>,
}

impl<T: Scalar, S: OdeState<Scalar = T>> Control<T, S> for Probe<T, S> {
    fn next_output(&mut self, after: T) -> Option<T> {
        self.times.iter().copied().find(|&o| o > after)
    }
    fn output(&mut self, t: T, y: &S) {
        self.outputs.push((t, y.clone()));
    }
    fn accepted(&mut self, step: &AcceptedStep<'_, T, S>) -> ControlFlow<()> {
        self.accepted = (self.accepted.0 + 1, step.t0, step.t1);
        if Some(self.accepted.0) == self.stop_after {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
    fn wants_corrections(&self) -> bool {
        self.correction.is_some()
    }
    fn correct(&mut self, t: T, y: &mut S) -> bool {
        self.correction.is_some_and(|c| c(t, y))
    }
}

/// The settings of a run beyond the tolerances.
#[derive(Clone, Copy, Default)]
struct Bounds {
    min_step: Option<f64>,
    max_step: Option<f64>,
    initial_step: Option<f64>,
    max_steps: Option<usize>,
}

/// The three solvers built from the same settings.
trait Build: Solver<f64> {
    fn build(rtol: f64, atol: f64, b: Bounds) -> Self;
}

macro_rules! build {
    ($($ty:ident),*) => {$(
        impl Build for $ty<f64> {
            fn build(rtol: f64, atol: f64, b: Bounds) -> Self {
                let mut s = $ty::new(rtol, atol);
                if let Some(h) = b.min_step {
                    s = s.min_step(h);
                }
                if let Some(h) = b.max_step {
                    s = s.max_step(h);
                }
                if let Some(h) = b.initial_step {
                    s = s.initial_step(h);
                }
                if let Some(n) = b.max_steps {
                    s = s.max_steps(n);
                }
                s
            }
        }
    )*};
}
build!(Dopri5, Dop853, Rodas4);

/// The test problems, all on two states.
#[derive(Clone, Copy)]
enum Problem {
    /// y'' = −y from (1, 0).
    Oscillator,
    /// Van der Pol, μ = 5, from (2, 0).
    VanDerPol,
    /// y₁' = −10⁴ (y₁ − cos t), y₂' = y₁ − y₂, from (0, 1): stiff and linear.
    StiffLinear,
    /// y₁' = y₁² from (1, 0): blows up at t = 1.
    BlowUp,
    /// As `BlowUp`, but f is NaN wherever y₁ > 3 (reached at t = 2/3).
    NanAbove3,
}

impl Problem {
    fn y0(self) -> Vector2<f64> {
        match self {
            Self::Oscillator | Self::BlowUp | Self::NanAbove3 => Vector2::new(1.0, 0.0),
            Self::VanDerPol => Vector2::new(2.0, 0.0),
            Self::StiffLinear => Vector2::new(0.0, 1.0),
        }
    }

    fn f(self, t: f64, y: &Vector2<f64>) -> Vector2<f64> {
        match self {
            Self::Oscillator => Vector2::new(y[1], -y[0]),
            Self::VanDerPol => Vector2::new(y[1], 5.0 * (1.0 - y[0] * y[0]) * y[1] - y[0]),
            Self::StiffLinear => Vector2::new(-1e4 * (y[0] - t.cos()), y[0] - y[1]),
            Self::BlowUp => Vector2::new(y[0] * y[0], 0.0),
            Self::NanAbove3 if y[0] > 3.0 => Vector2::new(f64::NAN, 0.0),
            Self::NanAbove3 => Vector2::new(y[0] * y[0], 0.0),
        }
    }
}

/// One run of a problem.
#[derive(Clone, Copy)]
struct Case {
    problem: Problem,
    t_end: f64,
    rtol: f64,
    atol: f64,
    bounds: Bounds,
    outputs: &'static [f64],
    stop_after: Option<usize>,
    /// Clamps y₁ to at most 0.9 after each step (a projection).
    clamp: bool,
}

impl Case {
    const fn new(problem: Problem, t_end: f64, rtol: f64, atol: f64) -> Self {
        Self {
            problem,
            t_end,
            rtol,
            atol,
            bounds: Bounds {
                min_step: None,
                max_step: None,
                initial_step: None,
                max_steps: None,
            },
            outputs: &[],
            stop_after: None,
            clamp: false,
        }
    }
}

fn fingerprint<T: Scalar, S: OdeState<Scalar = T>>(
    sol: &Solution<T, S>,
    probe: &Probe<T, S>,
) -> Fingerprint {
    let end = match sol.end {
        End::Reached => (0, 0, 0),
        End::Stopped => (1, 0, 0),
        End::Failed(StepFailure::NonFinite { time }) => (2, time.to_bits(), 0),
        End::Failed(StepFailure::StepSizeUnderflow { time, step }) => {
            (3, time.to_bits(), step.to_bits())
        }
        End::Failed(StepFailure::TooManySteps { time, steps }) => (4, time.to_bits(), steps as u64),
        other => panic!("an end this test does not know: {other:?}"),
    };
    let s = sol.statistics;
    Fingerprint {
        t: bits(sol.t),
        y: state_bits(&sol.y),
        end,
        statistics: [s.steps, s.rejected_steps, s.rhs_evaluations, s.corrections],
        outputs: probe
            .outputs
            .iter()
            .map(|(t, y)| (bits(*t), state_bits(y)))
            .collect(),
        accepted: (
            probe.accepted.0,
            bits(probe.accepted.1),
            bits(probe.accepted.2),
        ),
    }
}

fn clamp(_t: f64, y: &mut Vector2<f64>) -> bool {
    if y[0] > 0.9 {
        y[0] = 0.9;
        true
    } else {
        false
    }
}

fn run<M: Build>(case: &Case) -> Fingerprint {
    let mut solver = M::build(case.rtol, case.atol, case.bounds);
    let mut probe = Probe {
        times: case.outputs.to_vec(),
        outputs: Vec::new(),
        accepted: (0, 0.0, 0.0),
        stop_after: case.stop_after,
        correction: case
            .clamp
            .then_some(clamp as fn(f64, &mut Vector2<f64>) -> bool),
    };
    let problem = case.problem;
    let sol = solver
        .solve(
            &mut |t, y: &Vector2<f64>| problem.f(t, y),
            0.0,
            &problem.y0(),
            case.t_end,
            0.0,
            &mut probe,
        )
        .expect("valid settings");
    fingerprint(&sol, &probe)
}

const TWENTY_PI: f64 = 20.0 * core::f64::consts::PI;

/// The runs every solver makes.
fn cases() -> Vec<Case> {
    use Problem::*;
    let bounds = Bounds::default();
    vec![
        // Defaults, outputs inside steps and on t_end.
        Case {
            outputs: &[1.0, 2.5, 7.0, TWENTY_PI],
            ..Case::new(Oscillator, TWENTY_PI, 1e-6, 1e-9)
        },
        // Tight tolerances, many outputs.
        Case {
            outputs: &[0.7, 1.4, 2.1, 2.8, 3.5, 4.2, 4.9, 5.6, 6.3, 7.0],
            ..Case::new(Oscillator, 10.0, 1e-10, 1e-12)
        },
        // Loose tolerances.
        Case::new(Oscillator, 10.0, 1e-3, 1e-5),
        // Van der Pol at μ = 5, with outputs.
        Case {
            outputs: &[5.0, 10.0, 15.0],
            ..Case::new(VanDerPol, 20.0, 1e-6, 1e-8)
        },
        Case::new(VanDerPol, 20.0, 1e-9, 1e-11),
        // A maximum step.
        Case {
            bounds: Bounds {
                max_step: Some(0.05),
                ..bounds
            },
            outputs: &[3.0, 3.33],
            ..Case::new(VanDerPol, 10.0, 1e-6, 1e-8)
        },
        // A given initial step.
        Case {
            bounds: Bounds {
                initial_step: Some(1e-2),
                ..bounds
            },
            ..Case::new(VanDerPol, 10.0, 1e-7, 1e-9)
        },
        // The step limit.
        Case {
            bounds: Bounds {
                max_steps: Some(40),
                ..bounds
            },
            ..Case::new(VanDerPol, 20.0, 1e-8, 1e-10)
        },
        // The minimum step, on a blow-up.
        Case {
            bounds: Bounds {
                min_step: Some(1e-6),
                ..bounds
            },
            outputs: &[0.5, 0.9],
            ..Case::new(BlowUp, 2.0, 1e-8, 1e-10)
        },
        // Non-finite stages.
        Case::new(NanAbove3, 2.0, 1e-6, 1e-9),
        // A correction (y₁ clamped at its peaks), and a stop from the step hook.
        Case {
            outputs: &[0.5, 1.0, 2.0, 4.0],
            clamp: true,
            ..Case::new(Oscillator, 14.0, 1e-7, 1e-9)
        },
        Case {
            outputs: &[0.25, 0.5],
            stop_after: Some(7),
            ..Case::new(Oscillator, 6.0, 1e-7, 1e-9)
        },
        // The stiff linear system.
        Case {
            outputs: &[0.001, 0.5, 1.0],
            ..Case::new(StiffLinear, 2.0, 1e-6, 1e-9)
        },
    ]
}

/// Runs `actual` against `expected`; on a difference, prints every actual
/// fingerprint in the form of the table, with the index of the first that differs.
fn compare(name: &str, actual: &[Fingerprint], expected: &[Fingerprint]) {
    if actual != expected {
        let first = actual
            .iter()
            .zip(expected)
            .position(|(a, e)| a != e)
            .unwrap_or(actual.len().min(expected.len()));
        let table: Vec<String> = actual.iter().map(Fingerprint::literal).collect();
        panic!(
            "{name}: run {first} differs ({} runs, {} expected); the actual values:\n{}",
            actual.len(),
            expected.len(),
            table.join("\n")
        );
    }
}

/// The runs on the oscillator and the stiff system with a run-time-sized state.
fn dynamic_runs<M: Build>() -> Vec<Fingerprint> {
    let mut out = Vec::new();
    for (rtol, t_end, stiff) in [(1e-8, 10.0, false), (1e-6, 2.0, true)] {
        let mut solver = M::build(rtol, rtol * 1e-2, Bounds::default());
        let mut probe = Probe {
            times: vec![0.3, 1.7],
            outputs: Vec::new(),
            accepted: (0, 0.0, 0.0),
            stop_after: None,
            correction: None,
        };
        let f = &mut |t: f64, y: &DVector<f64>| {
            if stiff {
                DVector::from_vec(vec![-1e4 * (y[0] - t.cos()), y[0] - y[1], y[1] - y[2]])
            } else {
                DVector::from_vec(vec![y[1], -y[0], -0.5 * y[2]])
            }
        };
        let y0 = DVector::from_vec(vec![1.0, 0.0, 1.0]);
        let sol = solver
            .solve(f, 0.0, &y0, t_end, 0.0, &mut probe)
            .expect("valid settings");
        out.push(fingerprint(&sol, &probe));
    }
    out
}

/// The oscillator in single precision.
fn single_precision_run<M>(mut solver: M) -> Fingerprint
where
    M: Solver<f32>,
{
    let mut probe = Probe {
        times: vec![1.0f32, 4.5],
        outputs: Vec::new(),
        accepted: (0, 0.0, 0.0),
        stop_after: None,
        correction: None,
    };
    let sol = solver
        .solve(
            &mut |_t, y: &Vector2<f32>| Vector2::new(y[1], -y[0]),
            0.0,
            &Vector2::new(1.0f32, 0.0),
            6.0,
            0.0,
            &mut probe,
        )
        .expect("valid settings");
    fingerprint(&sol, &probe)
}

fn all_runs<M: Build>() -> Vec<Fingerprint> {
    let mut out: Vec<Fingerprint> = cases().iter().map(run::<M>).collect();
    out.extend(dynamic_runs::<M>());
    out
}

#[test]
fn dopri5_results_are_unchanged() {
    let mut actual = all_runs::<Dopri5<f64>>();
    actual.push(single_precision_run(Dopri5::<f32>::new(1e-5, 1e-7)));
    compare("Dopri5", &actual, &dopri5_expected());
}

#[test]
fn dop853_results_are_unchanged() {
    let mut actual = all_runs::<Dop853<f64>>();
    actual.push(single_precision_run(Dop853::<f32>::new(1e-5, 1e-7)));
    compare("Dop853", &actual, &dop853_expected());
}

#[test]
fn rodas4_results_are_unchanged() {
    let mut actual = all_runs::<Rodas4<f64>>();
    actual.push(single_precision_run(Rodas4::<f32>::new(1e-4, 1e-6)));
    compare("Rodas4", &actual, &rodas4_expected());
}

// The tables below are the values of the solvers before their adaptive
// driver was shared (each solver with its own copy of it), recorded by
// running this file against them. They change only if a solver's results do.

fn dopri5_expected() -> Vec<Fingerprint> {
    vec![
        fp(
            0x404f6a7a2955385e,
            &[0x3feffff462b18826, 0xbec11bf0c5f16000],
            (0, 0x0000000000000000, 0x0000000000000000),
            [324, 39, 2180, 0],
            &[
                (
                    0x3ff0000000000000,
                    &[0x3fe14a27f8c72591, 0xbfeaed547d0fb0bb],
                ),
                (
                    0x4004000000000000,
                    &[0xbfe9a2f7d52d27c2, 0xbfe326aeb6317218],
                ),
                (
                    0x401c000000000000,
                    &[0x3fe81ff671a6847a, 0xbfe506085b29ea4c],
                ),
                (
                    0x404f6a7a2955385e,
                    &[0x3feffff462b18826, 0xbec11bf0c5f16000],
                ),
            ],
            (324, 0x404f55bd44524868, 0x404f6a7a2955385e),
        ),
        fp(
            0x4024000000000000,
            &[0xbfead9ac8901dde0, 0x3fe1689ef5ed48ae],
            (0, 0x0000000000000000, 0x0000000000000000),
            [338, 2, 2042, 0],
            &[
                (
                    0x3fe6666666666666,
                    &[0x3fe87996529eecb6, 0xbfe49d6e6945ddb5],
                ),
                (
                    0x3ff6666666666666,
                    &[0x3fc5c17bbc11a622, 0xbfef88cddf430e63],
                ),
                (
                    0x4000cccccccccccd,
                    &[0xbfe027b3049915f9, 0xbfeb9f693fe8979b],
                ),
                (
                    0x4006666666666666,
                    &[0xbfee26af7754582e, 0xbfd570722359f7d1],
                ),
                (
                    0x400c000000000000,
                    &[0xbfedf77403bce289, 0x3fd6733b7eba03b1],
                ),
                (
                    0x4010cccccccccccd,
                    &[0xbfdf606eec84d31b, 0x3febe3f2dfcbaa50],
                ),
                (
                    0x401399999999999a,
                    &[0x3fc7dfa32779ec5d, 0x3fef7040761d0bed],
                ),
                (
                    0x4016666666666666,
                    &[0x3fe8d16f887f6164, 0x3fe433561790ab9c],
                ),
                (
                    0x4019333333333333,
                    &[0x3feffed789f4ad14, 0xbf9137a9c2d6b836],
                ),
                (
                    0x401c000000000000,
                    &[0x3fe81ff79ed2610b, 0xbfe50608c267cd02],
                ),
            ],
            (338, 0x4023f377a62e0f3c, 0x4024000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbfead158cd4019f4, 0x3fe171e120167247],
            (0, 0x0000000000000000, 0x0000000000000000),
            [15, 0, 92, 0],
            &[],
            (15, 0x40231a49cdb91caa, 0x4024000000000000),
        ),
        fp(
            0x4034000000000000,
            &[0xbff99ee8a1d0406e, 0x3fc962c6d6a3dd98],
            (0, 0x0000000000000000, 0x0000000000000000),
            [323, 25, 2090, 0],
            &[
                (
                    0x4014000000000000,
                    &[0x3fd9de1c48cf1aa4, 0xc0037f342d36475d],
                ),
                (
                    0x4024000000000000,
                    &[0xbff28a09ab5d33bf, 0x3fdb8cd4df6f1b69],
                ),
                (
                    0x402e000000000000,
                    &[0x3ff6baa120632a76, 0xbfd07e205cd32e98],
                ),
            ],
            (323, 0x4033ec8bd8e0f268, 0x4034000000000000),
        ),
        fp(
            0x4034000000000000,
            &[0xbff99ee979d2655c, 0x3fc962c4bef9c30f],
            (0, 0x0000000000000000, 0x0000000000000000),
            [1230, 12, 7454, 0],
            &[],
            (1230, 0x4033fcafea88f567, 0x4034000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbff28a09fb713180, 0x3fdb8cd2a4282d49],
            (0, 0x0000000000000000, 0x0000000000000000),
            [235, 4, 1436, 0],
            &[
                (
                    0x4008000000000000,
                    &[0x3ff836d76568b50a, 0xbfcc997ac888834f],
                ),
                (
                    0x400aa3d70a3d70a4,
                    &[0x3ff6f6e1ddd7b9c1, 0xbfd01a8a1cb479f7],
                ),
            ],
            (235, 0x4023ec48d49457e3, 0x4024000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbff28a0a41c55b6b, 0x3fdb8cd198e98d6c],
            (0, 0x0000000000000000, 0x0000000000000000),
            [231, 5, 1417, 0],
            &[],
            (231, 0x4023da1437dfd235, 0x4024000000000000),
        ),
        fp(
            0x3fd66814cf72f7e9,
            &[0x3fff637e13fbb6ae, 0xbfc164b2fbcc0dbe],
            (4, 0x3fd66814cf72f7e9, 0x0000000000000028),
            [40, 0, 242, 0],
            &[],
            (40, 0x3fd55896e1ace8e3, 0x3fd66814cf72f7e9),
        ),
        fp(
            0x3fefffdf8c238156,
            &[0x40ef8d33fe43550d, 0x0000000000000000],
            (3, 0x3fefffdf8c238156, 0x3eb07ecc525cbcd1),
            [171, 0, 1028, 0],
            &[
                (
                    0x3fe0000000000000,
                    &[0x3ffffffffc8ed502, 0x0000000000000000],
                ),
                (
                    0x3feccccccccccccd,
                    &[0x402400000205041d, 0x0000000000000000],
                ),
            ],
            (171, 0x3fefffdd58885ecb, 0x3fefffdf8c238156),
        ),
        fp(
            0x3fe55555b2b4d3f9,
            &[0x4008000000000000, 0x0000000000000000],
            (2, 0x3fe55555b2b4d3f9, 0x0000000000000000),
            [43, 39, 494, 0],
            &[],
            (43, 0x3fe55555b2b4d3e1, 0x3fe55555b2b4d3f9),
        ),
        fp(
            0x402c000000000000,
            &[0x3fbf556b9765f366, 0xbfec8882aaccc465],
            (0, 0x0000000000000000, 0x0000000000000000),
            [117, 6, 741, 1],
            &[
                (
                    0x3fe0000000000000,
                    &[0x3fe943c426d2e639, 0xbfdba755f6ffd29f],
                ),
                (
                    0x3ff0000000000000,
                    &[0x3fdf15fbba8bd06a, 0xbfe83f29bea96d96],
                ),
                (
                    0x4000000000000000,
                    &[0xbfd802941dc93668, 0xbfea2df352a0a588],
                ),
                (
                    0x4010000000000000,
                    &[0xbfe2cf2065be9906, 0x3fe5cf878d457cc5],
                ),
            ],
            (117, 0x402be48810925e84, 0x402c000000000000),
        ),
        fp(
            0x3fde20e4651458ce,
            &[0x3fec84ea274e5cad, 0xbfdd07272edd400f],
            (1, 0x0000000000000000, 0x0000000000000000),
            [7, 0, 44, 0],
            &[(
                0x3fd0000000000000,
                &[0x3fef01549f65fad0, 0xbfcfaaeed4ed3ee4],
            )],
            (7, 0x3fd6d6ee62487b9a, 0x3fde20e4651458ce),
        ),
        fp(
            0x4000000000000000,
            &[0xbfdaa0a944fa16b4, 0x3fd41d87fa37544c],
            (0, 0x0000000000000000, 0x0000000000000000),
            [6085, 1, 36518, 0],
            &[
                (
                    0x3f50624dd2f1a9fc,
                    &[0x3fefff9ffeda9ea3, 0x3fefff2e7b92dc38],
                ),
                (
                    0x3fe0000000000000,
                    &[0x3fec158cdaafe337, 0x3fef6a3e3fcfc2ac],
                ),
                (
                    0x3ff0000000000000,
                    &[0x3fe14ad90468d178, 0x3febfe8cd973be09],
                ),
            ],
            (6085, 0x3ffffeee968229fc, 0x4000000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbfead9ac83ab1a86, 0x3fe1689ef37f6fbf, 0x3f7b993fe02337f5],
            (0, 0x0000000000000000, 0x0000000000000000),
            [129, 4, 800, 0],
            &[
                (
                    0x3fd3333333333333,
                    &[0x3fee921dd41d5d3d, 0xbfd2e9cd9614c8b0, 0x3feb8aeb7443a2ff],
                ),
                (
                    0x3ffb333333333333,
                    &[0xbfc07df9f55d3a5d, 0xbfefbbb7d639fce1, 0x3fdb5ac428a4ff74],
                ),
            ],
            (129, 0x4023dcf7fe2538a5, 0x4024000000000000),
        ),
        fp(
            0x4000000000000000,
            &[0xbfdaa0a9706c0650, 0x3fc6e8d6daa15754, 0x3fdd19a352606c28],
            (0, 0x0000000000000000, 0x0000000000000000),
            [6055, 4, 36356, 0],
            &[
                (
                    0x3fd3333333333333,
                    &[0x3fee925ac67b3054, 0x3fd0524d2f5b8028, 0x3fe8e0eb5b5c37d3],
                ),
                (
                    0x3ffb333333333333,
                    &[0xbfc07ab9c110c319, 0x3fd5c4bf84d68160, 0x3fe0be98696418f2],
                ),
            ],
            (6055, 0x3ffffee2abc3041c, 0x4000000000000000),
        ),
        fp(
            0x4018000000000000,
            &[0x3feeb9aec0000000, 0x3fd1e1dc20000000],
            (0, 0x0000000000000000, 0x0000000000000000),
            [25, 0, 152, 0],
            &[
                (
                    0x3ff0000000000000,
                    &[0x3fe14a2740000000, 0xbfeaed55c0000000],
                ),
                (
                    0x4012000000000000,
                    &[0xbfcafb3680000000, 0x3fef47e820000000],
                ),
            ],
            (25, 0x4016eebb20000000, 0x4018000000000000),
        ),
    ]
}

fn dop853_expected() -> Vec<Fingerprint> {
    vec![
        fp(
            0x404f6a7a2955385e,
            &[0x3feffffe1746fd00, 0x3ec50d2c06f40000],
            (0, 0x0000000000000000, 0x0000000000000000),
            [71, 0, 866, 0],
            &[
                (
                    0x3ff0000000000000,
                    &[0x3fe14a28102d3b26, 0xbfeaed548eb83318],
                ),
                (
                    0x4004000000000000,
                    &[0xbfe9a2f7eeb32219, 0xbfe326af138bb7d7],
                ),
                (
                    0x401c000000000000,
                    &[0x3fe81ff7c61a71a0, 0xbfe506087542ad82],
                ),
                (
                    0x404f6a7a2955385e,
                    &[0x3feffffe1746fd00, 0x3ec50d2c06f40000],
                ),
            ],
            (71, 0x404efe7934d97f15, 0x404f6a7a2955385e),
        ),
        fp(
            0x4024000000000000,
            &[0xbfead9ac890ed308, 0x3fe1689ef5ee8fe7],
            (0, 0x0000000000000000, 0x0000000000000000),
            [36, 0, 464, 0],
            &[
                (
                    0x3fe6666666666666,
                    &[0x3fe87996529ccfbc, 0xbfe49d6e69444a98],
                ),
                (
                    0x3ff6666666666666,
                    &[0x3fc5c17bbc14e196, 0xbfef88cddf4590cf],
                ),
                (
                    0x4000cccccccccccd,
                    &[0xbfe027b304965dae, 0xbfeb9f693fe78ecc],
                ),
                (
                    0x4006666666666666,
                    &[0xbfee26af77570731, 0xbfd57072235fcf88],
                ),
                (
                    0x400c000000000000,
                    &[0xbfedf77403c5f2e7, 0x3fd6733b7eba9674],
                ),
                (
                    0x4010cccccccccccd,
                    &[0xbfdf606eec8c7fce, 0x3febe3f2dfce0c85],
                ),
                (
                    0x401399999999999a,
                    &[0x3fc7dfa327731386, 0x3fef704076232a5a],
                ),
                (
                    0x4016666666666666,
                    &[0x3fe8d16f88829f3a, 0x3fe43356179a23e0],
                ),
                (
                    0x4019333333333333,
                    &[0x3feffed789fb2e8d, 0xbf9137a9c26b3198],
                ),
                (
                    0x401c000000000000,
                    &[0x3fe81ff79edb29de, 0xbfe50608c26a20e3],
                ),
            ],
            (36, 0x4023633b572422d3, 0x4024000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbfead96a53cc71c9, 0x3fe1677bad4a1196],
            (0, 0x0000000000000000, 0x0000000000000000),
            [9, 0, 110, 0],
            &[],
            (9, 0x4023459c08ff4ae4, 0x4024000000000000),
        ),
        fp(
            0x4034000000000000,
            &[0xbff99ee8c824bd80, 0x3fc962c628f08bbc],
            (0, 0x0000000000000000, 0x0000000000000000),
            [130, 19, 1780, 0],
            &[
                (
                    0x4014000000000000,
                    &[0x3fd9de1c0738a3ac, 0xc0037f353c12f16c],
                ),
                (
                    0x4024000000000000,
                    &[0xbff28a0a69247a6a, 0x3fdb8cd0ba90be4d],
                ),
                (
                    0x402e000000000000,
                    &[0x3ff6baa17311c760, 0xbfd07e1fa2f6e610],
                ),
            ],
            (130, 0x4033dd9c1d30a800, 0x4034000000000000),
        ),
        fp(
            0x4034000000000000,
            &[0xbff99ee979f76bba, 0x3fc962c4be9291c6],
            (0, 0x0000000000000000, 0x0000000000000000),
            [317, 28, 4114, 0],
            &[],
            (317, 0x4033f10e69e9c2e4, 0x4034000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbff28a0a56d205f2, 0x3fdb8cd13d74ef5c],
            (0, 0x0000000000000000, 0x0000000000000000),
            [202, 1, 2443, 0],
            &[
                (
                    0x4008000000000000,
                    &[0x3ff836d76572168e, 0xbfcc997ac9313548],
                ),
                (
                    0x400aa3d70a3d70a4,
                    &[0x3ff6f6e1ddce5189, 0xbfd01a8a1b49ddb4],
                ),
            ],
            (202, 0x4023ea47385635ff, 0x4024000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbff28a0a55586e7e, 0x3fdb8cd1432b49c7],
            (0, 0x0000000000000000, 0x0000000000000000),
            [84, 8, 1097, 0],
            &[],
            (84, 0x4023d055a3b11b51, 0x4024000000000000),
        ),
        fp(
            0x4009ae88762e838c,
            &[0x3ff76f797e86c91b, 0xbfcebfed7665f3a2],
            (4, 0x4009ae88762e838c, 0x0000000000000028),
            [40, 0, 482, 0],
            &[],
            (40, 0x40088fc0ae1a450f, 0x4009ae88762e838c),
        ),
        fp(
            0x3feffff5f45f9a2e,
            &[0x41097a6d69beae84, 0x0000000000000000],
            (3, 0x3feffff5f45f9a2e, 0x3eb0682c880996ff),
            [55, 52, 1240, 0],
            &[
                (
                    0x3fe0000000000000,
                    &[0x400000000151b19c, 0x0000000000000000],
                ),
                (
                    0x3feccccccccccccd,
                    &[0x4023ffffff29a9e3, 0x0000000000000000],
                ),
            ],
            (55, 0x3feffff360b41488, 0x3feffff5f45f9a2e),
        ),
        fp(
            0x3fe5555564bcab29,
            &[0x4007fffffffffff3, 0x0000000000000000],
            (2, 0x3fe5555564bcab29, 0x0000000000000000),
            [32, 43, 859, 0],
            &[],
            (32, 0x3fe5555564bcab10, 0x3fe5555564bcab29),
        ),
        fp(
            0x402c000000000000,
            &[0x3fbf40de6a0bcd30, 0xbfec88ab185fd668],
            (0, 0x0000000000000000, 0x0000000000000000),
            [23, 0, 292, 2],
            &[
                (
                    0x3fe0000000000000,
                    &[0x3fe942bde07084e5, 0xbfdbac11c7876fab],
                ),
                (
                    0x3ff0000000000000,
                    &[0x3fdf11ea6b3491ad, 0xbfe840bfc0c036b1],
                ),
                (
                    0x4000000000000000,
                    &[0xbfd80771fead03e3, 0xbfea2d188aa19b10],
                ),
                (
                    0x4010000000000000,
                    &[0xbfe2cd563d548b6a, 0x3fe5d162ed99481c],
                ),
            ],
            (23, 0x402ac64c35577573, 0x402c000000000000),
        ),
        fp(
            0x40066547de4a82d1,
            &[0xbfee252f3a783fee, 0xbfd578e1c0a43df8],
            (1, 0x0000000000000000, 0x0000000000000000),
            [7, 0, 92, 0],
            &[
                (
                    0x3fd0000000000000,
                    &[0x3fef01549f997a09, 0xbfcfaaeed501d1c0],
                ),
                (
                    0x3fe0000000000000,
                    &[0x3fec15280661d95f, 0xbfdeaee87457175e],
                ),
            ],
            (7, 0x4000f7cde2123100, 0x40066547de4a82d1),
        ),
        fp(
            0x4000000000000000,
            &[0xbfdaa0a91aa83676, 0x3fd41d87fa363ede],
            (0, 0x0000000000000000, 0x0000000000000000),
            [3144, 1, 37750, 0],
            &[
                (
                    0x3f50624dd2f1a9fc,
                    &[0x3fefff9fe92456c3, 0x3fefff2e7b936a83],
                ),
                (
                    0x3fe0000000000000,
                    &[0x3fec158b3b91747c, 0x3fef6a3e3fda6391],
                ),
                (
                    0x3ff0000000000000,
                    &[0x3fe14ad6cbb0b1f7, 0x3febfe8cd9824d96],
                ),
            ],
            (3144, 0x3fffff2a1a03c6a1, 0x4000000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbfead9ac89e5e0c8, 0x3fe1689ef3d5200e, 0x3f7b993fe00e637a],
            (0, 0x0000000000000000, 0x0000000000000000),
            [22, 0, 272, 0],
            &[
                (
                    0x3fd3333333333333,
                    &[0x3fee921dd4502845, 0xbfd2e9cd95c56ba2, 0x3feb8aeb7444fb7f],
                ),
                (
                    0x3ffb333333333333,
                    &[0xbfc07df9f4d6cff4, 0xbfefbbb7d5f3a4e8, 0x3fdb5ac428a18ae2],
                ),
            ],
            (22, 0x4023e99fef1693b3, 0x4024000000000000),
        ),
        fp(
            0x4000000000000000,
            &[0xbfdaa0a8dcd29224, 0x3fc6e8d6da99c8b7, 0x3fdd19a352606c3c],
            (0, 0x0000000000000000, 0x0000000000000000),
            [3128, 4, 37588, 0],
            &[
                (
                    0x3fd3333333333333,
                    &[0x3fee92388a9ebcc6, 0x3fd0524d311c415f, 0x3fe8e0eb5b5c31f9],
                ),
                (
                    0x3ffb333333333333,
                    &[0xbfc07abfd73981d1, 0x3fd5c4bf84ea73b2, 0x3fe0be98696418ac],
                ),
            ],
            (3128, 0x3ffffecc76b95354, 0x4000000000000000),
        ),
        fp(
            0x4018000000000000,
            &[0x3feeb9b9c0000000, 0x3fd1e1e840000000],
            (0, 0x0000000000000000, 0x0000000000000000),
            [19, 0, 236, 0],
            &[
                (
                    0x3ff0000000000000,
                    &[0x3fe14a2780000000, 0xbfeaed5540000000],
                ),
                (
                    0x4012000000000000,
                    &[0xbfcafb4900000000, 0x3fef47efa0000000],
                ),
            ],
            (19, 0x4015d5a240000000, 0x4018000000000000),
        ),
    ]
}

fn rodas4_expected() -> Vec<Fingerprint> {
    vec![
        fp(
            0x404f6a7a2955385e,
            &[0x3fefffffd32b368b, 0x3edad5b1e9404df9],
            (0, 0x0000000000000000, 0x0000000000000000),
            [583, 30, 5981, 0],
            &[
                (
                    0x3ff0000000000000,
                    &[0x3fe14a2837f47c9e, 0xbfeaed547476184d],
                ),
                (
                    0x4004000000000000,
                    &[0xbfe9a2f7a1c74fe1, 0xbfe326af732183b3],
                ),
                (
                    0x401c000000000000,
                    &[0x3fe81ff891d1676e, 0xbfe50607a42bb8b5],
                ),
                (
                    0x404f6a7a2955385e,
                    &[0x3fefffffd32b368b, 0x3edad5b1e9404df9],
                ),
            ],
            (583, 0x404f5b910b744cc6, 0x404f6a7a2955385e),
        ),
        fp(
            0x4024000000000000,
            &[0xbfead9ac89140c29, 0x3fe1689ef5e7828a],
            (0, 0x0000000000000000, 0x0000000000000000),
            [924, 0, 9241, 0],
            &[
                (
                    0x3fe6666666666666,
                    &[0x3fe8799652a03d9a, 0xbfe49d6e69455b3f],
                ),
                (
                    0x3ff6666666666666,
                    &[0x3fc5c17bbc1afefc, 0xbfef88cddf448bda],
                ),
                (
                    0x4000cccccccccccd,
                    &[0xbfe027b304961335, 0xbfeb9f693feceef2],
                ),
                (
                    0x4006666666666666,
                    &[0xbfee26af77561fd5, 0xbfd57072236542c4],
                ),
                (
                    0x400c000000000000,
                    &[0xbfedf77403c2d26d, 0x3fd6733b7eb12b75],
                ),
                (
                    0x4010cccccccccccd,
                    &[0xbfdf606eec950327, 0x3febe3f2dfcd2fc0],
                ),
                (
                    0x401399999999999a,
                    &[0x3fc7dfa32761069e, 0x3fef704076243220],
                ),
                (
                    0x4016666666666666,
                    &[0x3fe8d16f887e1521, 0x3fe43356179d0920],
                ),
                (
                    0x4019333333333333,
                    &[0x3feffed789fc9d64, 0xbf9137a9c1b01cf2],
                ),
                (
                    0x401c000000000000,
                    &[0x3fe81ff79edf8ff9, 0xbfe50608c265a219],
                ),
            ],
            (924, 0x4023ff586bb3051a, 0x4024000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbfeade2aec42271d, 0x3fe1608cd814e20a],
            (0, 0x0000000000000000, 0x0000000000000000),
            [19, 0, 191, 0],
            &[],
            (19, 0x4023ba666cf1029c, 0x4024000000000000),
        ),
        fp(
            0x4034000000000000,
            &[0xbff99ee94dd4451a, 0x3fc962c515a472bd],
            (0, 0x0000000000000000, 0x0000000000000000),
            [582, 21, 5926, 0],
            &[
                (
                    0x4014000000000000,
                    &[0x3fd9de18d3941598, 0xc0037f371070059b],
                ),
                (
                    0x4024000000000000,
                    &[0xbff28a0a19d6d243, 0x3fdb8cd24b0a5a27],
                ),
                (
                    0x402e000000000000,
                    &[0x3ff6baa1af08499b, 0xbfd07e1f97ad02ab],
                ),
            ],
            (582, 0x4033dfd0565e10a1, 0x4034000000000000),
        ),
        fp(
            0x4034000000000000,
            &[0xbff99ee97a0b49fb, 0x3fc962c4be548663],
            (0, 0x0000000000000000, 0x0000000000000000),
            [3334, 11, 33396, 0],
            &[],
            (3334, 0x4033fd0d41f81480, 0x4034000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbff28a0a6181027b, 0x3fdb8cd1315582cb],
            (0, 0x0000000000000000, 0x0000000000000000),
            [324, 3, 3256, 0],
            &[
                (
                    0x4008000000000000,
                    &[0x3ff836d7651f351f, 0xbfcc997ac9fdaf76],
                ),
                (
                    0x400aa3d70a3d70a4,
                    &[0x3ff6f6e1dd47112f, 0xbfd01a8a1ce9c626],
                ),
            ],
            (324, 0x4023ff963982036a, 0x4024000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbff28a0a531bff15, 0x3fdb8cd14e9f2534],
            (0, 0x0000000000000000, 0x0000000000000000),
            [448, 11, 4535, 0],
            &[],
            (448, 0x4023fcffa0f95924, 0x4024000000000000),
        ),
        fp(
            0x3fb79a41134a1425,
            &[0x3fffe8eacf7c2870, 0xbfb998e931c1fe2e],
            (4, 0x3fb79a41134a1425, 0x0000000000000028),
            [40, 0, 402, 0],
            &[],
            (40, 0x3fb6bf9fd110e1c6, 0x3fb79a41134a1425),
        ),
        fp(
            0x3fefff8c2024aa34,
            &[0x40d1ac911113b729, 0x0000000000000000],
            (3, 0x3fefff8c2024aa34, 0x3eb076b822e726f6),
            [551, 0, 5516, 0],
            &[
                (
                    0x3fe0000000000000,
                    &[0x3fffffffffa48622, 0x0000000000000000],
                ),
                (
                    0x3feccccccccccccd,
                    &[0x4023fffffdf99864, 0x0000000000000000],
                ),
            ],
            (551, 0x3fefff8a06222667, 0x3fefff8c2024aa34),
        ),
        fp(
            0x3fe5555566239520,
            &[0x4007fffffd54ec3a, 0x0000000000000000],
            (2, 0x3fe5555566239520, 0x0000000000000000),
            [36, 16, 446, 0],
            &[],
            (36, 0x3fe5555565b3b931, 0x3fe5555566239520),
        ),
        fp(
            0x402c000000000000,
            &[0x3fbf7486ef87a4f5, 0xbfec87c8a4787f0b],
            (0, 0x0000000000000000, 0x0000000000000000),
            [232, 0, 2321, 1],
            &[
                (
                    0x3fe0000000000000,
                    &[0x3fe9457e762f9206, 0xbfdba038bcf61ed3],
                ),
                (
                    0x3ff0000000000000,
                    &[0x3fdf1c6d36ceccdf, 0xbfe83cdeabe65de6],
                ),
                (
                    0x4000000000000000,
                    &[0xbfd7fb3cd3feb4c8, 0xbfea2f6c25e40360],
                ),
                (
                    0x4010000000000000,
                    &[0xbfe2d1fe24a4f3c2, 0x3fe5cccdef0778d8],
                ),
            ],
            (232, 0x402bf7c9ad31b129, 0x402c000000000000),
        ),
        fp(
            0x3fd3e3846523c7d6,
            &[0x3fee779c789aa779, 0xbfd391f62d7f8a32],
            (1, 0x0000000000000000, 0x0000000000000000),
            [7, 0, 71, 0],
            &[(
                0x3fd0000000000000,
                &[0x3fef01549fc5ebd5, 0xbfcfaaeed0687627],
            )],
            (7, 0x3fd0000000000000, 0x3fd3e3846523c7d6),
        ),
        fp(
            0x4000000000000000,
            &[0xbfdaa0a909bb7da0, 0x3fd41d87fb8e5d89],
            (0, 0x0000000000000000, 0x0000000000000000),
            [78, 1, 786, 0],
            &[
                (
                    0x3f50624dd2f1a9fc,
                    &[0x3fefff9fb92fbc0f, 0x3fefff2e7b94a4d4],
                ),
                (
                    0x3fe0000000000000,
                    &[0x3fec158cc7b9b406, 0x3fef6a3e42e2035f],
                ),
                (
                    0x3ff0000000000000,
                    &[0x3fe14ad88a4e8724, 0x3febfe8cde3946a7],
                ),
            ],
            (78, 0x3fffa23c89622f92, 0x4000000000000000),
        ),
        fp(
            0x4024000000000000,
            &[0xbfead9ac8cbb4b4c, 0x3fe1689ef0370d7a, 0x3f7b993fe03c74fa],
            (0, 0x0000000000000000, 0x0000000000000000),
            [279, 0, 3070, 0],
            &[
                (
                    0x3fd3333333333333,
                    &[0x3fee921dd43d9417, 0xbfd2e9cd955b3f69, 0x3feb8aeb7446353e],
                ),
                (
                    0x3ffb333333333333,
                    &[0xbfc07df9f01116f6, 0xbfefbbb7d754478f, 0x3fdb5ac428aa90ce],
                ),
            ],
            (279, 0x4023f901eed6131e, 0x4024000000000000),
        ),
        fp(
            0x4000000000000000,
            &[0xbfdaa0a91bcf6f7b, 0x3fc6e8d6d2e68284, 0x3fdd19a3652947f4],
            (0, 0x0000000000000000, 0x0000000000000000),
            [34, 0, 375, 0],
            &[
                (
                    0x3fd3333333333333,
                    &[0x3fee925c04ad13b0, 0x3fd0524d2f7bea09, 0x3fe8e0eb5e33e9be],
                ),
                (
                    0x3ffb333333333333,
                    &[0xbfc07aba2b1f1cbd, 0x3fd5c4bf82481919, 0x3fe0be9873760860],
                ),
            ],
            (34, 0x3fff67aae4be4d8b, 0x4000000000000000),
        ),
        fp(
            0x4018000000000000,
            &[0x3feeb99080000000, 0x3fd1e2d460000000],
            (0, 0x0000000000000000, 0x0000000000000000),
            [21, 1, 216, 0],
            &[
                (
                    0x3ff0000000000000,
                    &[0x3fe14a32c0000000, 0xbfeaed4cc0000000],
                ),
                (
                    0x4012000000000000,
                    &[0xbfcafcade0000000, 0x3fef47d700000000],
                ),
            ],
            (21, 0x40179c2220000000, 0x4018000000000000),
        ),
    ]
}
