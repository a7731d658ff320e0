//! Least squares on the filtered model (theory §3) at four states, every entry
//! of A unknown (16 parameters, Γ 16 × 16), with forgetting:
//!
//! 1. **The rates.** `LeastSquares::rates` against the same rates written with
//!    nalgebra's products, as a user would write them (G = Γ * Φ_fᵀ,
//!    θ̂̇ = G * e / m², Γ̇ = −G * Gᵀ / m² + βΓ), at static sizes and at
//!    run-time sizes (`Dyn`, what the command line runs). Both give the same
//!    numbers to rounding (the bench fails beyond 1e-12 relative).
//! 2. **The update.** `SeriesParallel::update_interpolated` with RK4 over
//!    recorded samples at static and at run-time sizes; the estimates must
//!    agree bit for bit.
//!
//! Sides alternate (one untimed round first); medians and ratios are printed.
//!
//! ```sh
//! cargo bench --bench least_squares                      # 15 rounds
//! cargo bench --bench least_squares -- --interleave 31
//! ```

use std::hint::black_box;
use std::time::Instant;

use adaptid::filtered::{FilterState, Filtered, LeastSquaresState};
use adaptid::law::Signals;
use adaptid::nalgebra::{Const, DMatrix, DVector, Dim, Dyn, OMatrix, OVector, SMatrix, SVector};
use adaptid::{filtered, identifier, param, AdaptiveLaw, Forgetting, Parameterisation, Rk4};

mod interleave;

const N: usize = 4;
const M: usize = 2;
const P: usize = N * N;
const LAMBDA: f64 = 2.0;
const ALPHA: f64 = 0.1;
const DT: f64 = 0.01;
/// Rate evaluations per timed round of part 1.
const CALLS: usize = 20_000;
/// Samples of part 2.
const SAMPLES: usize = 5_000;

fn b() -> SMatrix<f64, N, M> {
    SMatrix::from_fn(|i, j| if i == 2 * j + 1 { 1.0 } else { 0.0 })
}

fn a() -> SMatrix<f64, N, N> {
    SMatrix::from_row_slice(&[
        0.0, 1.0, 0.0, 0.0, -2.0, -0.4, 1.0, 0.1, 0.0, 0.0, 0.0, 1.0, 0.5, 0.1, -3.0, -0.5,
    ])
}

/// Γ₀: SPD and full, so that no entry of G is zero by structure.
fn gamma0() -> SMatrix<f64, P, P> {
    let l = SMatrix::<f64, P, P>::from_fn(|i, j| ((3 * i + 7 * j) % 11) as f64 / 11.0 - 0.45);
    l * l.transpose() + SMatrix::identity() * 5.0
}

fn law<D: Dim>(gamma0: OMatrix<f64, D, D>) -> filtered::LeastSquares<f64, D>
where
    adaptid::nalgebra::DefaultAllocator: adaptid::dims::Square<D>,
{
    filtered::LeastSquares::new(gamma0, LAMBDA, ALPHA)
        .expect("Γ₀ is SPD")
        .with_forgetting(Forgetting::new(0.05, 1e4).expect("β, R₀ > 0"))
}

/// The rates with nalgebra's products.
fn textbook<Par, D: Dim, E: Dim, Q: Dim>(
    law: &filtered::LeastSquares<f64, Q>,
    par: &Par,
    state: &LeastSquaresState<f64, D, E, Q>,
    x: &OVector<f64, D>,
    theta_hat: &OVector<f64, Q>,
) -> (OVector<f64, Q>, OMatrix<f64, Q, Q>)
where
    Par: Parameterisation<f64, D, E, Q>,
    adaptid::nalgebra::DefaultAllocator: adaptid::dims::Shapes<D, E, Q>,
{
    let f = Filtered::new(par, LAMBDA, ALPHA, &state.filter, x, theta_hat);
    let g = &state.gamma * f.phi.transpose();
    let theta_dot = &g * &f.e / f.m2;
    let mut gamma_dot = -(&g * g.transpose()) / f.m2;
    if let Some(forget) = law.forgetting() {
        if forget.active(&state.gamma) {
            gamma_dot += &state.gamma * forget.beta();
        }
    }
    (theta_dot, gamma_dot)
}

fn close(a: &[f64], b: &[f64]) {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= 1e-12 * scale, "{x} against {y}");
    }
}

fn rates(rounds: usize) {
    let (b, g0) = (b(), gamma0());
    let par = param::FullMatrix::<f64, Const<N>, Const<M>, Const<P>>::new(b).expect("B finite");
    let par_d = param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::from_column_slice(
        N,
        M,
        b.as_slice(),
    ))
    .expect("B finite");
    let (ls, ls_d) = (
        law(g0),
        law(DMatrix::from_column_slice(P, P, g0.as_slice())),
    );
    let state = LeastSquaresState {
        filter: FilterState {
            xi: SVector::<f64, N>::new(0.3, -1.2, 0.8, 0.1),
            eta: SVector::<f64, M>::new(0.5, -0.7),
        },
        gamma: g0,
    };
    let state_d = LeastSquaresState {
        filter: FilterState {
            xi: DVector::from_column_slice(state.filter.xi.as_slice()),
            eta: DVector::from_column_slice(state.filter.eta.as_slice()),
        },
        gamma: DMatrix::from_column_slice(P, P, g0.as_slice()),
    };
    let (x, u) = (
        SVector::<f64, N>::new(1.0, 0.4, -0.6, 0.2),
        SVector::<f64, M>::new(0.2, 0.9),
    );
    let theta = param::FullMatrix::<f64, Const<N>, Const<M>, Const<P>>::encode(&(a() * 0.9));
    let (xd, ud, td) = (
        DVector::from_column_slice(x.as_slice()),
        DVector::from_column_slice(u.as_slice()),
        DVector::from_column_slice(theta.as_slice()),
    );
    let (pw, eps) = (SMatrix::<f64, N, N>::identity(), SVector::<f64, N>::zeros());
    let (pwd, epsd) = (DMatrix::identity(N, N), DVector::zeros(N));
    let s = Signals {
        x: &x,
        u: &u,
        eps: &eps,
        p: &pw,
        theta_hat: &theta,
        parameterisation: &par,
    };
    let sd = Signals {
        x: &xd,
        u: &ud,
        eps: &epsd,
        p: &pwd,
        theta_hat: &td,
        parameterisation: &par_d,
    };
    // The same numbers to rounding, both sizes.
    let (lib, lib_state) = ls.rates(&s, &state);
    let (book, book_gamma) = textbook(&ls, &par, &state, &x, &theta);
    close(lib.as_slice(), book.as_slice());
    close(lib_state.gamma.as_slice(), book_gamma.as_slice());
    let (lib_d, lib_state_d) = ls_d.rates(&sd, &state_d);
    assert_eq!(lib_d.as_slice(), lib.as_slice(), "Dyn and static differ");
    assert_eq!(lib_state_d.gamma.as_slice(), lib_state.gamma.as_slice());

    let ns = |run: &mut dyn FnMut()| {
        let start = Instant::now();
        run();
        start.elapsed().as_secs_f64() * 1e9 / CALLS as f64
    };
    interleave::compare_all(
        "least-squares rates, n = 4, p = 16",
        rounds,
        "ns",
        &mut [
            ("library, static", &mut || {
                ns(&mut || {
                    for _ in 0..CALLS {
                        black_box(ls.rates(black_box(&s), black_box(&state)));
                    }
                })
            }),
            ("nalgebra products, static", &mut || {
                ns(&mut || {
                    for _ in 0..CALLS {
                        black_box(textbook(&ls, &par, black_box(&state), &x, &theta));
                    }
                })
            }),
            ("library, Dyn", &mut || {
                ns(&mut || {
                    for _ in 0..CALLS {
                        black_box(ls_d.rates(black_box(&sd), black_box(&state_d)));
                    }
                })
            }),
            ("nalgebra products, Dyn", &mut || {
                ns(&mut || {
                    for _ in 0..CALLS {
                        black_box(textbook(&ls_d, &par_d, black_box(&state_d), &xd, &td));
                    }
                })
            }),
        ],
    );
}

/// The plant's samples under two sinusoids per input, by RK4 at DT/10.
fn samples() -> Vec<(SVector<f64, N>, SVector<f64, M>)> {
    let (a, b) = (a(), b());
    let input = |t: f64| {
        SVector::<f64, M>::new(
            (0.7 * t).sin() + (2.3 * t).sin(),
            (1.3 * t).sin() + (3.1 * t + 0.5).sin(),
        )
    };
    let f = |t: f64, x: &SVector<f64, N>| a * x + b * input(t);
    let (mut x, mut out) = (SVector::<f64, N>::zeros(), Vec::with_capacity(SAMPLES));
    let h = DT / 10.0;
    for k in 0..SAMPLES * 10 {
        let t = k as f64 * h;
        if k % 10 == 0 {
            out.push((x, input(t)));
        }
        let k1 = f(t, &x);
        let k2 = f(t + h / 2.0, &(x + k1 * (h / 2.0)));
        let k3 = f(t + h / 2.0, &(x + k2 * (h / 2.0)));
        let k4 = f(t + h, &(x + k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    out
}

fn update(rounds: usize) {
    let (b, g0) = (b(), gamma0());
    let xs = samples();
    let dxs: Vec<(DVector<f64>, DVector<f64>)> = xs
        .iter()
        .map(|(x, u)| {
            (
                DVector::from_column_slice(x.as_slice()),
                DVector::from_column_slice(u.as_slice()),
            )
        })
        .collect();
    let a_m = SMatrix::<f64, N, N>::identity() * -3.0;
    let fixed = || {
        identifier::SeriesParallel::builder(
            a_m,
            param::FullMatrix::<f64, Const<N>, Const<M>, Const<P>>::new(b).expect("B finite"),
            law(g0),
        )
        .build()
        .expect("A_m Hurwitz")
    };
    let dynamic = || {
        identifier::SeriesParallel::builder(
            DMatrix::from_column_slice(N, N, a_m.as_slice()),
            param::FullMatrix::<f64, Dyn, Dyn, Dyn>::new(DMatrix::from_column_slice(
                N,
                M,
                b.as_slice(),
            ))
            .expect("B finite"),
            law(DMatrix::from_column_slice(P, P, g0.as_slice())),
        )
        .build()
        .expect("A_m Hurwitz")
    };
    let per = |start: Instant| start.elapsed().as_secs_f64() * 1e9 / (SAMPLES - 1) as f64;
    let (mut last_static, mut last_dyn) = (Vec::new(), Vec::new());
    interleave::compare_all(
        "least-squares update_interpolated (RK4), n = 4, p = 16",
        rounds,
        "ns/update",
        &mut [
            ("static", &mut || {
                let mut id = fixed();
                let start = Instant::now();
                for k in 1..SAMPLES {
                    id.update_interpolated(
                        &mut Rk4,
                        (&xs[k - 1].0, &xs[k - 1].1),
                        (&xs[k].0, &xs[k].1),
                        DT,
                    )
                    .expect("stable");
                }
                let t = per(start);
                last_static = id.estimate().as_slice().to_vec();
                t
            }),
            ("Dyn", &mut || {
                let mut id = dynamic();
                let start = Instant::now();
                for k in 1..SAMPLES {
                    id.update_interpolated(
                        &mut Rk4,
                        (&dxs[k - 1].0, &dxs[k - 1].1),
                        (&dxs[k].0, &dxs[k].1),
                        DT,
                    )
                    .expect("stable");
                }
                let t = per(start);
                last_dyn = id.estimate().as_slice().to_vec();
                t
            }),
        ],
    );
    assert_eq!(last_static, last_dyn, "the two sizes' estimates differ");
    let error = last_static
        .iter()
        .zip(a().transpose().as_slice())
        .fold(0.0f64, |m, (e, t)| m.max((e - t).abs()));
    println!("  max |θ̂ − θ| after {SAMPLES} samples: {error:.2e}");
}

fn main() {
    let rounds = interleave::rounds().unwrap_or(15);
    rates(rounds);
    update(rounds);
}
