//! Outliers in measured data: an innovation check of each sample's estimation
//! error ε = x − x̂ against a running robust scale.
//!
//! A recorded log can hold a sample that is wrong by orders of magnitude (a
//! glitch, a dropped bit). Fed to the identifier it drives θ̂ far off, and
//! nothing downstream tells it from a real transient. The check compares each
//! component εᵢ with the median and the median absolute deviation (MAD) of the
//! last [`WINDOW`] samples' εᵢ, and flags the sample when
//!
//! |εᵢ − median| > k · 1.4826 · MAD
//!
//! for some i (1.4826·MAD estimates a standard deviation for Gaussian data, so
//! k = 6 is a six-sigma test). Every sample enters the window, flagged or not:
//! the median and the MAD ignore a few outliers, and a lasting change of level
//! is the new normal after half a window instead of being flagged forever.
//!
//! Everything is fixed-size, so the check runs in a `no_std` build. Each
//! component's window is also kept sorted, updated by one shift between the
//! removed and the added value's places per sample. Most samples pass on a
//! floor of the MAD read off two entries of it; for the others the MAD is read
//! off it by a bisection over the deviations below and above the median (both
//! already in order): O(`WINDOW`) data moved and O(log `WINDOW`) deviations
//! formed per sample instead of two sorts, with the same decisions, median and
//! MAD to the bit.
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
    /// The robust standard deviation 1.4826·MAD of εᵢ over the window.
    pub scale: f64,
    /// |εᵢ − median| / scale.
    pub ratio: f64,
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
    /// The last `len` values of each εᵢ in arrival order (a ring at `next`).
    window: OVector<[T; WINDOW], N>,
    /// The same values without the NaNs, ascending: `len - nans[i]` of them.
    sorted: OVector<[T; WINDOW], N>,
    /// NaNs in each component's window: while any is there the window has no
    /// order, and the statistics are taken the slow way, as a plain sort would.
    nans: OVector<usize, N>,
    len: usize,
    next: usize,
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
            window: OVector::from_element_generic(n, U1, [T::zero(); WINDOW]),
            sorted: OVector::from_element_generic(n, U1, [T::zero(); WINDOW]),
            nans: OVector::from_element_generic(n, U1, 0),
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
        self.nans.len()
    }

    /// Tests the sample's ε against the window, then adds it to the window;
    /// `Some` names the first component that is out. Until the window is full
    /// nothing is flagged, nor is a component whose MAD is zero (no scale to
    /// measure against).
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
        for i in 0..self.nans.len() {
            let mut count = self.len - self.nans[i];
            let new = eps[i];
            if self.len == WINDOW {
                let old = self.window[i][self.next];
                if !is_nan(old) && !is_nan(new) {
                    // The usual case: one shift between the two values' places
                    // instead of a removal and an insertion, the same order.
                    let replaced = replace(&mut self.sorted[i], count, old, new);
                    self.window[i][self.next] = new;
                    if !replaced {
                        // As below: a copy out of step is rebuilt, not trusted.
                        self.rebuild(i);
                    }
                    continue;
                }
                if is_nan(old) {
                    self.nans[i] -= 1;
                } else if let Some(fewer) = remove(&mut self.sorted[i], count, old) {
                    count = fewer;
                } else {
                    // Cannot happen (every non-NaN value of the ring is in the
                    // copy); should it, the copy is rebuilt rather than trusted.
                    self.window[i][self.next] = new;
                    self.rebuild(i);
                    continue;
                }
            }
            if is_nan(new) {
                self.nans[i] += 1;
            } else {
                insert(&mut self.sorted[i], count, new);
            }
            self.window[i][self.next] = new;
        }
        self.next = (self.next + 1) % WINDOW;
        self.len = (self.len + 1).min(WINDOW);
        flagged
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
        if self.len < WINDOW {
            return None;
        }
        let to_sigma = constant::<T>(MAD_TO_SIGMA);
        for i in 0..self.nans.len() {
            if let Some((median, floor)) = self.median_and_mad_floor(i) {
                // MAD ≥ floor, so a finite εᵢ within k·1.4826·floor of the
                // median passes whatever the MAD is (rounding is monotone):
                // the MAD is formed only near the threshold.
                let distance = (eps[i] - median).abs();
                if eps[i].is_finite() && distance <= self.k * (floor * to_sigma) {
                    continue;
                }
            }
            let (median, mad) = self.median_and_mad(i);
            let scale = mad * to_sigma;
            if scale.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
                continue;
            }
            let distance = (eps[i] - median).abs();
            if distance > self.k * scale || !eps[i].is_finite() {
                return Some(Outlier {
                    index: i,
                    value: to_f64(eps[i]),
                    scale: to_f64(scale),
                    ratio: to_f64(distance / scale),
                });
            }
        }
        None
    }
}

impl<T: Scalar, N: Dim> InnovationCheck<T, N>
where
    DefaultAllocator: Allocator<N>,
{
    /// Sorts component i's ring afresh into its copy (after `push` has
    /// written the sample but before it advances `next` and `len`).
    fn rebuild(&mut self, i: usize) {
        let filled = (self.len + 1).min(WINDOW);
        let mut count = 0;
        self.nans[i] = 0;
        for k in 0..filled {
            let v = self.window[i][k];
            if is_nan(v) {
                self.nans[i] += 1;
            } else {
                insert(&mut self.sorted[i], count, v);
                count += 1;
            }
        }
    }

    /// The median of component i's full window and a floor of its MAD
    /// ([`mad_floor`]), from its sorted copy; `None` while the window holds a
    /// NaN or the median is not finite (where the deviations lose their order).
    fn median_and_mad_floor(&self, i: usize) -> Option<(T, T)> {
        let sorted = &self.sorted[i];
        let median = middle(sorted);
        if self.nans[i] > 0 || !median.is_finite() {
            return None;
        }
        Some((median, mad_floor(sorted, median)))
    }

    /// The median and MAD of component i's full window, from its sorted copy;
    /// the slow way while the window holds a NaN or the median is not finite
    /// (where the deviations lose their order).
    fn median_and_mad(&self, i: usize) -> (T, T) {
        let sorted = &self.sorted[i];
        if self.nans[i] > 0 {
            return median_and_mad(&self.window[i]);
        }
        let median = middle(sorted);
        if !median.is_finite() {
            return median_and_mad(&self.window[i]);
        }
        (median, sorted_mad(sorted, median))
    }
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
/// not there (nothing changed).
///
/// Both places are counts over the sorted entries, taken in one pass with
/// no dependence from one entry to the next (the compiler vectorises it),
/// where two bisections would be a chain of dependent loads.
fn replace<T: Scalar>(sorted: &mut [T; WINDOW], count: usize, old: T, new: T) -> bool {
    let (mut below_old, mut upto_new) = (0usize, 0usize);
    for &v in &sorted[..count] {
        below_old += usize::from(v < old);
        upto_new += usize::from(v <= new);
    }
    // The first entry not below `old` is the first equal to it, if any.
    let at = below_old;
    if at == count || sorted[at] != old {
        return false;
    }
    // `upto_new` entries are not above `new`: with `old` among them when
    // new ≥ old (new then goes last of them, old's slot gone), and with every
    // entry before `at` and none from `at` on otherwise.
    let to = upto_new;
    if new >= old {
        sorted.copy_within(at + 1..to, at);
        sorted[to - 1] = new;
    } else {
        sorted.copy_within(to..at, to + 1);
        sorted[to] = new;
    }
    true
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

/// Insertion sort: 64 values, no allocation, and NaN-free input (the samples
/// are checked finite before they reach the check).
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
                let fast = check.median_and_mad(i);
                let slow = median_and_mad(&check.window[i]);
                if check.nans[i] == 0 && slow.0.is_finite() {
                    // == treats -0 and +0 alike, the only freedom a different
                    // order of equal values leaves; the test uses |ε − median|.
                    assert!(
                        fast.0 == slow.0 && fast.1 == slow.1,
                        "step {step}: {fast:?} against {slow:?}"
                    );
                } else {
                    assert_eq!(fast.0.to_bits(), slow.0.to_bits(), "step {step}");
                }
                let mut expected: Vec<f64> = check.window[i]
                    .iter()
                    .copied()
                    .filter(|v| !v.is_nan())
                    .collect();
                expected.sort_by(f64::total_cmp);
                let kept = WINDOW - check.nans[i];
                assert_eq!(check.sorted[i][..kept].len(), expected.len());
                for (a, b) in check.sorted[i][..kept].iter().zip(&expected) {
                    assert!(a == b, "step {step}: sorted copy out of step");
                }
            }
        }
    }

    /// The check's decisions with the sorted copy and the MAD's floor are
    /// those of the plain sort: the same samples flagged, with the same
    /// ratios, on noise with glitches, at thresholds from well inside the
    /// noise (where the floor decides little) to six sigma.
    #[test]
    fn flags_are_those_of_the_plain_sort() {
        for k in [0.5, 1.0, 2.0, 6.0] {
            let mut rng = Pcg64::seed_from_u64(11);
            let mut check = InnovationCheck::<f64, nalgebra::Const<1>>::new(k).unwrap();
            let mut flagged = 0;
            for _ in 0..5_000 {
                let glitch = unit(&mut rng) < 0.005;
                let e = nalgebra::Vector1::new(
                    2.0 * unit(&mut rng) - 1.0 + if glitch { 50.0 } else { 0.0 },
                );
                let expected = (check.len == WINDOW).then(|| {
                    let (median, mad) = median_and_mad(&check.window[0]);
                    let scale = mad * MAD_TO_SIGMA;
                    (
                        (e[0] - median).abs() > k * scale,
                        (e[0] - median).abs() / scale,
                    )
                });
                let got = check.push(&e);
                if let Some((out, ratio)) = expected {
                    assert_eq!(got.is_some(), out, "k = {k}");
                    if let Some(o) = got {
                        assert_eq!(o.ratio.to_bits(), ratio.to_bits());
                        flagged += 1;
                    }
                }
            }
            assert!(
                flagged >= 10,
                "k = {k}: the glitches are flagged ({flagged})"
            );
        }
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
