//! Linear-in-parameters forms ẋ = f₀(x, u) + Φ(x, u) θ (theory §1).

use nalgebra::{SMatrix, SVector};

use crate::lyapunov::ensure_finite;
use crate::{Error, Scalar};

/// How the unknown parameters θ ∈ ℝᴾ enter the plant:
/// A(θ) = A₀ + Σᵢ θᵢ Aᵢ, B(θ) = B₀ + Σᵢ θᵢ Bᵢ, so that
/// ẋ = f₀(x, u) + Φ(x, u) θ with f₀ = A₀x + B₀u and Φ = [A₁x + B₁u, …, A_P x + B_P u].
///
/// The identifier and the laws are generic over this trait, so a new
/// parameterisation (full A and B, a masked subset, physical parameters) is one
/// implementation. Only [`regressor`](Self::regressor), [`known`](Self::known)
/// and [`matrices`](Self::matrices) are required; [`apply`](Self::apply) and
/// [`apply_transpose`](Self::apply_transpose) have defaults through the dense
/// regressor and are overridden where structure makes them cheaper.
///
/// ```
/// use adaptid_core::{FullMatrix, Parameterisation};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2, Vector4};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let theta = Vector4::new(0.0, 1.0, -4.0, -0.1); // vec A, row-major
/// let (x, u) = (Vector2::new(1.0, 2.0), Vector1::new(3.0));
/// let xdot = par.known(&x, &u) + par.apply(&x, &u, &theta);
/// assert_eq!(xdot, Matrix2::new(0.0, 1.0, -4.0, -0.1) * x + Vector2::new(0.0, 3.0));
/// // the structured products agree with the dense regressor
/// assert_eq!(par.apply(&x, &u, &theta), par.regressor(&x, &u) * theta);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
pub trait Parameterisation<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// f₀(x, u) = A₀x + B₀u, the part of the dynamics that is known.
    fn known(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SVector<T, N>;

    /// The regressor Φ(x, u) ∈ ℝᴺˣᴾ.
    fn regressor(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SMatrix<T, N, P>;

    /// A(θ) and B(θ).
    fn matrices(&self, theta: &SVector<T, P>) -> (SMatrix<T, N, N>, SMatrix<T, N, M>);

    /// Φ(x, u) θ.
    #[inline]
    fn apply(&self, x: &SVector<T, N>, u: &SVector<T, M>, theta: &SVector<T, P>) -> SVector<T, N> {
        self.regressor(x, u) * theta
    }

    /// Φ(x, u)ᵀ v.
    #[inline]
    fn apply_transpose(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        v: &SVector<T, N>,
    ) -> SVector<T, P> {
        self.regressor(x, u).tr_mul(v)
    }
}

/// The paper's parameterisation: every entry of A unknown, B known.
///
/// θ = vec(A) in row-major order, θ[i·N + j] = `A[i][j]`, so Φθ = Âx and
/// ΦᵀPε = vec(Pε xᵀ) (theory §1). `P` must equal `N·N`; a mismatch is a
/// compile-time error.
///
/// ```
/// use adaptid_core::{FullMatrix, Parameterisation};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
/// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
/// let a = Matrix2::new(1.0, 2.0, 3.0, 4.0);
/// let theta = FullMatrix::<f64, 2, 1, 4>::encode(&a);
/// assert_eq!(theta[1], 2.0); // A[0][1]
/// assert_eq!(FullMatrix::<f64, 2, 1, 4>::decode(&theta), a);
/// // Φᵀv = vec(v xᵀ)
/// let (x, v) = (Vector2::new(1.0, 2.0), Vector2::new(3.0, 5.0));
/// let g = par.apply_transpose(&x, &Vector1::new(0.0), &v);
/// assert_eq!(FullMatrix::<f64, 2, 1, 4>::decode(&g), v * x.transpose());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FullMatrix<T: Scalar, const N: usize, const M: usize, const P: usize> {
    b: SMatrix<T, N, M>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> FullMatrix<T, N, M, P> {
    const DIMENSIONS_AGREE: () = assert!(P == N * N, "FullMatrix needs P = N·N parameters");

    /// The full-matrix parameterisation with known input matrix `b`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] if an entry of `b` is not finite.
    pub fn new(b: SMatrix<T, N, M>) -> Result<Self, Error> {
        #[allow(clippy::let_unit_value)]
        let () = Self::DIMENSIONS_AGREE;
        ensure_finite("B", &b)?;
        Ok(Self { b })
    }

    /// The known input matrix B.
    pub fn b(&self) -> &SMatrix<T, N, M> {
        &self.b
    }

    /// θ = vec(A), row-major.
    pub fn encode(a: &SMatrix<T, N, N>) -> SVector<T, P> {
        #[allow(clippy::let_unit_value)]
        let () = Self::DIMENSIONS_AGREE;
        SVector::from_fn(|k, _| a[(k / N, k % N)])
    }

    /// A from θ = vec(A), row-major.
    pub fn decode(theta: &SVector<T, P>) -> SMatrix<T, N, N> {
        #[allow(clippy::let_unit_value)]
        let () = Self::DIMENSIONS_AGREE;
        SMatrix::from_fn(|i, j| theta[i * N + j])
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Parameterisation<T, N, M, P>
    for FullMatrix<T, N, M, P>
{
    #[inline]
    fn known(&self, _x: &SVector<T, N>, u: &SVector<T, M>) -> SVector<T, N> {
        self.b * u
    }

    fn regressor(&self, x: &SVector<T, N>, _u: &SVector<T, M>) -> SMatrix<T, N, P> {
        SMatrix::from_fn(|i, k| if k / N == i { x[k % N] } else { T::zero() })
    }

    fn matrices(&self, theta: &SVector<T, P>) -> (SMatrix<T, N, N>, SMatrix<T, N, M>) {
        (Self::decode(theta), self.b)
    }

    #[inline]
    fn apply(&self, x: &SVector<T, N>, _u: &SVector<T, M>, theta: &SVector<T, P>) -> SVector<T, N> {
        SVector::from_fn(|i, _| {
            let mut acc = T::zero();
            for j in 0..N {
                acc += theta[i * N + j] * x[j];
            }
            acc
        })
    }

    #[inline]
    fn apply_transpose(
        &self,
        x: &SVector<T, N>,
        _u: &SVector<T, M>,
        v: &SVector<T, N>,
    ) -> SVector<T, P> {
        SVector::from_fn(|k, _| v[k / N] * x[k % N])
    }
}
