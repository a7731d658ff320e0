//! The simulator: plant + identifier + excitation, integrated together by a
//! fixed-step or an adaptive [`Solver`](crate::Solver), with observers, stop conditions and a
//! termination reason.
//!
//! The module is split by job: [`observe`] (records, events, observers, the
//! trajectory), [`outcome`] (termination reason, statistics, outcome),
//! [`run`] (the [`Simulation`] builder and its run) and `control` (the bridge
//! through which a [`Solver`](crate::Solver) drives a run). Everything is
//! re-exported here, so `adaptid_core::sim::X` names each item as before.

mod control;
pub mod observe;
pub mod outcome;
pub mod run;

pub use observe::*;
pub use outcome::*;
pub use run::*;

use nalgebra::{DefaultAllocator, Dim, OVector};

use crate::dims::Shapes;

use crate::identifier::IdentifierState;
use crate::state::{ErrorSum, Tolerance};
use crate::{OdeState, Scalar};

/// The faults of a signal a user supplies (an excitation's u, a plant's ẋ)
/// along a run: the first and the latest. An adaptive method retries a
/// failed attempt, so a bad value it then stepped around is not what a
/// later failure is about; a failure is blamed on a fault only when the
/// latest was at or after the start of the failed step (in it, so its NaNs
/// are what failed it), and the first such fault is the one named.
struct FaultLog<T: Scalar, F: Copy> {
    first: core::cell::Cell<Option<(T, F)>>,
    latest: core::cell::Cell<Option<(T, F)>>,
}

impl<T: Scalar, F: Copy> FaultLog<T, F> {
    fn new() -> Self {
        Self {
            first: core::cell::Cell::new(None),
            latest: core::cell::Cell::new(None),
        }
    }

    fn record(&self, t: T, fault: F) {
        if self.first.get().is_none() {
            self.first.set(Some((t, fault)));
        }
        self.latest.set(Some((t, fault)));
    }

    /// The fault that failed `termination`, with its time, if one did.
    fn cause(&self, termination: &Termination) -> Option<(f64, F)> {
        let failed = termination.time().filter(|_| termination.is_failure())?;
        let at = |(t, f): (T, F)| (crate::scalar::to_f64(t), f);
        let latest = at(self.latest.get()?);
        if latest.0 < failed {
            return None;
        }
        Some(match self.first.get().map(at) {
            Some(first) if first.0 >= failed => first,
            _ => latest,
        })
    }
}

/// NaNs of length `len`: the stand-in for a bad signal, so that the step
/// fails as any non-finite step does, instead of a panic in a product of
/// mismatched sizes or entries paired as far as they go.
fn nans<T: Scalar, D: Dim>(len: usize) -> OVector<T, D>
where
    DefaultAllocator: nalgebra::allocator::Allocator<D>,
{
    OVector::from_element_generic(
        D::from_usize(len),
        nalgebra::U1,
        crate::scalar::constant::<T>(f64::NAN),
    )
}

/// An excitation whose every u(t) is checked: of the identifier's `m`
/// inputs and finite. A bad one is replaced by NaNs of the right length and
/// kept for the run's termination ([`Termination::InvalidInput`]).
pub(crate) struct CheckedInput<'a, T: Scalar, Ex> {
    excitation: &'a Ex,
    m: usize,
    faults: FaultLog<T, InputFault>,
}

impl<'a, T: Scalar, Ex> CheckedInput<'a, T, Ex> {
    pub(crate) fn new(excitation: &'a Ex, m: usize) -> Self {
        Self {
            excitation,
            m,
            faults: FaultLog::new(),
        }
    }

    /// u(t), or NaNs where it is bad.
    #[inline]
    pub(crate) fn input<M: Dim>(&self, t: T) -> OVector<T, M>
    where
        Ex: crate::Excitation<T, M>,
        DefaultAllocator: nalgebra::allocator::Allocator<M>,
    {
        let u = self.excitation.input(t);
        let fault = if u.len() != self.m {
            InputFault::Length {
                expected: self.m,
                found: u.len(),
            }
        } else {
            match u.iter().position(|v| !v.is_finite()) {
                None => return u,
                Some(index) => InputFault::NonFinite { index },
            }
        };
        self.faults.record(t, fault);
        nans(self.m)
    }

    /// `termination`, or [`Termination::InvalidInput`] when a bad u failed it.
    pub(crate) fn blame(&self, termination: Termination) -> Termination {
        match self.faults.cause(&termination) {
            Some((time, fault)) => Termination::InvalidInput { time, fault },
            None => termination,
        }
    }
}

/// A plant whose every rate ẋ is checked for its length (at run-time sizes;
/// at static sizes the test is a constant): a ẋ of another length than x is
/// replaced by NaNs of x's and kept for the termination
/// ([`Termination::InvalidPlantRate`]).
pub(crate) struct CheckedRate<T: Scalar> {
    n: usize,
    /// The lengths found.
    faults: FaultLog<T, usize>,
}

impl<T: Scalar> CheckedRate<T> {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            n,
            faults: FaultLog::new(),
        }
    }

    /// `dx` at time `t`, or NaNs where it has another length.
    #[inline]
    pub(crate) fn check<N: Dim>(&self, t: T, dx: OVector<T, N>) -> OVector<T, N>
    where
        DefaultAllocator: nalgebra::allocator::Allocator<N>,
    {
        if dx.len() == self.n {
            return dx;
        }
        self.faults.record(t, dx.len());
        nans(self.n)
    }

    /// `termination`, or [`Termination::InvalidPlantRate`] when a ẋ of
    /// another length failed it.
    pub(crate) fn blame(&self, termination: Termination) -> Termination {
        match self.faults.cause(&termination) {
            Some((time, found)) => Termination::InvalidPlantRate {
                time,
                expected: self.n,
                found,
            },
            None => termination,
        }
    }
}

/// The joint state the simulator integrates: (plant state x, identifier state).
///
/// A pair with the pair's arithmetic, plus the components one by one
/// (x, x̂, θ̂, then the law's state), so that a method that forms a Jacobian
/// ([`Rodas4`](crate::Rodas4)) can integrate a simulation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Joint<T: Scalar, N: Dim, P: Dim, L>(
    pub(crate) OVector<T, N>,
    pub(crate) IdentifierState<T, N, P, L>,
)
where
    DefaultAllocator: Shapes<N, N, P>;

impl<T: Scalar, N: Dim, P: Dim, L: OdeState<Scalar = T>> OdeState for Joint<T, N, P, L>
where
    DefaultAllocator: Shapes<N, N, P>,
{
    type Scalar = T;
    #[inline]
    fn axpy(&mut self, a: T, x: &Self) {
        OdeState::axpy(&mut self.0, a, &x.0);
        self.1.axpy(a, &x.1);
    }
    #[inline]
    fn assign(&mut self, x: &Self) {
        self.0.assign(&x.0);
        self.1.assign(&x.1);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        OdeState::all_finite(&self.0) && self.1.all_finite()
    }
    #[inline]
    fn accumulate_error(&self, y0: &Self, y1: &Self, tol: &Tolerance<T>, sum: &mut ErrorSum<T>) {
        self.0.accumulate_error(&y0.0, &y1.0, tol, sum);
        self.1.accumulate_error(&y0.1, &y1.1, tol, sum);
    }
    #[inline]
    fn component_count(&self) -> Option<usize> {
        // x and x̂ have one length: the run checks x(0) against x̂ first.
        let (n, p) = (self.0.len(), self.1.theta_hat.len());
        Some(2 * n + p + self.1.law.component_count()?)
    }
    #[inline]
    fn write_components(&self, out: &mut [T]) {
        let (n, p) = (self.0.len(), self.1.theta_hat.len());
        out[..n].copy_from_slice(self.0.as_slice());
        out[n..2 * n].copy_from_slice(self.1.x_hat.as_slice());
        out[2 * n..2 * n + p].copy_from_slice(self.1.theta_hat.as_slice());
        self.1.law.write_components(&mut out[2 * n + p..]);
    }
    #[inline]
    fn read_components(&mut self, src: &[T]) {
        let (n, p) = (self.0.len(), self.1.theta_hat.len());
        self.0.as_mut_slice().copy_from_slice(&src[..n]);
        self.1.x_hat.as_mut_slice().copy_from_slice(&src[n..2 * n]);
        self.1
            .theta_hat
            .as_mut_slice()
            .copy_from_slice(&src[2 * n..2 * n + p]);
        self.1.law.read_components(&src[2 * n + p..]);
    }
}
