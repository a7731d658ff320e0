//! The bridge from run-time sizes to the core's `Dim`-generic code.
//!
//! Every entry point runs at any size up to 64 × 32, at run-time sizes
//! (nalgebra's `Dyn`): [`online`] (the online identifier of `identify`, its
//! bootstrap, and `simulate --check`'s check of the identifier),
//! [`innovation`] (`identify`'s outlier check), [`joint`], [`sampled`] and
//! [`plant`] (the runs of `simulate`). Each is one generic body
//! (`sized_model`, `joint_with`, `sampled_with`) instantiated once: the
//! parameterisation, the law, the modification and the integrator are
//! enums chosen at run time ([`AnyPar`], [`AnyLaw`], [`AnyModification`],
//! [`AnyIntegrator`], [`AnySolver`]) and dispatched inside the step, where
//! type parameters would multiply the count of bodies. The law code is the
//! core's.
//!
//! There is no table of static sizes: the core's online update writes its
//! stages into buffers it keeps ([`adaptid_core::integrator::StepWork`],
//! `AdaptiveLaw::rates_into`), so a step of the Lyapunov laws on the full
//! forms allocates nothing at run-time sizes, and the command line compiles
//! each body once instead of once
//! per (n, m) pair (docs/architecture.md, "The sizes").

use adaptid_core::confidence::{BlockConfidence, Confidence, Interval, PriorBox};
use adaptid_core::dims::{Shapes, Square};
use adaptid_core::filtered::{FilterState, LeastSquaresState};
use adaptid_core::integrator::{Control, Solution, StepWork};
use adaptid_core::law::Signals;
use adaptid_core::outlier::{InnovationCheck, Outlier};
use adaptid_core::robust::{
    BallProjection, BoxProjection, DeadZone, EModification, FixedSigma, Modification, Modified,
    SwitchingSigma,
};
use adaptid_core::sim::{Event, Fired, Firing, LazyRecord, Record, Simulation};
use adaptid_core::state::{ErrorSum, Tolerance};
use adaptid_core::{filtered, identifier, law, param, plant};
use adaptid_core::{
    AdaptiveLaw, Dop853, Dopri5, Error, Euler, FixedStep, Forgetting, Heun, Integrator, NoState,
    Observer, OdeState, Parameterisation, Rk4, Rodas4, Solver, Statistics, Termination,
};
use nalgebra::{DMatrix, DefaultAllocator, Dim, Dyn, OMatrix, OVector, U1};

use crate::confidence::{
    regression_blocks, ConfidencePlan, GateModel, GateTrack, IntervalTrack, Intervals, Method,
};
use crate::config::{IntegratorKind, Update};
use crate::identifiability::{Gram, Moments, Trail};
use crate::model::{
    BaseLaw, ExcitationModel, GammaModel, IdentifierModel, LawModel, ModificationModel, ParKind,
    WeightModel,
};

/// The parameterisations of a file as one type, chosen at run time, with
/// its own p (`P = Dyn`): one body of every run holds the three, where a
/// type parameter would triple the command line's generated code.
#[derive(Debug, Clone)]
pub enum AnyPar<N: Dim, M: Dim>
where
    DefaultAllocator: Shapes<N, M, Dyn>,
{
    /// Every entry of A unknown, B known.
    FullMatrix(param::FullMatrix<f64, N, M, Dyn>),
    /// Every entry of A and B unknown.
    FullAb(param::FullAB<f64, N, M, Dyn>),
    /// Known directions (masked and affine forms; see [`affine`]).
    Affine(param::Affine<f64, N, M, Dyn>),
}

impl<N: Dim, M: Dim> AnyPar<N, M>
where
    DefaultAllocator: Shapes<N, M, Dyn>,
{
    /// The parameterisation of `model` at sizes n, m.
    fn of(model: &IdentifierModel, (n, m): (N, M)) -> Result<Self, Error> {
        Ok(match &model.par.kind {
            ParKind::FullMatrix(b) => Self::FullMatrix(param::FullMatrix::new(omatrix(b, n, m))?),
            ParKind::FullAb => Self::FullAb(param::FullAB::with_shape(n, m)?),
            ParKind::Affine => Self::Affine(affine(model, (n, m))?),
        })
    }
}

/// Calls `$body` with `$p` bound to the parameterisation inside `$par`.
macro_rules! each_par {
    ($par:expr, $p:ident => $body:expr) => {
        match $par {
            AnyPar::FullMatrix($p) => $body,
            AnyPar::FullAb($p) => $body,
            AnyPar::Affine($p) => $body,
        }
    };
}

impl<N: Dim, M: Dim> Parameterisation<f64, N, M, Dyn> for AnyPar<N, M>
where
    DefaultAllocator: Shapes<N, M, Dyn>,
{
    #[inline]
    fn shape(&self) -> (N, M, Dyn) {
        each_par!(self, p => p.shape())
    }
    #[inline]
    fn known(&self, x: &OVector<f64, N>, u: &OVector<f64, M>) -> OVector<f64, N> {
        each_par!(self, p => p.known(x, u))
    }
    fn regressor(&self, x: &OVector<f64, N>, u: &OVector<f64, M>) -> OMatrix<f64, N, Dyn> {
        each_par!(self, p => p.regressor(x, u))
    }
    fn matrices(&self, theta: &OVector<f64, Dyn>) -> (OMatrix<f64, N, N>, OMatrix<f64, N, M>) {
        each_par!(self, p => p.matrices(theta))
    }
    #[inline]
    fn apply(
        &self,
        x: &OVector<f64, N>,
        u: &OVector<f64, M>,
        theta: &OVector<f64, Dyn>,
    ) -> OVector<f64, N> {
        each_par!(self, p => p.apply(x, u, theta))
    }
    #[inline]
    fn apply_transpose(
        &self,
        x: &OVector<f64, N>,
        u: &OVector<f64, M>,
        v: &OVector<f64, N>,
    ) -> OVector<f64, Dyn> {
        each_par!(self, p => p.apply_transpose(x, u, v))
    }
    #[inline]
    fn model_into(
        &self,
        x: &OVector<f64, N>,
        u: &OVector<f64, M>,
        theta: &OVector<f64, Dyn>,
        out: &mut OVector<f64, N>,
    ) {
        each_par!(self, p => p.model_into(x, u, theta, out));
    }
    #[inline]
    fn apply_transpose_into(
        &self,
        x: &OVector<f64, N>,
        u: &OVector<f64, M>,
        v: &OVector<f64, N>,
        out: &mut OVector<f64, Dyn>,
    ) {
        each_par!(self, p => p.apply_transpose_into(x, u, v, out));
    }
    #[inline]
    fn regressor_norm_squared(&self, x: &OVector<f64, N>, u: &OVector<f64, M>) -> f64 {
        each_par!(self, p => p.regressor_norm_squared(x, u))
    }
    fn gram(
        &self,
        x: &OVector<f64, N>,
        u: &OVector<f64, M>,
        gain: &law::AdaptationGain<f64, Dyn>,
    ) -> adaptid_core::param::Gram<f64, N> {
        each_par!(self, p => p.gram(x, u, gain))
    }
}

/// The integrators as one type, chosen at run time.
#[derive(Debug, Clone, Copy)]
pub struct AnyIntegrator(pub IntegratorKind);

impl Integrator<f64> for AnyIntegrator {
    fn order(&self) -> u32 {
        match self.0 {
            IntegratorKind::Euler => Integrator::<f64>::order(&Euler),
            IntegratorKind::Heun => Integrator::<f64>::order(&Heun),
            IntegratorKind::Rk4 => Integrator::<f64>::order(&Rk4),
        }
    }
    fn stages(&self) -> usize {
        match self.0 {
            IntegratorKind::Euler => Integrator::<f64>::stages(&Euler),
            IntegratorKind::Heun => Integrator::<f64>::stages(&Heun),
            IntegratorKind::Rk4 => Integrator::<f64>::stages(&Rk4),
        }
    }
    fn stability_radius(&self) -> Option<f64> {
        match self.0 {
            IntegratorKind::Euler => Integrator::<f64>::stability_radius(&Euler),
            IntegratorKind::Heun => Integrator::<f64>::stability_radius(&Heun),
            IntegratorKind::Rk4 => Integrator::<f64>::stability_radius(&Rk4),
        }
    }
    #[inline]
    fn step<S, F>(&mut self, f: &mut F, t: f64, y: &S, h: f64) -> S
    where
        S: OdeState<Scalar = f64>,
        F: FnMut(f64, &S) -> S,
    {
        match self.0 {
            IntegratorKind::Euler => Euler.step(f, t, y, h),
            IntegratorKind::Heun => Heun.step(f, t, y, h),
            IntegratorKind::Rk4 => Rk4.step(f, t, y, h),
        }
    }
    #[inline]
    fn step_in_place<S, F>(&mut self, f: &mut F, t: f64, y: &mut S, h: f64, work: &mut StepWork<S>)
    where
        S: OdeState<Scalar = f64>,
        F: FnMut(f64, &S, &mut S),
    {
        match self.0 {
            IntegratorKind::Euler => Euler.step_in_place(f, t, y, h, work),
            IntegratorKind::Heun => Heun.step_in_place(f, t, y, h, work),
            IntegratorKind::Rk4 => Rk4.step_in_place(f, t, y, h, work),
        }
    }
}

/// A robust modification chosen at run time, or none.
#[derive(Debug, Clone)]
pub enum AnyModification<P: Dim>
where
    DefaultAllocator: Square<P>,
{
    /// The base law unchanged.
    None,
    /// σ-modification.
    FixedSigma(FixedSigma<f64>),
    /// Switching σ.
    SwitchingSigma(SwitchingSigma<f64>),
    /// e-modification.
    EModification(EModification<f64>),
    /// Dead zone.
    DeadZone(DeadZone<f64>),
    /// Box projection.
    BoxProjection(BoxProjection<f64, P>),
    /// Ball projection.
    BallProjection(BallProjection<f64, P>),
}

/// Calls `$body` with `$k` bound to the modification inside `$m` (all but `None`).
macro_rules! each_modification {
    ($m:expr, $k:ident => $body:expr, None => $none:expr) => {
        match $m {
            AnyModification::None => $none,
            AnyModification::FixedSigma($k) => $body,
            AnyModification::SwitchingSigma($k) => $body,
            AnyModification::EModification($k) => $body,
            AnyModification::DeadZone($k) => $body,
            AnyModification::BoxProjection($k) => $body,
            AnyModification::BallProjection($k) => $body,
        }
    };
}

impl<P: Dim> Modification<f64, P> for AnyModification<P>
where
    DefaultAllocator: Square<P>,
{
    fn check_len(&self, p: usize) -> Result<(), Error> {
        each_modification!(self, k => k.check_len(p), None => Ok(()))
    }
    fn check_start(&self, theta_hat: &OVector<f64, P>) -> Result<(), Error> {
        each_modification!(self, k => k.check_start(theta_hat), None => Ok(()))
    }
    #[inline]
    fn modify<G: Fn(&OVector<f64, P>) -> OVector<f64, P>>(
        &self,
        rate: OVector<f64, P>,
        theta_hat: &OVector<f64, P>,
        error: f64,
        gain: G,
    ) -> OVector<f64, P> {
        each_modification!(self, k => k.modify(rate, theta_hat, error, gain), None => rate)
    }
    fn clamp(&self, theta_hat: &mut OVector<f64, P>) -> bool {
        each_modification!(self, k => k.clamp(theta_hat), None => false)
    }
    #[inline]
    fn leakage(&self, theta_hat: &OVector<f64, P>, error: f64) -> f64 {
        each_modification!(self, k => k.leakage(theta_hat, error), None => 0.0)
    }
}

/// The internal state of any law: none (the Lyapunov laws), the filters (the
/// normalised gradient), or the filters and the covariance (least squares),
/// boxed so that the state of the laws without a covariance stays small.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyState<N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// No state.
    None,
    /// ξ and η.
    Filter(FilterState<f64, N, M>),
    /// ξ, η and Γ.
    LeastSquares(Box<LeastSquaresState<f64, N, M, P>>),
}

/// The variant of one law's state cannot change along a run: every state is
/// made by that law's `initial_state` or `rates`.
const MIXED_STATES: &str = "the states of one run come from one law";

impl<N: Dim, M: Dim, P: Dim> OdeState for AnyState<N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    type Scalar = f64;
    #[inline]
    fn axpy(&mut self, a: f64, x: &Self) {
        match (self, x) {
            (Self::None, Self::None) => {}
            (Self::Filter(s), Self::Filter(x)) => s.axpy(a, x),
            (Self::LeastSquares(s), Self::LeastSquares(x)) => s.axpy(a, x),
            _ => unreachable!("{MIXED_STATES}"),
        }
    }
    #[inline]
    fn assign(&mut self, x: &Self) {
        match (self, x) {
            (Self::None, Self::None) => {}
            (Self::Filter(s), Self::Filter(x)) => s.assign(x),
            (Self::LeastSquares(s), Self::LeastSquares(x)) => s.assign(x),
            (s, x) => *s = x.clone(),
        }
    }
    #[inline]
    fn assign_sum(&mut self, y: &Self, a: f64, x: &Self) {
        match (self, y, x) {
            (Self::None, Self::None, Self::None) => {}
            (Self::Filter(s), Self::Filter(y), Self::Filter(x)) => s.assign_sum(y, a, x),
            (Self::LeastSquares(s), Self::LeastSquares(y), Self::LeastSquares(x)) => {
                s.assign_sum(y, a, x);
            }
            (s, y, x) => {
                s.assign(y);
                s.axpy(a, x);
            }
        }
    }
    #[inline]
    fn all_finite(&self) -> bool {
        match self {
            Self::None => true,
            Self::Filter(s) => s.all_finite(),
            Self::LeastSquares(s) => s.all_finite(),
        }
    }
    fn accumulate_error(
        &self,
        y0: &Self,
        y1: &Self,
        tol: &Tolerance<f64>,
        sum: &mut ErrorSum<f64>,
    ) {
        match (self, y0, y1) {
            (Self::Filter(e), Self::Filter(a), Self::Filter(b)) => {
                e.accumulate_error(a, b, tol, sum);
            }
            (Self::LeastSquares(e), Self::LeastSquares(a), Self::LeastSquares(b)) => {
                e.accumulate_error(a, b, tol, sum);
            }
            _ => {}
        }
    }
    // The components, for the Jacobian of the implicit `rodas4`: none for the
    // Lyapunov laws, the law's own order otherwise.
    #[inline]
    fn component_count(&self) -> Option<usize> {
        match self {
            Self::None => Some(0),
            Self::Filter(s) => s.component_count(),
            Self::LeastSquares(s) => s.component_count(),
        }
    }
    #[inline]
    fn size_mismatch(&self, like: &Self) -> Option<(usize, usize)> {
        match (self, like) {
            (Self::Filter(s), Self::Filter(l)) => s.size_mismatch(l),
            (Self::LeastSquares(s), Self::LeastSquares(l)) => s.size_mismatch(l),
            (Self::None, Self::None) => None,
            // Another law's state, which the update could not step: a
            // mismatch even where the counts agree.
            _ => Some((
                like.component_count().unwrap_or(0),
                self.component_count().unwrap_or(0),
            )),
        }
    }
    #[inline]
    fn write_components(&self, out: &mut [f64]) {
        match self {
            Self::None => {}
            Self::Filter(s) => s.write_components(out),
            Self::LeastSquares(s) => s.write_components(out),
        }
    }
    #[inline]
    fn read_components(&mut self, src: &[f64]) {
        match self {
            Self::None => {}
            Self::Filter(s) => s.read_components(src),
            Self::LeastSquares(s) => s.read_components(src),
        }
    }
}

/// Every law of the core, each with any modification, as one type chosen at
/// run time: one generated body per size and parameterisation holds them all,
/// where a type parameter would multiply the bodies by 4 laws × 7 choices.
#[derive(Debug, Clone)]
pub enum AnyLaw<P: Dim>
where
    DefaultAllocator: Square<P>,
{
    /// θ̂̇ = ΓΦᵀPε.
    Lyapunov(Modified<law::Lyapunov<f64, P>, AnyModification<P>>),
    /// The normalised law.
    NormalisedLyapunov(Modified<law::NormalisedLyapunov<f64, P>, AnyModification<P>>),
    /// The normalised gradient on the filtered model.
    NormalisedGradient(Modified<filtered::NormalisedGradient<f64, P>, AnyModification<P>>),
    /// Least squares on the filtered model.
    LeastSquares(Modified<filtered::LeastSquares<f64, P>, AnyModification<P>>),
}

/// Calls `$body` with `$l` bound to the `Modified` law inside `$law`.
macro_rules! each_law {
    ($law:expr, $l:ident => $body:expr) => {
        match $law {
            AnyLaw::Lyapunov($l) => $body,
            AnyLaw::NormalisedLyapunov($l) => $body,
            AnyLaw::NormalisedGradient($l) => $body,
            AnyLaw::LeastSquares($l) => $body,
        }
    };
}

impl<P: Dim> AnyLaw<P>
where
    DefaultAllocator: Square<P>,
{
    fn unmodified(&self) -> bool {
        each_law!(self, l => matches!(l.modification(), AnyModification::None))
    }
}

/// `$f` applied to the law and its state, for the state variant of the law;
/// without a modification the base law is called directly (the modified law
/// would compute its error measure for nothing).
macro_rules! with_state {
    ($law:expr, $state:expr, |$l:ident, $s:ident| $body:expr) => {{
        let plain = $law.unmodified();
        match ($law, $state) {
            (AnyLaw::Lyapunov(m), AnyState::None) => {
                let $s = &NoState::default();
                if plain {
                    let $l = m.base();
                    $body
                } else {
                    let $l = m;
                    $body
                }
            }
            (AnyLaw::NormalisedLyapunov(m), AnyState::None) => {
                let $s = &NoState::default();
                if plain {
                    let $l = m.base();
                    $body
                } else {
                    let $l = m;
                    $body
                }
            }
            (AnyLaw::NormalisedGradient(m), AnyState::Filter($s)) => {
                if plain {
                    let $l = m.base();
                    $body
                } else {
                    let $l = m;
                    $body
                }
            }
            (AnyLaw::LeastSquares(m), AnyState::LeastSquares(b)) => {
                let $s = &**b;
                if plain {
                    let $l = m.base();
                    $body
                } else {
                    let $l = m;
                    $body
                }
            }
            _ => unreachable!("{MIXED_STATES}"),
        }
    }};
}

impl<N: Dim, M: Dim, P: Dim> AdaptiveLaw<f64, N, M, P> for AnyLaw<P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    type State = AnyState<N, M, P>;

    fn check_shape(&self, shape: (N, M, P)) -> Result<(), Error> {
        each_law!(self, l => AdaptiveLaw::<f64, N, M, P>::check_shape(l, shape))
    }

    fn check_start(&self, theta_hat: &OVector<f64, P>) -> Result<(), Error> {
        each_law!(self, l => AdaptiveLaw::<f64, N, M, P>::check_start(l, theta_hat))
    }

    fn initial_state(&self, shape: (N, M, P)) -> Self::State {
        match self {
            Self::Lyapunov(_) | Self::NormalisedLyapunov(_) => AnyState::None,
            Self::NormalisedGradient(l) => {
                AnyState::Filter(AdaptiveLaw::<f64, N, M, P>::initial_state(l, shape))
            }
            Self::LeastSquares(l) => AnyState::LeastSquares(Box::new(
                AdaptiveLaw::<f64, N, M, P>::initial_state(l, shape),
            )),
        }
    }

    #[inline]
    fn normalisation(&self, x: &OVector<f64, N>, u: &OVector<f64, M>) -> f64 {
        each_law!(self, l => AdaptiveLaw::<f64, N, M, P>::normalisation(l, x, u))
    }

    // Not inlined: every stage of every solver calls it, and inlining four laws
    // × seven modifications into each stage of euler, heun, rk4 and dopri5
    // multiplied the command line's build time by four for a few ns a call.
    #[inline(never)]
    fn rates<Par: Parameterisation<f64, N, M, P>>(
        &self,
        signals: &Signals<'_, f64, N, M, P, Par>,
        state: &Self::State,
    ) -> (OVector<f64, P>, Self::State) {
        match (self, state) {
            (Self::Lyapunov(m), AnyState::None) => {
                let (rate, _) = if self.unmodified() {
                    m.base().rates(signals, &NoState::default())
                } else {
                    m.rates(signals, &NoState::default())
                };
                (rate, AnyState::None)
            }
            (Self::NormalisedLyapunov(m), AnyState::None) => {
                let (rate, _) = if self.unmodified() {
                    m.base().rates(signals, &NoState::default())
                } else {
                    m.rates(signals, &NoState::default())
                };
                (rate, AnyState::None)
            }
            (Self::NormalisedGradient(m), AnyState::Filter(s)) => {
                let (rate, ds) = if self.unmodified() {
                    m.base().rates(signals, s)
                } else {
                    m.rates(signals, s)
                };
                (rate, AnyState::Filter(ds))
            }
            (Self::LeastSquares(m), AnyState::LeastSquares(s)) => {
                let (rate, ds) = if self.unmodified() {
                    m.base().rates(signals, s)
                } else {
                    m.rates(signals, s)
                };
                (rate, AnyState::LeastSquares(Box::new(ds)))
            }
            _ => unreachable!("{MIXED_STATES}"),
        }
    }

    // In place for the Lyapunov laws and least squares, with or without a
    // modification (without one the base law is called directly: the
    // unmodified Lyapunov laws then allocate nothing at run-time sizes);
    // through `rates` for the normalised gradient.
    #[inline(never)]
    fn rates_into<Par: Parameterisation<f64, N, M, P>>(
        &self,
        signals: &Signals<'_, f64, N, M, P, Par>,
        state: &Self::State,
        theta_dot: &mut OVector<f64, P>,
        state_dot: &mut Self::State,
        p_eps: &mut OVector<f64, N>,
    ) {
        let none = &mut NoState::default();
        match (self, state) {
            (Self::Lyapunov(m), AnyState::None) if self.unmodified() => {
                m.base()
                    .rates_into(signals, &NoState::default(), theta_dot, none, p_eps);
            }
            (Self::NormalisedLyapunov(m), AnyState::None) if self.unmodified() => {
                m.base()
                    .rates_into(signals, &NoState::default(), theta_dot, none, p_eps);
            }
            (Self::Lyapunov(m), AnyState::None) => {
                m.rates_into(signals, &NoState::default(), theta_dot, none, p_eps);
            }
            (Self::NormalisedLyapunov(m), AnyState::None) => {
                m.rates_into(signals, &NoState::default(), theta_dot, none, p_eps);
            }
            (Self::LeastSquares(m), AnyState::LeastSquares(s)) => {
                if let AnyState::LeastSquares(out) = state_dot {
                    if self.unmodified() {
                        m.base().rates_into(signals, s, theta_dot, out, p_eps);
                    } else {
                        m.rates_into(signals, s, theta_dot, out, p_eps);
                    }
                } else {
                    let (rate, ds) = self.rates(signals, state);
                    *theta_dot = rate;
                    *state_dot = ds;
                }
            }
            _ => {
                let (rate, ds) = self.rates(signals, state);
                *theta_dot = rate;
                *state_dot = ds;
            }
        }
    }

    const HAS_AFTER_STEP: bool = true;

    #[inline(never)]
    fn after_step(
        &self,
        theta_hat: &mut OVector<f64, P>,
        state: &mut Self::State,
        time: f64,
    ) -> Result<bool, Error> {
        match (self, state) {
            (Self::Lyapunov(m), AnyState::None) => {
                AdaptiveLaw::<f64, N, M, P>::after_step(m, theta_hat, &mut NoState::default(), time)
            }
            (Self::NormalisedLyapunov(m), AnyState::None) => {
                AdaptiveLaw::<f64, N, M, P>::after_step(m, theta_hat, &mut NoState::default(), time)
            }
            (Self::NormalisedGradient(m), AnyState::Filter(s)) => m.after_step(theta_hat, s, time),
            (Self::LeastSquares(m), AnyState::LeastSquares(s)) => m.after_step(theta_hat, s, time),
            _ => unreachable!("{MIXED_STATES}"),
        }
    }

    #[inline(never)]
    fn stiffness<Par: Parameterisation<f64, N, M, P>>(
        &self,
        signals: &Signals<'_, f64, N, M, P, Par>,
        p_norm: f64,
        state: &Self::State,
    ) -> f64 {
        with_state!(self, state, |l, s| l.stiffness(signals, p_norm, s))
    }

    fn lyapunov(
        &self,
        p: &OMatrix<f64, N, N>,
        eps: &OVector<f64, N>,
        theta_tilde: &OVector<f64, P>,
        state: &Self::State,
    ) -> Option<f64> {
        with_state!(self, state, |l, s| AdaptiveLaw::<f64, N, M, P>::lyapunov(
            l,
            p,
            eps,
            theta_tilde,
            s
        ))
    }
}

/// Γ of the model's form, of size P (the model checked its sizes).
fn gain<P: Dim>(gamma: &GammaModel, pd: P) -> Result<law::AdaptationGain<f64, P>, Error>
where
    DefaultAllocator: Square<P>,
{
    match gamma {
        GammaModel::Scalar(g) => law::AdaptationGain::scalar(*g),
        GammaModel::Diagonal(d) => law::AdaptationGain::diagonal(ovector(d, pd)),
        GammaModel::Full(g) => law::AdaptationGain::full(omatrix(g, pd, pd)),
    }
}

fn modification<P: Dim>(
    model: Option<&ModificationModel>,
    pd: P,
) -> Result<AnyModification<P>, Error>
where
    DefaultAllocator: Square<P>,
{
    Ok(match model {
        None => AnyModification::None,
        Some(ModificationModel::FixedSigma(s)) => AnyModification::FixedSigma(FixedSigma::new(*s)?),
        Some(ModificationModel::SwitchingSigma(s, m0, q0)) => {
            AnyModification::SwitchingSigma(SwitchingSigma::new(*s, *m0, *q0)?)
        }
        Some(ModificationModel::EModification(nu)) => {
            AnyModification::EModification(EModification::new(*nu)?)
        }
        Some(ModificationModel::DeadZone(g0)) => AnyModification::DeadZone(DeadZone::new(*g0)?),
        Some(ModificationModel::BoxProjection(lo, hi)) => {
            AnyModification::BoxProjection(BoxProjection::new(ovector(lo, pd), ovector(hi, pd))?)
        }
        Some(ModificationModel::BallProjection(c, r)) => {
            AnyModification::BallProjection(BallProjection::new(ovector(c, pd), *r)?)
        }
    })
}

fn make_law<P: Dim>(model: &LawModel, pd: P) -> Result<AnyLaw<P>, Error>
where
    DefaultAllocator: Square<P>,
{
    let k = modification::<P>(model.modification.as_ref(), pd)?;
    Ok(match &model.base {
        BaseLaw::Lyapunov { gamma } => {
            AnyLaw::Lyapunov(Modified::new(law::Lyapunov::new(gain(gamma, pd)?), k))
        }
        BaseLaw::NormalisedLyapunov { gamma, alpha } => AnyLaw::NormalisedLyapunov(Modified::new(
            law::NormalisedLyapunov::new(gain(gamma, pd)?, *alpha)?,
            k,
        )),
        BaseLaw::NormalisedGradient {
            gamma,
            lambda,
            alpha,
        } => AnyLaw::NormalisedGradient(Modified::new(
            filtered::NormalisedGradient::new(gain(gamma, pd)?, *lambda, *alpha)?,
            k,
        )),
        BaseLaw::LeastSquares {
            gamma0,
            lambda,
            alpha,
            forgetting,
            resetting,
        } => {
            let mut ls = filtered::LeastSquares::new(omatrix(gamma0, pd, pd), *lambda, *alpha)?;
            if let Some((beta, bound)) = forgetting {
                ls = ls.with_forgetting(Forgetting::new(*beta, *bound)?);
            }
            if let Some(rho0) = resetting {
                ls = ls.with_resetting(*rho0)?;
            }
            AnyLaw::LeastSquares(Modified::new(ls, k))
        }
    })
}

/// The sums behind the intervals of `law` with blocks of `length`: the
/// jackknife's for least squares, with the sensitivities for the normalised
/// gradient; `None` for the other laws.
fn law_blocks<N: Dim, M: Dim, P: Dim, Par>(
    par: Par,
    law: &BaseLaw,
    length: f64,
) -> Result<Option<BlockConfidence<Par, N, M, P>>, Error>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let pd = par.shape().2;
    Ok(match law {
        BaseLaw::LeastSquares { lambda, alpha, .. } => {
            Some(BlockConfidence::new(par, *lambda, *alpha, length)?)
        }
        BaseLaw::NormalisedGradient {
            gamma,
            lambda,
            alpha,
        } => Some(
            BlockConfidence::new(par, *lambda, *alpha, length)?
                // The law's own Γ.
                .with_gradient_gain(gain::<P>(gamma, pd)?.to_matrix_of(pd))?,
        ),
        _ => None,
    })
}

/// The intervals at `level` of the estimate θ̂ with the law's state `law`
/// from `blocks`: on Γ(t) for least squares, on the sensitivities for the
/// normalised gradient; `None` for a law without them.
fn law_intervals<N: Dim, M: Dim, P: Dim, Par>(
    blocks: &BlockConfidence<Par, N, M, P>,
    theta: &OVector<f64, P>,
    law: &AnyState<N, M, P>,
    level: f64,
    p: usize,
) -> Option<Result<Intervals, Error>>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let c = match law {
        AnyState::LeastSquares(ls) => blocks.least_squares(theta, &ls.gamma, level),
        AnyState::Filter(_) => blocks.gradient(theta, level),
        AnyState::None => return None,
    };
    Some(c.and_then(|c| intervals_of(&c, p)))
}

/// An `r × c` matrix of any dimensions from a dynamic one.
fn omatrix<R: Dim, C: Dim>(m: &DMatrix<f64>, r: R, c: C) -> OMatrix<f64, R, C>
where
    DefaultAllocator: nalgebra::allocator::Allocator<R, C>,
{
    OMatrix::from_fn_generic(r, c, |i, j| m[(i, j)])
}

/// `v` ← `from` in place, as [`ovector`] builds it (entries past `from`'s
/// end zero).
fn fill<D: Dim>(v: &mut OVector<f64, D>, from: &[f64])
where
    DefaultAllocator: nalgebra::allocator::Allocator<D>,
{
    for (i, a) in v.as_mut_slice().iter_mut().enumerate() {
        *a = from.get(i).copied().unwrap_or(0.0);
    }
}

/// A vector of `n` entries (of any dimension) from a slice, zeros past its end.
fn ovector<D: Dim>(v: &[f64], n: D) -> OVector<f64, D>
where
    DefaultAllocator: nalgebra::allocator::Allocator<D>,
{
    let mut out = OVector::zeros_generic(n, U1);
    fill(&mut out, v);
    out
}

fn dmatrix<R: Dim, C: Dim>(m: &OMatrix<f64, R, C>) -> DMatrix<f64>
where
    DefaultAllocator: nalgebra::allocator::Allocator<R, C>,
{
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// The core's `Affine` with the p directions of `model`, at sizes n, m and
/// exactly p parameters (`P = Dyn(p)`, whatever n and m are).
pub fn affine<N: Dim, M: Dim>(
    model: &IdentifierModel,
    (n, m): (N, M),
) -> Result<param::Affine<f64, N, M, Dyn>, Error>
where
    DefaultAllocator: Shapes<N, M, Dyn>,
{
    let dirs = &model.par.directions;
    let a: Vec<_> = dirs.iter().map(|d| omatrix(&d.0, n, n)).collect();
    let b: Vec<_> = dirs.iter().map(|d| omatrix(&d.1, n, m)).collect();
    param::Affine::from_directions(
        omatrix(&model.par.a0, n, n),
        omatrix(&model.par.b0, n, m),
        &a,
        &b,
    )
}

/// The state of [`OnlineIdentifier`]: x̂, θ̂ and any law's state.
type OnlineState<N, M, P> = identifier::IdentifierState<f64, N, P, AnyState<N, M, P>>;

/// The identifier the command line runs: any parameterisation, any law.
type OnlineIdentifier<Par, N, M, P> = identifier::SeriesParallel<f64, Par, AnyLaw<P>, N, M, P>;

fn identifier<N: Dim, M: Dim, P: Dim, Par>(
    model: &IdentifierModel,
    par: Par,
) -> Result<OnlineIdentifier<Par, N, M, P>, Error>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let (n, _, pd) = par.shape();
    let law = make_law(&model.law, pd)?;
    let builder = identifier::SeriesParallel::builder(omatrix(&model.a_m, n, n), par, law);
    let builder = match &model.weight {
        WeightModel::Q(q) => builder.q(omatrix(q, n, n)),
        WeightModel::P(p) => builder.p(omatrix(p, n, n)),
    };
    builder
        .initial_estimate(ovector(&model.theta0, pd))
        .initial_state(ovector(&model.x_hat0, n))
        .build()
}

/// An identifier advanced sample by sample, with sizes hidden behind slices.
pub trait Online {
    /// Advances over one interval of length `dt` from the sample `start` to `end`
    /// (each `(x, u)`); with [`Update::Held`] only `start` is used.
    ///
    /// # Errors
    /// The core's errors: a non-finite sample, a bad `dt`, a diverged state.
    fn advance(
        &mut self,
        start: (&[f64], &[f64]),
        end: (&[f64], &[f64]),
        dt: f64,
        update: Update,
    ) -> Result<(), Error>;
    /// The interval from `start` to `end` in `pieces` equal steps of `dt`
    /// (x and u interpolated to each step's ends, or held at `start`), all or
    /// nothing: if one step fails the state before the first is restored.
    ///
    /// # Errors
    /// As for [`advance`](Self::advance).
    fn advance_in(
        &mut self,
        start: (&[f64], &[f64]),
        end: (&[f64], &[f64]),
        dt: f64,
        update: Update,
        pieces: usize,
    ) -> Result<(), Error>;
    /// Sets x̂ to the measured `x`, keeping θ̂ and the law state (a restart
    /// after a gap).
    ///
    /// # Errors
    /// The core's [`Error::NonFinite`] for a non-finite `x`.
    fn reset_observer(&mut self, x: &[f64]) -> Result<(), Error>;
    /// The longest step the integrator takes stably from the current state
    /// at the measured (x, u) (the core's `stable_step`: A_m and the law's
    /// stiffness there); `None` for rates of zero or a wrong length.
    fn stable_step(&mut self, x: &[f64], u: &[f64]) -> Option<f64>;
    /// θ̂, its p entries.
    fn theta(&self) -> Vec<f64>;
    /// x̂.
    fn x_hat(&self) -> &[f64];
    /// Â and B̂.
    fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>);
    /// Φₐ = Φ(eₐ) for each unit vector eₐ of z = (x, u) (n + m of them,
    /// each n × p over the p parameters of the model): the regressor is
    /// linear in z, and G follows from z's moments ([`Moments`]).
    fn regressor_basis(&self) -> Vec<DMatrix<f64>>;
    /// Keeps the identifier's state, for [`restore`](Self::restore).
    fn save(&mut self);
    /// Goes back to the state kept by the last [`save`](Self::save).
    ///
    /// # Errors
    /// None in practice: the saved state passed the core's checks once.
    fn restore(&mut self) -> Result<(), Error>;
    /// Adds the measured sample at time `t` to the regression behind the
    /// intervals (nothing when the run has none); samples in time order.
    ///
    /// # Errors
    /// The core's, for a non-finite sample or a time not after the last one.
    fn push_sample(&mut self, t: f64, x: &[f64], u: &[f64]) -> Result<(), Error>;
    /// The blocks of time the intervals would use now (0 without them).
    fn blocks(&self) -> usize;
    /// The intervals of θ̂ at `level` (p entries each); `None` when the run
    /// has none.
    fn intervals(&self, level: f64) -> Option<Result<Intervals, Error>>;
    /// The prior-box bound on θᵢ now (theory §8.3b); `None` without a gate.
    fn gate_bound(&self, i: usize) -> Option<Result<Interval, Error>>;
}

/// What runs beside an online identifier: the jackknife's blocks (their
/// length) for the intervals, and the prior box (its relative half-width)
/// for the gate.
#[derive(Debug, Clone, Copy, Default)]
pub struct Beside {
    /// The block length of the intervals.
    pub blocks: Option<f64>,
    /// The prior box of the gate.
    pub prior: Option<f64>,
}

/// Φ(eₐ) for each unit vector eₐ of z = (x, u) (see
/// [`Online::regressor_basis`]).
fn regressor_basis<N: Dim, M: Dim, P: Dim, Par>(par: &Par) -> Vec<DMatrix<f64>>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    let (nd, md, _) = par.shape();
    let n = nd.value();
    (0..n + md.value())
        .map(|a| {
            let x = OVector::<f64, N>::from_fn_generic(nd, U1, |i, _| f64::from(u8::from(i == a)));
            let u =
                OVector::<f64, M>::from_fn_generic(md, U1, |i, _| f64::from(u8::from(n + i == a)));
            dmatrix(&par.regressor(&x, &u))
        })
        .collect()
}

/// The core's [`InnovationCheck`] at run-time sizes, fed from slices
/// through a buffer it keeps (no allocation per sample).
#[derive(Debug, Clone)]
pub struct Innovation {
    check: InnovationCheck<f64, Dyn>,
    eps: OVector<f64, Dyn>,
}

impl Innovation {
    /// Tests ε = x − x̂ (n entries each) against the window, each
    /// component's scale at least its floor ([`set_floor`](Self::set_floor)),
    /// then adds it to the window; every component that is out goes to
    /// `flagged`, in order.
    #[inline]
    pub fn push_each(&mut self, x: &[f64], x_hat: &[f64], flagged: impl FnMut(Outlier)) {
        debug_assert!(x.len() == self.eps.len() && x_hat.len() == self.eps.len());
        for (e, (a, b)) in self.eps.iter_mut().zip(x.iter().zip(x_hat)) {
            *e = a - b;
        }
        self.check.push_each(&self.eps, flagged);
    }

    /// The floor under state i's scale from now on (none at the start).
    pub fn set_floor(&mut self, i: usize, floor: f64) {
        self.check.set_floor(i, floor);
    }
}

/// An innovation check of threshold `k` for `n` states.
///
/// # Errors
/// The core's, for a bad `k`.
pub fn innovation(n: usize, k: f64) -> Result<Innovation, Error> {
    Ok(Innovation {
        check: InnovationCheck::<f64, Dyn>::with_states(k, Dyn(n))?,
        eps: OVector::zeros_generic(Dyn(n), U1),
    })
}

/// One identifier of sizes N, M, P behind the
/// object-safe [`Online`].
struct SizedModel<N: Dim, M: Dim, P: Dim, Par>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    identifier: OnlineIdentifier<Par, N, M, P>,
    integrator: AnyIntegrator,
    p: usize,
    n: N,
    m: M,
    saved: Option<OnlineState<N, M, P>>,
    /// The jackknife's sums over the measured samples, when intervals are on.
    blocks: Option<BlockConfidence<Par, N, M, P>>,
    /// The gate's prior box, when there is a gate.
    prior_box: Option<PriorBox<P>>,
    /// (x, u) at the start and the end of a sample, kept from one sample to
    /// the next (no allocation per sample).
    ends: [(OVector<f64, N>, OVector<f64, M>); 2],
}

impl<N: Dim, M: Dim, P: Dim, Par> Online for SizedModel<N, M, P, Par>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn advance(
        &mut self,
        start: (&[f64], &[f64]),
        end: (&[f64], &[f64]),
        dt: f64,
        update: Update,
    ) -> Result<(), Error> {
        // A held sample is the interpolation from the sample to itself: x₀ + 0·s
        // is x₀ exactly, so this is `update`'s zero-order hold bit for bit, with
        // one generated step instead of two.
        let end = match update {
            Update::Held => start,
            Update::Interpolated => end,
            Update::HeldInputs => (end.0, start.1),
        };
        let [(x0, u0), (x1, u1)] = &mut self.ends;
        fill(x0, start.0);
        fill(u0, start.1);
        fill(x1, end.0);
        fill(u1, end.1);
        self.identifier
            .update_interpolated(&mut self.integrator, (x0, u0), (x1, u1), dt)?;
        Ok(())
    }
    fn stable_step(&mut self, x: &[f64], u: &[f64]) -> Option<f64> {
        if x.len() != self.n.value() || u.len() != self.m.value() {
            return None;
        }
        let [(x1, u1), _] = &mut self.ends;
        fill(x1, x);
        fill(u1, u);
        self.identifier.stable_step(&self.integrator, x1, u1)
    }
    fn advance_in(
        &mut self,
        start: (&[f64], &[f64]),
        end: (&[f64], &[f64]),
        dt: f64,
        update: Update,
        pieces: usize,
    ) -> Result<(), Error> {
        if pieces == 1 {
            return self.advance(start, end, dt, update);
        }
        let saved = self.identifier.state().clone();
        // Held inputs stay at the interval's start across its sub-steps.
        let end = match update {
            Update::HeldInputs => (end.0, start.1),
            _ => end,
        };
        let at = |v0: &[f64], v1: &[f64], s: f64| -> Vec<f64> {
            v0.iter().zip(v1).map(|(a, b)| a + (b - a) * s).collect()
        };
        let result = (0..pieces).try_for_each(|j| {
            let (s0, s1) = (j as f64 / pieces as f64, (j + 1) as f64 / pieces as f64);
            let (x0, u0) = (at(start.0, end.0, s0), at(start.1, end.1, s0));
            let (x1, u1) = (at(start.0, end.0, s1), at(start.1, end.1, s1));
            self.advance((&x0, &u0), (&x1, &u1), dt, update)
        });
        if result.is_err() {
            self.identifier.set_state(saved)?;
        }
        result
    }
    fn reset_observer(&mut self, x: &[f64]) -> Result<(), Error> {
        let mut state = self.identifier.state().clone();
        state.x_hat = ovector(x, self.n);
        self.identifier.set_state(state)
    }
    fn theta(&self) -> Vec<f64> {
        self.identifier.estimate().iter().copied().collect()
    }
    fn x_hat(&self) -> &[f64] {
        self.identifier.state().x_hat.as_slice()
    }
    fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (a, b) = self.identifier.matrices();
        (dmatrix(&a), dmatrix(&b))
    }
    fn regressor_basis(&self) -> Vec<DMatrix<f64>> {
        regressor_basis(self.identifier.parameterisation())
    }
    fn save(&mut self) {
        // In place after the first: a least-squares state keeps its boxed Γ
        // instead of allocating one per sample.
        let state = self.identifier.state();
        match &mut self.saved {
            Some(saved) => saved.assign(state),
            None => self.saved = Some(state.clone()),
        }
    }
    fn restore(&mut self) -> Result<(), Error> {
        match &self.saved {
            Some(state) => self.identifier.set_state(state.clone()),
            None => Ok(()),
        }
    }
    fn push_sample(&mut self, t: f64, x: &[f64], u: &[f64]) -> Result<(), Error> {
        match &mut self.blocks {
            Some(b) => b.push(t, &ovector(x, self.n), &ovector(u, self.m)),
            None => Ok(()),
        }
    }
    fn blocks(&self) -> usize {
        self.blocks.as_ref().map_or(0, BlockConfidence::block_count)
    }
    fn gate_bound(&self, i: usize) -> Option<Result<Interval, Error>> {
        let prior = self.prior_box.as_ref()?;
        let state = self.identifier.state();
        let AnyState::LeastSquares(ls) = &state.law else {
            return None;
        };
        Some(prior.interval(&state.theta_hat, &ls.gamma, i))
    }
    fn intervals(&self, level: f64) -> Option<Result<Intervals, Error>> {
        let blocks = self.blocks.as_ref()?;
        let state = self.identifier.state();
        law_intervals(blocks, &state.theta_hat, &state.law, level, self.p)
    }
}

/// The `p` intervals of `c`, with their standard errors and covariance.
fn intervals_of<P: Dim>(c: &Confidence<P>, p: usize) -> Result<Intervals, Error>
where
    DefaultAllocator: Square<P>,
{
    let (mut lower, mut upper) = (Vec::with_capacity(p), Vec::with_capacity(p));
    for i in 0..p {
        let interval = c.interval(i)?;
        lower.push(interval.lower());
        upper.push(interval.upper());
    }
    let sigma = c.covariance();
    Ok(Intervals {
        degrees_of_freedom: c.degrees_of_freedom(),
        standard_errors: c.standard_errors().iter().copied().collect(),
        lower,
        upper,
        covariance: (0..p)
            .map(|i| (0..p).map(|j| sigma[(i, j)]).collect())
            .collect(),
    })
}

/// What `simulate` runs beside its identifier: the intervals of its plan and
/// its gate, if any.
#[derive(Debug, Clone, Copy)]
pub struct Watch<'a> {
    /// The intervals asked for, or why there are none.
    pub plan: &'a ConfidencePlan,
    /// The gate, checked.
    pub gate: Option<&'a GateModel>,
}

/// What was watched along a `simulate` run.
#[derive(Debug, Clone)]
pub struct Watched {
    /// The intervals at each recorded row.
    pub intervals: IntervalTrack,
    /// The gate.
    pub gate: Option<GateTrack>,
    /// The regression's blocks at the end.
    pub blocks: usize,
    /// The intervals at the end, from the law's Γ(t) (with intervals on).
    pub last: Option<Result<Intervals, Error>>,
}

/// The intervals and the gate beside a simulated identifier, fed the state
/// of every step (joint) or every measured sample (sampled). The run's
/// records carry θ̂ but not the law's Γ(t); along the run Γ(t) is taken as
/// (Γ₀⁻¹ + R)⁻¹ with R the information the regression sums (theory §8.1,
/// exact for least squares without forgetting or resetting, here to the
/// trapezoidal rule over a step), and at the end the law's own Γ(t).
struct Watcher<Par, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    blocks: Option<BlockConfidence<Par, N, M, P>>,
    gamma0_inverse: OMatrix<f64, P, P>,
    prior_box: Option<PriorBox<P>>,
    p: usize,
    intervals: IntervalTrack,
    gate: Option<GateTrack>,
}

impl<N: Dim, M: Dim, P: Dim, Par> Watcher<Par, N, M, P>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn new(model: &IdentifierModel, par: Par, watch: Watch<'_>) -> Result<Self, Error> {
        let p = model.par.p();
        let mut prior_box = None;
        let pd = par.shape().2;
        let mut gamma0_inverse = OMatrix::<f64, P, P>::identity_generic(pd, pd);
        let length = regression_blocks(watch.plan, watch.gate.is_some(), &model.law);
        let blocks = match length {
            Some(length) => law_blocks(par, &model.law.base, length)?,
            None => None,
        };
        if let BaseLaw::LeastSquares { gamma0, .. } = &model.law.base {
            let gamma0 = omatrix(gamma0, pd, pd);
            if blocks.is_some() {
                gamma0_inverse = gamma0
                    .clone()
                    .cholesky()
                    .ok_or(Error::NotPositiveDefinite {
                        name: "Γ₀",
                        min_eigenvalue: f64::NAN,
                    })?
                    .inverse();
            }
            if let Some(g) = watch.gate {
                prior_box = Some(PriorBox::relative(
                    gamma0,
                    &ovector(&model.theta0, pd),
                    g.prior,
                )?);
            }
        }
        Ok(Self {
            blocks,
            gamma0_inverse,
            prior_box,
            p,
            intervals: IntervalTrack::new(watch.plan.clone()),
            gate: watch
                .gate
                .map(|g| GateTrack::new(g.clone(), model.theta0[g.index])),
        })
    }

    /// Γ(t) = (Γ₀⁻¹ + R)⁻¹ from the samples in `blocks` so far.
    fn gamma(
        blocks: &BlockConfidence<Par, N, M, P>,
        gamma0_inverse: &OMatrix<f64, P, P>,
    ) -> Option<OMatrix<f64, P, P>> {
        Some(
            (gamma0_inverse + blocks.information())
                .cholesky()?
                .inverse(),
        )
    }

    /// The state (x, u) at time t, with the estimate θ̂ the identifier has there.
    fn push(&mut self, t: f64, x: &OVector<f64, N>, u: &OVector<f64, M>, theta: &OVector<f64, P>) {
        let Some(blocks) = &mut self.blocks else {
            return;
        };
        if let Err(e) = blocks.push(t, x, u) {
            let why = format!("the state at t = {t} did not enter their regression: {e}");
            self.intervals.off(why.clone());
            if let Some(g) = &mut self.gate {
                g.void(format!("the state at t = {t} ({e})"));
            }
            return;
        }
        let (Some(g), Some(prior)) = (&mut self.gate, &self.prior_box) else {
            return;
        };
        let Some(index) = g.taking() else {
            return;
        };
        let Some(gamma) = Self::gamma(blocks, &self.gamma0_inverse) else {
            return;
        };
        if g.statistical() {
            // The interval the gate waits for, as of this sample (least
            // squares': the gate is refused with another method's).
            let p = self.p;
            self.intervals.refresh(blocks.block_count(), |level| {
                Some(
                    blocks
                        .least_squares(theta, &gamma, level)
                        .and_then(|c| intervals_of(&c, p)),
                )
            });
            g.interval(self.intervals.half_width(index));
        }
        if let Err(e) = prior
            .interval(theta, &gamma, index)
            .and_then(|bound| g.push(t, &bound))
        {
            g.void(format!("the state at t = {t} ({e})"));
        }
    }

    /// A recorded row with estimate θ̂.
    fn record(&mut self, theta: &OVector<f64, P>) {
        let Some(blocks) = &self.blocks else {
            return;
        };
        let count = blocks.block_count();
        let p = self.p;
        let gamma0_inverse = &self.gamma0_inverse;
        let gradient = matches!(
            self.intervals.plan(),
            ConfidencePlan::On(c) if c.method == Method::Gradient
        );
        self.intervals.record(count, |level| {
            if gradient {
                // The sensitivities need no Γ(t): the records' θ̂ is enough.
                return Some(
                    blocks
                        .gradient(theta, level)
                        .and_then(|c| intervals_of(&c, p)),
                );
            }
            let gamma = Self::gamma(blocks, gamma0_inverse)?;
            Some(
                blocks
                    .least_squares(theta, &gamma, level)
                    .and_then(|c| intervals_of(&c, p)),
            )
        });
        if let Some(g) = &mut self.gate {
            g.record();
        }
    }

    /// The end of the run: θ̂ and the law's state there.
    fn finish(self, theta: &OVector<f64, P>, law: &AnyState<N, M, P>) -> Watched {
        let last = match (&self.blocks, self.intervals.plan()) {
            (Some(blocks), ConfidencePlan::On(c)) => {
                law_intervals(blocks, theta, law, c.level, self.p)
            }
            _ => None,
        };
        Watched {
            blocks: self.blocks.as_ref().map_or(0, BlockConfidence::block_count),
            intervals: self.intervals,
            gate: self.gate,
            last,
        }
    }
}

/// In a joint run the watcher takes the exact state of every step, and
/// records a row at every record.
impl<N: Dim, M: Dim, P: Dim, Par> Observer<f64, N, M, P> for Watcher<Par, N, M, P>
where
    Par: Parameterisation<f64, N, M, P>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn observe(&mut self, record: &Record<f64, N, M, P>) {
        self.record(&record.theta_hat);
    }

    fn notify(&mut self, event: Event, record: &mut LazyRecord<'_, f64, N, M, P>) {
        match event {
            Event::Step { .. } => {
                let r = record.get();
                self.push(r.t, &r.x, &r.u, &r.theta_hat);
            }
            Event::Record => self.observe(record.get()),
            _ => {}
        }
    }

    fn wants_steps(&self) -> bool {
        self.blocks.is_some()
    }
}

/// The identifier of `model` on `par` behind [`Online`], with what runs
/// `beside` it when the law is least squares.
fn sized_model<N: Dim, M: Dim, P: Dim, Par>(
    model: &IdentifierModel,
    par: Par,
    beside: Beside,
) -> Result<Box<dyn Online>, Error>
where
    Par: Parameterisation<f64, N, M, P> + Clone + 'static,
    DefaultAllocator: Shapes<N, M, P>,
{
    let (mut blocks, mut prior_box) = (None, None);
    let (n, m, pd) = par.shape();
    // Built first: it checks Γ₀, with the error its key is found by.
    let identifier = identifier(model, par.clone())?;
    if let Some(length) = beside.blocks {
        blocks = law_blocks(par, &model.law.base, length)?;
    }
    if let BaseLaw::LeastSquares { gamma0, .. } = &model.law.base {
        if let Some(r) = beside.prior {
            prior_box = Some(PriorBox::relative(
                omatrix(gamma0, pd, pd),
                &ovector(&model.theta0, pd),
                r,
            )?);
        }
    }
    Ok(Box::new(SizedModel::<N, M, P, Par> {
        identifier,
        integrator: AnyIntegrator(model.integrator),
        p: model.par.p(),
        n,
        m,
        saved: None,
        blocks,
        prior_box,
        ends: [
            (OVector::zeros_generic(n, U1), OVector::zeros_generic(m, U1)),
            (OVector::zeros_generic(n, U1), OVector::zeros_generic(m, U1)),
        ],
    }))
}

/// Builds the online identifier of `model` for n states and m inputs, with
/// what runs `beside` it, at run-time sizes (nalgebra's `Dyn`): the
/// parameter count is exactly the model's.
///
/// # Errors
/// The core's, from the model's matrices.
pub fn online(
    n: usize,
    m: usize,
    model: &IdentifierModel,
    beside: Beside,
) -> Result<Box<dyn Online>, Error> {
    let par = AnyPar::of(model, (Dyn(n), Dyn(m)))?;
    sized_model(model, par, beside)
}

/// One recorded instant: time, θ̂ (p entries) and ε.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Time.
    pub t: f64,
    /// θ̂.
    pub theta: Vec<f64>,
    /// ε = x − x̂.
    pub eps: Vec<f64>,
}

/// What a joint simulation returns.
#[derive(Debug, Clone)]
pub struct JointRun {
    /// The recorded rows.
    pub rows: Vec<Row>,
    /// Steps taken.
    pub statistics: Statistics,
    /// Why it stopped.
    pub termination: Termination,
    /// Â, B̂ at the end.
    pub matrices: (DMatrix<f64>, DMatrix<f64>),
    /// ε at the end.
    pub eps_final: Vec<f64>,
    /// θ̂ at the end.
    pub theta_final: Vec<f64>,
    /// The regressor Gram matrix Σ ΦᵀΦ·Δt over every step (p × p).
    pub gram: Gram,
    /// θ̂ along the run for the drift test, whatever rows are recorded.
    pub trail: Trail,
    /// The intervals and the gate along the run.
    pub watched: Watched,
}

/// The settings of a joint simulation that do not depend on the sizes.
pub struct JointSettings<'a> {
    /// The identifier.
    pub model: &'a IdentifierModel,
    /// The plant's A and B.
    pub plant: (&'a DMatrix<f64>, &'a DMatrix<f64>),
    /// x(0).
    pub x0: &'a [f64],
    /// u(t).
    pub excitation: &'a ExcitationModel,
    /// The step.
    pub dt: f64,
    /// The horizon.
    pub t_end: f64,
    /// The recording interval.
    pub record_every: f64,
    /// The solver.
    pub solver: SolverModel,
    /// The intervals and the gate.
    pub watch: Watch<'a>,
    /// Called with the time of each record.
    pub progress: &'a dyn Fn(f64),
}

/// The solver of a joint run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolverModel {
    /// A fixed-step integrator at dt.
    Fixed(IntegratorKind),
    /// Dormand–Prince 5(4) with these tolerances.
    Dopri5 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
    /// Hairer's 8(5,3) pair with these tolerances.
    Dop853 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
    /// The L-stable Rosenbrock 4(3) pair with these tolerances.
    Rodas4 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
}

/// The solvers as one type, chosen at run time (one joint body per size).
#[derive(Debug, Clone)]
pub enum AnySolver {
    /// A fixed-step integrator.
    Fixed(FixedStep<AnyIntegrator>),
    /// The 5(4) adaptive pair.
    Dopri5(Dopri5<f64>),
    /// The 8(5,3) adaptive pair.
    Dop853(Dop853<f64>),
    /// The L-stable Rosenbrock 4(3) pair, for stiff runs (large gains).
    Rodas4(Rodas4<f64>),
}

impl Solver<f64> for AnySolver {
    fn is_adaptive(&self) -> bool {
        match self {
            Self::Fixed(s) => s.is_adaptive(),
            Self::Dopri5(s) => s.is_adaptive(),
            Self::Dop853(s) => s.is_adaptive(),
            Self::Rodas4(s) => s.is_adaptive(),
        }
    }
    fn stability_radius(&self) -> Option<f64> {
        match self {
            Self::Fixed(s) => s.stability_radius(),
            Self::Dopri5(s) => s.stability_radius(),
            Self::Dop853(s) => s.stability_radius(),
            Self::Rodas4(s) => s.stability_radius(),
        }
    }
    fn solve<S, F, C>(
        &mut self,
        f: &mut F,
        t0: f64,
        y0: &S,
        t_end: f64,
        step: f64,
        control: &mut C,
    ) -> Result<Solution<f64, S>, Error>
    where
        S: OdeState<Scalar = f64>,
        F: FnMut(f64, &S) -> S,
        C: Control<f64, S>,
    {
        match self {
            Self::Fixed(s) => s.solve(f, t0, y0, t_end, step, control),
            Self::Dopri5(s) => s.solve(f, t0, y0, t_end, step, control),
            Self::Dop853(s) => s.solve(f, t0, y0, t_end, step, control),
            Self::Rodas4(s) => s.solve(f, t0, y0, t_end, step, control),
        }
    }
}

/// Plant and identifier integrated together by the core's `Simulation`: the
/// identifier sees the exact plant state at every stage of every step.
///
/// # Errors
/// The core's, from the model's matrices or the run's settings.
pub fn joint(n: usize, m: usize, s: &JointSettings<'_>) -> Result<JointRun, Error> {
    joint_with(s, AnyPar::of(s.model, (Dyn(n), Dyn(m)))?)
}

fn joint_with<N: Dim, M: Dim, P: Dim, Par>(
    s: &JointSettings<'_>,
    par: Par,
) -> Result<JointRun, Error>
where
    Par: Parameterisation<f64, N, M, P> + Clone,
    DefaultAllocator: Shapes<N, M, P>,
{
    let (nd, md, _) = par.shape();
    // The identifier first: it checks Γ₀, with the error its key is found by.
    let id = identifier::<N, M, P, Par>(s.model, par.clone())?;
    let watcher = Watcher::new(s.model, par, s.watch)?;
    let plant = plant::LinearPlant::new(omatrix(s.plant.0, nd, nd), omatrix(s.plant.1, nd, md))?;
    let exc = s.excitation;
    let u = move |t: f64| OVector::<f64, M>::from_fn_generic(md, U1, |i, _| exc.value(i, t));
    let mut rows = Vec::new();
    let basis = regressor_basis(id.parameterisation());
    let mut moments = Moments::new(nd.value() + md.value());
    let mut last_t: Option<f64> = None;
    let mut trail = Trail::default();
    // G = Σ ΦᵀΦ·Δt over every step, Δt the step: over the records alone, a
    // coarse `record_every` would sample it too sparsely and report a rank
    // the run does not have. The drift test's θ̂ likewise.
    let steps = Fired::new(Firing::EveryStep, |r: &Record<f64, N, M, P>| {
        if let Some(t0) = last_t {
            moments.add(r.x.as_slice(), r.u.as_slice(), r.t - t0);
        }
        last_t = Some(r.t);
        trail.take(r.t, || r.theta_hat.iter().copied().collect());
    })?;
    let observe = |r: &Record<f64, N, M, P>| {
        (s.progress)(r.t);
        rows.push(Row {
            t: r.t,
            theta: r.theta_hat.iter().copied().collect(),
            eps: r.eps().iter().copied().collect(),
        });
    };
    let solver = match s.solver {
        SolverModel::Fixed(kind) => AnySolver::Fixed(FixedStep(AnyIntegrator(kind))),
        SolverModel::Dopri5 { rtol, atol } => AnySolver::Dopri5(Dopri5::new(rtol, atol)),
        SolverModel::Dop853 { rtol, atol } => AnySolver::Dop853(Dop853::new(rtol, atol)),
        SolverModel::Rodas4 { rtol, atol } => AnySolver::Rodas4(Rodas4::new(rtol, atol)),
    };
    let mut observers = (observe, (watcher, steps));
    let out = Simulation::new(plant, u, id)
        .solver(solver)
        .dt(s.dt)
        .t_end(s.t_end)
        .record_every(s.record_every)
        .initial_plant_state(ovector(s.x0, nd))
        .run_observed(&mut observers)?;
    let (_, (watcher, _)) = observers;
    let state = out.identifier.state();
    let watched = watcher.finish(&state.theta_hat, &state.law);
    let (a, b) = out.identifier.matrices();
    let eps = &out.final_plant_state - &state.x_hat;
    Ok(JointRun {
        rows,
        statistics: out.statistics,
        termination: out.termination,
        matrices: (dmatrix(&a), dmatrix(&b)),
        eps_final: eps.iter().copied().collect(),
        theta_final: out.identifier.estimate().iter().copied().collect(),
        gram: moments.gram(&basis),
        trail,
        watched,
    })
}

/// Samples of a plant run alone: times, states and inputs.
#[derive(Debug, Clone, Default)]
pub struct PlantSamples {
    /// Sample times.
    pub t: Vec<f64>,
    /// x at each time.
    pub x: Vec<Vec<f64>>,
    /// u at each time.
    pub u: Vec<Vec<f64>>,
    /// The time at which the plant's state became non-finite, if it did.
    pub diverged: Option<f64>,
}

/// The settings of a plant-only run.
pub struct PlantSettings<'a> {
    /// A and B.
    pub plant: (&'a DMatrix<f64>, &'a DMatrix<f64>),
    /// x(0).
    pub x0: &'a [f64],
    /// u(t).
    pub excitation: &'a ExcitationModel,
    /// The integrator.
    pub integrator: IntegratorKind,
    /// The step.
    pub dt: f64,
    /// The horizon.
    pub t_end: f64,
}

/// Integrates the plant alone on the grid of the core's `Simulation` (steps of
/// dt, the last shortened to land on T), sampling x and u at every step.
///
/// # Errors
/// A non-positive dt or T, a non-finite A or B.
pub fn plant(n: usize, m: usize, s: &PlantSettings<'_>) -> Result<PlantSamples, Error> {
    plant_sized(s, Dyn(n), Dyn(m))
}

fn plant_sized<N: Dim, M: Dim>(s: &PlantSettings<'_>, n: N, m: M) -> Result<PlantSamples, Error>
where
    DefaultAllocator: Shapes<N, M, N>,
{
    adaptid_core::check::ensure_positive("dt", s.dt)?;
    adaptid_core::check::ensure_positive("t_end", s.t_end)?;
    let plant =
        plant::LinearPlant::<f64, N, M>::new(omatrix(s.plant.0, n, n), omatrix(s.plant.1, n, m))?;
    let exc = s.excitation;
    let u = |t: f64| OVector::<f64, M>::from_fn_generic(m, U1, |i, _| exc.value(i, t));
    let ratio = s.t_end / s.dt;
    let steps = (ratio - 1e-9 * ratio.max(1.0)).ceil().max(1.0) as usize;
    let mut integrator = AnyIntegrator(s.integrator);
    let mut out = PlantSamples::default();
    let mut x: OVector<f64, N> = ovector(s.x0, n);
    let mut t = 0.0;
    let push = |out: &mut PlantSamples, t: f64, x: &OVector<f64, N>| {
        out.t.push(t);
        out.x.push(x.iter().copied().collect());
        out.u.push(u(t).iter().copied().collect());
    };
    push(&mut out, t, &x);
    for k in 0..steps {
        let t_next = if k + 1 == steps {
            s.t_end
        } else {
            s.dt * (k + 1) as f64
        };
        let next = integrator.step(
            &mut |t, x: &OVector<f64, N>| adaptid_core::Plant::derivative(&plant, t, x, &u(t)),
            t,
            &x,
            t_next - t,
        );
        if !next.all_finite() {
            out.diverged = Some(t);
            break;
        }
        x = next;
        t = t_next;
        push(&mut out, t, &x);
    }
    Ok(out)
}

/// The settings of a sampled simulation that do not depend on the sizes.
pub struct SampledSettings<'a> {
    /// The identifier (its integrator also integrates the plant).
    pub model: &'a IdentifierModel,
    /// The plant's A and B.
    pub plant: (&'a DMatrix<f64>, &'a DMatrix<f64>),
    /// x(0).
    pub x0: &'a [f64],
    /// u(t).
    pub excitation: &'a ExcitationModel,
    /// The step and sample interval.
    pub dt: f64,
    /// The horizon.
    pub t_end: f64,
    /// The recording interval.
    pub record_every: f64,
    /// σ of the measurement noise per state (absolute).
    pub std: &'a [f64],
    /// The seed of the noise stream.
    pub seed: u64,
    /// Whether to keep every measured sample (for `--write-data`).
    pub keep_samples: bool,
    /// The intervals and the gate.
    pub watch: Watch<'a>,
    /// Called with the time of each record.
    pub progress: &'a dyn Fn(f64),
}

/// What a sampled simulation returns.
#[derive(Debug, Clone)]
pub struct SampledRun {
    /// The recorded rows, ε against the measured state.
    pub rows: Vec<Row>,
    /// Steps taken.
    pub steps: usize,
    /// Why it stopped.
    pub termination: Termination,
    /// The core's error behind a fault.
    pub fault: Option<Error>,
    /// Â, B̂ at the end.
    pub matrices: (DMatrix<f64>, DMatrix<f64>),
    /// ε = x̃ − x̂ at the end, against the last measured sample.
    pub eps_final: Vec<f64>,
    /// θ̂ at the end.
    pub theta_final: Vec<f64>,
    /// The regressor Gram matrix Σ ΦᵀΦ·Δt over the measured samples after the
    /// first (p × p), and the time it covers.
    pub gram: Gram,
    /// θ̂ along the run for the drift test, whatever rows are recorded.
    pub trail: Trail,
    /// The measured samples, when asked for.
    pub samples: PlantSamples,
    /// The intervals and the gate along the run.
    pub watched: Watched,
}

/// The plant integrated alone, its state sampled at every step with the
/// noise stream of `seed` added, and the identifier advanced between the
/// samples: the core's one sampled-measurement loop, `SampledSimulation`.
///
/// # Errors
/// The core's, from the model's matrices or the run's settings.
pub fn sampled(n: usize, m: usize, s: &SampledSettings<'_>) -> Result<SampledRun, Error> {
    sampled_with(s, AnyPar::of(s.model, (Dyn(n), Dyn(m)))?)
}

fn sampled_with<N: Dim, M: Dim, P: Dim, Par>(
    s: &SampledSettings<'_>,
    par: Par,
) -> Result<SampledRun, Error>
where
    Par: Parameterisation<f64, N, M, P> + Clone,
    DefaultAllocator: Shapes<N, M, P>,
{
    use adaptid_core::noise::WhiteNoise;
    use adaptid_core::sampled::{Sample, SampledSimulation};
    // The identifier first: it checks Γ₀, with the error its key is found by.
    let (nd, md, _) = par.shape();
    let id = identifier::<N, M, P, Par>(s.model, par.clone())?;
    let mut watcher = Watcher::new(s.model, par, s.watch)?;
    let plant = plant::LinearPlant::new(omatrix(s.plant.0, nd, nd), omatrix(s.plant.1, nd, md))?;
    let exc = s.excitation;
    let u = move |t: f64| OVector::<f64, M>::from_fn_generic(md, U1, |i, _| exc.value(i, t));
    let noise = WhiteNoise::new(ovector(s.std, nd), s.seed)?;
    let basis = regressor_basis(id.parameterisation());
    let every = ((s.record_every / s.dt).round() as usize).max(1);
    let mut rows = Vec::new();
    let mut moments = Moments::new(nd.value() + md.value());
    let mut samples = PlantSamples::default();
    let mut last: Option<(usize, f64)> = None;
    let mut trail = Trail::default();
    let mut on_sample = |x: &Sample<f64, N, M, P>| {
        trail.take(x.t, || x.theta_hat.iter().copied().collect());
        // G = Σ ΦᵀΦ·Δt over the samples after the first, each weighted by the
        // interval that led to it.
        if let Some((_, t0)) = last {
            moments.add(x.measured.as_slice(), x.u.as_slice(), x.t - t0);
        }
        last = Some((x.index, x.t));
        // The measured sample, as `identify` would read it.
        watcher.push(x.t, &x.measured, &x.u, &x.theta_hat);
        if s.keep_samples {
            samples.t.push(x.t);
            samples.x.push(x.measured.iter().copied().collect());
            samples.u.push(x.u.iter().copied().collect());
        }
        // The rows: at t = 0, every `every` samples, and the last one (below).
        if x.index % every == 0 {
            (s.progress)(x.t);
            rows.push(Row {
                t: x.t,
                theta: x.theta_hat.iter().copied().collect(),
                eps: (&x.measured - &x.x_hat).iter().copied().collect(),
            });
            watcher.record(&x.theta_hat);
        }
    };
    let out = SampledSimulation::new(plant, u, id)
        .integrator(AnyIntegrator(s.model.integrator))
        .noise(noise)
        .dt(s.dt)
        .t_end(s.t_end)
        .record_every(s.record_every)
        .initial_plant_state(ovector(s.x0, nd))
        .run_with_samples(&mut |_: &Record<f64, N, M, P>| {}, &mut on_sample)?;
    let state = out.identifier.state();
    let watched = watcher.finish(&state.theta_hat, &state.law);
    let eps = &out.final_measurement - &out.identifier.state().x_hat;
    let theta_final: Vec<f64> = out.identifier.estimate().iter().copied().collect();
    if rows.last().map(|r| r.t) != Some(out.final_time) {
        rows.push(Row {
            t: out.final_time,
            theta: theta_final.clone(),
            eps: eps.iter().copied().collect(),
        });
    }
    let (a, b) = out.identifier.matrices();
    Ok(SampledRun {
        rows,
        steps: out.statistics.steps,
        termination: out.termination,
        fault: out.fault,
        matrices: (dmatrix(&a), dmatrix(&b)),
        eps_final: eps.iter().copied().collect(),
        theta_final,
        gram: moments.gram(&basis),
        trail,
        samples,
        watched,
    })
}
