//! `AdaptiveLaw::rates_into` gives the numbers of `rates`, to the bit, for the
//! laws that write their rates in place: least squares (with forgetting, its
//! Γ̇ into the state's buffer) and every robust modification of the Lyapunov
//! law and of least squares (`Modified::rates_into`: the base's in place,
//! then the modification), at static sizes and at run-time sizes (`Dyn`),
//! into buffers that start as NaN, at points where the dead zone is open and
//! the projections act (θ̂ beyond the ball and on the box's faces).

use adaptid_core::dims::Shapes;
use adaptid_core::filtered::{FilterState, Forgetting, LeastSquares, LeastSquaresState};
use adaptid_core::law::{AdaptationGain, Lyapunov, Signals};
use adaptid_core::param::FullMatrix;
use adaptid_core::robust::{BallProjection, BoxProjection};
use adaptid_core::state::NoState;
use adaptid_core::{
    AdaptiveLaw, DeadZone, EModification, FixedSigma, Modified, OdeState, Parameterisation,
    SwitchingSigma,
};
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, OMatrix, OVector};

const N: usize = 3;
const M: usize = 1;
const P: usize = N * N;

/// One point of the identifier's signals at sizes (n, m, p), θ̂ scaled by
/// `scale` (large enough to be outside the projections' sets).
struct Point<Nd: Dim, Md: Dim, Pd: Dim>
where
    DefaultAllocator: Shapes<Nd, Md, Pd>,
{
    x: OVector<f64, Nd>,
    u: OVector<f64, Md>,
    eps: OVector<f64, Nd>,
    p: OMatrix<f64, Nd, Nd>,
    theta_hat: OVector<f64, Pd>,
}

fn point<Nd: Dim, Md: Dim, Pd: Dim>((n, m, p): (Nd, Md, Pd), scale: f64) -> Point<Nd, Md, Pd>
where
    DefaultAllocator: Shapes<Nd, Md, Pd>,
{
    Point {
        x: OVector::from_fn_generic(n, Const::<1>, |i, _| 0.7 - 0.4 * i as f64),
        u: OVector::from_fn_generic(m, Const::<1>, |i, _| 0.3 + i as f64),
        eps: OVector::from_fn_generic(n, Const::<1>, |i, _| 0.05 * (i as f64 - 1.0)),
        p: OMatrix::from_fn_generic(n, n, |i, j| if i == j { 2.0 } else { 0.1 }),
        theta_hat: OVector::from_fn_generic(p, Const::<1>, |i, _| scale * (0.3 * i as f64 - 1.0)),
    }
}

/// `into.rates_into` into NaN buffers against `law.rates`, bit for bit;
/// `Err` names what differs.
fn compare<L, K, Par, Nd: Dim, Md: Dim, Pd: Dim>(
    law: &L,
    into: &K,
    par: &Par,
    at: &Point<Nd, Md, Pd>,
    state: &L::State,
) -> Result<(), &'static str>
where
    L: AdaptiveLaw<f64, Nd, Md, Pd>,
    K: AdaptiveLaw<f64, Nd, Md, Pd, State = L::State>,
    L::State: PartialEq,
    Par: Parameterisation<f64, Nd, Md, Pd>,
    DefaultAllocator: Shapes<Nd, Md, Pd>,
{
    let signals = Signals {
        x: &at.x,
        u: &at.u,
        eps: &at.eps,
        p: &at.p,
        theta_hat: &at.theta_hat,
        parameterisation: par,
    };
    let (rate, state_rate) = law.rates(&signals, state);
    let mut theta_dot = at.theta_hat.map(|_| f64::NAN);
    let mut state_dot = state.clone();
    state_dot.axpy(f64::NAN, state);
    let mut scratch = at.x.map(|_| f64::NAN);
    into.rates_into(
        &signals,
        state,
        &mut theta_dot,
        &mut state_dot,
        &mut scratch,
    );
    if theta_dot.as_slice() != rate.as_slice() {
        return Err("θ̂̇");
    }
    if state_dot != state_rate {
        return Err("the state's rate");
    }
    Ok(())
}

/// [`compare`] of a law with itself, which must hold.
fn same<L, Par, Nd: Dim, Md: Dim, Pd: Dim>(
    law: &L,
    par: &Par,
    at: &Point<Nd, Md, Pd>,
    state: &L::State,
    what: &str,
) where
    L: AdaptiveLaw<f64, Nd, Md, Pd>,
    L::State: PartialEq,
    Par: Parameterisation<f64, Nd, Md, Pd>,
    DefaultAllocator: Shapes<Nd, Md, Pd>,
{
    if let Err(part) = compare(law, law, par, at, state) {
        panic!("{what}: {part} of rates_into is not that of rates");
    }
}

/// Every law of the module docs at sizes (n, m, p), against `same`.
fn every_law<Nd: Dim, Md: Dim, Pd: Dim>(shape: (Nd, Md, Pd), label: &str)
where
    DefaultAllocator: Shapes<Nd, Md, Pd>,
{
    let (n, m, p) = shape;
    let b =
        OMatrix::<f64, Nd, Md>::from_fn_generic(n, m, |i, _| if i + 1 == N { 1.0 } else { 0.0 });
    let par = FullMatrix::<f64, Nd, Md, Pd>::new(b).expect("B finite");
    let vector =
        |f: &dyn Fn(usize) -> f64| OVector::<f64, Pd>::from_fn_generic(p, Const::<1>, |i, _| f(i));
    let gamma0 = OMatrix::<f64, Pd, Pd>::from_fn_generic(p, p, |i, j| {
        if i == j {
            2.0 + 0.1 * i as f64
        } else {
            0.05
        }
    });
    let lyapunov = Lyapunov::<f64, Pd>::new(AdaptationGain::scalar(3.0).expect("γ > 0"));
    let least_squares = LeastSquares::new(gamma0.clone(), 2.0, 0.1)
        .expect("Γ₀ SPD")
        .with_forgetting(Forgetting::new(0.05, 1e3).expect("β, R₀ > 0"));
    let ls_state = LeastSquaresState::<f64, Nd, Md, Pd> {
        filter: FilterState {
            xi: OVector::from_fn_generic(n, Const::<1>, |i, _| 0.2 * i as f64 - 0.1),
            eta: OVector::from_fn_generic(m, Const::<1>, |_, _| 0.4),
        },
        gamma: gamma0,
    };
    let ball = || BallProjection::new(vector(&|_| 0.0), 1.0).expect("r > 0");
    let cube = || BoxProjection::new(vector(&|_| -0.5), vector(&|_| 0.5)).expect("lo < hi");
    // θ̂ inside everything (scale 0.1) and outside the sets (scale 3).
    for scale in [0.1, 3.0] {
        let at = point(shape, scale);
        let what = |law: &str| format!("{label}, θ̂ × {scale}: {law}");
        same(&least_squares, &par, &at, &ls_state, &what("least squares"));
        macro_rules! both {
            ($name:literal, $modification:expr) => {
                same(
                    &Modified::new(lyapunov.clone(), $modification),
                    &par,
                    &at,
                    &NoState::default(),
                    &what(concat!("Lyapunov + ", $name)),
                );
                same(
                    &Modified::new(least_squares.clone(), $modification),
                    &par,
                    &at,
                    &ls_state,
                    &what(concat!("least squares + ", $name)),
                );
            };
        }
        both!("fixed σ", FixedSigma::new(0.2).expect("σ > 0"));
        both!(
            "switching σ",
            SwitchingSigma::new(0.2, 1.0, 2.0).expect("σ₀, M₀ > 0")
        );
        both!("e-modification", EModification::new(0.3).expect("ν > 0"));
        both!("dead zone", DeadZone::new(1e-3).expect("g₀ > 0"));
        both!("ball projection", ball());
        both!("box projection", cube());
    }
}

#[test]
fn rates_into_is_rates_at_static_sizes() {
    every_law((Const::<N>, Const::<M>, Const::<P>), "static");
}

#[test]
fn rates_into_is_rates_at_run_time_sizes() {
    every_law((Dyn(N), Dyn(M), Dyn(P)), "Dyn");
}

/// The comparison sees a `rates_into` that leaves the modification out: the
/// base law's in-place rates against the σ-modified law's `rates`, at a θ̂
/// where the leakage σθ̂ is far above rounding.
#[test]
fn a_rates_into_without_the_modification_is_caught() {
    let shape = (Const::<N>, Const::<M>, Const::<P>);
    let b = OMatrix::<f64, Const<N>, Const<M>>::from_fn(|i, _| if i + 1 == N { 1.0 } else { 0.0 });
    let par = FullMatrix::<f64, Const<N>, Const<M>, Const<P>>::new(b).expect("B finite");
    let base = Lyapunov::<f64, Const<P>>::new(AdaptationGain::scalar(3.0).expect("γ > 0"));
    let modified = Modified::new(base.clone(), FixedSigma::new(0.2).expect("σ > 0"));
    let at = point(shape, 3.0);
    let state = NoState::default();
    assert_eq!(compare(&modified, &modified, &par, &at, &state), Ok(()));
    assert_eq!(compare(&modified, &base, &par, &at, &state), Err("θ̂̇"));
}
