//! Plants: the dynamics ẋ = f(t, x, u) of the system being identified.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

use crate::dims::Shapes;

use crate::check::{ensure_finite, ensure_square};
use crate::{Error, Scalar};

/// A plant with `N` states and `M` inputs, ẋ = f(t, x, u).
///
/// The identifier never calls this: it only sees measured `x` and `u`. The
/// simulator uses it to generate the "true" trajectory. Any closure
/// `Fn(T, &OVector<T, N>, &OVector<T, M>) -> OVector<T, N>` is a plant too.
///
/// ```
/// use adaptid_core::Plant;
/// use nalgebra::{Vector1, Vector2};
/// // an undamped oscillator driven on its velocity
/// let plant = |_t: f64, x: &Vector2<f64>, u: &Vector1<f64>| Vector2::new(x[1], -x[0] + u[0]);
/// assert_eq!(plant.derivative(0.0, &Vector2::new(1.0, 0.0), &Vector1::new(0.5)), Vector2::new(0.0, -0.5));
/// ```
pub trait Plant<T: Scalar, N: Dim, M: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<M>,
{
    /// ẋ at time `t`, state `x` and input `u`.
    ///
    /// ```
    /// use adaptid_core::Plant;
    /// use nalgebra::{Vector1, Vector2};
    /// /// A pendulum, which is not linear: fine for simulation, the identifier never calls it.
    /// struct Pendulum { g_over_l: f64 }
    /// impl Plant<f64, nalgebra::U2, nalgebra::U1> for Pendulum {
    ///     fn derivative(&self, _t: f64, x: &Vector2<f64>, u: &Vector1<f64>) -> Vector2<f64> {
    ///         Vector2::new(x[1], -self.g_over_l * x[0].sin() + u[0])
    ///     }
    /// }
    /// let xdot = Pendulum { g_over_l: 9.81 }.derivative(0.0, &Vector2::new(0.0, 1.0), &Vector1::new(0.0));
    /// assert_eq!(xdot, Vector2::new(1.0, 0.0));
    /// ```
    fn derivative(&self, t: T, x: &OVector<T, N>, u: &OVector<T, M>) -> OVector<T, N>;

    /// The (states, inputs) the plant is made for, when it knows them (a
    /// [`LinearPlant`]'s A and B): a [`Simulation`](crate::Simulation) at
    /// run-time sizes checks them against the identifier's before it
    /// evaluates the plant, which at another size would panic inside the
    /// product. `None` by default (the check then reads ẋ(0)'s length).
    ///
    /// ```
    /// use adaptid_core::{plant::LinearPlant, Plant};
    /// use nalgebra::{DMatrix, Dyn};
    /// let plant = LinearPlant::<f64, Dyn, Dyn>::new(DMatrix::zeros(3, 3), DMatrix::zeros(3, 2))?;
    /// assert_eq!(plant.sizes(), Some((3, 2)));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    #[inline]
    fn sizes(&self) -> Option<(usize, usize)> {
        None
    }
}

impl<T, F, N: Dim, M: Dim> Plant<T, N, M> for F
where
    T: Scalar,
    F: Fn(T, &OVector<T, N>, &OVector<T, M>) -> OVector<T, N>,
    DefaultAllocator: Allocator<N> + Allocator<M>,
{
    #[inline]
    fn derivative(&self, t: T, x: &OVector<T, N>, u: &OVector<T, M>) -> OVector<T, N> {
        self(t, x, u)
    }
}

/// A linear time-invariant plant ẋ = A x + B u (the paper's (2.7)).
///
/// ```
/// use adaptid_core::{LinearPlant, Plant};
/// use nalgebra::{Matrix2, Matrix2x1, Vector1, Vector2};
/// let plant = LinearPlant::new(Matrix2::new(0.0, 1.0, -4.0, -0.1), Matrix2x1::new(0.0, 1.0))?;
/// let xdot = plant.derivative(0.0, &Vector2::new(1.0, 0.0), &Vector1::new(2.0));
/// assert_eq!(xdot, Vector2::new(0.0, -2.0));
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LinearPlant<T: Scalar, N: Dim, M: Dim>
where
    DefaultAllocator: Shapes<N, M, N>,
{
    a: OMatrix<T, N, N>,
    b: OMatrix<T, N, M>,
}

impl<T: Scalar, N: Dim, M: Dim> LinearPlant<T, N, M>
where
    DefaultAllocator: Shapes<N, M, N>,
{
    /// A plant from its system and input matrices.
    ///
    /// ```
    /// use adaptid_core::LinearPlant;
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// // An unstable plant is allowed (identify it with the normalised law).
    /// assert!(LinearPlant::new(Matrix2::new(1.0, 0.0, 0.0, 1.0), Matrix2x1::new(0.0, 1.0)).is_ok());
    /// assert!(LinearPlant::new(Matrix2::new(f64::NAN, 0.0, 0.0, 1.0), Matrix2x1::new(0.0, 1.0)).is_err());
    /// ```
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] (run-time sizes only) for an `a` that is
    /// not square or a `b` of other rows; [`Error::NonFinite`] if an entry of
    /// `a` or `b` is NaN or infinite. The plant
    /// need not be stable: the normalised law is made for unstable plants.
    pub fn new(a: OMatrix<T, N, N>, b: OMatrix<T, N, M>) -> Result<Self, Error> {
        // At run-time sizes the shapes are values (by type at static ones).
        ensure_square("A", &a)?;
        if b.nrows() != a.nrows() {
            return Err(Error::DimensionMismatch {
                name: "B (rows)",
                expected: a.nrows(),
                found: b.nrows(),
            });
        }
        ensure_finite("A", &a)?;
        ensure_finite("B", &b)?;
        Ok(Self { a, b })
    }

    /// The system matrix A.
    ///
    /// ```
    /// use adaptid_core::LinearPlant;
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let plant = LinearPlant::new(Matrix2::new(0.0, 1.0, -4.0, -0.1), Matrix2x1::new(0.0, 1.0))?;
    /// assert_eq!(plant.a()[(1, 0)], -4.0);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn a(&self) -> &OMatrix<T, N, N> {
        &self.a
    }

    /// The input matrix B.
    ///
    /// ```
    /// use adaptid_core::LinearPlant;
    /// use nalgebra::{Matrix2, Matrix2x1};
    /// let plant = LinearPlant::new(Matrix2::new(0.0, 1.0, -4.0, -0.1), Matrix2x1::new(0.0, 1.0))?;
    /// assert_eq!(plant.b(), &Matrix2x1::new(0.0, 1.0));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn b(&self) -> &OMatrix<T, N, M> {
        &self.b
    }
}

impl<T: Scalar, N: Dim, M: Dim> Plant<T, N, M> for LinearPlant<T, N, M>
where
    DefaultAllocator: Shapes<N, M, N>,
{
    #[inline]
    fn derivative(&self, _t: T, x: &OVector<T, N>, u: &OVector<T, M>) -> OVector<T, N> {
        &self.a * x + &self.b * u
    }

    #[inline]
    fn sizes(&self) -> Option<(usize, usize)> {
        Some((self.a.nrows(), self.b.ncols()))
    }
}
