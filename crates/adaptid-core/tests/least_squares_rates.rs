//! Least squares' rates (theory §3) against the textbook products.
//!
//! `LeastSquares::rates` forms G = ΓΦ_fᵀ over the nonzero entries of Φ_f and
//! Γ̇ = −GGᵀ/m² (+ βΓ) column by column on slices. Here, at random SPD Γ,
//! filter states, x, u and θ̂, for the full-matrix form (Φ_f with n nonzeros
//! of p in a row) and the full (A, B) form with a random B₀-free plant, in
//! f64:
//!
//! - θ̂̇ and Γ̇ equal nalgebra's `Γ * Φ_fᵀ`, `G * e / m²` and `−G * Gᵀ / m²
//!   (+ Γβ)` to a bound of the rounding of sums of p (or n) terms:
//!   4(p + n)·ε times the same sums of absolute values;
//! - Γ̇ is exactly symmetric;
//! - the filter rates are ξ̇ = x − λξ and η̇ = u − λη to the bit;
//! - the same law at run-time sizes (`Dyn`) gives the same numbers to the bit:
//!   one body of arithmetic for both.
//!
//! The negative control perturbs one entry of Γ by a relative 1e-9 and checks
//! that the comparison sees it.

use adaptid_core::filtered::{FilterState, Filtered, Forgetting, LeastSquares, LeastSquaresState};
use adaptid_core::law::Signals;
use adaptid_core::param::{FullAB, FullMatrix};
use adaptid_core::{AdaptiveLaw, Parameterisation};
use nalgebra::{Const, DMatrix, DVector, Dyn, SMatrix, SVector};
use proptest::prelude::*;

const N: usize = 3;
const M: usize = 2;

/// An SPD matrix LLᵀ + I/10 from a random L.
fn spd<const P: usize>(l: &SMatrix<f64, P, P>) -> SMatrix<f64, P, P> {
    l * l.transpose() + SMatrix::<f64, P, P>::identity() * 0.1
}

/// θ̂̇ and Γ̇ by nalgebra's products, with the sums of absolute values
/// that bound their rounding.
struct Reference<const P: usize> {
    theta_dot: SVector<f64, P>,
    gamma_dot: SMatrix<f64, P, P>,
    theta_scale: SVector<f64, P>,
    gamma_scale: SMatrix<f64, P, P>,
}

fn reference<const P: usize>(
    gamma: &SMatrix<f64, P, P>,
    f: &Filtered<f64, Const<N>, Const<P>>,
    beta: Option<f64>,
) -> Reference<P> {
    let g = gamma * f.phi.transpose();
    let g_abs = gamma.abs() * f.phi.abs().transpose();
    let mut gamma_dot = -(g * g.transpose()) / f.m2;
    let mut gamma_scale = (g_abs * g_abs.transpose()) / f.m2;
    if let Some(beta) = beta {
        gamma_dot += gamma * beta;
        gamma_scale += gamma.abs() * beta;
    }
    Reference {
        theta_dot: g * f.e / f.m2,
        gamma_dot,
        theta_scale: g_abs * f.e.abs() / f.m2,
        gamma_scale,
    }
}

/// The checks of the module docs for one law and one point; `Err` names the
/// first entry off.
#[allow(clippy::too_many_arguments)]
fn check<Par, ParD, const P: usize>(
    law: &LeastSquares<f64, Const<P>>,
    law_dyn: &LeastSquares<f64, Dyn>,
    (par, par_dyn): (&Par, &ParD),
    state: &LeastSquaresState<f64, Const<N>, Const<M>, Const<P>>,
    x: &SVector<f64, N>,
    u: &SVector<f64, M>,
    theta_hat: &SVector<f64, P>,
    perturbed: Option<&SMatrix<f64, P, P>>,
) -> Result<(), String>
where
    Par: Parameterisation<f64, Const<N>, Const<M>, Const<P>>,
    ParD: Parameterisation<f64, Dyn, Dyn, Dyn>,
{
    let p_weight = SMatrix::<f64, N, N>::identity();
    let eps = SVector::<f64, N>::zeros();
    let signals = Signals {
        x,
        u,
        eps: &eps,
        p: &p_weight,
        theta_hat,
        parameterisation: par,
    };
    let (theta_dot, state_dot) = law.rates(&signals, state);
    let f = Filtered::new(par, law.lambda(), law.alpha(), &state.filter, x, theta_hat);
    // The filtered error itself, against nalgebra's product: e = z − Φ_f θ̂.
    let e = f.z - f.phi * theta_hat;
    let e_scale = f.z.abs() + f.phi.abs() * theta_hat.abs();
    for i in 0..N {
        if (f.e[i] - e[i]).abs() > 4.0 * P as f64 * f64::EPSILON * e_scale[i] {
            return Err(format!("e[{i}] = {:e} against {:e}", f.e[i], e[i]));
        }
    }
    let beta = law
        .forgetting()
        .filter(|forget| forget.active(&state.gamma))
        .map(|forget| forget.beta());
    let r = reference(perturbed.unwrap_or(&state.gamma), &f, beta);
    let tol = 4.0 * (P + N) as f64 * f64::EPSILON;
    for i in 0..P {
        let (got, want) = (theta_dot[i], r.theta_dot[i]);
        if (got - want).abs() > tol * r.theta_scale[i] {
            return Err(format!("θ̂̇[{i}] = {got:e} against {want:e}"));
        }
        for j in 0..P {
            let (got, want) = (state_dot.gamma[(i, j)], r.gamma_dot[(i, j)]);
            if (got - want).abs() > tol * r.gamma_scale[(i, j)] {
                return Err(format!("Γ̇[{i}, {j}] = {got:e} against {want:e}"));
            }
        }
    }
    if state_dot.gamma != state_dot.gamma.transpose() {
        return Err("Γ̇ is not exactly symmetric".into());
    }
    if state_dot.filter.xi != x - state.filter.xi * law.lambda()
        || state_dot.filter.eta != u - state.filter.eta * law.lambda()
    {
        return Err("the filter rates are not x − λξ, u − λη".into());
    }
    // The same point at run-time sizes.
    let d = |m: &[f64], r: usize, c: usize| DMatrix::from_column_slice(r, c, m);
    let v = |m: &[f64]| DVector::from_column_slice(m);
    let state_dyn = LeastSquaresState {
        filter: FilterState {
            xi: v(state.filter.xi.as_slice()),
            eta: v(state.filter.eta.as_slice()),
        },
        gamma: d(state.gamma.as_slice(), P, P),
    };
    let (xd, ud, thd) = (v(x.as_slice()), v(u.as_slice()), v(theta_hat.as_slice()));
    let (pd, ed) = (d(p_weight.as_slice(), N, N), v(eps.as_slice()));
    let signals_dyn = Signals {
        x: &xd,
        u: &ud,
        eps: &ed,
        p: &pd,
        theta_hat: &thd,
        parameterisation: par_dyn,
    };
    let (theta_dyn, state_dot_dyn) = law_dyn.rates(&signals_dyn, &state_dyn);
    if theta_dyn.as_slice() != theta_dot.as_slice()
        || state_dot_dyn.gamma.as_slice() != state_dot.gamma.as_slice()
    {
        return Err("the run-time sizes give other numbers".into());
    }
    Ok(())
}

fn law_pair<const P: usize>(
    gamma0: &SMatrix<f64, P, P>,
    (lambda, alpha): (f64, f64),
    forgetting: Option<(f64, f64)>,
) -> (LeastSquares<f64, Const<P>>, LeastSquares<f64, Dyn>) {
    let law = LeastSquares::new(*gamma0, lambda, alpha).unwrap();
    let law_dyn = LeastSquares::new(
        DMatrix::from_column_slice(P, P, gamma0.as_slice()),
        lambda,
        alpha,
    )
    .unwrap();
    match forgetting {
        Some((beta, bound)) => {
            let forget = Forgetting::new(beta, bound).unwrap();
            (law.with_forgetting(forget), law_dyn.with_forgetting(forget))
        }
        None => (law, law_dyn),
    }
}

/// A random point: Γ, ξ, η, x, u, θ̂ and the law's λ, α, forgetting.
#[allow(clippy::type_complexity)]
fn point<const P: usize>() -> impl Strategy<
    Value = (
        SMatrix<f64, P, P>,
        [f64; N],
        [f64; M],
        [f64; N],
        [f64; M],
        Vec<f64>,
        (f64, f64),
        Option<(f64, f64)>,
    ),
> {
    let entry = -2.0..2.0f64;
    (
        proptest::collection::vec(entry.clone(), P * P)
            .prop_map(|l| spd(&SMatrix::<f64, P, P>::from_column_slice(&l))),
        proptest::array::uniform3(entry.clone()),
        proptest::array::uniform2(entry.clone()),
        proptest::array::uniform3(entry.clone()),
        proptest::array::uniform2(entry.clone()),
        proptest::collection::vec(entry, P),
        (0.1..10.0f64, 0.01..1.0f64),
        proptest::option::of((0.01..1.0f64, 1.0..1e3f64)),
    )
}

fn state_of<const P: usize>(
    gamma: SMatrix<f64, P, P>,
    xi: [f64; N],
    eta: [f64; M],
) -> LeastSquaresState<f64, Const<N>, Const<M>, Const<P>> {
    LeastSquaresState {
        filter: FilterState {
            xi: SVector::from(xi),
            eta: SVector::from(eta),
        },
        gamma,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn full_matrix_rates_are_the_products(
        (gamma, xi, eta, x, u, theta, filter, forgetting) in point::<9>()
    ) {
        let b = SMatrix::<f64, N, M>::new(0.0, 1.0, 1.0, 0.5, -0.3, 0.2);
        let par = FullMatrix::<f64, Const<N>, Const<M>, Const<9>>::new(b).unwrap();
        let par_dyn = FullMatrix::<f64, Dyn, Dyn, Dyn>::new(
            DMatrix::from_column_slice(N, M, b.as_slice()),
        )
        .unwrap();
        let (law, law_dyn) = law_pair(&(gamma * 0.5), filter, forgetting);
        let state = state_of(gamma, xi, eta);
        let theta = SVector::<f64, 9>::from_column_slice(&theta);
        let result = check(&law, &law_dyn, (&par, &par_dyn), &state, &x.into(), &u.into(), &theta, None);
        prop_assert!(result.is_ok(), "{}", result.unwrap_err());
    }

    #[test]
    fn full_ab_rates_are_the_products(
        (gamma, xi, eta, x, u, theta, filter, forgetting) in point::<15>()
    ) {
        let par = FullAB::<f64, Const<N>, Const<M>, Const<15>>::new();
        let par_dyn = FullAB::<f64, Dyn, Dyn, Dyn>::with_shape(Dyn(N), Dyn(M)).unwrap();
        let (law, law_dyn) = law_pair(&gamma, filter, forgetting);
        let state = state_of(gamma, xi, eta);
        let theta = SVector::<f64, 15>::from_column_slice(&theta);
        let result = check(&law, &law_dyn, (&par, &par_dyn), &state, &x.into(), &u.into(), &theta, None);
        prop_assert!(result.is_ok(), "{}", result.unwrap_err());
    }
}

/// The comparison is fine enough to see Γ off by a relative 1e-9 in one
/// entry (mirrored, so that Γ stays symmetric).
#[test]
fn a_perturbed_covariance_is_caught() {
    let l = SMatrix::<f64, 9, 9>::from_fn(|i, j| ((3 * i + 5 * j) % 7) as f64 / 7.0 - 0.4);
    let gamma = spd(&l);
    let mut off = gamma;
    off[(2, 5)] *= 1.0 + 1e-9;
    off[(5, 2)] = off[(2, 5)];
    let b = SMatrix::<f64, N, M>::new(0.0, 1.0, 1.0, 0.5, -0.3, 0.2);
    let par = FullMatrix::<f64, Const<N>, Const<M>, Const<9>>::new(b).unwrap();
    let par_dyn =
        FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::from_column_slice(N, M, b.as_slice()))
            .unwrap();
    let (law, law_dyn) = law_pair(&gamma, (2.0, 0.1), None);
    let state = state_of(gamma, [0.3, -1.2, 0.8], [0.5, -0.7]);
    let (x, u) = (SVector::from([1.0, 0.4, -0.6]), SVector::from([0.2, 0.9]));
    let theta = SVector::<f64, 9>::from_fn(|i, _| 0.1 * i as f64 - 0.3);
    let pars = (&par, &par_dyn);
    assert_eq!(
        check(&law, &law_dyn, pars, &state, &x, &u, &theta, None),
        Ok(())
    );
    assert!(check(&law, &law_dyn, pars, &state, &x, &u, &theta, Some(&off)).is_err());
}
