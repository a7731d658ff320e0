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
