//! Linear-in-parameters forms ẋ = f₀(x, u) + Φ(x, u) θ (theory §1).

use nalgebra::{SMatrix, SVector};

use crate::check::ensure_finite;
use crate::{AdaptationGain, Error, Scalar};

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
    ///
    /// ```
    /// use adaptid_core::{FullMatrix, Parameterisation};
    /// use nalgebra::{Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 2.0))?;
    /// // f₀ = Bu for the full matrix: B is known.
    /// assert_eq!(par.known(&Vector2::new(1.0, 1.0), &Vector1::new(3.0)), Vector2::new(0.0, 6.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn known(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SVector<T, N>;

    /// The regressor Φ(x, u) ∈ ℝᴺˣᴾ.
    ///
    /// ```
    /// use adaptid_core::{FullMatrix, Parameterisation};
    /// use nalgebra::{Matrix2x1, Matrix2x4, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// // Φ = I ⊗ xᵀ: each row of A multiplies x.
    /// let phi = par.regressor(&Vector2::new(1.0, 2.0), &Vector1::new(0.0));
    /// assert_eq!(phi, Matrix2x4::new(1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn regressor(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SMatrix<T, N, P>;

    /// A(θ) and B(θ).
    ///
    /// ```
    /// use adaptid_core::{param::Entry, Masked, Parameterisation};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1};
    /// let a0 = Matrix2::new(0.0, 1.0, -4.0, 0.0);
    /// let par = Masked::<f64, 2, 1, 1>::new(a0, Matrix2x1::new(0.0, 1.0), [Entry::A(1, 1)])?;
    /// let (a, b) = par.matrices(&Vector1::new(-0.4));
    /// assert_eq!((a, b), (Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0)));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn matrices(&self, theta: &SVector<T, P>) -> (SMatrix<T, N, N>, SMatrix<T, N, M>);

    /// Φ(x, u) θ.
    ///
    /// ```
    /// use adaptid_core::{FullAB, Parameterisation};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
    /// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.1), Matrix2x1::new(0.0, 2.0));
    /// let par = FullAB::<f64, 2, 1, 6>::new();
    /// let (x, u) = (Vector2::new(1.0, -1.0), Vector1::new(0.5));
    /// assert_eq!(par.apply(&x, &u, &FullAB::<f64, 2, 1, 6>::encode(&a, &b)), a * x + b * u);
    /// ```
    #[inline]
    fn apply(&self, x: &SVector<T, N>, u: &SVector<T, M>, theta: &SVector<T, P>) -> SVector<T, N> {
        self.regressor(x, u) * theta
    }

    /// Φ(x, u)ᵀ v.
    ///
    /// ```
    /// use adaptid_core::{FullAB, Parameterisation};
    /// use nalgebra::{Vector1, Vector2};
    /// let par = FullAB::<f64, 2, 1, 6>::new();
    /// let (x, u, v) = (Vector2::new(1.0, 2.0), Vector1::new(3.0), Vector2::new(0.5, -1.0));
    /// assert_eq!(par.apply_transpose(&x, &u, &v), par.regressor(&x, &u).transpose() * v);
    /// ```
    #[inline]
    fn apply_transpose(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        v: &SVector<T, N>,
    ) -> SVector<T, P> {
        self.regressor(x, u).tr_mul(v)
    }

    /// An upper bound on ‖Φ(x, u)‖₂², the squared spectral norm of the
    /// regressor, for the step guards of theory §7. The default is the squared
    /// Frobenius norm of [`regressor`](Self::regressor); the provided forms
    /// override it with the exact value, computed without forming Φ.
    ///
    /// ```
    /// use adaptid_core::{FullMatrix, Parameterisation};
    /// use nalgebra::{Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// // Φ = I ⊗ xᵀ, so ΦΦᵀ = |x|² I.
    /// assert_eq!(par.regressor_norm_squared(&Vector2::new(3.0, 4.0), &Vector1::new(9.0)), 25.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn regressor_norm_squared(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> T {
        self.regressor(x, u).norm_squared()
    }

    /// G = Φ(x, u) Γ Φ(x, u)ᵀ ∈ ℝᴺˣᴺ: with x and u held over a step, the
    /// Lyapunov law's θ̂̇ = ΓΦᵀPε moves Φθ̂ at the rate G·Pε, which is how the
    /// held online update advances Φθ̂ without θ̂ (docs/theory.md §10).
    ///
    /// The default builds G column by column from [`apply`](Self::apply) and
    /// [`apply_transpose`](Self::apply_transpose) (dense); [`FullMatrix`],
    /// [`FullAB`] and [`Masked`] return the scalar or diagonal form that a
    /// scalar or diagonal Γ gives them. Every form must equal ΦΓΦᵀ.
    ///
    /// ```
    /// use adaptid_core::{param::Gram, AdaptationGain, FullMatrix, Parameterisation};
    /// use nalgebra::{Matrix2x1, Vector1, Vector2};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let (x, u) = (Vector2::new(3.0, 4.0), Vector1::new(1.0));
    /// // Φ = I ⊗ xᵀ: ΦΓΦᵀ = γ|x|² I
    /// let g = par.gram(&x, &u, &AdaptationGain::scalar(2.0)?);
    /// assert_eq!(g, Gram::Scalar(50.0));
    /// let phi = par.regressor(&x, &u);
    /// assert_eq!(g.to_matrix(), phi * phi.transpose() * 2.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn gram(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        gain: &AdaptationGain<T, P>,
    ) -> Gram<T, N> {
        dense_gram(self, x, u, gain)
    }
}

/// ΦΓΦᵀ column by column, Φ(Γ(Φᵀeᵢ)), through the structured products.
fn dense_gram<T, Par, const N: usize, const M: usize, const P: usize>(
    par: &Par,
    x: &SVector<T, N>,
    u: &SVector<T, M>,
    gain: &AdaptationGain<T, P>,
) -> Gram<T, N>
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P> + ?Sized,
{
    let mut g = SMatrix::<T, N, N>::zeros();
    for i in 0..N {
        let mut e = SVector::<T, N>::zeros();
        e[i] = T::one();
        let column = par.apply(x, u, &gain.apply(&par.apply_transpose(x, u, &e)));
        g.set_column(i, &column);
    }
    Gram::Dense(g)
}

/// ΦΓΦᵀ for a Φ whose columns each have one nonzero entry, in row `row(k)`
/// with value `value(k)`: no two rows share a column, so a scalar or diagonal Γ
/// gives a diagonal G (Σₖ over row i's columns of γₖ·value(k)²).
#[inline]
fn one_per_column_gram<T: Scalar, const N: usize, const P: usize>(
    gain: &AdaptationGain<T, P>,
    row: impl Fn(usize) -> usize,
    value: impl Fn(usize) -> T,
) -> Option<Gram<T, N>> {
    let weight = |k: usize| match gain {
        AdaptationGain::Scalar(g) => *g,
        AdaptationGain::Diagonal(d) => d[k],
        AdaptationGain::Full { .. } => T::zero(),
    };
    match gain {
        AdaptationGain::Full { .. } => None,
        _ => {
            let mut d = SVector::<T, N>::zeros();
            for k in 0..P {
                let v = value(k);
                d[row(k)] += weight(k) * v * v;
            }
            Some(Gram::Diagonal(d))
        }
    }
}

/// A Gram matrix G = ΦΓΦᵀ ∈ ℝᴺˣᴺ in the cheapest form its structure allows,
/// from [`Parameterisation::gram`].
///
/// ```
/// use adaptid_core::param::Gram;
/// use nalgebra::{Matrix2, Vector2};
/// let v = Vector2::new(1.0, 2.0);
/// assert_eq!(Gram::Scalar(3.0).apply(&v), Vector2::new(3.0, 6.0));
/// assert_eq!(Gram::Diagonal(Vector2::new(1.0, 0.5)).apply(&v), Vector2::new(1.0, 1.0));
/// assert_eq!(Gram::Dense(Matrix2::new(0.0, 1.0, 1.0, 0.0)).apply(&v), Vector2::new(2.0, 1.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gram<T: Scalar, const N: usize> {
    /// G = g·I.
    Scalar(T),
    /// G = diag(d).
    Diagonal(SVector<T, N>),
    /// G as a dense matrix.
    Dense(SMatrix<T, N, N>),
}

impl<T: Scalar, const N: usize> Gram<T, N> {
    /// G v.
    ///
    /// ```
    /// use adaptid_core::param::Gram;
    /// use nalgebra::Vector2;
    /// assert_eq!(Gram::Scalar(0.5).apply(&Vector2::new(2.0, 4.0)), Vector2::new(1.0, 2.0));
    /// ```
    #[inline(always)]
    pub fn apply(&self, v: &SVector<T, N>) -> SVector<T, N> {
        match self {
            Self::Scalar(g) => v * *g,
            Self::Diagonal(d) => v.component_mul(d),
            Self::Dense(m) => m * v,
        }
    }

    /// G as a dense matrix.
    ///
    /// ```
    /// use adaptid_core::param::Gram;
    /// use nalgebra::{Matrix2, Vector2};
    /// assert_eq!(Gram::Diagonal(Vector2::new(1.0, 3.0)).to_matrix(), Matrix2::new(1.0, 0.0, 0.0, 3.0));
    /// ```
    pub fn to_matrix(&self) -> SMatrix<T, N, N> {
        match self {
            Self::Scalar(g) => SMatrix::identity() * *g,
            Self::Diagonal(d) => SMatrix::from_diagonal(d),
            Self::Dense(m) => *m,
        }
    }
}

/// The product of a row-major block of θ with `v`: row i is
/// Σⱼ θ[offset + i·C + j]·v[j]. It is Âx for the full-matrix forms (and B̂u for
/// the B block of [`FullAB`]) without forming Φ.
#[inline(always)]
fn row_major_times<T: Scalar, const N: usize, const C: usize, const P: usize>(
    theta: &SVector<T, P>,
    offset: usize,
    v: &SVector<T, C>,
) -> SVector<T, N> {
    SVector::from_fn(|i, _| {
        let mut acc = T::zero();
        for j in 0..C {
            acc += theta[offset + i * C + j] * v[j];
        }
        acc
    })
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
    /// ```
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::Matrix2x1;
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// assert_eq!(par.b(), &Matrix2x1::new(0.0, 1.0));
    /// assert!(FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, f64::NAN)).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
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
    ///
    /// ```
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::Matrix2x1;
    /// let b = Matrix2x1::new(0.0, 2.0);
    /// assert_eq!(FullMatrix::<f64, 2, 1, 4>::new(b)?.b(), &b);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn b(&self) -> &SMatrix<T, N, M> {
        &self.b
    }

    /// θ = vec(A), row-major.
    ///
    /// ```
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::{Matrix2, Vector4};
    /// let a = Matrix2::new(1.0, 2.0, 3.0, 4.0);
    /// assert_eq!(FullMatrix::<f64, 2, 1, 4>::encode(&a), Vector4::new(1.0, 2.0, 3.0, 4.0)); // row-major
    /// ```
    pub fn encode(a: &SMatrix<T, N, N>) -> SVector<T, P> {
        #[allow(clippy::let_unit_value)]
        let () = Self::DIMENSIONS_AGREE;
        SVector::from_fn(|k, _| a[(k / N, k % N)])
    }

    /// A from θ = vec(A), row-major.
    ///
    /// ```
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::{Matrix2, Vector4};
    /// assert_eq!(FullMatrix::<f64, 2, 1, 4>::decode(&Vector4::new(1.0, 2.0, 3.0, 4.0)), Matrix2::new(1.0, 2.0, 3.0, 4.0));
    /// ```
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
        row_major_times(theta, 0, x)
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

    #[inline]
    fn regressor_norm_squared(&self, x: &SVector<T, N>, _u: &SVector<T, M>) -> T {
        x.norm_squared()
    }

    /// Φ = I ⊗ xᵀ: ΦΓΦᵀ = γ|x|² I for Γ = γI, diagonal for a diagonal Γ.
    #[inline]
    fn gram(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        gain: &AdaptationGain<T, P>,
    ) -> Gram<T, N> {
        match gain {
            AdaptationGain::Scalar(g) => Gram::Scalar(*g * x.norm_squared()),
            _ => one_per_column_gram(gain, |k| k / N, |k| x[k % N])
                .unwrap_or_else(|| dense_gram(self, x, u, gain)),
        }
    }
}

/// Every entry of A and of B unknown: θ = (vec A, vec B), both row-major, so
/// `θ[i·N + j] = A[i][j]` and `θ[N·N + i·M + j] = B[i][j]`. `P` must equal
/// `N·N + N·M`; a mismatch is a compile-time error.
///
/// ```
/// use adaptid_core::{FullAB, Parameterisation};
/// use nalgebra::{Matrix2, Matrix2x1, SVector, Vector1, Vector2};
/// let par = FullAB::<f64, 2, 1, 6>::new();
/// let (a, b) = (Matrix2::new(0.0, 1.0, -4.0, -0.1), Matrix2x1::new(0.0, 2.0));
/// let theta = FullAB::<f64, 2, 1, 6>::encode(&a, &b);
/// let (x, u) = (Vector2::new(1.0, 2.0), Vector1::new(3.0));
/// assert_eq!(par.apply(&x, &u, &theta), a * x + b * u);
/// assert_eq!(par.matrices(&theta), (a, b));
/// assert_eq!(par.apply_transpose(&x, &u, &Vector2::new(1.0, 0.0)), par.regressor(&x, &u).tr_mul(&Vector2::new(1.0, 0.0)));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FullAB<T, const N: usize, const M: usize, const P: usize> {
    _scalar: core::marker::PhantomData<T>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Default for FullAB<T, N, M, P> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> FullAB<T, N, M, P> {
    const DIMENSIONS_AGREE: () = assert!(P == N * N + N * M, "FullAB needs P = N·N + N·M");

    /// The parameterisation with every entry of A and B unknown.
    ///
    /// ```
    /// use adaptid_core::{FullAB, Parameterisation};
    /// use nalgebra::{Vector1, Vector2};
    /// let par = FullAB::<f64, 2, 1, 6>::new();
    /// // Nothing is known: f₀ = 0.
    /// assert_eq!(par.known(&Vector2::new(1.0, 2.0), &Vector1::new(3.0)), Vector2::zeros());
    /// ```
    pub fn new() -> Self {
        #[allow(clippy::let_unit_value)]
        let () = Self::DIMENSIONS_AGREE;
        Self {
            _scalar: core::marker::PhantomData,
        }
    }

    /// θ = (vec A, vec B), row-major.
    ///
    /// ```
    /// use adaptid_core::FullAB;
    /// use nalgebra::{Matrix2, Matrix2x1, Vector6};
    /// let theta = FullAB::<f64, 2, 1, 6>::encode(&Matrix2::new(1.0, 2.0, 3.0, 4.0), &Matrix2x1::new(5.0, 6.0));
    /// assert_eq!(theta, Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0));
    /// ```
    pub fn encode(a: &SMatrix<T, N, N>, b: &SMatrix<T, N, M>) -> SVector<T, P> {
        #[allow(clippy::let_unit_value)]
        let () = Self::DIMENSIONS_AGREE;
        SVector::from_fn(|k, _| {
            if k < N * N {
                a[(k / N, k % N)]
            } else {
                let k = k - N * N;
                b[(k / M, k % M)]
            }
        })
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Parameterisation<T, N, M, P>
    for FullAB<T, N, M, P>
{
    #[inline]
    fn known(&self, _x: &SVector<T, N>, _u: &SVector<T, M>) -> SVector<T, N> {
        SVector::zeros()
    }

    fn regressor(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SMatrix<T, N, P> {
        SMatrix::from_fn(|i, k| {
            if k < N * N {
                if k / N == i {
                    x[k % N]
                } else {
                    T::zero()
                }
            } else {
                let k = k - N * N;
                if k / M == i {
                    u[k % M]
                } else {
                    T::zero()
                }
            }
        })
    }

    fn matrices(&self, theta: &SVector<T, P>) -> (SMatrix<T, N, N>, SMatrix<T, N, M>) {
        (
            SMatrix::from_fn(|i, j| theta[i * N + j]),
            SMatrix::from_fn(|i, j| theta[N * N + i * M + j]),
        )
    }

    #[inline]
    fn apply(&self, x: &SVector<T, N>, u: &SVector<T, M>, theta: &SVector<T, P>) -> SVector<T, N> {
        row_major_times(theta, 0, x) + row_major_times(theta, N * N, u)
    }

    #[inline]
    fn apply_transpose(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        v: &SVector<T, N>,
    ) -> SVector<T, P> {
        SVector::from_fn(|k, _| {
            if k < N * N {
                v[k / N] * x[k % N]
            } else {
                let k = k - N * N;
                v[k / M] * u[k % M]
            }
        })
    }

    #[inline]
    fn regressor_norm_squared(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> T {
        // Φ = [I ⊗ xᵀ, I ⊗ uᵀ]: ΦΦᵀ = (|x|² + |u|²) I.
        x.norm_squared() + u.norm_squared()
    }

    /// Φ = [I ⊗ xᵀ, I ⊗ uᵀ]: ΦΓΦᵀ = γ(|x|² + |u|²) I for Γ = γI, diagonal for
    /// a diagonal Γ.
    #[inline]
    fn gram(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        gain: &AdaptationGain<T, P>,
    ) -> Gram<T, N> {
        match gain {
            AdaptationGain::Scalar(g) => Gram::Scalar(*g * (x.norm_squared() + u.norm_squared())),
            _ => one_per_column_gram(
                gain,
                |k| if k < N * N { k / N } else { (k - N * N) / M },
                |k| {
                    if k < N * N {
                        x[k % N]
                    } else {
                        u[(k - N * N) % M]
                    }
                },
            )
            .unwrap_or_else(|| dense_gram(self, x, u, gain)),
        }
    }
}

/// Which matrix an unknown entry of a [`Masked`] parameterisation belongs to.
///
/// ```
/// use adaptid_core::param::Entry;
/// // `A[1][0]` and `B[1][0]` of a 2-state, 1-input plant, indices from 0.
/// let unknown = [Entry::A(1, 0), Entry::B(1, 0)];
/// assert_ne!(unknown[0], unknown[1]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    /// `A[row][col]`.
    A(usize, usize),
    /// `B[row][col]`.
    B(usize, usize),
}

/// Chosen entries of A and B unknown, every other entry fixed at a known value.
///
/// θₖ is the value of the k-th listed entry; the known matrices' values at the
/// listed entries are ignored. Built with [`Masked::new`], which checks that
/// there are exactly `P` distinct, in-range entries.
///
/// ```
/// use adaptid_core::{param::Entry, Masked, Parameterisation};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
/// // Kinematic row [0 1] known; the dynamics row unknown.
/// let a0 = Matrix2::new(0.0, 1.0, 0.0, 0.0);
/// let b0 = Matrix2x1::new(0.0, 1.0);
/// let par = Masked::<f64, 2, 1, 2>::new(a0, b0, [Entry::A(1, 0), Entry::A(1, 1)])?;
/// let theta = nalgebra::Vector2::new(-4.0, -0.1);
/// let (x, u) = (Vector2::new(1.0, 2.0), Vector1::new(3.0));
/// let a = Matrix2::new(0.0, 1.0, -4.0, -0.1);
/// assert_eq!(par.known(&x, &u) + par.apply(&x, &u, &theta), a * x + b0 * u);
/// assert_eq!(par.matrices(&theta).0, a);
/// assert!(Masked::<f64, 2, 1, 2>::new(a0, b0, [Entry::A(1, 0), Entry::A(1, 0)]).is_err());
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Masked<T: Scalar, const N: usize, const M: usize, const P: usize> {
    a0: SMatrix<T, N, N>,
    b0: SMatrix<T, N, M>,
    entries: [Entry; P],
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Masked<T, N, M, P> {
    /// Known matrices `a0`, `b0` and the `P` unknown entries, in θ's order.
    ///
    /// ```
    /// use adaptid_core::{param::Entry, Error, Masked};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// // Kinematics known (ẋ₁ = x₂), the dynamics row and the input gain unknown.
    /// let (a0, b0) = (Matrix2::new(0.0, 1.0, 0.0, 0.0), Matrix2x1::zeros());
    /// let par = Masked::<f64, 2, 1, 3>::new(a0, b0, [Entry::A(1, 0), Entry::A(1, 1), Entry::B(1, 0)])?;
    /// assert_eq!(par.entries().len(), 3);
    /// let outside = Masked::<f64, 2, 1, 1>::new(a0, b0, [Entry::A(2, 0)]);
    /// assert!(matches!(outside, Err(Error::InvalidEntry { index: 0, .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InvalidEntry`] for an entry outside the matrix or listed twice;
    /// [`Error::NonFinite`] for a non-finite known value.
    pub fn new(
        mut a0: SMatrix<T, N, N>,
        mut b0: SMatrix<T, N, M>,
        entries: [Entry; P],
    ) -> Result<Self, Error> {
        for (k, e) in entries.iter().enumerate() {
            let (r, c, cols) = match *e {
                Entry::A(r, c) => (r, c, N),
                Entry::B(r, c) => (r, c, M),
            };
            if r >= N || c >= cols {
                return Err(Error::InvalidEntry {
                    index: k,
                    reason: "outside the matrix",
                });
            }
            if entries[..k].contains(e) {
                return Err(Error::InvalidEntry {
                    index: k,
                    reason: "listed twice",
                });
            }
            // The known part must not count an unknown entry twice.
            match *e {
                Entry::A(r, c) => a0[(r, c)] = T::zero(),
                Entry::B(r, c) => b0[(r, c)] = T::zero(),
            }
        }
        ensure_finite("A₀", &a0)?;
        ensure_finite("B₀", &b0)?;
        Ok(Self { a0, b0, entries })
    }

    /// The unknown entries, in θ's order.
    ///
    /// ```
    /// use adaptid_core::{param::Entry, Masked};
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let par = Masked::<f64, 2, 1, 1>::new(Matrix2::zeros(), Matrix2x1::zeros(), [Entry::B(1, 0)])?;
    /// assert_eq!(par.entries(), &[Entry::B(1, 0)]);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn entries(&self) -> &[Entry; P] {
        &self.entries
    }

    /// θ read off full matrices A and B at the unknown entries.
    ///
    /// ```
    /// use adaptid_core::{param::Entry, Masked};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector2};
    /// let par = Masked::<f64, 2, 1, 2>::new(Matrix2::zeros(), Matrix2x1::zeros(), [Entry::A(1, 0), Entry::B(1, 0)])?;
    /// let theta = par.encode(&Matrix2::new(0.0, 1.0, -4.0, -0.1), &Matrix2x1::new(0.0, 2.0));
    /// assert_eq!(theta, Vector2::new(-4.0, 2.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn encode(&self, a: &SMatrix<T, N, N>, b: &SMatrix<T, N, M>) -> SVector<T, P> {
        SVector::from_fn(|k, _| match self.entries[k] {
            Entry::A(r, c) => a[(r, c)],
            Entry::B(r, c) => b[(r, c)],
        })
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Parameterisation<T, N, M, P>
    for Masked<T, N, M, P>
{
    #[inline]
    fn known(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SVector<T, N> {
        self.a0 * x + self.b0 * u
    }

    fn regressor(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SMatrix<T, N, P> {
        let mut phi = SMatrix::<T, N, P>::zeros();
        for (k, e) in self.entries.iter().enumerate() {
            match *e {
                Entry::A(r, c) => phi[(r, k)] = x[c],
                Entry::B(r, c) => phi[(r, k)] = u[c],
            }
        }
        phi
    }

    fn matrices(&self, theta: &SVector<T, P>) -> (SMatrix<T, N, N>, SMatrix<T, N, M>) {
        let (mut a, mut b) = (self.a0, self.b0);
        for (k, e) in self.entries.iter().enumerate() {
            match *e {
                Entry::A(r, c) => a[(r, c)] = theta[k],
                Entry::B(r, c) => b[(r, c)] = theta[k],
            }
        }
        (a, b)
    }

    #[inline]
    fn apply(&self, x: &SVector<T, N>, u: &SVector<T, M>, theta: &SVector<T, P>) -> SVector<T, N> {
        let mut out = SVector::zeros();
        for (k, e) in self.entries.iter().enumerate() {
            match *e {
                Entry::A(r, c) => out[r] += theta[k] * x[c],
                Entry::B(r, c) => out[r] += theta[k] * u[c],
            }
        }
        out
    }

    #[inline]
    fn apply_transpose(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        v: &SVector<T, N>,
    ) -> SVector<T, P> {
        SVector::from_fn(|k, _| match self.entries[k] {
            Entry::A(r, c) => v[r] * x[c],
            Entry::B(r, c) => v[r] * u[c],
        })
    }

    /// Each column of Φ has one nonzero entry, so ΦΦᵀ is diagonal and its
    /// largest entry is ‖Φ‖₂².
    fn regressor_norm_squared(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> T {
        let mut rows = SVector::<T, N>::zeros();
        for e in &self.entries {
            match *e {
                Entry::A(r, c) => rows[r] += x[c] * x[c],
                Entry::B(r, c) => rows[r] += u[c] * u[c],
            }
        }
        rows.max()
    }

    /// Each column of Φ has one nonzero entry: ΦΓΦᵀ is diagonal for a scalar
    /// or diagonal Γ.
    #[inline]
    fn gram(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        gain: &AdaptationGain<T, P>,
    ) -> Gram<T, N> {
        let at = |k: usize| match self.entries[k] {
            Entry::A(r, c) => (r, x[c]),
            Entry::B(r, c) => (r, u[c]),
        };
        one_per_column_gram(gain, |k| at(k).0, |k| at(k).1)
            .unwrap_or_else(|| dense_gram(self, x, u, gain))
    }
}

/// The general affine form of theory §1: A(θ) = A₀ + Σᵢ θᵢ Aᵢ, B(θ) = B₀ + Σᵢ θᵢ Bᵢ,
/// from user-given matrices. Physical parameterisations (the gyroscope's
/// θ = (ω_x², ω_y², ω_xy, d_xx, d_yy, d_xy, Ω_z)) are built on it.
///
/// ```
/// use adaptid_core::{Affine, Parameterisation};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
/// // ẍ = −k x − c ẋ + u with θ = (k, c).
/// let a0 = Matrix2::new(0.0, 1.0, 0.0, 0.0);
/// let b0 = Matrix2x1::new(0.0, 1.0);
/// let ak = Matrix2::new(0.0, 0.0, -1.0, 0.0);
/// let ac = Matrix2::new(0.0, 0.0, 0.0, -1.0);
/// let par = Affine::new(a0, b0, [ak, ac], [Matrix2x1::zeros(); 2])?;
/// let theta = Vector2::new(4.0, 0.1);
/// let (x, u) = (Vector2::new(1.0, 2.0), Vector1::new(3.0));
/// let a = Matrix2::new(0.0, 1.0, -4.0, -0.1);
/// assert!((par.known(&x, &u) + par.apply(&x, &u, &theta) - (a * x + b0 * u)).amax() < 1e-15);
/// assert_eq!(par.regressor(&x, &u).column(0).into_owned(), ak * x);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Affine<T: Scalar, const N: usize, const M: usize, const P: usize> {
    a0: SMatrix<T, N, N>,
    b0: SMatrix<T, N, M>,
    a: [SMatrix<T, N, N>; P],
    b: [SMatrix<T, N, M>; P],
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Affine<T, N, M, P> {
    /// A₀, B₀ and the direction matrices Aᵢ, Bᵢ of each parameter.
    ///
    /// ```
    /// use adaptid_core::{Affine, Parameterisation};
    /// use nalgebra::{Matrix2, Matrix2x1, Vector2};
    /// // q̈ = −k q + g u with θ = (k, g): k enters A, g enters B.
    /// let par = Affine::new(
    ///     Matrix2::new(0.0, 1.0, 0.0, 0.0), Matrix2x1::zeros(),
    ///     [Matrix2::new(0.0, 0.0, -1.0, 0.0), Matrix2::zeros()],
    ///     [Matrix2x1::zeros(), Matrix2x1::new(0.0, 1.0)],
    /// )?;
    /// let (a, b) = par.matrices(&Vector2::new(4.0, 0.5));
    /// assert_eq!((a[(1, 0)], b[1]), (-4.0, 0.5));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite entry in any matrix.
    pub fn new(
        a0: SMatrix<T, N, N>,
        b0: SMatrix<T, N, M>,
        a: [SMatrix<T, N, N>; P],
        b: [SMatrix<T, N, M>; P],
    ) -> Result<Self, Error> {
        ensure_finite("A₀", &a0)?;
        ensure_finite("B₀", &b0)?;
        for ai in &a {
            ensure_finite("Aᵢ", ai)?;
        }
        for bi in &b {
            ensure_finite("Bᵢ", bi)?;
        }
        Ok(Self { a0, b0, a, b })
    }

    /// A₀ and B₀.
    ///
    /// ```
    /// use adaptid_core::Affine;
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let a0 = Matrix2::new(0.0, 1.0, 0.0, 0.0);
    /// let par = Affine::new(a0, Matrix2x1::new(0.0, 1.0), [Matrix2::new(0.0, 0.0, -1.0, 0.0)], [Matrix2x1::zeros()])?;
    /// assert_eq!(par.known_matrices(), (&a0, &Matrix2x1::new(0.0, 1.0)));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn known_matrices(&self) -> (&SMatrix<T, N, N>, &SMatrix<T, N, M>) {
        (&self.a0, &self.b0)
    }

    /// The direction matrices (Aᵢ, Bᵢ) of parameter `i`, if `i < P`.
    ///
    /// ```
    /// use adaptid_core::Affine;
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let ak = Matrix2::new(0.0, 0.0, -1.0, 0.0);
    /// let par = Affine::new(Matrix2::zeros(), Matrix2x1::zeros(), [ak], [Matrix2x1::new(0.0, 1.0)])?;
    /// assert_eq!(par.direction(0), Some((&ak, &Matrix2x1::new(0.0, 1.0))));
    /// assert_eq!(par.direction(1), None);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn direction(&self, i: usize) -> Option<(&SMatrix<T, N, N>, &SMatrix<T, N, M>)> {
        Some((self.a.get(i)?, self.b.get(i)?))
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Parameterisation<T, N, M, P>
    for Affine<T, N, M, P>
{
    #[inline]
    fn known(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SVector<T, N> {
        self.a0 * x + self.b0 * u
    }

    fn regressor(&self, x: &SVector<T, N>, u: &SVector<T, M>) -> SMatrix<T, N, P> {
        let mut phi = SMatrix::<T, N, P>::zeros();
        for i in 0..P {
            phi.set_column(i, &(self.a[i] * x + self.b[i] * u));
        }
        phi
    }

    fn matrices(&self, theta: &SVector<T, P>) -> (SMatrix<T, N, N>, SMatrix<T, N, M>) {
        let (mut a, mut b) = (self.a0, self.b0);
        for i in 0..P {
            a += self.a[i] * theta[i];
            b += self.b[i] * theta[i];
        }
        (a, b)
    }

    #[inline]
    fn apply_transpose(
        &self,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        v: &SVector<T, N>,
    ) -> SVector<T, P> {
        SVector::from_fn(|i, _| v.dot(&(self.a[i] * x + self.b[i] * u)))
    }
}
