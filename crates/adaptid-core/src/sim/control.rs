//! The bridge to the solvers: the simulator's [`Control`], which records,
//! notifies observers, applies the after-step hook and checks the stop conditions.

use core::ops::ControlFlow;

use nalgebra::{DefaultAllocator, Dim};

use crate::dims::Shapes;

use crate::scalar::{constant, to_f64};
use crate::{AcceptedStep, Control, Error, Scalar};

use super::*;
use run::Stops;

/// The simulator's [`Control`]: records, observer events and stop conditions.
pub(super) struct SimControl<'a, T: Scalar, O, R, G, C, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    pub(super) observer: &'a mut O,
    /// The sizes the observer and the records are written over.
    pub(super) dims: core::marker::PhantomData<(N, M, P)>,
    pub(super) make_record: &'a R,
    /// The divergence bound and the stability limit, at each record.
    pub(super) guard: &'a G,
    /// The law's [`after_step`](AdaptiveLaw::after_step) hook, if it has one.
    pub(super) after_step: Option<&'a C>,
    /// What the hook reported on the last step, for [`accepted`](Control::accepted).
    pub(super) fault: Option<Error>,
    /// (base, multiple) of the recording instants; `None`: every step.
    pub(super) spacing: Option<(T, usize)>,
    pub(super) t_end: T,
    pub(super) stops: Stops<T>,
    pub(super) pending_record: Option<T>,
    pub(super) pending_time: Option<T>,
    pub(super) last_record: Option<T>,
    pub(super) quiet_since: Option<T>,
    pub(super) stop: Option<Termination>,
}

impl<T, O, R, G, C, N: Dim, M: Dim, P: Dim> SimControl<'_, T, O, R, G, C, N, M, P>
where
    T: Scalar,
    DefaultAllocator: Shapes<N, M, P>,
{
    pub(super) fn emit<L>(&mut self, event: Event, t: T, y: &Joint<T, N, P, L>)
    where
        O: Observer<T, N, M, P>,
        R: Fn(T, &Joint<T, N, P, L>) -> Record<T, N, M, P>,
    {
        let make = || (self.make_record)(t, y);
        self.observer.notify(event, &mut LazyRecord::new(t, &make));
        if event == Event::Record {
            self.last_record = Some(t);
        }
    }

    /// The first recording instant strictly after `after` and clear of t_end
    /// (the final instant is recorded on its own).
    pub(super) fn next_record(&self, after: T) -> Option<T> {
        let (base, multiple) = self.spacing?;
        let at = |j: usize| base * constant::<T>((j * multiple) as f64);
        let period = base * constant::<T>(multiple as f64);
        let mut j = (to_f64(after / period).floor().max(0.0) as usize) + 1;
        while j > 1 && at(j - 1) > after {
            j -= 1;
        }
        while at(j) <= after {
            j += 1;
        }
        let t = at(j);
        (t < self.t_end - period * constant::<T>(1e-9)).then_some(t)
    }
}

impl<T, O, R, G, C, L, N: Dim, M: Dim, P: Dim> Control<T, Joint<T, N, P, L>>
    for SimControl<'_, T, O, R, G, C, N, M, P>
where
    T: Scalar,
    L: crate::OdeState<Scalar = T>,
    O: Observer<T, N, M, P>,
    R: Fn(T, &Joint<T, N, P, L>) -> Record<T, N, M, P>,
    G: Fn(T, &Joint<T, N, P, L>) -> Option<Termination>,
    C: Fn(T, &mut Joint<T, N, P, L>) -> Result<bool, Error>,
    DefaultAllocator: Shapes<N, M, P>,
{
    fn wants_corrections(&self) -> bool {
        self.after_step.is_some()
    }

    fn halted(&self) -> bool {
        self.stop.is_some()
    }

    fn correct(&mut self, t: T, y: &mut Joint<T, N, P, L>) -> bool {
        // A state that broke the law's invariants is left as the step made
        // it (the hook changes nothing when it reports one): a reset would
        // hide the fault, and `accepted` stops the run on it, as the online
        // update refuses such a step.
        let Some(after_step) = self.after_step else {
            return false;
        };
        after_step(t, y).unwrap_or_else(|fault| {
            self.fault = Some(fault);
            false
        })
    }

    // Every step is needed when records are taken at every step, an observer
    // or a stop condition looks at each step, or the law has an after-step
    // hook whose fault `accepted` reports.
    fn wants_steps(&self) -> bool {
        self.spacing.is_none()
            || self.observer.wants_steps()
            || self.stops.convergence.is_some()
            || self.stops.estimate_bound.is_some()
            || self.stops.error_bound.is_some()
            || self.after_step.is_some()
    }

    fn next_output(&mut self, after: T) -> Option<T> {
        let record = self.next_record(after);
        let time = self.observer.next_time(after).filter(|&t| t > after);
        // An observer's time a rounding away from a recording instant is the
        // same output, so a fixed step is not split into a sliver.
        let (record, time) = match (record, time) {
            (Some(r), Some(o)) if (r - o).abs() <= (r.abs() + o.abs()) * constant::<T>(1e-12) => {
                let t = r.min(o);
                (Some(t), Some(t))
            }
            pair => pair,
        };
        self.pending_record = record;
        self.pending_time = time;
        earliest(record, time)
    }

    fn output(&mut self, t: T, y: &Joint<T, N, P, L>) {
        if self.pending_record == Some(t) {
            self.emit(Event::Record, t, y);
            if self.stop.is_none() {
                self.stop = (self.guard)(t, y);
            }
        }
        if self.pending_time == Some(t) {
            self.emit(Event::Time, t, y);
        }
    }

    fn accepted(&mut self, step: &AcceptedStep<'_, T, Joint<T, N, P, L>>) -> ControlFlow<()> {
        let (t1, y1) = (step.t1, step.y1);
        self.emit(Event::Step { index: step.index }, t1, y1);
        if self.spacing.is_none() {
            self.emit(Event::Record, t1, y1);
            if let Some(fault) = (self.guard)(t1, y1) {
                return self.halt(fault);
            }
        }
        if let Some(fault) = self.fault.take() {
            let time = to_f64(step.t0);
            return self.halt(match fault {
                Error::LostDefiniteness {
                    name,
                    min_eigenvalue,
                    ..
                } => Termination::LostDefiniteness {
                    time,
                    name,
                    min_eigenvalue,
                },
                _ => Termination::Diverged { time },
            });
        }
        if let Some(bound) = self.stops.estimate_bound {
            let value = y1.1.theta_hat.amax();
            if value > bound {
                return self.halt(Termination::BoundExceeded {
                    time: to_f64(t1),
                    quantity: Bounded::Estimate,
                    value: to_f64(value),
                });
            }
        }
        if let Some(bound) = self.stops.error_bound {
            let value = (&y1.0 - &y1.1.x_hat).amax();
            if value > bound {
                return self.halt(Termination::BoundExceeded {
                    time: to_f64(t1),
                    quantity: Bounded::StateError,
                    value: to_f64(value),
                });
            }
        }
        if let Some((rate, window)) = self.stops.convergence {
            let moved = (&y1.1.theta_hat - &step.y0.1.theta_hat).amax() / (t1 - step.t0);
            if moved <= rate {
                let since = *self.quiet_since.get_or_insert(step.t0);
                if t1 - since >= window {
                    return self.halt(Termination::Converged { time: to_f64(t1) });
                }
            } else {
                self.quiet_since = None;
            }
        }
        ControlFlow::Continue(())
    }
}

impl<T: Scalar, O, R, G, C, N: Dim, M: Dim, P: Dim> SimControl<'_, T, O, R, G, C, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    pub(super) fn halt(&mut self, termination: Termination) -> ControlFlow<()> {
        self.stop = Some(termination);
        ControlFlow::Break(())
    }
}
