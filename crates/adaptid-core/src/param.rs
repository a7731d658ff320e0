//! Linear-in-parameters forms ẋ = f₀(x, u) + Φ(x, u) θ (theory §1).

use nalgebra::{Const, DefaultAllocator, Dim, OMatrix, OVector, SMatrix, U1};

use crate::check::{ensure_finite, ensure_size, ensure_square};
use crate::dims::{dimension, Shapes};
use crate::law::AdaptationGain;
use crate::{Error, Scalar};

/// How the unknown parameters θ ∈ ℝᴾ enter the plant:
/// A(θ) = A₀ + Σᵢ θᵢ Aᵢ, B(θ) = B₀ + Σᵢ θᵢ Bᵢ, so that
/// ẋ = f₀(x, u) + Φ(x, u) θ with f₀ = A₀x + B₀u and Φ = [A₁x + B₁u, …, A_P x + B_P u].
///
/// The identifier and the laws are generic over this trait, so a new
/// parameterisation (full A and B, a masked subset, physical parameters) is one
/// implementation. The sizes are nalgebra dimensions ([`crate::dims`]):
/// `Const<N>` for the static types at the crate root (`FullMatrix<T, N, M, P>`
/// and the others), `Dyn` for sizes known at run time. Only
/// [`shape`](Self::shape), [`regressor`](Self::regressor), [`known`](Self::known)
/// and [`matrices`](Self::matrices) are required; [`apply`](Self::apply) and
/// [`apply_transpose`](Self::apply_transpose) have defaults through the dense
/// regressor and are overridden where structure makes them cheaper.
///
/// At run-time sizes the arguments must have the lengths of
/// [`shape`](Self::shape) (another length panics, as nalgebra's products
/// do); the identifier checks every sample before it reaches them.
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
pub trait Parameterisation<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The dimensions (N, M, P): the states, the inputs and the parameters,
    /// so that generic code sizes its buffers from the parameterisation.
    ///
    /// ```
    /// use adaptid_core::{FullMatrix, Parameterisation};
    /// use nalgebra::{Dim, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// let (n, m, p) = par.shape();
    /// assert_eq!((n.value(), m.value(), p.value()), (2, 1, 4));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    fn shape(&self) -> (N, M, P);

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
    fn known(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> OVector<T, N>;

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
    fn regressor(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> OMatrix<T, N, P>;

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
    fn matrices(&self, theta: &OVector<T, P>) -> (OMatrix<T, N, N>, OMatrix<T, N, M>);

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
    fn apply(&self, x: &OVector<T, N>, u: &OVector<T, M>, theta: &OVector<T, P>) -> OVector<T, N> {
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
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        v: &OVector<T, N>,
    ) -> OVector<T, P> {
        self.regressor(x, u).tr_mul(v)
    }

    /// `out ← f₀(x, u) + Φ(x, u) θ`, the model part of the identifier's
    /// x̂̇, written into `out` (of N entries) so that a step at run-time sizes
    /// allocates nothing. The default forms [`known`](Self::known) and
    /// [`apply`](Self::apply) and adds them; the provided forms write in
    /// place, with the same sums.
    ///
    /// ```
    /// use adaptid_core::{param::FullMatrix, Parameterisation};
    /// use nalgebra::{DMatrix, DVector, Dyn};
    /// let par = FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::from_row_slice(2, 1, &[0.0, 1.0]))?;
    /// let (x, u) = (DVector::from_vec(vec![1.0, 2.0]), DVector::from_vec(vec![3.0]));
    /// let theta = DVector::from_vec(vec![0.0, 1.0, -2.0, -0.5]);
    /// let mut out = DVector::zeros(2);
    /// par.model_into(&x, &u, &theta, &mut out);
    /// assert_eq!(out, par.known(&x, &u) + par.apply(&x, &u, &theta));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn model_into(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        theta: &OVector<T, P>,
        out: &mut OVector<T, N>,
    ) {
        *out = self.known(x, u) + self.apply(x, u, theta);
    }

    /// `out ← Φ(x, u)ᵀ v`, [`apply_transpose`](Self::apply_transpose) written
    /// into `out` (of P entries). The default calls `apply_transpose`; the
    /// full-matrix and full-(A, B) forms write in place.
    ///
    /// ```
    /// use adaptid_core::{param::FullAB, Parameterisation};
    /// use nalgebra::{DVector, Dyn};
    /// let par = FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(2), Dyn(1))?;
    /// let (x, u, v) = (DVector::from_vec(vec![1.0, 2.0]), DVector::from_vec(vec![3.0]), DVector::from_vec(vec![0.5, -1.0]));
    /// let mut out = DVector::zeros(6);
    /// par.apply_transpose_into(&x, &u, &v, &mut out);
    /// assert_eq!(out, par.apply_transpose(&x, &u, &v));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn apply_transpose_into(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        v: &OVector<T, N>,
        out: &mut OVector<T, P>,
    ) {
        *out = self.apply_transpose(x, u, v);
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
    fn regressor_norm_squared(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> T {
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
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        gain: &AdaptationGain<T, P>,
    ) -> Gram<T, N> {
        dense_gram(self, x, u, gain)
    }
}

/// ΦΓΦᵀ column by column, Φ(Γ(Φᵀeᵢ)), through the structured products.
fn dense_gram<T, Par, N: Dim, M: Dim, P: Dim>(
    par: &Par,
    x: &OVector<T, N>,
    u: &OVector<T, M>,
    gain: &AdaptationGain<T, P>,
) -> Gram<T, N>
where
    T: Scalar,
    Par: Parameterisation<T, N, M, P> + ?Sized,
    DefaultAllocator: Shapes<N, M, P>,
{
    let (n, _) = x.shape_generic();
    let mut g = OMatrix::<T, N, N>::zeros_generic(n, n);
    let mut e = OVector::<T, N>::zeros_generic(n, U1);
    for i in 0..n.value() {
        e.fill(T::zero());
        e[i] = T::one();
        let column = par.apply(x, u, &gain.apply(&par.apply_transpose(x, u, &e)));
        g.set_column(i, &column);
    }
    Gram::Dense(g)
}

/// ΦΓΦᵀ for a Φ whose `p` columns each have one nonzero entry, in row
/// `row(k)` with value `value(k)`: no two rows share a column, so a scalar or
/// diagonal Γ gives a diagonal G (Σₖ over row i's columns of γₖ·value(k)²).
/// Out of line, so that the forms' scalar-gain G (a norm and a product)
/// inlines into the held update.
#[inline(never)]
fn one_per_column_gram<T: Scalar, N: Dim, P: Dim>(
    gain: &AdaptationGain<T, P>,
    n: N,
    p: usize,
    row: impl Fn(usize) -> usize,
    value: impl Fn(usize) -> T,
) -> Option<Gram<T, N>>
where
    DefaultAllocator: Shapes<N, N, P>,
{
    let weight = |k: usize| match gain {
        AdaptationGain::Scalar(g) => *g,
        AdaptationGain::Diagonal(d) => d[k],
        AdaptationGain::Full { .. } => T::zero(),
    };
    match gain {
        AdaptationGain::Full { .. } => None,
        _ => {
            let mut d = OVector::<T, N>::zeros_generic(n, U1);
            for k in 0..p {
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
#[derive(Debug, Clone, PartialEq)]
pub enum Gram<T: Scalar, N: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N> + nalgebra::allocator::Allocator<N, N>,
{
    /// G = g·I.
    Scalar(T),
    /// G = diag(d).
    Diagonal(OVector<T, N>),
    /// G as a dense matrix.
    Dense(OMatrix<T, N, N>),
}

/// A static-size Gram matrix is a plain value.
impl<T: Scalar, const N: usize> Copy for Gram<T, Const<N>> {}

impl<T: Scalar, N: Dim> Gram<T, N>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N> + nalgebra::allocator::Allocator<N, N>,
{
    /// G v.
    ///
    /// ```
    /// use adaptid_core::param::Gram;
    /// use nalgebra::Vector2;
    /// assert_eq!(Gram::Scalar(0.5).apply(&Vector2::new(2.0, 4.0)), Vector2::new(1.0, 2.0));
    /// ```
    #[inline(always)]
    pub fn apply(&self, v: &OVector<T, N>) -> OVector<T, N> {
        match self {
            Self::Scalar(g) => v * *g,
            Self::Diagonal(d) => v.component_mul(d),
            Self::Dense(m) => m * v,
        }
    }

    /// G as a dense `n × n` matrix.
    ///
    /// ```
    /// use adaptid_core::param::Gram;
    /// use nalgebra::{DMatrix, Dyn};
    /// let g: Gram<f64, Dyn> = Gram::Scalar(2.0);
    /// assert_eq!(g.to_matrix_of(Dyn(3)), DMatrix::identity(3, 3) * 2.0);
    /// ```
    pub fn to_matrix_of(&self, n: N) -> OMatrix<T, N, N> {
        match self {
            Self::Scalar(g) => OMatrix::<T, N, N>::identity_generic(n, n) * *g,
            Self::Diagonal(d) => OMatrix::from_diagonal(d),
            Self::Dense(m) => m.clone(),
        }
    }
}

impl<T: Scalar, const N: usize> Gram<T, Const<N>> {
    /// G as a dense matrix (a static size; [`to_matrix_of`](Self::to_matrix_of)
    /// at any size).
    ///
    /// ```
    /// use adaptid_core::param::Gram;
    /// use nalgebra::{Matrix2, Vector2};
    /// assert_eq!(Gram::Diagonal(Vector2::new(1.0, 3.0)).to_matrix(), Matrix2::new(1.0, 0.0, 0.0, 3.0));
    /// ```
    pub fn to_matrix(&self) -> SMatrix<T, N, N> {
        self.to_matrix_of(Const::<N>)
    }
}

/// The product of a row-major block of θ with `v`: row i is
/// Σⱼ θ[offset + i·C + j]·v[j]. It is Âx for the full-matrix forms (and B̂u for
/// the B block of [`FullAB`]) without forming Φ.
#[inline(always)]
fn row_major_times<T: Scalar, N: Dim, C: Dim, P: Dim>(
    n: N,
    theta: &OVector<T, P>,
    offset: usize,
    v: &OVector<T, C>,
) -> OVector<T, N>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>
        + nalgebra::allocator::Allocator<C>
        + nalgebra::allocator::Allocator<P>,
{
    let mut out = OVector::zeros_generic(n, U1);
    crate::linalg::add_row_dots(
        out.as_mut_slice(),
        &theta.as_slice()[offset..],
        v.as_slice(),
    );
    out
}

/// The paper's parameterisation: every entry of A unknown, B known.
///
/// θ = vec(A) in row-major order, θ[i·N + j] = `A[i][j]`, so Φθ = Âx and
/// ΦᵀPε = vec(Pε xᵀ) (theory §1). `P` must equal `N·N`:
/// [`new`](Self::new) refuses any other P.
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
pub struct FullMatrix<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    b: OMatrix<T, N, M>,
    p: P,
}

/// The side n of an n × n matrix stored in `len` entries: the static `N`, or
/// ⌊√len⌋ for a dynamic one.
fn square_side<N: Dim>(len: usize) -> N {
    N::from_usize(N::try_to_usize().unwrap_or_else(|| len.isqrt()))
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> FullMatrix<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The full-matrix parameterisation with known input matrix `b`; N and M
    /// are `b`'s dimensions, and P must be N·N.
    ///
    /// ```
    /// use adaptid_core::{param, FullMatrix, Parameterisation};
    /// use nalgebra::{DMatrix, Dim, Dyn, Matrix2x1};
    /// let par = FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, 1.0))?;
    /// assert_eq!(par.b(), &Matrix2x1::new(0.0, 1.0));
    /// assert!(FullMatrix::<f64, 2, 1, 4>::new(Matrix2x1::new(0.0, f64::NAN)).is_err());
    /// // P ≠ N·N is refused
    /// assert!(FullMatrix::<f64, 2, 1, 5>::new(Matrix2x1::new(0.0, 1.0)).is_err());
    /// // at run-time sizes, P follows from B
    /// let dynamic = param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::zeros(5, 2))?;
    /// assert_eq!(dynamic.shape().2.value(), 25);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] if an entry of `b` is not finite;
    /// [`Error::DimensionMismatch`] for a static P other than N·N.
    pub fn new(b: OMatrix<T, N, M>) -> Result<Self, Error> {
        let n = b.nrows();
        let p = dimension::<P>("θ (FullMatrix needs P = N·N)", n * n)?;
        ensure_finite("B", &b)?;
        Ok(Self { b, p })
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
    pub fn b(&self) -> &OMatrix<T, N, M> {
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
    ///
    /// # Panics
    /// For a static P other than N·N (which [`new`](Self::new) refuses).
    pub fn encode(a: &OMatrix<T, N, N>) -> OVector<T, P> {
        let n = a.nrows();
        OVector::from_fn_generic(P::from_usize(n * n), U1, |k, _| a[(k / n, k % n)])
    }

    /// A from θ = vec(A), row-major.
    ///
    /// ```
    /// use adaptid_core::FullMatrix;
    /// use nalgebra::{Matrix2, Vector4};
    /// assert_eq!(FullMatrix::<f64, 2, 1, 4>::decode(&Vector4::new(1.0, 2.0, 3.0, 4.0)), Matrix2::new(1.0, 2.0, 3.0, 4.0));
    /// ```
    ///
    /// # Panics
    /// For a θ of more than N·N entries; at a dynamic size, for a length that
    /// is not a square.
    pub fn decode(theta: &OVector<T, P>) -> OMatrix<T, N, N> {
        let side = square_side::<N>(theta.len());
        let n = side.value();
        assert_eq!(n * n, theta.len(), "FullMatrix::decode needs N·N entries");
        OMatrix::from_fn_generic(side, side, |i, j| theta[i * n + j])
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Parameterisation<T, N, M, P> for FullMatrix<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn shape(&self) -> (N, M, P) {
        let (n, m) = self.b.shape_generic();
        (n, m, self.p)
    }

    #[inline]
    fn known(&self, _x: &OVector<T, N>, u: &OVector<T, M>) -> OVector<T, N> {
        &self.b * u
    }

    fn regressor(&self, x: &OVector<T, N>, _u: &OVector<T, M>) -> OMatrix<T, N, P> {
        let (nd, _) = self.b.shape_generic();
        let n = nd.value();
        OMatrix::from_fn_generic(
            nd,
            self.p,
            |i, k| if k / n == i { x[k % n] } else { T::zero() },
        )
    }

    fn matrices(&self, theta: &OVector<T, P>) -> (OMatrix<T, N, N>, OMatrix<T, N, M>) {
        (Self::decode(theta), self.b.clone())
    }

    #[inline]
    fn apply(&self, x: &OVector<T, N>, _u: &OVector<T, M>, theta: &OVector<T, P>) -> OVector<T, N> {
        row_major_times(x.shape_generic().0, theta, 0, x)
    }

    #[inline]
    fn model_into(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        theta: &OVector<T, P>,
        out: &mut OVector<T, N>,
    ) {
        // Bu + Âx, the sums of `known` and `apply`.
        crate::linalg::mat_vec_into(out.as_mut_slice(), self.b.as_slice(), u.as_slice());
        crate::linalg::add_row_dots(out.as_mut_slice(), theta.as_slice(), x.as_slice());
    }

    #[inline]
    fn apply_transpose(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        v: &OVector<T, N>,
    ) -> OVector<T, P> {
        let mut out = OVector::zeros_generic(self.p, U1);
        self.apply_transpose_into(x, u, v, &mut out);
        out
    }

    #[inline]
    fn apply_transpose_into(
        &self,
        x: &OVector<T, N>,
        _u: &OVector<T, M>,
        v: &OVector<T, N>,
        out: &mut OVector<T, P>,
    ) {
        // vec(v xᵀ), row-major, by rows: no index division, which at a
        // run-time n is a hardware divide per entry.
        crate::linalg::outer_rows(out.as_mut_slice(), v.as_slice(), x.as_slice());
    }

    #[inline]
    fn regressor_norm_squared(&self, x: &OVector<T, N>, _u: &OVector<T, M>) -> T {
        x.norm_squared()
    }

    /// Φ = I ⊗ xᵀ: ΦΓΦᵀ = γ|x|² I for Γ = γI, diagonal for a diagonal Γ.
    #[inline(always)]
    fn gram(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        gain: &AdaptationGain<T, P>,
    ) -> Gram<T, N> {
        let n = x.len();
        match gain {
            AdaptationGain::Scalar(g) => Gram::Scalar(*g * x.norm_squared()),
            _ => one_per_column_gram(
                gain,
                x.shape_generic().0,
                self.p.value(),
                |k| k / n,
                |k| x[k % n],
            )
            .unwrap_or_else(|| dense_gram(self, x, u, gain)),
        }
    }
}

/// Every entry of A and of B unknown: θ = (vec A, vec B), both row-major, so
/// `θ[i·N + j] = A[i][j]` and `θ[N·N + i·M + j] = B[i][j]`. `P` must equal
/// `N·N + N·M`: for the static type a mismatch is a compile-time error, and
/// [`with_shape`](Self::with_shape) checks it at run time.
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
pub struct FullAB<T, N: Dim, M: Dim, P: Dim> {
    n: N,
    m: M,
    p: P,
    _scalar: core::marker::PhantomData<T>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Default
    for FullAB<T, Const<N>, Const<M>, Const<P>>
{
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize>
    FullAB<T, Const<N>, Const<M>, Const<P>>
{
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
            n: Const,
            m: Const,
            p: Const,
            _scalar: core::marker::PhantomData,
        }
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> FullAB<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// The parameterisation with every entry of A and B unknown, for `n`
    /// states and `m` inputs: P = n·n + n·m.
    ///
    /// ```
    /// use adaptid_core::{param, FullAB, Parameterisation};
    /// use nalgebra::{Const, Dim, Dyn};
    /// let par = param::FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(3), Dyn(2))?;
    /// assert_eq!(par.shape().2.value(), 15);
    /// assert!(FullAB::<f64, 2, 1, 5>::with_shape(Const, Const).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for a static P other than n·n + n·m.
    pub fn with_shape(n: N, m: M) -> Result<Self, Error> {
        let (nv, mv) = (n.value(), m.value());
        let p = dimension::<P>("θ (FullAB needs P = N·N + N·M)", nv * nv + nv * mv)?;
        Ok(Self {
            n,
            m,
            p,
            _scalar: core::marker::PhantomData,
        })
    }

    /// θ = (vec A, vec B), row-major.
    ///
    /// ```
    /// use adaptid_core::FullAB;
    /// use nalgebra::{Matrix2, Matrix2x1, Vector6};
    /// let theta = FullAB::<f64, 2, 1, 6>::encode(&Matrix2::new(1.0, 2.0, 3.0, 4.0), &Matrix2x1::new(5.0, 6.0));
    /// assert_eq!(theta, Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0));
    /// ```
    ///
    /// # Panics
    /// For a static P other than N·N + N·M; at a dynamic size, for an `a`
    /// that is not square or a `b` without its rows (θ would silently lose
    /// entries of A).
    pub fn encode(a: &OMatrix<T, N, N>, b: &OMatrix<T, N, M>) -> OVector<T, P> {
        let (n, m) = (a.nrows(), b.ncols());
        assert!(
            a.ncols() == n && b.nrows() == n,
            "FullAB::encode needs A n × n and B n × m: got {:?} and {:?}",
            a.shape(),
            b.shape()
        );
        OVector::from_fn_generic(P::from_usize(n * n + n * m), U1, |k, _| {
            if k < n * n {
                a[(k / n, k % n)]
            } else {
                let k = k - n * n;
                b[(k / m, k % m)]
            }
        })
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Parameterisation<T, N, M, P> for FullAB<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn shape(&self) -> (N, M, P) {
        (self.n, self.m, self.p)
    }

    #[inline]
    fn known(&self, _x: &OVector<T, N>, _u: &OVector<T, M>) -> OVector<T, N> {
        OVector::zeros_generic(self.n, U1)
    }

    fn regressor(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> OMatrix<T, N, P> {
        let (n, m) = (self.n.value(), self.m.value());
        OMatrix::from_fn_generic(self.n, self.p, |i, k| {
            if k < n * n {
                if k / n == i {
                    x[k % n]
                } else {
                    T::zero()
                }
            } else {
                let k = k - n * n;
                if k / m == i {
                    u[k % m]
                } else {
                    T::zero()
                }
            }
        })
    }

    fn matrices(&self, theta: &OVector<T, P>) -> (OMatrix<T, N, N>, OMatrix<T, N, M>) {
        let (n, m) = (self.n.value(), self.m.value());
        (
            OMatrix::from_fn_generic(self.n, self.n, |i, j| theta[i * n + j]),
            OMatrix::from_fn_generic(self.n, self.m, |i, j| theta[n * n + i * m + j]),
        )
    }

    #[inline]
    fn apply(&self, x: &OVector<T, N>, u: &OVector<T, M>, theta: &OVector<T, P>) -> OVector<T, N> {
        let n = self.n.value();
        row_major_times(self.n, theta, 0, x) + row_major_times(self.n, theta, n * n, u)
    }

    #[inline]
    fn model_into(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        theta: &OVector<T, P>,
        out: &mut OVector<T, N>,
    ) {
        // 0 + (Âx + B̂u), the sums of `known` and `apply`.
        let (n, m) = (self.n.value(), self.m.value());
        let (a, b) = theta.as_slice().split_at(n * n);
        let (x, u) = (x.as_slice(), u.as_slice());
        // Rows by index: with no inputs (m = 0) B̂'s rows are empty, not absent.
        for (i, o) in out.as_mut_slice().iter_mut().enumerate() {
            let (ra, rb) = (&a[i * n..(i + 1) * n], &b[i * m..(i + 1) * m]);
            let (mut ax, mut bu) = (T::zero(), T::zero());
            for (&t, &xj) in ra.iter().zip(x) {
                ax += t * xj;
            }
            for (&t, &uj) in rb.iter().zip(u) {
                bu += t * uj;
            }
            *o = T::zero() + (ax + bu);
        }
    }

    #[inline]
    fn apply_transpose(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        v: &OVector<T, N>,
    ) -> OVector<T, P> {
        let mut out = OVector::zeros_generic(self.p, U1);
        self.apply_transpose_into(x, u, v, &mut out);
        out
    }

    #[inline]
    fn apply_transpose_into(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        v: &OVector<T, N>,
        out: &mut OVector<T, P>,
    ) {
        // vec(v xᵀ) then vec(v uᵀ), row-major, by rows (no index division).
        let n = self.n.value();
        let (a, b) = out.as_mut_slice().split_at_mut(n * n);
        let (x, u, v) = (x.as_slice(), u.as_slice(), v.as_slice());
        crate::linalg::outer_rows(a, v, x);
        crate::linalg::outer_rows(b, v, u);
    }

    #[inline]
    fn regressor_norm_squared(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> T {
        // Φ = [I ⊗ xᵀ, I ⊗ uᵀ]: ΦΦᵀ = (|x|² + |u|²) I.
        x.norm_squared() + u.norm_squared()
    }

    /// Φ = [I ⊗ xᵀ, I ⊗ uᵀ]: ΦΓΦᵀ = γ(|x|² + |u|²) I for Γ = γI, diagonal for
    /// a diagonal Γ.
    #[inline(always)]
    fn gram(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        gain: &AdaptationGain<T, P>,
    ) -> Gram<T, N> {
        let (n, m) = (self.n.value(), self.m.value());
        match gain {
            AdaptationGain::Scalar(g) => Gram::Scalar(*g * (x.norm_squared() + u.norm_squared())),
            _ => one_per_column_gram(
                gain,
                self.n,
                self.p.value(),
                |k| if k < n * n { k / n } else { (k - n * n) / m },
                |k| {
                    if k < n * n {
                        x[k % n]
                    } else {
                        u[(k - n * n) % m]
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
/// listed entries are ignored. Built with [`Masked::new`] (static sizes, the
/// entries as an array of P) or [`Masked::from_entries`] (any size, P the
/// number of entries), which check that the entries are distinct and in range.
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
pub struct Masked<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    a0: OMatrix<T, N, N>,
    b0: OMatrix<T, N, M>,
    entries: OVector<Entry, P>,
}

/// (n, m) of the known matrices A₀ (n × n) and B₀ (n × m): A₀ square first,
/// so that a B₀ of the wrong height is named as such.
fn known_shape<T: Scalar, N: Dim, M: Dim>(
    a0: &OMatrix<T, N, N>,
    b0: &OMatrix<T, N, M>,
) -> Result<(usize, usize), Error>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N, N> + nalgebra::allocator::Allocator<N, M>,
{
    ensure_square("A₀", a0)?;
    let n = a0.nrows();
    if b0.nrows() != n {
        return Err(Error::DimensionMismatch {
            name: "B₀",
            expected: n,
            found: b0.nrows(),
        });
    }
    Ok((n, b0.ncols()))
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize>
    Masked<T, Const<N>, Const<M>, Const<P>>
{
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
        a0: SMatrix<T, N, N>,
        b0: SMatrix<T, N, M>,
        entries: [Entry; P],
    ) -> Result<Self, Error> {
        Self::from_entries(a0, b0, &entries)
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Masked<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// Known matrices `a0`, `b0` and the unknown entries, in θ's order, at
    /// any size: P is the number of entries.
    ///
    /// ```
    /// use adaptid_core::{param::{self, Entry}, Error, Parameterisation};
    /// use nalgebra::{DMatrix, Dim, Dyn};
    /// let (a0, b0) = (DMatrix::<f64>::zeros(3, 3), DMatrix::zeros(3, 1));
    /// let par = param::Masked::<f64, Dyn, Dyn, Dyn>::from_entries(a0.clone(), b0.clone(), &[Entry::A(2, 0), Entry::B(2, 0)])?;
    /// assert_eq!(par.shape().2.value(), 2);
    /// let twice = param::Masked::<f64, Dyn, Dyn, Dyn>::from_entries(a0.clone(), b0, &[Entry::A(2, 0), Entry::A(2, 0)]);
    /// assert!(matches!(twice, Err(Error::InvalidEntry { index: 1, .. })));
    /// // A B₀ of two rows for a 3 × 3 A₀ is named as B₀.
    /// let short = param::Masked::<f64, Dyn, Dyn, Dyn>::from_entries(a0, DMatrix::zeros(2, 1), &[]);
    /// assert!(matches!(short, Err(Error::DimensionMismatch { name: "B₀", expected: 3, found: 2 })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InvalidEntry`] for an entry outside the matrix or listed twice;
    /// [`Error::NonFinite`] for a non-finite known value;
    /// [`Error::DimensionMismatch`] for `a0` not square, `b0` with another
    /// number of rows, or a static size that the matrices or the number of
    /// entries do not have.
    pub fn from_entries(
        mut a0: OMatrix<T, N, N>,
        mut b0: OMatrix<T, N, M>,
        entries: &[Entry],
    ) -> Result<Self, Error> {
        let (n, m) = known_shape(&a0, &b0)?;
        let p = dimension::<P>("the unknown entries", entries.len())?;
        for (k, e) in entries.iter().enumerate() {
            let (r, c, cols) = match *e {
                Entry::A(r, c) => (r, c, n),
                Entry::B(r, c) => (r, c, m),
            };
            if r >= n || c >= cols {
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
        let entries = OVector::from_fn_generic(p, U1, |k, _| entries[k]);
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
    pub fn entries(&self) -> &[Entry] {
        self.entries.as_slice()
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
    ///
    /// # Panics
    /// For an A or B too small to hold an unknown entry (possible only at
    /// run-time sizes; the parameterisation's own A₀ and B₀ have its shape).
    pub fn encode(&self, a: &OMatrix<T, N, N>, b: &OMatrix<T, N, M>) -> OVector<T, P> {
        OVector::from_fn_generic(self.entries.shape_generic().0, U1, |k, _| {
            match self.entries[k] {
                Entry::A(r, c) => a[(r, c)],
                Entry::B(r, c) => b[(r, c)],
            }
        })
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Parameterisation<T, N, M, P> for Masked<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn shape(&self) -> (N, M, P) {
        let (n, m) = self.b0.shape_generic();
        (n, m, self.entries.shape_generic().0)
    }

    #[inline]
    fn known(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> OVector<T, N> {
        &self.a0 * x + &self.b0 * u
    }

    fn regressor(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> OMatrix<T, N, P> {
        let (n, _, p) = self.shape();
        let mut phi = OMatrix::<T, N, P>::zeros_generic(n, p);
        for (k, e) in self.entries.iter().enumerate() {
            match *e {
                Entry::A(r, c) => phi[(r, k)] = x[c],
                Entry::B(r, c) => phi[(r, k)] = u[c],
            }
        }
        phi
    }

    fn matrices(&self, theta: &OVector<T, P>) -> (OMatrix<T, N, N>, OMatrix<T, N, M>) {
        let (mut a, mut b) = (self.a0.clone(), self.b0.clone());
        for (k, e) in self.entries.iter().enumerate() {
            match *e {
                Entry::A(r, c) => a[(r, c)] = theta[k],
                Entry::B(r, c) => b[(r, c)] = theta[k],
            }
        }
        (a, b)
    }

    #[inline]
    fn apply(&self, x: &OVector<T, N>, u: &OVector<T, M>, theta: &OVector<T, P>) -> OVector<T, N> {
        let mut out = OVector::<T, N>::zeros_generic(x.shape_generic().0, U1);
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
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        v: &OVector<T, N>,
    ) -> OVector<T, P> {
        OVector::from_fn_generic(self.entries.shape_generic().0, U1, |k, _| {
            match self.entries[k] {
                Entry::A(r, c) => v[r] * x[c],
                Entry::B(r, c) => v[r] * u[c],
            }
        })
    }

    /// Each column of Φ has one nonzero entry, so ΦΦᵀ is diagonal and its
    /// largest entry is ‖Φ‖₂².
    fn regressor_norm_squared(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> T {
        let mut rows = OVector::<T, N>::zeros_generic(x.shape_generic().0, U1);
        for e in self.entries.iter() {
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
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        gain: &AdaptationGain<T, P>,
    ) -> Gram<T, N> {
        let at = |k: usize| match self.entries[k] {
            Entry::A(r, c) => (r, x[c]),
            Entry::B(r, c) => (r, u[c]),
        };
        one_per_column_gram(
            gain,
            x.shape_generic().0,
            self.entries.len(),
            |k| at(k).0,
            |k| at(k).1,
        )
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
pub struct Affine<T: Scalar, N: Dim, M: Dim, P: Dim>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    a0: OMatrix<T, N, N>,
    b0: OMatrix<T, N, M>,
    // One direction per parameter, held in a vector of P matrices so that a
    // static P needs no heap.
    a: OVector<OMatrix<T, N, N>, P>,
    b: OVector<OMatrix<T, N, M>, P>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize>
    Affine<T, Const<N>, Const<M>, Const<P>>
{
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
        Self::from_directions(a0, b0, &a, &b)
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Affine<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    /// A₀, B₀ and the direction matrices Aᵢ, Bᵢ of each parameter, at any
    /// size: P is the number of directions.
    ///
    /// ```
    /// use adaptid_core::{param, Parameterisation};
    /// use nalgebra::{DMatrix, DVector, Dim, Dyn};
    /// let (a0, b0) = (DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]), DMatrix::zeros(2, 1));
    /// let ak = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, -1.0, 0.0]);
    /// let par = param::Affine::<f64, Dyn, Dyn, Dyn>::from_directions(a0, b0.clone(), &[ak], &[b0])?;
    /// assert_eq!(par.shape().2.value(), 1);
    /// let (a, _) = par.matrices(&DVector::from_element(1, 4.0));
    /// assert_eq!(a[(1, 0)], -4.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite entry in any matrix;
    /// [`Error::DimensionMismatch`] for matrices of different sizes, a number
    /// of Bᵢ other than of Aᵢ, or a static P other than the number of
    /// directions.
    pub fn from_directions(
        a0: OMatrix<T, N, N>,
        b0: OMatrix<T, N, M>,
        a: &[OMatrix<T, N, N>],
        b: &[OMatrix<T, N, M>],
    ) -> Result<Self, Error> {
        let (n, m) = known_shape(&a0, &b0)?;
        if b.len() != a.len() {
            return Err(Error::DimensionMismatch {
                name: "the directions Bᵢ",
                expected: a.len(),
                found: b.len(),
            });
        }
        let p = dimension::<P>("the directions Aᵢ", a.len())?;
        ensure_finite("A₀", &a0)?;
        ensure_finite("B₀", &b0)?;
        for ai in a {
            ensure_size("Aᵢ", ai, n)?;
            ensure_finite("Aᵢ", ai)?;
        }
        for bi in b {
            if bi.nrows() != n {
                return Err(Error::DimensionMismatch {
                    name: "Bᵢ",
                    expected: n,
                    found: bi.nrows(),
                });
            }
            if bi.ncols() != m {
                return Err(Error::DimensionMismatch {
                    name: "Bᵢ",
                    expected: m,
                    found: bi.ncols(),
                });
            }
            ensure_finite("Bᵢ", bi)?;
        }
        Ok(Self {
            a0,
            b0,
            a: OVector::from_fn_generic(p, U1, |k, _| a[k].clone()),
            b: OVector::from_fn_generic(p, U1, |k, _| b[k].clone()),
        })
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
    pub fn known_matrices(&self) -> (&OMatrix<T, N, N>, &OMatrix<T, N, M>) {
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
    // The pair (Aᵢ, Bᵢ) reads best spelled out.
    #[allow(clippy::type_complexity)]
    pub fn direction(&self, i: usize) -> Option<(&OMatrix<T, N, N>, &OMatrix<T, N, M>)> {
        Some((self.a.get(i)?, self.b.get(i)?))
    }
}

impl<T: Scalar, N: Dim, M: Dim, P: Dim> Parameterisation<T, N, M, P> for Affine<T, N, M, P>
where
    DefaultAllocator: Shapes<N, M, P>,
{
    #[inline]
    fn shape(&self) -> (N, M, P) {
        let (n, m) = self.b0.shape_generic();
        (n, m, self.a.shape_generic().0)
    }

    #[inline]
    fn known(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> OVector<T, N> {
        &self.a0 * x + &self.b0 * u
    }

    fn regressor(&self, x: &OVector<T, N>, u: &OVector<T, M>) -> OMatrix<T, N, P> {
        let (n, _, p) = self.shape();
        let mut phi = OMatrix::<T, N, P>::zeros_generic(n, p);
        for i in 0..p.value() {
            phi.set_column(i, &(&self.a[i] * x + &self.b[i] * u));
        }
        phi
    }

    fn matrices(&self, theta: &OVector<T, P>) -> (OMatrix<T, N, N>, OMatrix<T, N, M>) {
        let (mut a, mut b) = (self.a0.clone(), self.b0.clone());
        for i in 0..self.a.len() {
            a += &self.a[i] * theta[i];
            b += &self.b[i] * theta[i];
        }
        (a, b)
    }

    #[inline]
    fn apply_transpose(
        &self,
        x: &OVector<T, N>,
        u: &OVector<T, M>,
        v: &OVector<T, N>,
    ) -> OVector<T, P> {
        OVector::from_fn_generic(self.a.shape_generic().0, U1, |i, _| {
            v.dot(&(&self.a[i] * x + &self.b[i] * u))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, Dyn, SVector};

    /// The in-place model and Φᵀv are the owned ones, to the bit, for both
    /// full forms, with and without inputs (m = 0 has empty rows of B̂).
    #[test]
    fn the_in_place_forms_equal_the_owned_ones() {
        for (n, m) in [(1, 1), (2, 0), (3, 2), (5, 1), (9, 3)] {
            let x = DVector::from_fn(n, |i, _| 0.3 + i as f64);
            let u = DVector::from_fn(m, |i, _| -1.1 + 0.7 * i as f64);
            let v = DVector::from_fn(n, |i, _| (i as f64 * 0.9).sin());
            let full_ab = FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(n), Dyn(m)).unwrap();
            let theta = DVector::from_fn(n * n + n * m, |k, _| (k as f64 * 0.37).cos());
            let mut out = DVector::from_element(n, f64::NAN);
            full_ab.model_into(&x, &u, &theta, &mut out);
            assert_eq!(out, full_ab.known(&x, &u) + full_ab.apply(&x, &u, &theta));
            let mut back = DVector::from_element(n * n + n * m, f64::NAN);
            full_ab.apply_transpose_into(&x, &u, &v, &mut back);
            assert_eq!(back, full_ab.regressor(&x, &u).tr_mul(&v));

            let b = DMatrix::from_fn(n, m, |i, j| 0.5 * i as f64 - j as f64);
            let full = FullMatrix::<f64, Dyn, Dyn, Dyn>::new(b).unwrap();
            let theta = DVector::from_fn(n * n, |k, _| (k as f64 * 0.61).sin());
            let mut out = DVector::from_element(n, f64::NAN);
            full.model_into(&x, &u, &theta, &mut out);
            assert_eq!(out, full.known(&x, &u) + full.apply(&x, &u, &theta));
            let mut back = DVector::from_element(n * n, f64::NAN);
            full.apply_transpose_into(&x, &u, &v, &mut back);
            assert_eq!(back, full.regressor(&x, &u).tr_mul(&v));
        }
        // And at a static size with no inputs.
        let par = FullAB::<f64, Const<2>, Const<0>, Const<4>>::new();
        let (x, u) = (
            SVector::<f64, 2>::new(1.0, -2.0),
            SVector::<f64, 0>::zeros(),
        );
        let theta = SVector::<f64, 4>::new(0.5, 1.0, -1.0, 2.0);
        let mut out = SVector::<f64, 2>::zeros();
        par.model_into(&x, &u, &theta, &mut out);
        assert_eq!(out, SVector::<f64, 2>::new(-1.5, -5.0));
    }
}
