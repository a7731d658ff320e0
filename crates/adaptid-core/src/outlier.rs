//! Outliers in measured data: an innovation check of each sample's estimation
//! error ε = x − x̂ against a running robust scale.
//!
//! A recorded log can hold a sample that is wrong by orders of magnitude (a
//! glitch, a dropped bit). Fed to the identifier it drives θ̂ far off, and
//! nothing downstream tells it from a real transient. The check compares each
//! component εᵢ with the median and the median absolute deviation (MAD) of the
//! last [`WINDOW`] samples' εᵢ, and flags the sample when
//!
//! |εᵢ − median| > k · max(1.4826 · MAD, floorᵢ)
//!
//! for some i (1.4826·MAD estimates a standard deviation for Gaussian data, so
//! k = 6 is a six-sigma test; floorᵢ is 0 unless
//! [`InnovationCheck::set_floor`] gives one). Every sample enters the window,
//! flagged or not: the median and the MAD ignore a few outliers, and a lasting
//! change of level is the new normal after half a window instead of being
//! flagged forever.
//!
//! Everything is fixed-size, so the check runs in a `no_std` build. Each
//! component's window is also kept sorted, updated by one shift between the
//! removed and the added value's places, both found by one branch-free count
//! over the window. Most samples pass on a floor of the MAD read off two
//! entries of it; for the others the MAD is read off it by a bisection over
//! the deviations below and above the median (both already in order):
//! O(`WINDOW`) data moved and compared per sample instead of two sorts, with
//! the same decisions, median and MAD to the bit.
//!
//! ```
//! use adaptid_core::outlier::InnovationCheck;
//! use nalgebra::Vector2;
//! let mut check = InnovationCheck::<f64, nalgebra::U2>::new(6.0)?;
//! for k in 0..100 {
//!     let e = Vector2::new((0.7 * k as f64).sin(), (1.3 * k as f64).cos()) * 1e-3;
//!     assert!(check.push(&e).is_none(), "ordinary samples pass");
//! }
//! let flagged = check.push(&Vector2::new(0.0, 2.0)).expect("a sample 2000× the scale");
//! assert_eq!(flagged.index, 1);
//! assert!(flagged.ratio > 1000.0);
//! # Ok::<(), adaptid_core::Error>(())
//! ```

use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, Dim, OVector, U1};

use crate::check::ensure_positive;
use crate::scalar::{constant, to_f64};
use crate::{Error, Scalar};

/// The number of past samples the robust scale is computed over; the check
/// starts once the window is full.
pub const WINDOW: usize = 64;

/// 1/Φ⁻¹(3/4): 1.4826·MAD estimates σ for Gaussian data.
const MAD_TO_SIGMA: f64 = 1.482_602_218_505_602;

/// The default threshold of the check that is always on: a sample whose ε is
/// 1000 robust standard deviations out is a fault of the data, never noise.
pub const GROSS_THRESHOLD: f64 = 1000.0;

/// A flagged sample: which component, its distance from the window's median
/// and the robust scale it was measured against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outlier {
    /// The component i of ε that is out.
    pub index: usize,
    /// εᵢ of the sample.
    pub value: f64,
    /// The scale εᵢ was measured against: the robust standard deviation
    /// 1.4826·MAD of εᵢ over the window, or the floor given to
    /// [`set_floor`](InnovationCheck::set_floor) where that is larger.
    pub scale: f64,
    /// |εᵢ − median| / scale.
    pub ratio: f64,
    /// Whether the floor set the scale (the window's spread was below it).
    pub floored: bool,
}

/// The running innovation check: a window of the last [`WINDOW`] values of
/// each εᵢ, and the threshold k.
///
/// ```
/// use adaptid_core::outlier::{InnovationCheck, GROSS_THRESHOLD};
/// let check = InnovationCheck::<f64, nalgebra::Const<3>>::new(GROSS_THRESHOLD)?;
/// assert_eq!(check.threshold(), 1000.0);
/// assert!(InnovationCheck::<f64, nalgebra::Const<3>>::new(0.0).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct InnovationCheck<T: Scalar, N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    k: T,
    /// Each component's window and its sorted copy.
    components: OVector<Component<T>, N>,
    /// How many samples the windows hold (at most [`WINDOW`]).
    len: usize,
    /// Where the next sample goes in the rings.
    next: usize,
}

/// One component's window: the last values of εᵢ and the same sorted, kept
/// together so that a sample touches one place per component.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Component<T> {
    /// The values in arrival order (a ring at the check's `next`).
    window: [T; WINDOW],
    /// The same values without the NaNs, ascending (the window's length less
    /// `nans` of them).
    sorted: [T; WINDOW],
    /// NaNs in the window: while any is there the window has no order, and
    /// the statistics are taken the slow way, as a plain sort would.
    nans: usize,
    /// The floor under the scale (0: none), [`InnovationCheck::set_floor`].
    floor: T,
}

impl<T: Scalar, const N: usize> InnovationCheck<T, Const<N>> {
    /// A check with threshold k > 0 (in robust standard deviations), for a
    /// static number of states.
    ///
    /// ```
    /// use adaptid_core::outlier::InnovationCheck;
    /// use nalgebra::U2;
    /// assert!(InnovationCheck::<f64, U2>::new(6.0).is_ok());
    /// assert!(InnovationCheck::<f64, U2>::new(f64::NAN).is_err());
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a k that is not finite and positive.
    pub fn new(k: T) -> Result<Self, Error> {
        Self::with_states(k, Const)
    }
}

impl<T: Scalar, N: Dim> InnovationCheck<T, N>
where
    DefaultAllocator: Allocator<N>,
{
    /// A check with threshold k > 0 for `n` states, at any size.
    ///
    /// ```
    /// use adaptid_core::outlier::InnovationCheck;
    /// use nalgebra::{DVector, Dyn};
    /// let mut check = InnovationCheck::<f64, Dyn>::with_states(6.0, Dyn(3))?;
    /// assert!(check.push(&DVector::from_element(3, 0.1)).is_none());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a k that is not finite and positive.
    pub fn with_states(k: T, n: N) -> Result<Self, Error> {
        ensure_positive("outlier threshold k", k)?;
        Ok(Self {
            k,
            components: OVector::from_element_generic(
                n,
                U1,
                Component {
                    window: [T::zero(); WINDOW],
                    sorted: [T::zero(); WINDOW],
                    nans: 0,
                    floor: T::zero(),
                },
            ),
            len: 0,
            next: 0,
        })
    }

    /// The threshold k.
    ///
    /// ```
    /// use adaptid_core::outlier::InnovationCheck;
    /// assert_eq!(InnovationCheck::<f64, nalgebra::Const<1>>::new(6.0)?.threshold(), 6.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn threshold(&self) -> T {
        self.k
    }

    /// The number of states the check was made for.
    ///
    /// ```
    /// use adaptid_core::outlier::InnovationCheck;
    /// use nalgebra::Dyn;
    /// assert_eq!(InnovationCheck::<f64, Dyn>::with_states(6.0, Dyn(5))?.states(), 5);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn states(&self) -> usize {
        self.components.len()
    }

    /// Tests the sample's ε against the window, then adds it to the window;
    /// `Some` names the first component that is out. Until the window is full
    /// nothing is flagged, nor is a component whose MAD is zero and that has
    /// no floor (no scale to measure against).
    ///
    /// ```
    /// use adaptid_core::outlier::{InnovationCheck, WINDOW};
    /// use nalgebra::Vector1;
    /// let mut check = InnovationCheck::<f64, nalgebra::Const<1>>::new(6.0)?;
    /// // Before the window is full even a huge value passes.
    /// assert!(check.push(&Vector1::new(1e9)).is_none());
    /// for k in 0..WINDOW {
    ///     check.push(&Vector1::new(if k % 2 == 0 { 1.0 } else { -1.0 }));
    /// }
    /// assert!(check.push(&Vector1::new(1.5)).is_none());
    /// assert_eq!(check.push(&Vector1::new(50.0)).map(|o| o.index), Some(0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Panics
    /// For an ε of another length than the check's states (possible only at
    /// run-time sizes).
    pub fn push(&mut self, eps: &OVector<T, N>) -> Option<Outlier> {
        let flagged = self.test(eps);
        self.add(eps);
        flagged
    }

    /// [`push`](Self::push) that names every component that is out, in
    /// order, to `flagged`, not only the first: a caller that holds the
    /// flagged components of a sample (and lets the rest in) must know all
    /// of them, or a second bad component of the same sample goes in.
    ///
    /// ```
    /// use adaptid_core::outlier::{InnovationCheck, WINDOW};
    /// use nalgebra::Vector3;
    /// let mut check = InnovationCheck::<f64, nalgebra::U3>::new(6.0)?;
    /// for k in 0..WINDOW {
    ///     let e = if k % 2 == 0 { 1.0 } else { -1.0 };
    ///     check.push(&Vector3::new(e, e, e));
    /// }
    /// let mut out = Vec::new();
    /// check.push_each(&Vector3::new(50.0, 0.5, -80.0), |o| out.push(o.index));
    /// assert_eq!(out, [0, 2]);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Panics
    /// As [`push`](Self::push).
    #[inline]
    pub fn push_each(&mut self, eps: &OVector<T, N>, flagged: impl FnMut(Outlier)) {
        self.test_each(eps, flagged);
        self.add(eps);
    }

    /// [`test`](Self::test) that names every component that is out, in
    /// order, to `flagged`; the window is left as it is (a sample tested
    /// before it is known whether it will be kept).
    ///
    /// ```
    /// use adaptid_core::outlier::{InnovationCheck, WINDOW};
    /// use nalgebra::Vector2;
    /// let mut check = InnovationCheck::<f64, nalgebra::U2>::new(1000.0)?;
    /// let eps: Vec<_> = (0..WINDOW)
    ///     .map(|k| Vector2::new((k as f64).sin(), if k == 9 { 5e3 } else { (k as f64).cos() }))
    ///     .collect();
    /// eps.iter().for_each(|e| { check.push(e); });
    /// let mut out = Vec::new();
    /// for (k, e) in eps.iter().enumerate() {
    ///     check.test_each(e, |o| out.push((k, o.index)));
    /// }
    /// assert_eq!(out, [(9, 1)]);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Panics
    /// As [`push`](Self::push).
    #[inline]
    pub fn test_each(&self, eps: &OVector<T, N>, mut flagged: impl FnMut(Outlier)) {
        self.flagged(eps).for_each(&mut flagged);
    }

    /// Sets a floor under component i's scale from now on: εᵢ is measured
    /// against max(1.4826·MAD, floor). On data without noise the MAD of ε
    /// falls to rounding (10⁻⁸ of the signal), and the first samples after
    /// an input step, where ε moves by 10⁻³, would score 10³ to 10⁵ robust
    /// deviations; a floor tied to the signal's own scale keeps such a check
    /// for faults of the data. A floor that is not finite or not positive
    /// is no floor (the default), as is an i beyond the states.
    ///
    /// ```
    /// use adaptid_core::outlier::{InnovationCheck, WINDOW};
    /// use nalgebra::Vector1;
    /// let (mut bare, mut floored) = (
    ///     InnovationCheck::<f64, nalgebra::U1>::new(1000.0)?,
    ///     InnovationCheck::<f64, nalgebra::U1>::new(1000.0)?,
    /// );
    /// floored.set_floor(0, 1e-4);
    /// for k in 0..WINDOW {
    ///     // Clean data: ε is rounding.
    ///     let e = Vector1::new(1e-12 * (k as f64).sin());
    ///     bare.push(&e);
    ///     floored.push(&e);
    /// }
    /// let step = Vector1::new(5e-3); // ε after an input step
    /// assert!(bare.push(&step).is_some());
    /// assert!(floored.push(&step).is_none());
    /// let fault = floored.push(&Vector1::new(10.0)).expect("a fault");
    /// assert!(fault.floored && fault.scale == 1e-4);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn set_floor(&mut self, i: usize, floor: T) {
        if let Some(c) = self.components.as_mut_slice().get_mut(i) {
            // NaN and negative floors fail `>`: no floor.
            c.floor = if floor > T::zero() && floor.is_finite() {
                floor
            } else {
                T::zero()
            };
        }
    }

    /// Adds ε to the windows.
    fn add(&mut self, eps: &OVector<T, N>) {
        let (len, next) = (self.len, self.next);
        for (c, &e) in self.components.iter_mut().zip(eps.as_slice()) {
            c.add(e, next, len);
        }
        self.next = (next + 1) % WINDOW;
        self.len = (len + 1).min(WINDOW);
    }

    /// Tests ε against the window without adding it.
    ///
    /// ```
    /// use adaptid_core::outlier::InnovationCheck;
    /// use nalgebra::Vector1;
    /// let check = InnovationCheck::<f64, nalgebra::Const<1>>::new(6.0)?;
    /// assert!(check.test(&Vector1::new(1e9)).is_none()); // an empty window flags nothing
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Panics
    /// As [`push`](Self::push).
    pub fn test(&self, eps: &OVector<T, N>) -> Option<Outlier> {
        self.flagged(eps).next()
    }

    /// Every component of ε that is out, in order (none until the window
    /// is full).
    #[inline]
    fn flagged<'a>(&'a self, eps: &'a OVector<T, N>) -> impl Iterator<Item = Outlier> + 'a {
        assert_eq!(
            eps.len(),
            self.components.len(),
            "ε has one entry per state"
        );
        let k = self.k;
        let tested = if self.len < WINDOW { 0 } else { eps.len() };
        self.components
            .as_slice()
            .iter()
            .zip(eps.as_slice())
            .take(tested)
            .enumerate()
            .filter_map(move |(i, (c, &e))| {
                if c.clears(e, k) {
                    return None;
                }
                exact(i, e, c.sorted_stats(), k, c.floor)
            })
    }
}

impl<T: Scalar> Component<T> {
    /// Adds `new` at the ring's place `next`, the window holding `len`
    /// values before it.
    fn add(&mut self, new: T, next: usize, len: usize) {
        let filled = (len + 1).min(WINDOW);
        let mut count = len - self.nans;
        if len == WINDOW {
            let old = self.window[next];
            if !is_nan(old) && !is_nan(new) {
                // One shift between the two values' places instead of a
                // removal and an insertion, the same order.
                let replaced = replace(&mut self.sorted, count, old, new);
                self.window[next] = new;
                if !replaced {
                    // As below: a copy out of step is rebuilt, not trusted.
                    self.rebuild(filled);
                }
                return;
            }
            if is_nan(old) {
                self.nans -= 1;
            } else if let Some(fewer) = remove(&mut self.sorted, count, old) {
                count = fewer;
            } else {
                // Cannot happen (every non-NaN value of the ring is in the
                // copy); should it, the copy is rebuilt rather than trusted.
                self.window[next] = new;
                self.rebuild(filled);
                return;
            }
        }
        if is_nan(new) {
            self.nans += 1;
        } else {
            insert(&mut self.sorted, count, new);
        }
        self.window[next] = new;
    }

    /// Sorts the first `filled` values of the ring afresh into the copy.
    fn rebuild(&mut self, filled: usize) {
        let mut count = 0;
        self.nans = 0;
        for k in 0..filled {
            let v = self.window[k];
            if is_nan(v) {
                self.nans += 1;
            } else {
                insert(&mut self.sorted, count, v);
                count += 1;
            }
        }
    }

    /// Whether εᵢ = `e` passes the test of threshold `k` for certain, on a
    /// floor of the MAD ([`mad_floor`]): MAD ≥ floor, so a finite `e` within
    /// k·1.4826·floor of the median passes whatever the MAD is (rounding is
    /// monotone), and the MAD is formed only near the threshold. `false`
    /// (decide exactly) while the window holds a NaN or the median is not
    /// finite (where the deviations lose their order).
    /// With a floor set ([`InnovationCheck::set_floor`]) the scale is at
    /// least the larger of the two floors.
    #[inline]
    fn clears(&self, e: T, k: T) -> bool {
        if self.nans > 0 || !e.is_finite() {
            return false;
        }
        let median = middle(&self.sorted);
        if !median.is_finite() {
            return false;
        }
        let least = mad_floor(&self.sorted, median) * constant::<T>(MAD_TO_SIGMA);
        let least = if self.floor > least {
            self.floor
        } else {
            least
        };
        (e - median).abs() <= k * least
    }

    /// The median and MAD of the full window, from the sorted copy; the slow
    /// way while the window holds a NaN or the median is not finite (where
    /// the deviations lose their order).
    fn sorted_stats(&self) -> (T, T) {
        if self.nans > 0 {
            return median_and_mad(&self.window);
        }
        let median = middle(&self.sorted);
        if !median.is_finite() {
            return median_and_mad(&self.window);
        }
        (median, sorted_mad(&self.sorted, median))
    }
}

/// The exact test of component i's εᵢ = `e` at threshold `k` against a
/// window of median and MAD `stats`, its scale max(1.4826·MAD, `floor`):
/// `Some` if it is out. A scale of zero (no floor and a MAD of zero) has
/// nothing to measure against and flags nothing.
fn exact<T: Scalar>(i: usize, e: T, (median, mad): (T, T), k: T, floor: T) -> Option<Outlier> {
    let robust = mad * constant::<T>(MAD_TO_SIGMA);
    // A floor holds against a MAD that is not a number too (a window with
    // non-finite values): `floor > NaN` would have dropped it.
    let floored = floor > T::zero()
        && !matches!(
            robust.partial_cmp(&floor),
            Some(core::cmp::Ordering::Greater | core::cmp::Ordering::Equal)
        );
    let scale = if floored { floor } else { robust };
    if scale.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
        return None;
    }
    let distance = (e - median).abs();
    (distance > k * scale || !e.is_finite()).then(|| Outlier {
        index: i,
        value: to_f64(e),
        scale: to_f64(scale),
        ratio: to_f64(distance / scale),
        floored,
    })
}

/// A lower bound of [`sorted_mad`] from two deviations: the smallest half of
/// the deviations takes i from the run below the median and `WINDOW / 2 − i`
/// from the run above, so one of the two shares holds at least a quarter of
/// the window, and the MAD is at least that run's `WINDOW / 4`-th deviation
/// (both runs grow away from the middle). In floating point too: the MAD is
/// the mean of two values no smaller than the bound.
fn mad_floor<T: Scalar>(sorted: &[T; WINDOW], median: T) -> T {
    let (half, quarter) = (WINDOW / 2, WINDOW / 4);
    let below = (sorted[half - quarter] - median).abs();
    let above = (sorted[half - 1 + quarter] - median).abs();
    if below <= above {
        below
    } else {
        above
    }
}

/// The MAD of a sorted full window about its median. The deviations of the
/// values below the median grow leftwards from the middle, those above grow
/// rightwards (rounding is monotone, so this holds in floating point too):
/// two sorted runs of `WINDOW / 2` deviations each. The MAD is the mean of the
/// union's two middle values, the very ones a sort of all the deviations would
/// give; each is found by bisecting how many of them the left run supplies
/// (O(log `WINDOW`) deviations formed, not a merge of half the window).
fn sorted_mad<T: Scalar>(sorted: &[T; WINDOW], median: T) -> T {
    let half = WINDOW / 2;
    // The j-th smallest deviation of each run (j < half).
    let below = |j: usize| (sorted[half - 1 - j] - median).abs();
    let above = |j: usize| (sorted[half + j] - median).abs();
    // The smallest `half` deviations (indices 0..half of the union) take i
    // from the left run and half − i from the right: the least i with
    // below(i) > above(half − 1 − i) (a left value that comes after the
    // right run's share), found by bisection; ties go to the left run, as
    // a merge preferring it would take them.
    let (mut lo, mut hi) = (0, half);
    while lo < hi {
        let i = (lo + hi) / 2;
        if below(i) <= above(half - 1 - i) {
            lo = i + 1;
        } else {
            hi = i;
        }
    }
    let (i, j) = (lo, half - lo);
    // The union's value at index half − 1 is the larger of the two shares'
    // last values; the one at index half is the smaller of the next ones.
    let last = match (i, j) {
        (0, _) => above(j - 1),
        (_, 0) => below(i - 1),
        _ => {
            let (b, a) = (below(i - 1), above(j - 1));
            if b <= a {
                a
            } else {
                b
            }
        }
    };
    let next = match (i < half, j < half) {
        (true, true) => {
            let (b, a) = (below(i), above(j));
            if b <= a {
                b
            } else {
                a
            }
        }
        (true, false) => below(i),
        _ => above(j),
    };
    let two = T::one() + T::one();
    (last + next) / two
}

/// NaN is the one value that is not ordered against itself.
fn is_nan<T: Scalar>(v: T) -> bool {
    v.partial_cmp(&v).is_none()
}

/// Removes one value equal to `value` from the first `count` sorted entries
/// and returns the new count; `None` if there is none.
fn remove<T: Scalar>(sorted: &mut [T; WINDOW], count: usize, value: T) -> Option<usize> {
    // The first entry not below `value` is the first equal to it, if any
    // (NaN never enters the copy, so the entries are totally ordered).
    let at = sorted[..count].partition_point(|&v| v < value);
    if at == count || sorted[at] != value {
        return None;
    }
    sorted.copy_within(at + 1..count, at);
    Some(count - 1)
}

/// Replaces one entry equal to `old` in the first `count` sorted entries by
/// `new`, moving only the entries between their two places: the order a
/// [`remove`] of `old` then an [`insert`] of `new` gives, equal values
/// included (`new` goes after the entries equal to it). `false` if `old` is
/// not there (nothing changed). Both places are counted in one pass
/// ([`places`]).
fn replace<T: Scalar>(sorted: &mut [T; WINDOW], count: usize, old: T, new: T) -> bool {
    // Both places by counting, branch-free (a vectorised pass over the
    // window): a bisection is a chain of dependent loads and comparisons,
    // fewer instructions but three times the time (`cargo bench --bench
    // innovation_check`). `at` is the first entry
    // not below `old` (the first equal to it, if any); `to` the entries not
    // above `new`: on `new`'s side of `old` every entry between is counted,
    // on the other side none is.
    let (at, to) = places(sorted, count, old, new);
    if at == count || sorted[at] != old {
        return false;
    }
    if new >= old {
        // `new` goes after the entries not above it; `old`'s slot is freed.
        sorted.copy_within(at + 1..to, at);
        sorted[to - 1] = new;
    } else {
        // Every entry not above `new` is below `old`, so before `at`.
        sorted.copy_within(to..at, to + 1);
        sorted[to] = new;
    }
    true
}

/// (entries below `old`, entries not above `new`) of the first `count`
/// entries of `sorted`, counted; with AVX2 where the CPU has it (four f64
/// compared an instruction instead of SSE2's two: the same counts).
#[inline]
fn places<T: Scalar>(sorted: &[T; WINDOW], count: usize, old: T, new: T) -> (usize, usize) {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { places_avx2(sorted, count, old, new) };
    }
    count_places(sorted, count, old, new)
}

/// [`places`] compiled with AVX2.
///
/// # Safety
/// The CPU must have AVX2 (`is_x86_feature_detected!("avx2")`); an `unsafe
/// fn` for the workspace's Rust 1.85, as `batch`'s AVX copy.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
unsafe fn places_avx2<T: Scalar>(
    sorted: &[T; WINDOW],
    count: usize,
    old: T,
    new: T,
) -> (usize, usize) {
    count_places(sorted, count, old, new)
}

/// The counts of [`places`]: over the whole window at a length the
/// compiler knows (unrolled), over its filled part otherwise.
#[inline(always)]
fn count_places<T: Scalar>(sorted: &[T; WINDOW], count: usize, old: T, new: T) -> (usize, usize) {
    let tally = |(below, upto): (usize, usize), &v: &T| {
        (below + usize::from(v < old), upto + usize::from(v <= new))
    };
    if count == WINDOW {
        sorted.iter().fold((0, 0), tally)
    } else {
        sorted[..count].iter().fold((0, 0), tally)
    }
}

/// Inserts `value` into the first `count` sorted entries; a full copy
/// (which `push` never passes) is left as it is.
fn insert<T: Scalar>(sorted: &mut [T; WINDOW], count: usize, value: T) {
    if count >= WINDOW {
        return;
    }
    let at = sorted[..count].partition_point(|&v| v <= value);
    sorted.copy_within(at..count, at + 1);
    sorted[at] = value;
}

/// The median of a window and the median of the absolute deviations from it,
/// by sorting both: the reference the sorted copy agrees with, and the path
/// for a window that holds a NaN.
fn median_and_mad<T: Scalar>(values: &[T; WINDOW]) -> (T, T) {
    let mut sorted = *values;
    sort(&mut sorted);
    let median = middle(&sorted);
    let mut deviations = sorted.map(|v| (v - median).abs());
    sort(&mut deviations);
    (median, middle(&deviations))
}

/// The median of a sorted window of even length.
fn middle<T: Scalar>(sorted: &[T; WINDOW]) -> T {
    let two = T::one() + T::one();
    (sorted[WINDOW / 2 - 1] + sorted[WINDOW / 2]) / two
}

/// Insertion sort by `>`, with no allocation. A NaN compares false with every
/// value, so it stops the entries that would pass it: the order is fixed by
/// the input, and that is what the slow path of a window holding a NaN reports.
fn sort<T: Scalar>(v: &mut [T; WINDOW]) {
    for i in 1..WINDOW {
        let mut j = i;
        while j > 0 && v[j - 1] > v[j] {
            v.swap(j - 1, j);
            j -= 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use rand_pcg::rand_core::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    /// Uniform in [0, 1) from the top 53 bits.
    fn unit(rng: &mut Pcg64) -> f64 {
        (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The sorted copy must give the very median and MAD that sorting the ring
    /// gives (so that flags, scales and ratios are unchanged to the bit), on
    /// windows with repeated values, zeros of both signs, a NaN and infinities.
    #[test]
    fn sorted_copy_matches_a_fresh_sort_bitwise() {
        let mut rng = Pcg64::seed_from_u64(7);
        let mut check = InnovationCheck::<f64, nalgebra::Const<2>>::new(6.0).unwrap();
        for step in 0..20_000 {
            let draw = |rng: &mut Pcg64| -> f64 {
                match (unit(rng) * 100.0) as u32 {
                    0..=9 => 0.5, // repeats
                    10 => -0.0,
                    11 => 0.0,
                    12 if step > 10_000 && step < 10_200 => f64::NAN,
                    13 if step > 15_000 && step < 15_100 => f64::INFINITY,
                    _ => (2.0 * unit(rng) - 1.0) * 1e-3,
                }
            };
            let e = Vector2::new(draw(&mut rng), draw(&mut rng));
            check.push(&e);
            if check.len < WINDOW {
                continue;
            }
            for i in 0..2 {
                let c = &check.components[i];
                let fast = c.sorted_stats();
                let slow = median_and_mad(&c.window);
                if c.nans == 0 && slow.0.is_finite() {
                    // == treats -0 and +0 alike, the only freedom a different
                    // order of equal values leaves; the test uses |ε − median|.
                    assert!(
                        fast.0 == slow.0 && fast.1 == slow.1,
                        "step {step}: {fast:?} against {slow:?}"
                    );
                } else {
                    assert_eq!(fast.0.to_bits(), slow.0.to_bits(), "step {step}");
                }
                let mut expected: Vec<f64> =
                    c.window.iter().copied().filter(|v| !v.is_nan()).collect();
                expected.sort_by(f64::total_cmp);
                let kept = WINDOW - c.nans;
                assert_eq!(c.sorted[..kept].len(), expected.len());
                for (a, b) in c.sorted[..kept].iter().zip(&expected) {
                    assert!(a == b, "step {step}: sorted copy out of step");
                }
            }
        }
    }

    /// The check's decisions with the sorted copy and the MAD's floor are those of the plain sort: the same samples
    /// flagged, the same component, with the same ratios, on three components
    /// of noise with glitches and a change of level, at thresholds from well
    /// inside the noise (where the bounds decide little) to the gross check's.
    #[test]
    fn flags_are_those_of_the_plain_sort() {
        let mut several = 0;
        for k in [0.5, 1.0, 2.0, 3.0, 6.0, GROSS_THRESHOLD] {
            let mut rng = Pcg64::seed_from_u64(11);
            let mut check = InnovationCheck::<f64, nalgebra::Const<3>>::new(k).unwrap();
            // The same samples through `push_each`, which names every
            // component out.
            let mut each = check.clone();
            let mut flagged = 0;
            for step in 0..6_000 {
                let e = nalgebra::Vector3::from_fn(|i, _| {
                    let glitch = unit(&mut rng) < 0.004;
                    let level = if step > 3_000 && i == 2 { 5.0 } else { 0.0 };
                    let scale = [1.0, 1e-3, 1e4][i];
                    scale * (2.0 * unit(&mut rng) - 1.0 + level + if glitch { 5e4 } else { 0.0 })
                });
                let all: Vec<_> = (0..3)
                    .filter(|_| check.len == WINDOW)
                    .filter_map(|i| {
                        let (median, mad) = median_and_mad(&check.components[i].window);
                        let scale = mad * MAD_TO_SIGMA;
                        let distance = (e[i] - median).abs();
                        (distance > k * scale).then(|| (i, (distance / scale).to_bits()))
                    })
                    .collect();
                let expected = all.first().copied();
                let tested = check.test(&e).map(|o| (o.index, o.ratio.to_bits()));
                let got = check.push(&e).map(|o| (o.index, o.ratio.to_bits()));
                assert_eq!(got, expected, "k = {k}, step {step}");
                assert_eq!(tested, expected, "k = {k}, step {step}: test without push");
                let mut got_all = Vec::new();
                each.push_each(&e, |o| got_all.push((o.index, o.ratio.to_bits())));
                assert_eq!(got_all, all, "k = {k}, step {step}: push_each");
                several += usize::from(all.len() > 1);
                flagged += usize::from(got.is_some());
            }
            assert!(
                flagged >= 10,
                "k = {k}: the glitches are flagged ({flagged})"
            );
        }
        assert!(
            several >= 10,
            "samples with several components out: {several}"
        );
    }

    /// The counted places are those of the bisections they replaced, on
    /// every path the CPU may take (AVX2 or the baseline), on sorted windows
    /// with repeats and zeros of both signs, full and filling.
    #[test]
    fn counted_places_are_the_bisections() {
        let mut rng = Pcg64::seed_from_u64(3);
        for trial in 0..5_000 {
            let count = if trial % 4 == 0 {
                1 + trial % WINDOW
            } else {
                WINDOW
            };
            let draw = |rng: &mut Pcg64| match (unit(rng) * 10.0) as u32 {
                0 => 0.25,
                1 => -0.0,
                2 => 0.0,
                _ => 2.0 * unit(rng) - 1.0,
            };
            let mut sorted = [f64::NAN; WINDOW];
            for v in sorted.iter_mut().take(count) {
                *v = draw(&mut rng);
            }
            sorted[..count].sort_by(f64::total_cmp);
            let old = if unit(&mut rng) < 0.5 {
                sorted[(unit(&mut rng) * count as f64) as usize]
            } else {
                draw(&mut rng)
            };
            let new = draw(&mut rng);
            let bisected = (
                sorted[..count].partition_point(|&v| v < old),
                sorted[..count].partition_point(|&v| v <= new),
            );
            assert_eq!(places(&sorted, count, old, new), bisected, "trial {trial}");
            assert_eq!(
                count_places(&sorted, count, old, new),
                bisected,
                "trial {trial}"
            );
        }
    }

    /// With a floor under the scale, the decisions are those of the plain
    /// sort against max(1.4826·MAD, floor): on noise far below the floor and
    /// far above it, with glitches, for floors that are no floor (zero,
    /// negative, NaN, infinite).
    #[test]
    fn floored_flags_are_those_of_the_plain_sort() {
        for k in [1.0, 6.0, GROSS_THRESHOLD] {
            let mut rng = Pcg64::seed_from_u64(17);
            let mut check = InnovationCheck::<f64, nalgebra::Const<3>>::new(k).unwrap();
            let mut floored = 0;
            for step in 0..6_000 {
                let e = nalgebra::Vector3::from_fn(|i, _| {
                    let glitch = unit(&mut rng) < 0.01;
                    let noise = [1e-12, 1e-3, 1.0][i] * (2.0 * unit(&mut rng) - 1.0);
                    noise + if glitch { 10.0 * unit(&mut rng) } else { 0.0 }
                });
                let floor = match step % 7 {
                    0 => nalgebra::Vector3::new(0.0, -1.0, f64::NAN),
                    1 => nalgebra::Vector3::repeat(f64::INFINITY),
                    _ => nalgebra::Vector3::new(1e-4, 3e-3, 0.5) * (1 + step % 3) as f64,
                };
                let expected = (check.len == WINDOW)
                    .then(|| {
                        (0..3).find_map(|i| {
                            let (median, mad) = median_and_mad(&check.components[i].window);
                            let f = if floor[i] > 0.0 && floor[i].is_finite() {
                                floor[i]
                            } else {
                                0.0
                            };
                            let scale = (mad * MAD_TO_SIGMA).max(f);
                            let distance = (e[i] - median).abs();
                            (scale > 0.0 && distance > k * scale)
                                .then(|| (i, (distance / scale).to_bits(), f > mad * MAD_TO_SIGMA))
                        })
                    })
                    .flatten();
                for (i, &f) in floor.iter().enumerate() {
                    check.set_floor(i, f);
                }
                let got = check
                    .push(&e)
                    .map(|o| (o.index, o.ratio.to_bits(), o.floored));
                assert_eq!(got, expected, "k = {k}, step {step}");
                floored += usize::from(got.is_some_and(|g| g.2));
            }
            assert!(floored > 0, "k = {k}: some flags are against the floor");
        }
    }

    /// A floor holds when the window's MAD is not a number: a non-finite ε
    /// is flagged against the floor (it had been passed, the scale NaN).
    #[test]
    fn a_floor_holds_against_a_window_of_non_finite_values() {
        let mut check = InnovationCheck::<f64, nalgebra::Const<1>>::new(GROSS_THRESHOLD).unwrap();
        check.set_floor(0, 1e-3);
        for k in 0..WINDOW {
            let e = if k % 2 == 0 {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            };
            check.push(&nalgebra::Vector1::new(e));
        }
        let out = check
            .push(&nalgebra::Vector1::new(f64::NAN))
            .expect("flagged");
        assert!(out.floored && out.scale == 1e-3, "{out:?}");
    }

    /// The floor the check screens with is never above the MAD, on windows
    /// with repeats, a spread-out tail and values far on one side.
    #[test]
    fn mad_floor_is_below_the_mad() {
        let mut rng = Pcg64::seed_from_u64(5);
        for trial in 0..20_000 {
            let mut w = [0.0; WINDOW];
            for v in &mut w {
                *v = match (unit(&mut rng) * 10.0) as u32 {
                    0 => 1.0,
                    1 if trial % 3 == 0 => 1e6 * unit(&mut rng),
                    _ => unit(&mut rng) * (1 + trial % 7) as f64,
                };
            }
            sort(&mut w);
            let median = middle(&w);
            let (floor, mad) = (mad_floor(&w, median), sorted_mad(&w, median));
            assert!(
                floor <= mad,
                "trial {trial}: floor {floor} above the MAD {mad}"
            );
        }
    }
}
