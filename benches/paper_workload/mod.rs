//! The paper workload of the peer comparison, shared by `paper_bench` and the
//! test that checks its reference values (`tests/paper_reference.rs`): the
//! 24-state run (plant + x̂ + Â) of the paper's gyroscope, A_m = −20·I,
//! P = 100·I, Γ = I, Â(0) = 0.9·A, u = (400 sin 2t, 400 sin 10t), T = 60, Ω̂
//! recorded every 0.01; by the library with any of its solvers, and by the
//! `ode_solvers` crate's Dopri5 and Dop853 on a hand-written right-hand side
//! of the same arithmetic.

// The bench and the test each use part of this module.
#![allow(dead_code, clippy::needless_range_loop)]

use adaptid::mems::{rates, GyroFullMatrix, Nondimensional};
use adaptid::nalgebra::Matrix4;
use adaptid::{
    AdaptationGain, Excitation, Lyapunov, PerChannel, PhasorSinusoids, Record, SeriesParallel,
    Simulation, Sinusoid, Solver,
};

/// The final time.
pub const T_END: f64 = 60.0;
/// The recording interval of Ω̂.
pub const RECORD: f64 = 0.01;

/// The reference values at t = 60: Ω̂(60) and Â(60) (row-major), from
/// `Dop853` at rtol = atol = 1e-13, checked in `tests/paper_reference.rs`
/// against two independent solvers (the library's `Dopri5` and
/// `ode_solvers`' `Dop853`); `cargo test --test paper_reference -- --ignored
/// --nocapture` prints them again.
pub mod reference {
    /// Ω̂(60).
    pub const OMEGA: f64 = 1.0000003486925357e-1;
    /// Â(60), row by row.
    pub const A: [[f64; 4]; 4] = [
        [
            7.488486975214573e-10,
            9.999999997906859e-1,
            1.0882149276917922e-9,
            -1.9651358653534573e-10,
        ],
        [
            -3.552999994188123e2,
            -1.0000162453386243e-2,
            -7.098999915542689e1,
            1.979998474871909e-1,
        ],
        [
            -3.1144091342844866e-10,
            8.705674664806479e-11,
            -4.5256486852143535e-10,
            1.0000000000817217e0,
        ],
        [
            -7.098999895538732e1,
            -2.020002919898234e-1,
            -5.328999984819845e2,
            -1.0000274122929606e-2,
        ],
    ];
}

/// The reference accuracy a solver must reach (issue 18): |Ω̂(60) − ref| ≤ 1e-9
/// and max |Â(60) − ref| ≤ 1e-8.
pub const OMEGA_TOLERANCE: f64 = 1e-9;
/// See [`OMEGA_TOLERANCE`].
pub const A_TOLERANCE: f64 = 1e-8;

/// What one run computed and the work it did.
#[derive(Debug, Clone)]
pub struct Run {
    /// Ω̂ at t = 0, 0.01, …, 60.
    pub omega: Vec<f64>,
    /// Â(60), row by row.
    pub a_final: [[f64; 4]; 4],
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps.
    pub rejected: usize,
    /// Right-hand-side evaluations.
    pub evaluations: usize,
}

impl Run {
    /// |Ω̂(60) − ref| and max |Â(60) − ref|.
    pub fn errors(&self, omega: f64, a: &[[f64; 4]; 4]) -> (f64, f64) {
        let omega_final = *self.omega.last().expect("a record at t = 60");
        let a_error = (0..16)
            .map(|k| (self.a_final[k / 4][k % 4] - a[k / 4][k % 4]).abs())
            .fold(0.0, f64::max);
        ((omega_final - omega).abs(), a_error)
    }

    /// The errors against [`reference`].
    pub fn reference_errors(&self) -> (f64, f64) {
        self.errors(reference::OMEGA, &reference::A)
    }

    /// Whether the run reaches the reference accuracy.
    pub fn meets_reference(&self) -> bool {
        let (omega, a) = self.reference_errors();
        omega <= OMEGA_TOLERANCE && a <= A_TOLERANCE
    }
}

fn rows(m: &Matrix4<f64>) -> [[f64; 4]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// The paper's input, u = (400 sin 2t, 400 sin 10t).
pub const INPUT: [Sinusoid<f64>; 2] = [
    Sinusoid {
        amplitude: 400.0,
        frequency: 2.0,
        phase: 0.0,
    },
    Sinusoid {
        amplitude: 400.0,
        frequency: 10.0,
        phase: 0.0,
    },
];

/// The workload through the library's `Simulation` with `solver`, Ω̂
/// recorded by an observer (as `paper_bench`'s fixed-step framework run).
pub fn library<S: Solver<f64>>(solver: S) -> Run {
    library_with(solver, PerChannel(INPUT))
}

/// [`library`] with the input's phasor fast path, `PhasorSinusoids`.
pub fn library_phasor<S: Solver<f64>>(solver: S) -> Run {
    library_with(solver, PhasorSinusoids::new(INPUT))
}

fn library_with<S: Solver<f64>, E: Excitation<f64, nalgebra::Const<2>>>(
    solver: S,
    excitation: E,
) -> Run {
    let gyro = Nondimensional::paper();
    let a = gyro.system_matrix();
    let identifier = SeriesParallel::builder(
        -20.0 * Matrix4::identity(),
        GyroFullMatrix::new(Nondimensional::input_matrix()).unwrap(),
        Lyapunov::new(AdaptationGain::scalar(1.0).unwrap()),
    )
    .p(100.0 * Matrix4::identity())
    .initial_estimate(GyroFullMatrix::encode(&(0.9 * a)))
    .build()
    .unwrap();
    let mut omega = Vec::with_capacity((T_END / RECORD) as usize + 2);
    let mut observer = |r: &Record<f64, 4, 2, 16>| {
        omega.push(rates::omega_z(&GyroFullMatrix::decode(&r.theta_hat)))
    };
    let out = Simulation::new(gyro.plant().unwrap(), excitation, identifier)
        .solver(solver)
        .t_end(T_END)
        .record_every(RECORD)
        .run_observed(&mut observer)
        .unwrap();
    assert_eq!(out.termination, adaptid::Termination::Completed);
    Run {
        omega,
        a_final: rows(&out.identifier.matrices().0),
        steps: out.statistics.steps,
        rejected: out.statistics.rejected_steps,
        evaluations: out.statistics.rhs_evaluations,
    }
}

/// The joint state for `ode_solvers`: x (0..4), x̂ (4..8), Â row-major (8..24).
pub type PeerState = ode_solvers::SVector<f64, 24>;

/// The right-hand side as an `ode_solvers` user would write it: the plant
/// (2.7) and the identifier (3.3) with law (3.6), with the library's
/// arithmetic (x̂̇ = Bu + Âx − A_m ε, Ȧ̂ = γPεxᵀ, ε = x − x̂; dense A_m and P).
pub struct PeerSystem {
    a: [[f64; 4]; 4],
    a_m: [[f64; 4]; 4],
    p: [[f64; 4]; 4],
    gamma: f64,
    b: [[f64; 2]; 4],
}

impl PeerSystem {
    /// The paper's gyroscope and identifier.
    pub fn paper() -> Self {
        let gyro = Nondimensional::paper();
        let b = Nondimensional::input_matrix();
        Self {
            a: rows(&gyro.system_matrix()),
            a_m: rows(&(-20.0 * Matrix4::identity())),
            p: rows(&(100.0 * Matrix4::identity())),
            gamma: 1.0,
            b: std::array::from_fn(|i| [b[(i, 0)], b[(i, 1)]]),
        }
    }

    /// The initial state: x(0) = 0, x̂(0) = 0, Â(0) = 0.9·A.
    pub fn initial(&self) -> PeerState {
        let mut y = PeerState::zeros();
        for i in 0..4 {
            for j in 0..4 {
                y[8 + 4 * i + j] = 0.9 * self.a[i][j];
            }
        }
        y
    }
}

impl ode_solvers::System<f64, PeerState> for PeerSystem {
    #[inline]
    fn system(&self, t: f64, y: &PeerState, dy: &mut PeerState) {
        let u = [400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin()];
        let mut eps = [0.0; 4];
        for i in 0..4 {
            eps[i] = y[i] - y[4 + i];
        }
        for i in 0..4 {
            let bu = self.b[i][0] * u[0] + self.b[i][1] * u[1];
            let (mut plant, mut model, mut p_eps) = (bu, bu, 0.0);
            for j in 0..4 {
                plant += self.a[i][j] * y[j];
                model += y[8 + 4 * i + j] * y[j] - self.a_m[i][j] * eps[j];
                p_eps += self.p[i][j] * eps[j];
            }
            dy[i] = plant;
            dy[4 + i] = model;
            let g = self.gamma * p_eps;
            for j in 0..4 {
                dy[8 + 4 * i + j] = g * y[j];
            }
        }
    }
}

/// Which `ode_solvers` method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// `ode_solvers::Dopri5`.
    Dopri5,
    /// `ode_solvers::Dop853`.
    Dop853,
}

/// The workload by an `ode_solvers` method at `rtol`, `atol`: its default
/// settings (Hairer's), but for a step budget of 10⁶ like the library's (the
/// crate's default, 10⁵, is too few for DOPRI5 at the tightest tolerances),
/// and its dense output on the recording grid. `None` when the method gives
/// up (too many steps, or its stiffness test).
pub fn peer(method: Peer, rtol: f64, atol: f64) -> Option<Run> {
    let system = PeerSystem::paper();
    let y0 = system.initial();
    let dense = ode_solvers::OutputType::Dense;
    let (stats, x_out, y_out) = match method {
        Peer::Dopri5 => {
            let mut s = ode_solvers::Dopri5::from_param(
                system, 0.0, T_END, RECORD, y0, rtol, atol, 0.9, 0.04, 0.2, 10.0, T_END, 0.0,
                1_000_000, 1000, dense,
            );
            let stats = s.integrate().ok()?;
            (stats, s.x_out().clone(), s.y_out().clone())
        }
        Peer::Dop853 => {
            let mut s = ode_solvers::Dop853::from_param(
                system, 0.0, T_END, RECORD, y0, rtol, atol, 0.9, 0.0, 0.333, 6.0, T_END, 0.0,
                1_000_000, 1000, dense,
            );
            let stats = s.integrate().ok()?;
            (stats, s.x_out().clone(), s.y_out().clone())
        }
    };
    let last = y_out.last().expect("dense output at t = 60");
    assert!((x_out.last().unwrap() - T_END).abs() < 1e-9);
    let omega = y_out
        .iter()
        .map(|y| (y[8 + 4 + 3] - y[8 + 12 + 1]) / 4.0)
        .collect();
    Some(Run {
        omega,
        a_final: std::array::from_fn(|i| std::array::from_fn(|j| last[8 + 4 * i + j])),
        steps: stats.accepted_steps as usize,
        rejected: stats.rejected_steps as usize,
        evaluations: stats.num_eval as usize,
    })
}
