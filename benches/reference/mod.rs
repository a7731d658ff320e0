//! Hand-written references: the arithmetic of the benchmarked framework code on
//! fixed-size arrays, with no traits, no nalgebra and no framework types, so that
//! the framework's overhead is the ratio of the two timings in one run.
//!
//! Each reference does the same work as the framework path it stands beside:
//! dense A_m and P (the framework takes general matrices), Γ = γI, the same
//! finiteness checks on the samples and on the new state, and, for the
//! simulation, the same u(t) evaluations and recording.

// Each benchmark uses part of this module.
#![allow(dead_code, clippy::needless_range_loop)]

macro_rules! online_reference {
    ($module:ident, $t:ty) => {
        /// The full-matrix 4-state series-parallel identifier (paper (3.3), (3.6))
        /// advanced by one RK4 step with x and u held over the step.
        pub mod $module {
            /// The scalar.
            pub type T = $t;

            /// The identifier's 20 states: x̂ and Â (row-major).
            #[derive(Clone, Copy, Debug)]
            pub struct State {
                /// x̂.
                pub x_hat: [T; 4],
                /// Â.
                pub a_hat: [[T; 4]; 4],
            }

            /// A_m, P, γ, B and the state.
            #[derive(Clone, Debug)]
            pub struct Identifier {
                /// A_m.
                pub a_m: [[T; 4]; 4],
                /// P.
                pub p: [[T; 4]; 4],
                /// Γ = γI.
                pub gamma: T,
                /// B.
                pub b: [[T; 2]; 4],
                /// x̂ and Â.
                pub state: State,
            }

            /// x̂̇ = Bu + Âx − A_m ε, Ȧ̂ = γ Pε xᵀ, ε = x − x̂.
            #[inline(always)]
            pub fn rates(id: &Identifier, x: &[T; 4], u: &[T; 2], s: &State) -> State {
                let mut eps = [0.0; 4];
                for i in 0..4 {
                    eps[i] = x[i] - s.x_hat[i];
                }
                let mut out = State {
                    x_hat: [0.0; 4],
                    a_hat: [[0.0; 4]; 4],
                };
                for i in 0..4 {
                    let mut p_eps = 0.0;
                    let mut acc = id.b[i][0] * u[0] + id.b[i][1] * u[1];
                    for j in 0..4 {
                        p_eps += id.p[i][j] * eps[j];
                        acc += s.a_hat[i][j] * x[j] - id.a_m[i][j] * eps[j];
                    }
                    out.x_hat[i] = acc;
                    let g = id.gamma * p_eps;
                    for j in 0..4 {
                        out.a_hat[i][j] = g * x[j];
                    }
                }
                out
            }

            /// y + a·k.
            #[inline(always)]
            pub fn axpy(y: &State, a: T, k: &State) -> State {
                let mut out = *y;
                for i in 0..4 {
                    out.x_hat[i] += a * k.x_hat[i];
                    for j in 0..4 {
                        out.a_hat[i][j] += a * k.a_hat[i][j];
                    }
                }
                out
            }

            fn all_finite(s: &State) -> bool {
                s.x_hat.iter().all(|v| v.is_finite())
                    && s.a_hat.iter().flatten().all(|v| v.is_finite())
            }

            /// One RK4 step of length `dt` from the held sample (x, u); `None` on a
            /// non-finite sample, a bad dt or a non-finite result (state kept).
            #[inline(never)]
            pub fn update<'a>(
                id: &'a mut Identifier,
                x: &[T; 4],
                u: &[T; 2],
                dt: T,
            ) -> Option<&'a [[T; 4]; 4]> {
                if !(x.iter().chain(u).all(|v| v.is_finite()) && dt.is_finite() && dt > 0.0) {
                    return None;
                }
                let y = id.state;
                let (half, sixth) = (dt * 0.5, dt / 6.0);
                let k1 = rates(id, x, u, &y);
                let k2 = rates(id, x, u, &axpy(&y, half, &k1));
                let k3 = rates(id, x, u, &axpy(&y, half, &k2));
                let k4 = rates(id, x, u, &axpy(&y, dt, &k3));
                let third = sixth + sixth;
                let next = axpy(
                    &axpy(&axpy(&axpy(&y, sixth, &k1), third, &k2), third, &k3),
                    sixth,
                    &k4,
                );
                if !all_finite(&next) {
                    return None;
                }
                id.state = next;
                Some(&id.state.a_hat)
            }

            /// (x̂̇, ż, Pε) of the held step's reduced state at the stage (x̂, z):
            /// x̂̇ = Bu + z − A_m ε, ż = γ|x|²·Pε, ε = x − x̂.
            #[inline(always)]
            fn held_rates(
                id: &Identifier,
                x: &[T; 4],
                known: &[T; 4],
                g: T,
                xh: &[T; 4],
                z: &[T; 4],
            ) -> ([T; 4], [T; 4], [T; 4]) {
                let mut eps = [0.0; 4];
                for i in 0..4 {
                    eps[i] = x[i] - xh[i];
                }
                let (mut xd, mut zd, mut pe) = ([0.0; 4], [0.0; 4], [0.0; 4]);
                for i in 0..4 {
                    let (mut p_eps, mut am_eps) = (0.0, 0.0);
                    for j in 0..4 {
                        p_eps += id.p[i][j] * eps[j];
                        am_eps += id.a_m[i][j] * eps[j];
                    }
                    xd[i] = known[i] + z[i] - am_eps;
                    zd[i] = g * p_eps;
                    pe[i] = p_eps;
                }
                (xd, zd, pe)
            }

            /// y + a·k on four numbers.
            #[inline(always)]
            fn stage(y: &[T; 4], a: T, k: &[T; 4]) -> [T; 4] {
                let mut out = *y;
                for i in 0..4 {
                    out[i] += a * k[i];
                }
                out
            }

            /// The same RK4 step using its structure (docs/theory.md §10):
            /// with x held, Â enters x̂̇ only through z = Âx, which moves at
            /// ż = γ|x|²·Pε, and Â's change over the step is the rank-one
            /// γ·s·xᵀ with s = Σ bᵢh·Pεᵢ. Eight numbers per stage instead of
            /// twenty, and no product with Â in the stages. The same checks
            /// as [`update`].
            #[inline(never)]
            pub fn update_rank_one<'a>(
                id: &'a mut Identifier,
                x: &[T; 4],
                u: &[T; 2],
                dt: T,
            ) -> Option<&'a [[T; 4]; 4]> {
                if !(x.iter().chain(u).all(|v| v.is_finite()) && dt.is_finite() && dt > 0.0) {
                    return None;
                }
                let (x_hat, a_hat) = (&id.state.x_hat, &id.state.a_hat);
                let (mut known, mut z) = ([0.0; 4], [0.0; 4]);
                let mut xx = 0.0;
                for i in 0..4 {
                    known[i] = id.b[i][0] * u[0] + id.b[i][1] * u[1];
                    let mut acc = 0.0;
                    for j in 0..4 {
                        acc += a_hat[i][j] * x[j];
                    }
                    z[i] = acc;
                    xx += x[i] * x[i];
                }
                let g = id.gamma * xx;
                let (half, sixth) = (dt * 0.5, dt / 6.0);
                let third = sixth + sixth;
                let (xd1, zd1, pe1) = held_rates(id, x, &known, g, x_hat, &z);
                let (xd2, zd2, pe2) = held_rates(
                    id,
                    x,
                    &known,
                    g,
                    &stage(x_hat, half, &xd1),
                    &stage(&z, half, &zd1),
                );
                let (xd3, zd3, pe3) = held_rates(
                    id,
                    x,
                    &known,
                    g,
                    &stage(x_hat, half, &xd2),
                    &stage(&z, half, &zd2),
                );
                let (xd4, _, pe4) = held_rates(
                    id,
                    x,
                    &known,
                    g,
                    &stage(x_hat, dt, &xd3),
                    &stage(&z, dt, &zd3),
                );
                let (mut new_x, mut new_a) = (*x_hat, *a_hat);
                let mut finite = true;
                for i in 0..4 {
                    new_x[i] += sixth * xd1[i] + third * xd2[i] + third * xd3[i] + sixth * xd4[i];
                    let s = sixth * pe1[i] + third * pe2[i] + third * pe3[i] + sixth * pe4[i];
                    let gs = id.gamma * s;
                    finite &= new_x[i].is_finite();
                    for j in 0..4 {
                        new_a[i][j] += gs * x[j];
                        finite &= new_a[i][j].is_finite();
                    }
                }
                if !finite {
                    return None;
                }
                id.state.x_hat = new_x;
                id.state.a_hat = new_a;
                Some(&id.state.a_hat)
            }
        }
    };
}

online_reference!(online_f64, f64);
online_reference!(online_f32, f32);

/// The paper's simulation (plant (2.7) + identifier (3.3) + law (3.6), 24 states)
/// by RK4 at a fixed step, recording Ω̂ = (Â[1][3] − Â[3][1])/4 every `every` steps.
pub mod paper {
    use super::online_f64::{axpy as id_axpy, rates as id_rates, Identifier, State};

    /// The plant state and the identifier state together.
    #[derive(Clone, Copy, Debug)]
    struct Joint {
        x: [f64; 4],
        id: State,
    }

    fn joint_axpy(y: &Joint, a: f64, k: &Joint) -> Joint {
        let mut x = y.x;
        for i in 0..4 {
            x[i] += a * k.x[i];
        }
        Joint {
            x,
            id: id_axpy(&y.id, a, &k.id),
        }
    }

    /// u(t) of the paper's (3.16).
    #[inline(always)]
    fn input(t: f64) -> [f64; 2] {
        [400.0 * (2.0 * t).sin(), 400.0 * (10.0 * t).sin()]
    }

    #[inline(always)]
    fn rates(a: &[[f64; 4]; 4], id: &Identifier, u: &[f64; 2], y: &Joint) -> Joint {
        let mut x_dot = [0.0; 4];
        for i in 0..4 {
            let mut acc = id.b[i][0] * u[0] + id.b[i][1] * u[1];
            for j in 0..4 {
                acc += a[i][j] * y.x[j];
            }
            x_dot[i] = acc;
        }
        Joint {
            x: x_dot,
            id: id_rates(id, &y.x, u, &y.id),
        }
    }

    /// Runs `steps` RK4 steps of `dt` from x(0) = 0 and the identifier's state;
    /// returns the recorded Ω̂ (the initial instant, then every `every` steps and
    /// the final one) and the final identifier state, or `None` on divergence.
    #[inline(never)]
    pub fn run(
        a: &[[f64; 4]; 4],
        id: &Identifier,
        dt: f64,
        steps: usize,
        every: usize,
    ) -> Option<(Vec<f64>, State)> {
        let omega = |s: &State| (s.a_hat[1][3] - s.a_hat[3][1]) / 4.0;
        let mut record = Vec::with_capacity(steps / every + 2);
        let mut y = Joint {
            x: [0.0; 4],
            id: id.state,
        };
        let mut time = 0.0;
        record.push(omega(&y.id));
        // u at the step's start is the previous step's u at its end: two
        // evaluations of u per step (at t + h/2 and t + h).
        let mut u_start = input(time);
        for k in 0..steps {
            let t_next = dt * (k + 1) as f64;
            let h = t_next - time;
            let (half, sixth) = (h * 0.5, h / 6.0);
            let (u_half, u_end) = (input(time + half), input(time + h));
            let k1 = rates(a, id, &u_start, &y);
            let k2 = rates(a, id, &u_half, &joint_axpy(&y, half, &k1));
            let k3 = rates(a, id, &u_half, &joint_axpy(&y, half, &k2));
            let k4 = rates(a, id, &u_end, &joint_axpy(&y, h, &k3));
            u_start = u_end;
            let third = sixth + sixth;
            let next = joint_axpy(
                &joint_axpy(
                    &joint_axpy(&joint_axpy(&y, sixth, &k1), third, &k2),
                    third,
                    &k3,
                ),
                sixth,
                &k4,
            );
            // A branch-free pass: in this loop it compiles to fewer
            // instructions than `all` (the online step above is the opposite).
            if !(next
                .x
                .iter()
                .chain(&next.id.x_hat)
                .chain(next.id.a_hat.iter().flatten())
                .fold(true, |ok, v| ok & v.is_finite()))
            {
                return None;
            }
            y = next;
            time = t_next;
            if (k + 1) % every == 0 || k + 1 == steps {
                record.push(omega(&y.id));
            }
        }
        Some((record, y.id))
    }
}
