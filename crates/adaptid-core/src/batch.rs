//! K sampled identifications of the same structure advanced together, lane by
//! lane: the [`SampledSimulation`](crate::sampled::SampledSimulation) loop
//! on a structure of arrays.
//!
//! A Monte Carlo batch runs many identifications that share everything but
//! the plant, the initial estimate and the noise: the step dt, the horizon T,
//! the input u(t), A_m, P, the gain and the known B. [`BatchSampled`] holds K
//! such runs ("lanes") and advances them in one loop:
//!
//! - every number that differs between runs is a [`Lanes`], K `f64` side by
//!   side, and every operation on it is the scalar one applied lane by lane,
//!   in the scalar path's order (the same nalgebra expressions, instantiated
//!   at `Lanes` instead of `f64`, or the same sums written out). IEEE
//!   arithmetic is deterministic, so each lane carries the bits of its
//!   scalar run (products skip entries that are zero in every lane, which
//!   can change only the sign of an exact zero; see `Sparse`); the compiler
//!   turns the lane loops into SIMD instructions: four lanes per instruction
//!   in the AVX copy of the loop, taken where the CPU has AVX (detected at
//!   run time; without FMA every operation rounds as on SSE2), two per SSE2
//!   instruction elsewhere;
//! - what is the same for all runs is computed once: u(t) at the plant's
//!   stage times (the scalar loop evaluates it at five times per step, the
//!   batch at the two distinct ones), the identifier's held u and B·u, the
//!   step sizes and the stage times;
//! - a decision the scalar path takes per run stays per lane: the step guard
//!   (how many sub-steps the identifier's update needs, theory §7), a
//!   non-finite plant or identifier state, a measurement that is not finite,
//!   θ̂ outside its divergence bound. A lane whose scalar run would do
//!   anything but one plain sub-step leaves the batch at that sample: it is
//!   reported as [`LaneOutcome::Departed`] and the caller runs it on the
//!   scalar path, which then gives exactly the scalar result or error.
//!
//! The structure is the one whose right-hand side is plain arithmetic: a
//! [`LinearPlant`] ẋ = Ax + Bu (A and B per lane), the full-matrix
//! parameterisation with known B ([`FullMatrix`], θ = vec Â row-major) and
//! the [`Lyapunov`] law θ̂̇ = γΦᵀPε (3.6) with a scalar gain, integrated by
//! RK4, the plant at dt and the identifier on the first-order hold of
//! [`SeriesParallel::update_interpolated`]. The Lyapunov law's guard depends
//! on (x, u) alone, not on the identifier's state: it is decided lane by lane,
//! and by the lane's own identifier near its threshold, so that a lane stays
//! only where its scalar run takes one plain sub-step. Dimensions N, M, P and all matrices are
//! free; the module lives in the core, next to the scalar loop it mirrors,
//! because it relies on the identifier's guard and on the exact order of the
//! scalar arithmetic, which only the core can keep in step.
//!
//! ```
//! use adaptid_core::batch::{BatchSampled, LaneOutcome};
//! use adaptid_core::noise::WhiteNoise;
//! use adaptid_core::sampled::SampledSimulation;
//! use adaptid_core::*;
//! use nalgebra::{Matrix2, Matrix2x1, Vector2, Vector4};
//! let b = Matrix2x1::new(0.0, 1.0);
//! let id = |theta0: Vector4<f64>| SeriesParallel::builder(-2.0 * Matrix2::identity(),
//!         FullMatrix::<f64, 2, 1, 4>::new(b).unwrap(), Lyapunov::new(AdaptationGain::scalar(20.0).unwrap()))
//!     .initial_estimate(theta0).build().unwrap();
//! let plant = |k: f64| LinearPlant::new(Matrix2::new(0.0, 1.0, -k, -0.4), b).unwrap();
//! let noise = |seed| WhiteNoise::new(Vector2::new(1e-3, 1e-3), seed).unwrap();
//! let u = PerChannel([SumOfSinusoids([Sinusoid::new(2.0, 1.0), Sinusoid::new(2.0, 3.0)])]);
//! let ks = [3.0, 4.0];
//! let batch = BatchSampled::new(
//!     [plant(ks[0]), plant(ks[1])], u, [id(Vector4::zeros()), id(Vector4::repeat(0.1))], [noise(1), noise(2)])?
//!     .dt(1e-2).t_end(20.0);
//! let out = batch.run(&mut |_sample| {})?;
//! // Each lane is its scalar run, bit for bit.
//! let scalar = SampledSimulation::new(plant(ks[1]), u, id(Vector4::repeat(0.1)))
//!     .noise(noise(2)).dt(1e-2).t_end(20.0).run()?;
//! let LaneOutcome::Completed { theta_hat, .. } = out.lanes[1] else { panic!() };
//! assert_eq!(&theta_hat, scalar.identifier.estimate());
//! # Ok::<(), adaptid_core::Error>(())
//! ```

use core::ops::{Add, AddAssign, Mul, MulAssign, Sub, SubAssign};

use nalgebra::{SMatrix, SVector};

use crate::check::ensure_positive;
use crate::noise::MeasurementNoise;
use crate::sampled::Grid;
use crate::{
    AdaptationGain, Error, Excitation, FullMatrix, LinearPlant, Lyapunov, Rk4, SeriesParallel,
};

/// K `f64` values, one per lane, with the arithmetic applied lane by lane.
///
/// Implements what nalgebra's matrix products need, so that the scalar
/// path's expressions run unchanged on matrices of `Lanes`.
///
/// ```
/// use adaptid_core::batch::Lanes;
/// let (a, b) = (Lanes([1.0, 2.0]), Lanes::splat(0.5));
/// assert_eq!(a * b + a, Lanes([1.5, 3.0]));
/// assert_eq!(a.lane(1), 2.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(16))]
pub struct Lanes<const K: usize>(pub [f64; K]);

impl<const K: usize> Lanes<K> {
    /// The same value in every lane.
    ///
    /// ```
    /// use adaptid_core::batch::Lanes;
    /// assert_eq!(Lanes::<3>::splat(2.0), Lanes([2.0; 3]));
    /// ```
    #[inline(always)]
    pub fn splat(value: f64) -> Self {
        Self([value; K])
    }

    /// The value in lane `l`.
    ///
    /// ```
    /// use adaptid_core::batch::Lanes;
    /// assert_eq!(Lanes([1.0, 7.0]).lane(1), 7.0);
    /// ```
    #[inline(always)]
    pub fn lane(&self, l: usize) -> f64 {
        self.0[l]
    }

    #[inline(always)]
    fn zip(self, rhs: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = self.0;
        for (o, r) in out.iter_mut().zip(rhs.0) {
            *o = f(*o, r);
        }
        Self(out)
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $assign:ident, $assign_method:ident, $op:tt) => {
        impl<const K: usize> $trait for Lanes<K> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: Self) -> Self {
                self.zip(rhs, |a, b| a $op b)
            }
        }
        impl<const K: usize> $assign for Lanes<K> {
            #[inline(always)]
            fn $assign_method(&mut self, rhs: Self) {
                *self = *self $op rhs;
            }
        }
    };
}
lane_op!(Add, add, AddAssign, add_assign, +);
lane_op!(Sub, sub, SubAssign, sub_assign, -);
lane_op!(Mul, mul, MulAssign, mul_assign, *);

impl<const K: usize> num_traits::Zero for Lanes<K> {
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    #[inline(always)]
    fn is_zero(&self) -> bool {
        self.0.iter().all(|v| *v == 0.0)
    }
}

impl<const K: usize> num_traits::One for Lanes<K> {
    #[inline(always)]
    fn one() -> Self {
        Self::splat(1.0)
    }
}

/// A vector of lanes.
pub type LaneVector<const K: usize, const N: usize> = SVector<Lanes<K>, N>;

/// Lane `l` of a vector of lanes.
///
/// ```
/// use adaptid_core::batch::{lane_of, Lanes};
/// use nalgebra::{Vector2, SVector};
/// let v = SVector::<Lanes<2>, 2>::new(Lanes([1.0, 2.0]), Lanes([3.0, 4.0]));
/// assert_eq!(lane_of(&v, 1), Vector2::new(2.0, 4.0));
/// ```
#[inline(always)]
pub fn lane_of<const K: usize, const R: usize, const C: usize>(
    m: &SMatrix<Lanes<K>, R, C>,
    l: usize,
) -> SMatrix<f64, R, C> {
    m.map(|v| v.0[l])
}

/// The same matrix in every lane.
///
/// ```
/// use adaptid_core::batch::{splat, Lanes};
/// use nalgebra::Vector2;
/// assert_eq!(splat::<3, 2, 1>(&Vector2::new(1.0, 2.0))[1], Lanes([2.0; 3]));
/// ```
#[inline(always)]
pub fn splat<const K: usize, const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
) -> SMatrix<Lanes<K>, R, C> {
    m.map(Lanes::splat)
}

/// The identifier the batch advances: full-matrix parameterisation, Lyapunov law.
pub type BatchIdentifier<const N: usize, const M: usize, const P: usize> =
    SeriesParallel<f64, FullMatrix<f64, N, M, P>, Lyapunov<f64, P>, N, M, P>;

/// One sample of a [`BatchSampled`] run in every lane, after the identifiers
/// were advanced to it (a departed lane's values are meaningless), lent to
/// the per-sample callback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchSample<'a, const K: usize, const N: usize, const M: usize, const P: usize> {
    /// k: 0 for t = 0, then one per step.
    pub index: usize,
    /// tₖ.
    pub t: f64,
    /// The plant states x(tₖ).
    pub x: &'a LaneVector<K, N>,
    /// The measured states x̃ₖ the identifiers were given.
    pub measured: &'a LaneVector<K, N>,
    /// u(tₖ), the same in every lane.
    pub u: &'a SVector<f64, M>,
    /// The identifiers' x̂ at tₖ.
    pub x_hat: &'a LaneVector<K, N>,
    /// The estimates θ̂ at tₖ.
    pub theta_hat: &'a LaneVector<K, P>,
    /// Which lanes are still on the batched path.
    pub active: [bool; K],
}

/// How one lane of a [`BatchSampled`] run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LaneOutcome<const N: usize, const P: usize> {
    /// It reached T on the batched path, bit for bit its scalar run.
    Completed {
        /// x̂ at T.
        x_hat: SVector<f64, N>,
        /// θ̂ at T.
        theta_hat: SVector<f64, P>,
        /// The plant state at T.
        x: SVector<f64, N>,
    },
    /// At the step from sample `step`, its scalar run would split the
    /// identifier's update, or would stop with a fault: run it on the
    /// scalar path for its result.
    Departed {
        /// The sample the lane's last batched step started from.
        step: usize,
    },
}

/// The result of a [`BatchSampled`] run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchOutcome<const K: usize, const N: usize, const P: usize> {
    /// Each lane's end.
    pub lanes: [LaneOutcome<N, P>; K],
}

/// K sampled runs of one structure (module docs): RK4 at `dt` to `t_end`
/// (defaults 1e-3 and 1, as [`SampledSimulation`](crate::sampled::SampledSimulation)),
/// x(0) = 0.
#[derive(Debug, Clone)]
pub struct BatchSampled<Ex, Nz, const K: usize, const N: usize, const M: usize, const P: usize> {
    a: Sparse<K, N, N>,
    /// B when every lane has the same (B·u is then formed once), else per lane.
    b: Result<SMatrix<f64, N, M>, Sparse<K, N, M>>,
    excitation: Ex,
    identifiers: [BatchIdentifier<N, M, P>; K],
    noise: [Nz; K],
    dt: f64,
    t_end: f64,
}

/// The body of [`BatchSampled::run`], expanded once per instruction set
/// (`run_avx`, `run_baseline`) so that its closures are compiled with that
/// set too: a closure takes the target features of the function it is
/// written in, not of the one it is inlined into.
macro_rules! run_lanes {
    ($this:expr, $on_sample:expr) => {{
        let BatchSampled {
            a,
            b,
            excitation,
            identifiers,
            mut noise,
            dt,
            t_end,
        } = $this;
        let on_sample = $on_sample;
        ensure_positive("dt", dt)?;
        ensure_positive("t_end", t_end)?;
        crate::integrator::ensure_grid("steps t_end / dt", t_end / dt)?;
        let grid = Grid::new(dt, t_end);
        let first = &identifiers[0];
        let a_m = Sparse::<K, N, N>::new(splat(first.a_m()));
        let p = Sparse::<K, N, N>::new(splat(first.p()));
        let known_b = *first.parameterisation().b();
        let gain = match first.law().gain() {
            AdaptationGain::Scalar(g) => Lanes::splat(*g),
            // `new` admits scalar gains only.
            _ => unreachable!("a scalar gain"),
        };
        // θ̂ must stay within each lane's divergence bound; none: any finite θ̂.
        let bound: [f64; K] =
            core::array::from_fn(|l| identifiers[l].estimate_bound().unwrap_or(f64::INFINITY));
        let mut active = [true; K];
        let mut departed = [0usize; K];
        let mut depart = |active: &mut [bool; K], l: usize, k: usize| {
            if active[l] {
                active[l] = false;
                departed[l] = k;
            }
        };

        let mut t = 0.0;
        let mut x = LaneVector::<K, N>::zeros();
        let mut u = excitation.input(t);
        let mut measured = x;
        for (l, nz) in noise.iter_mut().enumerate() {
            let n = nz.sample(0, t);
            for i in 0..N {
                measured[i].0[l] = x[i].0[l] + n[i];
            }
        }
        let mut x_hat: LaneVector<K, N> = SVector::from_fn(|i, _| {
            Lanes(core::array::from_fn(|l| identifiers[l].state().x_hat[i]))
        });
        let mut theta: LaneVector<K, P> = SVector::from_fn(|i, _| {
            Lanes(core::array::from_fn(|l| {
                identifiers[l].state().theta_hat[i]
            }))
        });
        let mut t_id = first.time();
        let emit = |on_sample: &mut dyn FnMut(&BatchSample<'_, K, N, M, P>),
                    index: usize,
                    t: f64,
                    x: &LaneVector<K, N>,
                    measured: &LaneVector<K, N>,
                    u: &SVector<f64, M>,
                    x_hat: &LaneVector<K, N>,
                    theta: &LaneVector<K, P>,
                    active: [bool; K]| {
            on_sample(&BatchSample {
                index,
                t,
                x,
                measured,
                u,
                x_hat,
                theta_hat: theta,
                active,
            })
        };
        emit(on_sample, 0, t, &x, &measured, &u, &x_hat, &theta, active);
        // The guard at the end of a sample is the one at the start of the
        // next (the Lyapunov law's depends on (x, u) only), for the same step.
        let mut guard_cache: Option<(f64, [bool; K])> = None;
        fn on_fast_path<const N: usize, const M: usize, const P: usize>(
            id: &BatchIdentifier<N, M, P>,
            h: f64,
            x: &SVector<f64, N>,
            u: &SVector<f64, M>,
        ) -> bool {
            x.iter().all(|v| v.is_finite()) && matches!(id.pieces(&Rk4, h, x, u), Ok(1))
        }
        let u_finite = |u: &SVector<f64, M>| u.iter().all(|v| v.is_finite());
        // The guard's test, slack² ≥ h²·‖P‖·g·|x|² with slack = r − h·ρ(A_m)
        // (the Lyapunov law adds no n_s², and its ω² = ‖P‖·g·|x|²; theory §7),
        // decided lane by lane from |x|² summed in lanes: that sum and the
        // products are within a few ulp of the identifier's, so a lane below
        // the threshold by more than 1e-9 of it is on the identifier's fast
        // path. One above it by as much departs (a wrong departure would
        // cost time, never bits: the run is redone on the scalar path);
        // in between, and for a negative slack, the identifier decides.
        let (a_m_radius, p_norm) = first.guard_constants();
        let stiffness = p_norm * first.law().gain_bound();
        let radius =
            <Rk4 as crate::Integrator<f64>>::stability_radius(&Rk4).unwrap_or(f64::INFINITY);
        let lanes_guard = |h: f64, x: &LaneVector<K, N>, u: &SVector<f64, M>| -> [bool; K] {
            let slack = radius - h * a_m_radius;
            let finite = finite_lanes(x.as_slice());
            let mut n2 = Lanes::splat(0.0);
            for v in x.as_slice() {
                n2 += *v * *v;
            }
            let (limit, h2) = (slack * slack, h * h * stiffness);
            core::array::from_fn(|l| {
                if !finite[l] {
                    return false;
                }
                let demand = h2 * n2.0[l];
                if slack >= 0.0 && demand <= limit * (1.0 - 1e-9) {
                    true
                } else if slack >= 0.0 && demand >= limit * (1.0 + 1e-9) {
                    // Not one piece: the scalar run splits or refuses.
                    false
                } else {
                    on_fast_path(&identifiers[l], h, &lane_of(x, l), u)
                }
            })
        };
        for k in 0..grid.steps() {
            let t_next = grid.time(k + 1);
            let h = t_next - t;
            // The plant: RK4 as `Rk4::step`, the input evaluated once per
            // distinct stage time for all lanes.
            let half_h = h * 0.5;
            let u_half = excitation.input(t + half_h);
            let t_full = t + h;
            let u_full = excitation.input(t_full);
            let u_next = if t_full == t_next {
                u_full
            } else {
                excitation.input(t_next)
            };
            let stage_u = [u, u_half, u_half, u_full];
            let x_next = rk4(
                &mut |s, y: &LaneVector<K, N>| {
                    let bu: LaneVector<K, N> = match &b {
                        Ok(b) => splat(&(b * stage_u[s])),
                        Err(b) => b.mul(&splat(&stage_u[s])),
                    };
                    a.mul(y) + bu
                },
                &x,
                h,
            );
            let mut measured_next = x_next;
            let plant_finite = finite_lanes(x_next.as_slice());
            for l in 0..K {
                if !active[l] {
                    continue;
                }
                if !plant_finite[l] {
                    depart(&mut active, l, k);
                    continue;
                }
                let n = noise[l].sample(k + 1, t_next);
                for i in 0..N {
                    measured_next[i].0[l] = x_next[i].0[l] + n[i];
                }
            }
            // The identifiers' guard, lane by lane, as `update_interpolated`.
            let uf = u_finite(&u) && u_finite(&u_next);
            let start_ok = match guard_cache {
                Some((cached_h, ok)) if cached_h == h => ok,
                _ => lanes_guard(h, &measured, &u),
            };
            let end_ok = lanes_guard(h, &measured_next, &u_next);
            guard_cache = Some((h, end_ok));
            for l in 0..K {
                if active[l] && !(uf && start_ok[l] && end_ok[l]) {
                    depart(&mut active, l, k);
                }
            }
            // One RK4 step of the identifiers on the first-order hold, as
            // `SeriesParallel::advance` with one piece.
            let t0 = t_id;
            let du = u_next - u;
            let dx = measured_next - measured;
            let (x0, u0) = (measured, u);
            let mut stage_times = [t0; 4];
            stage_times[1] = t0 + half_h;
            stage_times[2] = t0 + half_h;
            stage_times[3] = t0 + h;
            let holds: [(Lanes<K>, SVector<f64, M>); 4] = core::array::from_fn(|s| {
                let f = (stage_times[s] - t0) / h;
                (Lanes::splat(f), u0 + du * f)
            });
            // `Rk4::step` on (x̂, θ̂) with each stage's rate used as soon as it
            // is formed: out += w·k and stage = y + node·k element by element,
            // the same operations on each element as the scalar method.
            let (half, sixth) = (Lanes::splat(half_h), h / 6.0);
            let weights = [sixth, sixth + sixth, sixth + sixth, sixth].map(Lanes::splat);
            let nodes = [half, half, Lanes::splat(h)];
            let (mut stepped_x_hat, mut stepped_theta) = (x_hat, theta);
            let (mut stage_x_hat, mut stage_theta) = (x_hat, theta);
            for (s, (f, us)) in holds.iter().enumerate() {
                let xs = x0 + dx.map(|v| v * *f);
                // `SeriesParallel::rates`: f₀ + Φθ̂ − A_m ε, then γΦᵀPε.
                let eps = xs - stage_x_hat;
                let known: LaneVector<K, N> = splat(&(known_b * us));
                let x_hat_dot = known + row_major_times(&stage_theta, &xs) - a_m.mul(&eps);
                let v = p.mul(&eps).map(|e| e * gain);
                let w = weights[s];
                for i in 0..N {
                    stepped_x_hat[i] += w * x_hat_dot[i];
                    if s < 3 {
                        stage_x_hat[i] = x_hat[i] + nodes[s] * x_hat_dot[i];
                    }
                }
                // θ row-major (θ_{rN+c} = Â_rc): the rate of entry (r, c) is
                // (γPε)_r·x_c. Rows and columns as two loops of N, so that the
                // compiler unrolls them (P = N² for this form).
                for r in 0..N {
                    let vr = v[r];
                    for c in 0..N {
                        let j = r * N + c;
                        let rate = vr * xs[c];
                        stepped_theta[j] += w * rate;
                        if s < 3 {
                            stage_theta[j] = theta[j] + nodes[s] * rate;
                        }
                    }
                }
            }
            let finite_x_hat = finite_lanes(stepped_x_hat.as_slice());
            let finite_theta = finite_lanes(stepped_theta.as_slice());
            let within = within_lanes(stepped_theta.as_slice(), &bound);
            for l in 0..K {
                if active[l] && !(finite_x_hat[l] && finite_theta[l] && within[l]) {
                    depart(&mut active, l, k);
                }
            }
            (x_hat, theta) = (stepped_x_hat, stepped_theta);
            t_id += h;
            (t, x, u, measured) = (t_next, x_next, u_next, measured_next);
            if !active.iter().any(|&a| a) {
                break;
            }
            emit(
                on_sample,
                k + 1,
                t,
                &x,
                &measured,
                &u,
                &x_hat,
                &theta,
                active,
            );
        }
        Ok(BatchOutcome {
            lanes: core::array::from_fn(|l| {
                if active[l] {
                    LaneOutcome::Completed {
                        x_hat: lane_of(&x_hat, l),
                        theta_hat: lane_of(&theta, l),
                        x: lane_of(&x, l),
                    }
                } else {
                    LaneOutcome::Departed { step: departed[l] }
                }
            }),
        })
    }};
}

impl<Ex, Nz, const K: usize, const N: usize, const M: usize, const P: usize>
    BatchSampled<Ex, Nz, K, N, M, P>
where
    Ex: Excitation<f64, nalgebra::Const<M>>,
    Nz: MeasurementNoise<f64, nalgebra::Const<N>>,
{
    /// Lane l: `plants[l]` identified by `identifiers[l]` on measurements with
    /// noise `noise[l]`; all driven by `excitation`.
    ///
    /// # Errors
    /// [`Error::Unsupported`] if the identifiers do not share A_m, P, the
    /// known B, the gain and their time, or the gain is not a scalar, and
    /// for K = 0.
    pub fn new(
        plants: [LinearPlant<f64, N, M>; K],
        excitation: Ex,
        identifiers: [BatchIdentifier<N, M, P>; K],
        noise: [Nz; K],
    ) -> Result<Self, Error> {
        let Some(first) = identifiers.first() else {
            return Err(Error::Unsupported {
                name: "K",
                reason: "a batch of no runs (K = 0) has nothing to advance",
            });
        };
        let shared = identifiers.iter().all(|id| {
            id.a_m() == first.a_m()
                && id.p() == first.p()
                && id.parameterisation().b() == first.parameterisation().b()
                && id.law().gain() == first.law().gain()
                && id.time() == first.time()
        });
        if !shared {
            return Err(Error::Unsupported {
                name: "batch lanes",
                reason: "the identifiers must share A_m, P, B, the gain and the time",
            });
        }
        if !matches!(first.law().gain(), AdaptationGain::Scalar(_)) {
            return Err(Error::Unsupported {
                name: "batch gain",
                reason: "the batched law takes a scalar gain",
            });
        }
        Ok(Self {
            a: Sparse::new(SMatrix::from_fn(|i, j| {
                Lanes(core::array::from_fn(|l| plants[l].a()[(i, j)]))
            })),
            b: if plants.iter().all(|p| p.b() == plants[0].b()) {
                Ok(*plants[0].b())
            } else {
                Err(Sparse::new(SMatrix::from_fn(|i, j| {
                    Lanes(core::array::from_fn(|l| plants[l].b()[(i, j)]))
                })))
            },
            excitation,
            identifiers,
            noise,
            dt: 1e-3,
            t_end: 1.0,
        })
    }

    /// The step, which is also the sample interval.
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }

    /// The horizon T.
    pub fn t_end(mut self, t_end: f64) -> Self {
        self.t_end = t_end;
        self
    }

    /// Runs every lane to T or to its departure, passing every sample
    /// (k = 0 included) to `on_sample`.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a non-positive or non-finite `dt` or `t_end`.
    pub fn run(
        self,
        on_sample: &mut dyn FnMut(&BatchSample<'_, K, N, M, P>),
    ) -> Result<BatchOutcome<K, N, P>, Error> {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX, checked just above.
            return unsafe { self.run_avx(on_sample) };
        }
        self.run_baseline(on_sample)
    }

    /// [`run`](Self::run) compiled with AVX: four lanes per instruction
    /// instead of SSE2's two. AVX without FMA rounds every operation as
    /// SSE2 does (Rust never fuses a product and a sum by itself), so the
    /// lanes keep their scalar bits.
    ///
    /// # Safety
    /// The CPU must have AVX (`is_x86_feature_detected!("avx")`). An
    /// `unsafe fn` rather than a safe `#[target_feature]` one, which needs
    /// Rust 1.86 where the workspace's `rust-version` is 1.85.
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx")]
    unsafe fn run_avx(
        self,
        on_sample: &mut dyn FnMut(&BatchSample<'_, K, N, M, P>),
    ) -> Result<BatchOutcome<K, N, P>, Error> {
        run_lanes!(self, on_sample)
    }

    /// [`run`](Self::run) with the target's baseline instruction set (on
    /// x86-64, SSE2: two lanes per instruction).
    fn run_baseline(
        self,
        on_sample: &mut dyn FnMut(&BatchSample<'_, K, N, M, P>),
    ) -> Result<BatchOutcome<K, N, P>, Error> {
        run_lanes!(self, on_sample)
    }
}

/// A matrix of lanes whose entries that are zero in every lane are skipped
/// in products.
///
/// nalgebra forms y = Ax column by column, yᵢ = ((aᵢ₀x₀ + aᵢ₁x₁) + …); a
/// skipped term aᵢⱼxⱼ = ±0 (xⱼ finite) leaves the sum's value unchanged, so
/// the product is the scalar one except for the sign of an exact zero,
/// which no later +, − or × turns into a different non-zero number. A
/// non-finite xⱼ still reaches its own row (A_m and P are non-singular, and
/// A's zero columns do not matter), so a lane that the scalar path finds
/// non-finite is non-finite here too. For A_m = −20·I and P = 300·I this
/// drops 12 of the 16 products of each.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sparse<const K: usize, const R: usize, const C: usize> {
    m: SMatrix<Lanes<K>, R, C>,
    nonzero: [[bool; C]; R],
    /// Square with no entry off the diagonal.
    diagonal: bool,
}

impl<const K: usize, const R: usize, const C: usize> Sparse<K, R, C> {
    fn new(m: SMatrix<Lanes<K>, R, C>) -> Self {
        let nonzero = core::array::from_fn(|i| {
            core::array::from_fn(|j| m[(i, j)].0.iter().any(|v| *v != 0.0))
        });
        let diagonal = R == C && (0..R).all(|i| (0..C).all(|j| i == j || !nonzero[i][j]));
        Self {
            m,
            nonzero,
            diagonal,
        }
    }

    /// Ax, the terms of each row summed in the order of j, as nalgebra does.
    #[inline(always)]
    fn mul(&self, x: &LaneVector<K, C>) -> LaneVector<K, R> {
        let mut out = LaneVector::<K, R>::zeros();
        if self.diagonal {
            // One term per row: the product itself.
            for i in 0..R {
                out[i] = self.m[(i, i)] * x[i];
            }
            return out;
        }
        for i in 0..R {
            let mut acc: Option<Lanes<K>> = None;
            for j in 0..C {
                if self.nonzero[i][j] {
                    let term = self.m[(i, j)] * x[j];
                    acc = Some(match acc {
                        Some(s) => s + term,
                        None => term,
                    });
                }
            }
            out[i] = acc.unwrap_or(Lanes::splat(0.0));
        }
        out
    }
}

/// Φθ for the full-matrix form, lane by lane: `row_major_times` of the
/// parameterisation (θ read row-major, the same sums in the same order).
#[inline(always)]
fn row_major_times<const K: usize, const N: usize, const P: usize>(
    theta: &LaneVector<K, P>,
    v: &LaneVector<K, N>,
) -> LaneVector<K, N> {
    // A loop into a zeroed vector rather than `from_fn`, which the compiler
    // left out of line (and so without the caller's AVX).
    let mut out = LaneVector::<K, N>::zeros();
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = Lanes::splat(0.0);
        for j in 0..N {
            acc += theta[i * N + j] * v[j];
        }
        *o = acc;
    }
    out
}

/// A state of lanes that RK4 can advance: `self += a·x` and
/// `self = y + a·x`, part by part, over contiguous storage (the strided
/// matrix iterators do not vectorise).
trait LaneState: Clone {
    fn axpy(&mut self, a: f64, x: &Self);
    fn assign_axpy(&mut self, y: &Self, a: f64, x: &Self);
}

impl<const K: usize, const N: usize> LaneState for LaneVector<K, N> {
    #[inline(always)]
    fn axpy(&mut self, a: f64, x: &Self) {
        let a = Lanes::splat(a);
        for (s, v) in self.as_mut_slice().iter_mut().zip(x.as_slice()) {
            *s += a * *v;
        }
    }
    #[inline(always)]
    fn assign_axpy(&mut self, y: &Self, a: f64, x: &Self) {
        let a = Lanes::splat(a);
        for ((s, y), v) in self
            .as_mut_slice()
            .iter_mut()
            .zip(y.as_slice())
            .zip(x.as_slice())
        {
            *s = *y + a * *v;
        }
    }
}

impl<A: LaneState, B: LaneState> LaneState for (A, B) {
    #[inline(always)]
    fn axpy(&mut self, a: f64, x: &Self) {
        self.0.axpy(a, &x.0);
        self.1.axpy(a, &x.1);
    }
    #[inline(always)]
    fn assign_axpy(&mut self, y: &Self, a: f64, x: &Self) {
        self.0.assign_axpy(&y.0, a, &x.0);
        self.1.assign_axpy(&y.1, a, &x.1);
    }
}

/// Which lanes of `v` are finite throughout, in one pass over its storage.
#[inline(always)]
fn finite_lanes<const K: usize>(v: &[Lanes<K>]) -> [bool; K] {
    let mut ok = [true; K];
    for e in v {
        for (o, x) in ok.iter_mut().zip(e.0) {
            *o &= x.is_finite();
        }
    }
    ok
}

/// Which lanes of `v` stay within `bound` (per lane) throughout: false for
/// NaN, as the identifier's check.
#[inline(always)]
fn within_lanes<const K: usize>(v: &[Lanes<K>], bound: &[f64; K]) -> [bool; K] {
    let mut ok = [true; K];
    for e in v {
        for ((o, x), b) in ok.iter_mut().zip(e.0).zip(bound) {
            *o &= x.abs() <= *b;
        }
    }
    ok
}

/// `Rk4::step` on lanes, the stage given by its number (0..4) instead of its
/// time: the same coefficients and the same sums in the same order.
#[inline(always)]
fn rk4<S: LaneState>(f: &mut impl FnMut(usize, &S) -> S, y: &S, h: f64) -> S {
    let half_h = h * 0.5;
    let sixth_h = h / 6.0;
    let third_h = sixth_h + sixth_h;
    let nodes = [half_h, half_h, h];
    let weights = [sixth_h, third_h, third_h, sixth_h];
    let mut out = y.clone();
    let mut stage = y.clone();
    for s in 0..4 {
        let k = f(s, &stage);
        out.axpy(weights[s], &k);
        if s < 3 {
            // y + a·k, as `add` forms it.
            stage.assign_axpy(y, nodes[s], &k);
        }
    }
    out
}

#[cfg(all(test, feature = "noise"))]
mod tests {
    use super::*;
    use crate::noise::WhiteNoise;
    use crate::sampled::SampledSimulation;
    use crate::{PerChannel, Sinusoid};
    use nalgebra::{Matrix2, Matrix2x1, Vector2, Vector4};

    type Id = BatchIdentifier<2, 1, 4>;

    fn id(theta0: Vector4<f64>, gain: f64, bound: Option<f64>) -> Id {
        let builder = SeriesParallel::builder(
            -2.0 * Matrix2::identity(),
            FullMatrix::new(Matrix2x1::new(0.0, 1.0)).unwrap(),
            Lyapunov::new(AdaptationGain::scalar(gain).unwrap()),
        )
        .initial_estimate(theta0);
        match bound {
            Some(b) => builder.estimate_bound(b).build().unwrap(),
            None => builder.build().unwrap(),
        }
    }

    fn plant(k: f64) -> LinearPlant<f64, 2, 1> {
        LinearPlant::new(Matrix2::new(0.0, 1.0, -k, -0.4), Matrix2x1::new(0.0, 1.0)).unwrap()
    }

    fn noise(seed: u64) -> WhiteNoise<f64, nalgebra::Const<2>> {
        WhiteNoise::new(Vector2::new(1e-3, 2e-3), seed).unwrap()
    }

    /// Which copy of the loop a test runs.
    #[derive(Debug, Clone, Copy)]
    enum LoopCopy {
        /// `run`: AVX where the CPU has it.
        Dispatched,
        Baseline,
        /// `run_avx`, only where the CPU has AVX.
        #[cfg(target_arch = "x86_64")]
        Avx,
    }

    /// The copies this CPU can run.
    fn copies() -> Vec<LoopCopy> {
        let mut copies = vec![LoopCopy::Dispatched, LoopCopy::Baseline];
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            copies.push(LoopCopy::Avx);
        }
        copies
    }

    /// Runs K lanes (plants `ks`, estimates `thetas`, noise seeds 1…K) on
    /// `copy` and asserts that every lane gives its scalar run's bits,
    /// samples included.
    fn assert_lanes_are_scalar<const K: usize>(
        ks: [f64; K],
        thetas: [Vector4<f64>; K],
        copy: LoopCopy,
    ) {
        let u = PerChannel([Sinusoid::new(2.0, 1.3)]);
        let (dt, t_end) = (0.01, 7.005);
        let mut samples = Vec::new();
        let mut record = |s: &BatchSample<'_, K, 2, 1, 4>| {
            let lanes: [_; K] =
                core::array::from_fn(|l| (lane_of(s.measured, l), lane_of(s.theta_hat, l)));
            samples.push((s.index, s.t, *s.u, lanes));
        };
        let batch = BatchSampled::new(
            ks.map(plant),
            u,
            thetas.map(|t| id(t, 30.0, None)),
            core::array::from_fn(|l| noise(l as u64 + 1)),
        )
        .unwrap()
        .dt(dt)
        .t_end(t_end);
        let out = match copy {
            LoopCopy::Dispatched => batch.run(&mut record),
            LoopCopy::Baseline => batch.run_baseline(&mut record),
            // SAFETY: `copies` offers it only where the CPU has AVX.
            #[cfg(target_arch = "x86_64")]
            LoopCopy::Avx => unsafe { batch.run_avx(&mut record) },
        }
        .unwrap();
        for l in 0..K {
            let mut scalar_samples = Vec::new();
            let scalar = SampledSimulation::new(plant(ks[l]), u, id(thetas[l], 30.0, None))
                .noise(noise(l as u64 + 1))
                .dt(dt)
                .t_end(t_end)
                .run_with_samples(&mut crate::NoObserver, &mut |s| scalar_samples.push(*s))
                .unwrap();
            let LaneOutcome::Completed {
                theta_hat,
                x_hat,
                x,
            } = out.lanes[l]
            else {
                panic!("{copy:?}, lane {l}: {:?}", out.lanes[l])
            };
            assert_eq!(
                &theta_hat,
                scalar.identifier.estimate(),
                "{copy:?}, lane {l}"
            );
            assert_eq!(x_hat, scalar.identifier.state().x_hat, "{copy:?}, lane {l}");
            assert_eq!(x, scalar.final_plant_state, "{copy:?}, lane {l}");
            assert_eq!(samples.len(), scalar_samples.len());
            for ((index, t, u, lanes), s) in samples.iter().zip(&scalar_samples) {
                assert_eq!((*index, *t, *u), (s.index, s.t, s.u));
                assert_eq!(lanes[l], (s.measured, s.theta_hat), "{copy:?}, lane {l}");
            }
        }
    }

    /// Every lane gives its scalar run's bits, with a last step shorter than
    /// dt, on every copy of the loop this CPU runs, at three lanes and at the
    /// four of the Monte Carlo runner (one AVX register).
    #[test]
    fn lanes_are_their_scalar_runs() {
        for copy in copies() {
            assert_lanes_are_scalar(
                [1.0, 2.5, 4.0],
                [
                    Vector4::zeros(),
                    Vector4::repeat(0.2),
                    Vector4::new(0.0, 1.0, -3.0, 0.0),
                ],
                copy,
            );
            assert_lanes_are_scalar(
                [1.0, 2.5, 4.0, 6.0],
                [
                    Vector4::zeros(),
                    Vector4::repeat(0.2),
                    Vector4::new(0.0, 1.0, -3.0, 0.0),
                    Vector4::new(0.5, -0.5, -1.0, -2.0),
                ],
                copy,
            );
        }
    }

    /// Full A_m and P, and B different per lane: the products keep
    /// nalgebra's order of summation.
    #[test]
    fn full_matrices_and_lane_b_keep_the_bits() {
        let a_m = Matrix2::new(-2.0, 1.0, 0.5, -3.0);
        let p = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        let bs = [Matrix2x1::new(0.0, 1.0), Matrix2x1::new(0.5, 1.5)];
        let id = |b: Matrix2x1<f64>| {
            SeriesParallel::builder(
                a_m,
                FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.2, 1.0)).unwrap(),
                Lyapunov::new(AdaptationGain::scalar(15.0).unwrap()),
            )
            .p(p)
            .initial_estimate(Vector4::new(b[0], 0.5, -1.0, 0.0))
            .build()
            .unwrap()
        };
        let plant =
            |b: Matrix2x1<f64>| LinearPlant::new(Matrix2::new(-0.1, 1.0, -3.0, -0.4), b).unwrap();
        let u = PerChannel([Sinusoid::new(1.5, 0.7)]);
        let out = BatchSampled::new(bs.map(plant), u, bs.map(id), [noise(11), noise(12)])
            .unwrap()
            .dt(0.02)
            .t_end(9.0)
            .run(&mut |_| {})
            .unwrap();
        for (l, b) in bs.into_iter().enumerate() {
            let scalar = SampledSimulation::new(plant(b), u, id(b))
                .noise(noise(11 + l as u64))
                .dt(0.02)
                .t_end(9.0)
                .run()
                .unwrap();
            let LaneOutcome::Completed { theta_hat, x, .. } = out.lanes[l] else {
                panic!("lane {l}: {:?}", out.lanes[l])
            };
            assert_eq!(&theta_hat, scalar.identifier.estimate(), "lane {l}");
            assert_eq!(x, scalar.final_plant_state, "lane {l}");
        }
    }

    /// A lane whose scalar run faults (θ̂ beyond its bound) or needs more
    /// than one sub-step departs; the others go on unchanged.
    #[test]
    fn lanes_that_leave_the_fast_path_depart() {
        let u = PerChannel([Sinusoid::new(2.0, 1.0)]);
        let ids = [
            id(Vector4::zeros(), 10.0, None),
            id(Vector4::zeros(), 100.0, Some(0.5)),
            id(Vector4::zeros(), 10.0, None),
        ];
        let run = |ids: [Id; 3]| {
            BatchSampled::new([4.0; 3].map(plant), u, ids, [noise(5), noise(6), noise(7)])
                .unwrap()
                .dt(0.01)
                .t_end(20.0)
                .run(&mut |_| {})
                .unwrap()
        };
        // Lane 1 has a different gain: the lanes do not share their structure.
        assert!(matches!(
            BatchSampled::new(
                [4.0; 3].map(plant),
                u,
                ids.clone(),
                [noise(5), noise(6), noise(7)]
            ),
            Err(Error::Unsupported { .. })
        ));
        let bounded = [
            id(Vector4::zeros(), 10.0, None),
            id(Vector4::zeros(), 10.0, Some(0.5)),
            id(Vector4::zeros(), 10.0, None),
        ];
        let out = run(bounded.clone());
        let scalar = SampledSimulation::new(plant(4.0), u, bounded[1].clone())
            .noise(noise(6))
            .dt(0.01)
            .t_end(20.0)
            .run()
            .unwrap();
        assert!(matches!(scalar.fault, Some(Error::EstimateDiverged { .. })));
        // The scalar run stopped at the sample it could not complete.
        let LaneOutcome::Departed { step } = out.lanes[1] else {
            panic!("{:?}", out.lanes[1])
        };
        assert_eq!(step, scalar.statistics.steps);
        assert!(matches!(out.lanes[0], LaneOutcome::Completed { .. }));
        // A dt beyond RK4's stability limit at this gain: the guard would split.
        let stiff = [
            id(Vector4::zeros(), 10.0, None),
            id(Vector4::zeros(), 10.0, None),
            id(Vector4::zeros(), 10.0, None),
        ];
        let out = BatchSampled::new(
            [plant(4.0), plant(400.0), plant(4.0)],
            PerChannel([Sinusoid::new(2000.0, 1.0)]),
            stiff,
            [noise(5), noise(6), noise(7)],
        )
        .unwrap()
        .dt(0.05)
        .t_end(2.0)
        .run(&mut |_| {})
        .unwrap();
        assert!(out
            .lanes
            .iter()
            .any(|l| matches!(l, LaneOutcome::Departed { .. })));
    }
}
