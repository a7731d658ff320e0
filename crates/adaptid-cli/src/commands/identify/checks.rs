//! The sums behind the end-of-run checks, formed on a thread of their own.
//!
//! The Gram moments, the least-squares consistency fit, the moments' trail
//! and the prediction-error track read only the samples used and x̂ at each,
//! and nothing of them goes back into the run before its end. The identifier
//! thread hands them over in batches, in the order it used the samples, and a
//! worker thread sums them, so that they cost the identifier's thread a copy
//! of each sample instead of about a fifth of its time. The sums are the same
//! numbers either way: the same additions in the same order.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use crate::identifiability::{LeastSquaresFit, Moments, Trail};
use crate::prediction::PredictionTrack;

/// What the checks have summed along the run.
pub struct Sums {
    /// The moments of z = (x, u), the identifiability Gram matrix's.
    pub gram: Moments,
    /// The equation-error least-squares fit θ̂ is compared with.
    pub fit: LeastSquaresFit,
    /// Snapshots of `gram` along the run, for the excitation of its last part.
    pub moments_trail: Trail,
    /// ε and x along the run, for the checks of the prediction error.
    pub prediction: PredictionTrack,
}

/// The sums, and the last sample used (x, u), where the next interval starts.
struct Worked {
    sums: Sums,
    last: Vec<f64>,
}

impl Worked {
    /// Applies one event, whose values are `v` (laid out as [`Kind`] says).
    fn apply(&mut self, kind: Kind, v: &[f64], (n, m): (usize, usize)) {
        let sums = &mut self.sums;
        let t = v[0];
        match kind {
            Kind::First | Kind::Restart => {
                let (z, x_hat) = v[1..].split_at(n + m);
                if matches!(kind, Kind::Restart) {
                    sums.prediction.restart();
                }
                sums.fit.interrupt();
                sums.prediction.push(t, &z[..n], x_hat);
                if matches!(kind, Kind::First) {
                    let gram = &sums.gram;
                    sums.moments_trail.take(t, || gram.snapshot());
                }
                self.last.clear();
                self.last.extend_from_slice(z);
            }
            Kind::Advance { fit } => {
                let dt = v[1];
                let (z, x_hat) = v[2..].split_at(n + m);
                let (x1, u1) = z.split_at(n);
                sums.gram.add(x1, u1, dt);
                if fit {
                    let (x0, u0) = self.last.split_at(n);
                    sums.fit.add((x0, u0), (x1, u1), dt);
                } else {
                    sums.fit.interrupt();
                }
                let gram = &sums.gram;
                sums.moments_trail.take(t, || gram.snapshot());
                sums.prediction.push(t, x1, x_hat);
                self.last.clear();
                self.last.extend_from_slice(z);
            }
        }
    }

    /// Applies a batch of events in order.
    fn apply_all(&mut self, events: &Events, shape: (usize, usize)) {
        let mut at = 0;
        for &kind in &events.kinds {
            let len = kind.len(shape);
            self.apply(kind, &events.values[at..at + len], shape);
            at += len;
        }
    }
}

/// One used sample, as the checks see it.
#[derive(Debug, Clone, Copy)]
enum Kind {
    /// The first sample: t, x, u, x̂.
    First,
    /// The first sample after a restart (a gap skipped or reset): t, x, u, x̂.
    Restart,
    /// A sample advanced to across an interval from the last sample: t, Δt,
    /// x, u, x̂; `fit` when the interval's difference is a derivative (not
    /// a gap held across in an interpolated run).
    Advance { fit: bool },
}

impl Kind {
    /// The values of an event of this kind at n states and m inputs.
    fn len(self, (n, m): (usize, usize)) -> usize {
        match self {
            Self::First | Self::Restart => 1 + 2 * n + m,
            Self::Advance { .. } => 2 + 2 * n + m,
        }
    }
}

/// Events with their values in one buffer: no allocation an event.
#[derive(Default)]
struct Events {
    kinds: Vec<Kind>,
    values: Vec<f64>,
}

/// Events handed over at a time: the channel's cost is then negligible.
const BATCH: usize = 512;
/// Batches in flight before the identifier waits for the worker.
const BATCHES_AHEAD: usize = 4;

/// Where the sums are formed.
enum Worker {
    /// On a thread of their own, fed through the channel.
    Thread {
        tx: SyncSender<Events>,
        handle: JoinHandle<Option<Worked>>,
    },
    /// On the caller's thread, where no thread could be started.
    Inline(Box<Worked>),
}

/// The identifier thread's side of the checks.
pub struct Checks {
    worker: Option<Worker>,
    events: Events,
    /// (n, m): the layout of an event's values.
    shape: (usize, usize),
}

impl Checks {
    /// The checks of a run at n states and m inputs, starting from `sums`.
    pub fn new(sums: Sums, shape: (usize, usize)) -> Self {
        let (tx, rx) = sync_channel::<Events>(BATCHES_AHEAD);
        // The sums go to the thread once it runs, so that a thread that
        // cannot start leaves them here, to be formed inline: the same
        // numbers, on the identifier's time.
        let sums = Worked {
            sums,
            last: Vec::with_capacity(shape.0 + shape.1),
        };
        let (start_tx, start_rx) = sync_channel::<Worked>(1);
        let spawned = std::thread::Builder::new()
            .name("adaptid-checks".into())
            .spawn(move || {
                // The sender is dropped only after the send below.
                let sums = start_rx.recv().ok()?;
                Some(work(sums, &rx, shape))
            });
        let worker = match spawned {
            Ok(handle) => match start_tx.send(sums) {
                Ok(()) => Worker::Thread { tx, handle },
                Err(back) => Worker::Inline(Box::new(back.0)),
            },
            Err(_) => Worker::Inline(Box::new(sums)),
        };
        Self {
            worker: Some(worker),
            events: Events::default(),
            shape,
        }
    }

    /// The first sample of the run: t, x, u and x̂ there.
    pub fn first(&mut self, t: f64, (x, u): (&[f64], &[f64]), x_hat: &[f64]) {
        self.push(Kind::First, &[t], [x, u, x_hat]);
    }

    /// The first sample after a restart.
    pub fn restart(&mut self, t: f64, (x, u): (&[f64], &[f64]), x_hat: &[f64]) {
        self.push(Kind::Restart, &[t], [x, u, x_hat]);
    }

    /// A sample at `t` advanced to across `dt` from the last one, x̂ there;
    /// `fit` as [`Kind::Advance`].
    pub fn advance(
        &mut self,
        (t, dt): (f64, f64),
        (x, u): (&[f64], &[f64]),
        x_hat: &[f64],
        fit: bool,
    ) {
        self.push(Kind::Advance { fit }, &[t, dt], [x, u, x_hat]);
    }

    /// Queues an event of `kind` with values `head` then `parts`.
    #[inline]
    fn push(&mut self, kind: Kind, head: &[f64], parts: [&[f64]; 3]) {
        self.events.kinds.push(kind);
        let v = &mut self.events.values;
        v.reserve(kind.len(self.shape));
        // `extend` over copied entries: a plain loop with the length set once
        // (`push` stored and reloaded it per entry, a chain through memory;
        // `extend_from_slice` calls `memcpy` for a few entries).
        for part in [head].into_iter().chain(parts) {
            v.extend(part.iter().copied());
        }
        self.due();
    }

    /// Hands the batch over when it is full.
    fn due(&mut self) {
        if self.events.kinds.len() >= BATCH {
            self.hand_over();
        }
    }

    /// Hands the events so far to the worker (or applies them inline).
    fn hand_over(&mut self) {
        // The next batch with room for a full one, of the longest event.
        let room = Events {
            kinds: Vec::with_capacity(BATCH),
            values: Vec::with_capacity(BATCH * Kind::Advance { fit: true }.len(self.shape)),
        };
        let events = std::mem::replace(&mut self.events, room);
        match &mut self.worker {
            // A send fails only when the worker is gone: it panicked, which
            // `finish` passes on.
            Some(Worker::Thread { tx, .. }) => drop(tx.send(events)),
            Some(Worker::Inline(worked)) => worked.apply_all(&events, self.shape),
            None => {}
        }
    }

    /// The sums over every event.
    ///
    /// # Panics
    /// If the worker thread panicked (the panic is passed on), or on a
    /// second call.
    pub fn finish(&mut self) -> Sums {
        self.hand_over();
        match self.worker.take() {
            Some(Worker::Thread { tx, handle }) => {
                // Closing the channel ends the worker's loop.
                drop(tx);
                handle
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
                    .expect("the worker received the sums before any event")
                    .sums
            }
            Some(Worker::Inline(worked)) => worked.sums,
            None => unreachable!("finish is called once"),
        }
    }
}

/// The worker's loop: every batch in order, until the channel closes.
fn work(mut worked: Worked, rx: &Receiver<Events>, shape: (usize, usize)) -> Worked {
    for events in rx {
        worked.apply_all(&events, shape);
    }
    worked
}
