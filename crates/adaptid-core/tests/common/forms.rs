//! Random parameterisations of every kind, so that a property stated for "any
//! parameterisation" is checked on all four (`FullMatrix`, `FullAB`, `Masked`
//! with random distinct entries, `Affine` with random directions), and
//! deliberately wrong ones for the negative controls of those checks.
//!
//! A [`Form`] is the random structure of a parameterisation (which entries are
//! unknown, which directions θ moves A and B along); [`Form::build`] turns it and
//! a plant (A, B) into the parameterisation and the θ with A(θ) = A, B(θ) = B.

use adaptid_core::param::Entry;
use adaptid_core::{Affine, FullAB, FullMatrix, Masked, Parameterisation};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use std::fmt::Debug;

use super::matrix;

/// An upper bound on ‖Φ(x, u)‖₂ over |x| ≤ x̄, |u| ≤ ū (the trajectory checks
/// choose their step from it).
pub trait RegressorBound {
    /// The bound for |x| ≤ `x_bar`, |u| ≤ `u_bar`.
    fn regressor_bound(&self, x_bar: f64, u_bar: f64) -> f64;
}

impl<const N: usize, const M: usize, const P: usize> RegressorBound for FullMatrix<f64, N, M, P> {
    /// Φ = I ⊗ xᵀ, so ΦΦᵀ = |x|² I: ‖Φ‖₂ = |x|.
    fn regressor_bound(&self, x_bar: f64, _u_bar: f64) -> f64 {
        x_bar
    }
}

impl<const N: usize, const M: usize, const P: usize> RegressorBound for FullAB<f64, N, M, P> {
    /// Φ = [I ⊗ xᵀ, I ⊗ uᵀ], so ΦΦᵀ = (|x|² + |u|²) I.
    fn regressor_bound(&self, x_bar: f64, u_bar: f64) -> f64 {
        x_bar.hypot(u_bar)
    }
}

impl<const N: usize, const M: usize, const P: usize> RegressorBound for Masked<f64, N, M, P> {
    /// Distinct entries pick distinct columns of the `FullAB` regressor, so
    /// ‖Φ‖₂ is at most that of the `FullAB` one.
    fn regressor_bound(&self, x_bar: f64, u_bar: f64) -> f64 {
        x_bar.hypot(u_bar)
    }
}

impl<const N: usize, const M: usize, const P: usize> RegressorBound for Affine<f64, N, M, P> {
    /// ‖Φ‖₂ ≤ ‖Φ‖_F = (Σᵢ |Aᵢx + Bᵢu|²)^½ ≤ (Σᵢ (‖Aᵢ‖_F x̄ + ‖Bᵢ‖_F ū)²)^½.
    fn regressor_bound(&self, x_bar: f64, u_bar: f64) -> f64 {
        (0..P)
            .map(|i| {
                let (a, b) = self.direction(i).expect("i < P");
                (a.norm() * x_bar + b.norm() * u_bar).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    }
}

/// The random structure of a parameterisation.
pub trait Form<const N: usize, const M: usize, const P: usize>: Clone + Debug {
    /// The parameterisation it builds.
    type Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
        + RegressorBound
        + Clone
        + Debug;
    /// The parameterisation and θ with A(θ) = `a`, B(θ) = `b` (for `Affine` up
    /// to the rounding of A₀ + Σθᵢ Aᵢ: use [`Parameterisation::matrices`] of the
    /// result as the plant).
    fn build(&self, a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, M>)
        -> (Self::Par, SVector<f64, P>);
}

/// Every entry of A unknown, B known (P = N²).
#[derive(Debug, Clone, Copy)]
pub struct FullMatrixForm;

impl<const N: usize, const M: usize, const P: usize> Form<N, M, P> for FullMatrixForm {
    type Par = FullMatrix<f64, N, M, P>;
    fn build(
        &self,
        a: &SMatrix<f64, N, N>,
        b: &SMatrix<f64, N, M>,
    ) -> (Self::Par, SVector<f64, P>) {
        (
            FullMatrix::new(*b).expect("finite B"),
            FullMatrix::<f64, N, M, P>::encode(a),
        )
    }
}

/// Every entry of A and B unknown (P = N² + NM).
#[derive(Debug, Clone, Copy)]
pub struct FullAbForm;

impl<const N: usize, const M: usize, const P: usize> Form<N, M, P> for FullAbForm {
    type Par = FullAB<f64, N, M, P>;
    fn build(
        &self,
        a: &SMatrix<f64, N, N>,
        b: &SMatrix<f64, N, M>,
    ) -> (Self::Par, SVector<f64, P>) {
        (FullAB::new(), FullAB::<f64, N, M, P>::encode(a, b))
    }
}

/// P distinct entries of A and B unknown, in a random order; the others known.
#[derive(Debug, Clone, Copy)]
pub struct MaskedForm<const P: usize> {
    /// The unknown entries, in θ's order.
    pub entries: [Entry; P],
}

impl<const N: usize, const M: usize, const P: usize> Form<N, M, P> for MaskedForm<P> {
    type Par = Masked<f64, N, M, P>;
    fn build(
        &self,
        a: &SMatrix<f64, N, N>,
        b: &SMatrix<f64, N, M>,
    ) -> (Self::Par, SVector<f64, P>) {
        let par = Masked::new(*a, *b, self.entries).expect("distinct in-range entries");
        let theta = par.encode(a, b);
        (par, theta)
    }
}

/// Random directions Aᵢ, Bᵢ and a random θ; A₀, B₀ are what is left of the plant.
#[derive(Debug, Clone, Copy)]
pub struct AffineForm<const N: usize, const M: usize, const P: usize> {
    /// Aᵢ.
    pub a: [SMatrix<f64, N, N>; P],
    /// Bᵢ.
    pub b: [SMatrix<f64, N, M>; P],
    /// θ.
    pub theta: SVector<f64, P>,
}

impl<const N: usize, const M: usize, const P: usize> Form<N, M, P> for AffineForm<N, M, P> {
    type Par = Affine<f64, N, M, P>;
    fn build(
        &self,
        a: &SMatrix<f64, N, N>,
        b: &SMatrix<f64, N, M>,
    ) -> (Self::Par, SVector<f64, P>) {
        let (mut a0, mut b0) = (*a, *b);
        for i in 0..P {
            a0 -= self.a[i] * self.theta[i];
            b0 -= self.b[i] * self.theta[i];
        }
        let par = Affine::new(a0, b0, self.a, self.b).expect("finite matrices");
        (par, self.theta)
    }
}

/// The full-matrix form (no randomness of its own).
pub fn full_matrix<const N: usize, const M: usize, const P: usize>(
) -> impl Strategy<Value = FullMatrixForm> {
    Just(FullMatrixForm)
}

/// The full A-and-B form (no randomness of its own).
pub fn full_ab<const N: usize, const M: usize, const P: usize>() -> impl Strategy<Value = FullAbForm>
{
    Just(FullAbForm)
}

/// P distinct entries out of the N² + NM of A and B, in random order.
pub fn masked<const N: usize, const M: usize, const P: usize>(
) -> impl Strategy<Value = MaskedForm<P>> {
    let all: Vec<usize> = (0..N * N + N * M).collect();
    proptest::sample::subsequence(all, P)
        .prop_shuffle()
        .prop_map(|picked| MaskedForm {
            entries: core::array::from_fn(|k| {
                let i = picked[k];
                if i < N * N {
                    Entry::A(i / N, i % N)
                } else {
                    let i = i - N * N;
                    Entry::B(i / M, i % M)
                }
            }),
        })
}

/// Directions with entries uniform in [−1, 1), θ uniform in [−2, 2)ᴾ.
pub fn affine<const N: usize, const M: usize, const P: usize>(
) -> impl Strategy<Value = AffineForm<N, M, P>> {
    (
        proptest::collection::vec(matrix::<N, N>(-1.0, 1.0), P),
        proptest::collection::vec(matrix::<N, M>(-1.0, 1.0), P),
        super::vector::<P>(-2.0, 2.0),
    )
        .prop_map(|(a, b, theta)| AffineForm {
            a: core::array::from_fn(|i| a[i]),
            b: core::array::from_fn(|i| b[i]),
            theta,
        })
}

/// Φ with every product of a sum taken in absolute value: column i is
/// |Aᵢ||x| + |Bᵢ||u| (entrywise), from the regressor's linearity in (x, u).
/// The rounding of anything computed from Φ is relative to this, not to |Φ|
/// (an `Affine` column Aᵢx + Bᵢu may cancel).
pub fn abs_regressor<Par, const N: usize, const M: usize, const P: usize>(
    par: &Par,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
) -> SMatrix<f64, N, P>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    let (zx, zu) = (SVector::<f64, N>::zeros(), SVector::<f64, M>::zeros());
    let mut out = SMatrix::<f64, N, P>::zeros();
    for j in 0..N {
        let mut e = zx;
        e[j] = 1.0;
        out += par.regressor(&e, &zu).abs() * x[j].abs();
    }
    for j in 0..M {
        let mut e = zu;
        e[j] = 1.0;
        out += par.regressor(&zx, &e).abs() * u[j].abs();
    }
    out
}

/// Where a [`Shifted`] parameterisation goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slip {
    /// Nothing: the inner parameterisation as it is (the control's baseline).
    Nowhere,
    /// `apply` reads θ with its index shifted by one: Σₖ θ₍ₖ₊₁₎ mod P · Φ₍:,ₖ₎.
    Apply,
    /// `apply_transpose` returns Φᵀv with its index shifted by one.
    Transpose,
    /// `regressor` has its columns shifted by one (`apply`, `apply_transpose`
    /// and `matrices` stay right).
    Regressor,
    /// `matrices` reads θ with its index shifted by one.
    Matrices,
}

/// A parameterisation with one deliberate index shift: the kind of bug a
/// hand-written structured product can have. Everything else is the inner one.
#[derive(Debug, Clone)]
pub struct Shifted<Par> {
    /// The correct parameterisation.
    pub inner: Par,
    /// Which method is wrong.
    pub slip: Slip,
}

/// v₍ₖ₊₁₎ mod P at k.
fn rotate<const P: usize>(v: &SVector<f64, P>) -> SVector<f64, P> {
    SVector::from_fn(|k, _| v[(k + 1) % P])
}

impl<Par, const N: usize, const M: usize, const P: usize>
    Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>
    for Shifted<Par>
where
    Par: Parameterisation<f64, nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>>,
{
    fn shape(&self) -> (nalgebra::Const<N>, nalgebra::Const<M>, nalgebra::Const<P>) {
        self.inner.shape()
    }

    fn known(&self, x: &SVector<f64, N>, u: &SVector<f64, M>) -> SVector<f64, N> {
        self.inner.known(x, u)
    }

    fn regressor(&self, x: &SVector<f64, N>, u: &SVector<f64, M>) -> SMatrix<f64, N, P> {
        let phi = self.inner.regressor(x, u);
        if self.slip == Slip::Regressor {
            SMatrix::from_fn(|r, k| phi[(r, (k + 1) % P)])
        } else {
            phi
        }
    }

    fn matrices(&self, theta: &SVector<f64, P>) -> (SMatrix<f64, N, N>, SMatrix<f64, N, M>) {
        if self.slip == Slip::Matrices {
            self.inner.matrices(&rotate(theta))
        } else {
            self.inner.matrices(theta)
        }
    }

    fn apply(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, M>,
        theta: &SVector<f64, P>,
    ) -> SVector<f64, N> {
        if self.slip == Slip::Apply {
            self.inner.apply(x, u, &rotate(theta))
        } else {
            self.inner.apply(x, u, theta)
        }
    }

    fn apply_transpose(
        &self,
        x: &SVector<f64, N>,
        u: &SVector<f64, M>,
        v: &SVector<f64, N>,
    ) -> SVector<f64, P> {
        let g = self.inner.apply_transpose(x, u, v);
        if self.slip == Slip::Transpose {
            rotate(&g)
        } else {
            g
        }
    }
}

impl<Par: RegressorBound> RegressorBound for Shifted<Par> {
    /// A column shift leaves ‖Φ‖₂ as it was.
    fn regressor_bound(&self, x_bar: f64, u_bar: f64) -> f64 {
        self.inner.regressor_bound(x_bar, u_bar)
    }
}
