//! # adaptid-montecarlo
//!
//! Many identifications at once, in parallel and reproducibly.
//!
//! - [`MonteCarlo`] runs a closure `f(index, rng)` for `index = 0..runs` on the
//!   current rayon thread pool and returns the results in index order. Run `i`
//!   draws from its own generator [`run_rng`]`(seed, i)`, a ChaCha8 stream chosen
//!   by the run index, so the results are bit-identical whatever the number of
//!   threads and whichever thread takes which run.
//! - [`Distribution`] summarises a sample: median, 5 % and 95 % quantiles
//!   (defined in [`quantile`]), minimum, maximum and mean.
//! - [`histogram_svg`] draws a histogram as an SVG document.
//! - [`gyroscope`] is a provided scenario: the paper's gyroscope identifier over
//!   spreads of the defect terms ω_xy, d_xy, of the initial estimate, and of
//!   measurement-noise seeds, reporting settle time and final error of Ω̂;
//!   [`physical`] spreads any SI parameter of the gyroscope instead.
//! - [`outcome`] is what the statistics of a gyroscope batch are made of, one
//!   fixed-size record per run (the binary shard file), and the statistics:
//!   quantiles per parameter and the sensitivity table ([`spearman`],
//!   [`standardised_regression`]).
//! - [`checksum`] is the XXH64 hash that guards the shard files.
//!
//! ```
//! use adaptid_montecarlo::{Distribution, MonteCarlo};
//! use rand::RngExt;
//! // 1000 runs of "draw a uniform number": the same numbers on any pool.
//! let draws = MonteCarlo::new(1000, 7).run(|_index, rng| rng.random_range(0.0..1.0));
//! let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
//! let again = pool.install(|| MonteCarlo::new(1000, 7).run(|_, rng| rng.random_range(0.0..1.0)));
//! assert_eq!(draws, again);
//! let d = Distribution::of(&draws)?;
//! assert!((d.median - 0.5).abs() < 0.05 && d.q05 < 0.1 && d.q95 > 0.9);
//! # Ok::<(), adaptid_montecarlo::MonteCarloError>(())
//! ```
#![deny(missing_docs)]

pub mod checksum;
pub mod gyroscope;
pub mod outcome;
pub mod physical;
mod plot;
mod stats;

use std::io::IsTerminal;

use chacha20::ChaCha8Rng;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rand::SeedableRng;
use rayon::prelude::*;
use thiserror::Error;

pub use plot::histogram_svg;
pub use stats::{quantile, spearman, standardised_regression, Distribution, Quantiles, LEVELS};

/// The generator each run draws from: ChaCha8, whose 2⁶⁴ streams give every run
/// an independent sequence, and whose output is fixed by its specification.
///
/// ```
/// use adaptid_montecarlo::{run_rng, RunRng};
/// use rand::Rng;
/// let mut rng: RunRng = run_rng(5, 2);
/// assert_ne!(rng.next_u64(), run_rng(5, 3).next_u64());
/// ```
pub type RunRng = ChaCha8Rng;

/// The generator of run `index` in a batch with master seed `seed`: ChaCha8
/// keyed by `seed` (expanded by `SeedableRng::seed_from_u64`) on stream `index`.
///
/// It depends only on `(seed, index)`, never on the thread that runs it.
///
/// ```
/// use adaptid_montecarlo::run_rng;
/// use rand::Rng;
/// let (mut a, mut b, mut c) = (run_rng(1, 0), run_rng(1, 0), run_rng(1, 1));
/// let x = a.next_u64();
/// assert_eq!(x, b.next_u64());
/// assert_ne!(x, c.next_u64());
/// ```
pub fn run_rng(seed: u64, index: usize) -> RunRng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    rng
}

/// Errors of the Monte Carlo tools.
///
/// ```
/// use adaptid_montecarlo::{Distribution, MonteCarloError};
/// assert!(matches!(Distribution::of(&[]), Err(MonteCarloError::EmptySample { .. })));
/// ```
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum MonteCarloError {
    /// A statistic or plot was asked of a sample with no usable value.
    #[error("{name}: the sample has no usable values")]
    EmptySample {
        /// Which statistic or plot.
        name: &'static str,
    },
    /// A sample value is NaN.
    #[error("{name}: value at index {index} is NaN")]
    NotANumber {
        /// Which statistic or plot.
        name: &'static str,
        /// Position of the first NaN.
        index: usize,
    },
    /// A setting is out of its range.
    #[error("{name} = {value} is out of range: {expected}")]
    OutOfRange {
        /// Which setting.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// Drawing a plot failed.
    #[error("plotting failed: {0}")]
    Plot(String),
    /// An identification could not be set up.
    #[error(transparent)]
    Identification(#[from] adaptid_core::Error),
    /// The nominal SI gyroscope of a [`physical::PhysicalStudy`] is not physical.
    #[error("the nominal gyroscope: {0}")]
    NominalPhysical(adaptid_mems::PhysicalError),
    /// A run drew an SI gyroscope that is not physical (a mass ≤ 0, a
    /// stiffness matrix that is not positive definite, a negative damping).
    #[error("run {run}: the drawn gyroscope is not physical: {source}")]
    DrawnPhysical {
        /// The run's index in the batch.
        run: usize,
        /// What is wrong with it.
        source: adaptid_mems::PhysicalError,
    },
}

/// When to draw a progress bar.
///
/// ```
/// use adaptid_montecarlo::{MonteCarlo, Progress};
/// assert_eq!(Progress::default(), Progress::Auto);
/// let quiet = MonteCarlo::new(1000, 1).progress(Progress::Hidden);
/// assert_eq!(quiet.runs(), 1000);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Progress {
    /// On stderr, when stderr is a terminal and the batch has at least
    /// [`MonteCarlo::LONG_BATCH`] runs.
    #[default]
    Auto,
    /// Never.
    Hidden,
}

/// A batch of `runs` independent runs with master seed `seed`.
///
/// [`run`](Self::run) executes on the current rayon pool: wrap the call in
/// `ThreadPool::install` to choose the number of threads.
///
/// ```
/// use adaptid_montecarlo::{MonteCarlo, Progress};
/// let squares = MonteCarlo::new(5, 0).progress(Progress::Hidden).run(|i, _rng| i * i);
/// assert_eq!(squares, vec![0, 1, 4, 9, 16]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MonteCarlo {
    runs: usize,
    seed: u64,
    progress: Progress,
}

impl MonteCarlo {
    /// The batch size from which [`Progress::Auto`] draws a bar.
    ///
    /// ```
    /// use adaptid_montecarlo::MonteCarlo;
    /// assert_eq!(MonteCarlo::LONG_BATCH, 64);
    /// ```
    pub const LONG_BATCH: usize = 64;

    /// `runs` runs with master seed `seed`; a progress bar on long batches.
    ///
    /// ```
    /// use adaptid_montecarlo::MonteCarlo;
    /// let batch = MonteCarlo::new(10, 42);
    /// assert_eq!((batch.runs(), batch.seed()), (10, 42));
    /// ```
    pub fn new(runs: usize, seed: u64) -> Self {
        Self {
            runs,
            seed,
            progress: Progress::Auto,
        }
    }

    /// When to draw a progress bar.
    ///
    /// ```
    /// use adaptid_montecarlo::{MonteCarlo, Progress};
    /// // No bar, e.g. inside a test or a larger progress display.
    /// let values = MonteCarlo::new(100, 0).progress(Progress::Hidden).run(|i, _| i);
    /// assert_eq!(values.len(), 100);
    /// ```
    pub fn progress(mut self, progress: Progress) -> Self {
        self.progress = progress;
        self
    }

    /// The number of runs.
    ///
    /// ```
    /// use adaptid_montecarlo::MonteCarlo;
    /// assert_eq!(MonteCarlo::new(12, 0).runs(), 12);
    /// ```
    pub fn runs(&self) -> usize {
        self.runs
    }

    /// The master seed.
    ///
    /// ```
    /// use adaptid_montecarlo::MonteCarlo;
    /// assert_eq!(MonteCarlo::new(12, 99).seed(), 99);
    /// ```
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Runs `f(index, &mut run_rng(seed, index))` for every index, in parallel,
    /// and returns the results in index order.
    ///
    /// ```
    /// use adaptid_montecarlo::{MonteCarlo, Progress};
    /// use rand::RngExt;
    /// let batch = MonteCarlo::new(8, 1).progress(Progress::Hidden);
    /// let two_threads = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    /// let a = two_threads.install(|| batch.run(|_, rng| rng.random::<u32>()));
    /// let b = batch.run(|_, rng| rng.random::<u32>());
    /// assert_eq!(a, b); // in index order, bit-identical on any pool
    /// ```
    pub fn run<R, F>(&self, f: F) -> Vec<R>
    where
        R: Send,
        F: Fn(usize, &mut RunRng) -> R + Sync,
    {
        self.run_range(0..self.runs, f)
    }

    /// The runs of shard `index` of `count`: the contiguous index range
    /// ⌊index·runs/count⌋ .. ⌊(index + 1)·runs/count⌋. The `count` shards of a
    /// batch cover `0..runs` exactly once, in order, and differ in size by at
    /// most one run.
    ///
    /// ```
    /// use adaptid_montecarlo::MonteCarlo;
    /// let batch = MonteCarlo::new(37, 1);
    /// let ranges: Vec<_> = (0..7).map(|i| batch.shard(i, 7)).collect();
    /// assert_eq!(ranges[0], 0..5);
    /// assert_eq!(ranges[1], 5..10);
    /// assert_eq!(ranges[6], 31..37);
    /// assert!(ranges.windows(2).all(|w| w[0].end == w[1].start));
    /// ```
    ///
    /// # Panics
    /// If `count` is 0 or `index >= count`.
    pub fn shard(&self, index: usize, count: usize) -> std::ops::Range<usize> {
        assert!(index < count, "shard {index} of {count}");
        // In u128 so that index·runs cannot overflow.
        let at = |i: usize| (i as u128 * self.runs as u128 / count as u128) as usize;
        at(index)..at(index + 1)
    }

    /// Runs `f(index, &mut run_rng(seed, index))` for the indices of `range`
    /// only (a shard of the batch), in parallel, and returns the results in
    /// index order: each is the one [`run`](Self::run) gives at that index.
    ///
    /// ```
    /// use adaptid_montecarlo::{MonteCarlo, Progress};
    /// use rand::RngExt;
    /// let batch = MonteCarlo::new(10, 3).progress(Progress::Hidden);
    /// let all = batch.run(|_, rng| rng.random::<u64>());
    /// let part = batch.run_range(batch.shard(1, 3), |_, rng| rng.random::<u64>());
    /// assert_eq!(part, all[3..6]);
    /// ```
    ///
    /// # Panics
    /// If `range` reaches beyond the batch's runs.
    pub fn run_range<R, F>(&self, range: std::ops::Range<usize>, f: F) -> Vec<R>
    where
        R: Send,
        F: Fn(usize, &mut RunRng) -> R + Sync,
    {
        assert!(
            range.end <= self.runs,
            "runs {range:?} of a batch of {}",
            self.runs
        );
        let bar = self.bar(range.len());
        let results = range
            .into_par_iter()
            .map(|index| {
                let result = f(index, &mut run_rng(self.seed, index));
                if let Some(bar) = &bar {
                    bar.inc(1);
                }
                result
            })
            .collect();
        if let Some(bar) = bar {
            bar.finish_and_clear();
        }
        results
    }

    /// Runs the indices of `range` in chunks of `chunk` consecutive ones
    /// (the last may be shorter), `f(first_index, generators)` once per chunk
    /// with `run_rng(seed, i)` for each of its indices, chunks in parallel,
    /// and returns the results in index order. The chunks are laid from
    /// `range.start` whatever the pool, so a chunk function that gives each
    /// index what [`run`](Self::run) gives it (a batched kernel, say) gives
    /// the same results on any number of threads.
    ///
    /// ```
    /// use adaptid_montecarlo::{MonteCarlo, Progress};
    /// use rand::RngExt;
    /// let batch = MonteCarlo::new(10, 3).progress(Progress::Hidden);
    /// let one_by_one = batch.run(|_, rng| rng.random::<u64>());
    /// let chunked = batch.run_range_chunked(0..10, 4, |_first, rngs| {
    ///     rngs.iter_mut().map(|rng| rng.random::<u64>()).collect()
    /// });
    /// assert_eq!(chunked, one_by_one);
    /// ```
    ///
    /// # Panics
    /// If `range` reaches beyond the batch's runs, `chunk` is 0, or `f`
    /// returns other than one result per generator.
    pub fn run_range_chunked<R, F>(
        &self,
        range: std::ops::Range<usize>,
        chunk: usize,
        f: F,
    ) -> Vec<R>
    where
        R: Send,
        F: Fn(usize, &mut [RunRng]) -> Vec<R> + Sync,
    {
        assert!(
            range.end <= self.runs,
            "runs {range:?} of a batch of {}",
            self.runs
        );
        assert!(chunk > 0, "chunks of at least one run");
        let bar = self.bar(range.len());
        let starts: Vec<usize> = range.clone().step_by(chunk).collect();
        let parts: Vec<Vec<R>> = starts
            .into_par_iter()
            .map(|first| {
                let end = (first + chunk).min(range.end);
                let mut rngs: Vec<RunRng> = (first..end).map(|i| run_rng(self.seed, i)).collect();
                let results = f(first, &mut rngs);
                assert_eq!(
                    results.len(),
                    end - first,
                    "one result per run of the chunk"
                );
                if let Some(bar) = &bar {
                    bar.inc((end - first) as u64);
                }
                results
            })
            .collect();
        if let Some(bar) = bar {
            bar.finish_and_clear();
        }
        parts.into_iter().flatten().collect()
    }

    fn bar(&self, len: usize) -> Option<ProgressBar> {
        let show = match self.progress {
            Progress::Auto => len >= Self::LONG_BATCH && std::io::stderr().is_terminal(),
            Progress::Hidden => false,
        };
        show.then(|| {
            let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs, {elapsed} elapsed, ~{eta} left",
            ) {
                bar.set_style(style);
            }
            bar
        })
    }
}
