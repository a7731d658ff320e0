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

/// An excitation whose every u(t) is checked: of the identifier's `m`
/// inputs and finite. A bad one is replaced by NaNs of the right length (so
/// that the step fails as any non-finite step does, instead of a panic in a
/// product of mismatched sizes), and the first such time and fault are kept
/// for the run's termination ([`Termination::InvalidInput`]).
pub(crate) struct CheckedInput<'a, T: Scalar, Ex> {
    excitation: &'a Ex,
    m: usize,
    /// The first bad u(t) and the latest: an adaptive method retries a
    /// failed attempt, and a bad u it then stepped around is not what a
    /// later failure is about.
    first: core::cell::Cell<Option<(T, InputFault)>>,
    fault: core::cell::Cell<Option<(T, InputFault)>>,
}

impl<'a, T: Scalar, Ex> CheckedInput<'a, T, Ex> {
    pub(crate) fn new(excitation: &'a Ex, m: usize) -> Self {
        Self {
            excitation,
            m,
            first: core::cell::Cell::new(None),
            fault: core::cell::Cell::new(None),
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
        if self.first.get().is_none() {
            self.first.set(Some((t, fault)));
        }
        self.fault.set(Some((t, fault)));
        OVector::from_element_generic(
            M::from_usize(self.m),
            nalgebra::U1,
            crate::scalar::constant::<T>(f64::NAN),
        )
    }

    /// The termination a failed run ends with: the input's fault when the
    /// latest bad u was at or after the start of the failed step (in it,
    /// so its NaNs are what failed it; the first such one is named), else
    /// `termination`.
    pub(crate) fn blame(&self, termination: Termination) -> Termination {
        let (Some(failed), Some((latest, fault))) = (termination.time(), self.fault.get()) else {
            return termination;
        };
        let at = |t: T| crate::scalar::to_f64(t);
        if !termination.is_failure() || at(latest) < failed {
            return termination;
        }
        let (time, fault) = match self.first.get() {
            Some((t, first)) if at(t) >= failed => (at(t), first),
            _ => (at(latest), fault),
        };
        Termination::InvalidInput { time, fault }
    }

    /// The error of the first bad u(t), if there was one.
    pub(crate) fn error(&self) -> Option<crate::Error> {
        let name = "u(t), the excitation's input";
        self.fault.get().map(|(_, fault)| match fault {
            InputFault::NonFinite { index } => crate::Error::NonFinite { name, index },
            InputFault::Length { expected, found } => crate::Error::DimensionMismatch {
                name,
                expected,
                found,
            },
        })
    }
}

/// A plant whose every rate ẋ is checked for its length (at run-time sizes;
/// at static sizes the test is a constant): a ẋ of another length than x is
/// replaced by NaNs of x's, so that the step fails instead of pairing the
/// entries there are, and the first such time is kept for the termination
/// ([`Termination::InvalidPlantRate`]).
pub(crate) struct CheckedRate<T: Scalar> {
    n: usize,
    fault: core::cell::Cell<Option<(T, usize)>>,
}

impl<T: Scalar> CheckedRate<T> {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            n,
            fault: core::cell::Cell::new(None),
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
        self.fault.set(Some((t, dx.len())));
        OVector::from_element_generic(
            N::from_usize(self.n),
            nalgebra::U1,
            crate::scalar::constant::<T>(f64::NAN),
        )
    }

    /// The termination of a failed run: the plant's fault when its latest
    /// was at or after the start of the failed step (as for the input).
    pub(crate) fn blame(&self, termination: Termination) -> Termination {
        match (self.fault.get(), termination.time()) {
            (Some((t, found)), Some(failed))
                if termination.is_failure() && crate::scalar::to_f64(t) >= failed =>
            {
                Termination::InvalidPlantRate {
                    time: crate::scalar::to_f64(t),
                    expected: self.n,
                    found,
                }
            }
            _ => termination,
        }
    }

    /// The error of the fault, if there was one.
    pub(crate) fn error(&self) -> Option<crate::Error> {
        self.fault
            .get()
            .map(|(_, found)| crate::Error::DimensionMismatch {
                name: "ẋ, the plant's rate",
                expected: self.n,
                found,
            })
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
