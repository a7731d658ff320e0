//! Dense linear algebra on static `N × N` matrices, without allocation.
//!
//! nalgebra's general eigen-solvers need `DimSub<U1>` bounds that a generic
//! `Const<N>` does not satisfy, and its dynamic matrices need a heap. The
//! construction-time checks (Hurwitz, positive definiteness) and the Lyapunov
//! solver need only three classical algorithms, written here on `SMatrix`:
//!
//! - eigenvalues of a general matrix: Parlett–Reinsch balancing, reduction to
//!   Hessenberg form by stabilised elementary similarities and the Francis
//!   double-shift QR iteration (the EISPACK `balanc`/`elmhes`/`hqr` sequence);
//! - eigenvalues of a symmetric matrix: the cyclic Jacobi method;
//! - the inverse and log |det| by Gauss–Jordan elimination with partial pivoting.
//!
//! Every loop has a fixed iteration limit, so these functions never hang on
//! adversarial input; failure is reported as `None`.

use nalgebra::{SMatrix, SVector};

use crate::scalar::constant;
use crate::Scalar;

/// |a| with the sign of b (Fortran's `SIGN`).
#[inline]
fn sign<T: Scalar>(a: T, b: T) -> T {
    if b >= T::zero() {
        a.abs()
    } else {
        -a.abs()
    }
}

/// Balances `a` in place by exact powers of two, so that rows and columns have
/// comparable norms; a similarity transform, so the eigenvalues are unchanged and
/// the QR iteration sees a better-conditioned matrix.
fn balance<T: Scalar, const N: usize>(a: &mut SMatrix<T, N, N>) {
    let radix: T = constant(2.0);
    let radix2 = radix * radix;
    let threshold: T = constant(0.95);
    // Each sweep either rescales or terminates; 64 sweeps is far beyond what a
    // finite matrix needs (scale factors are powers of two within the exponent range).
    for _ in 0..64 {
        let mut done = true;
        for i in 0..N {
            let (mut c, mut r) = (T::zero(), T::zero());
            for j in 0..N {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            if c == T::zero() || r == T::zero() {
                continue;
            }
            let s = c + r;
            let mut f = T::one();
            let mut g = r / radix;
            let mut guard = 0;
            while c < g && guard < 256 {
                f *= radix;
                c *= radix2;
                guard += 1;
            }
            g = r * radix;
            while c > g && guard < 512 {
                f /= radix;
                c /= radix2;
                guard += 1;
            }
            if (c + r) / f < threshold * s {
                done = false;
                let g = T::one() / f;
                for j in 0..N {
                    a[(i, j)] *= g;
                }
                for j in 0..N {
                    a[(j, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
}

/// Reduces `a` to upper Hessenberg form in place by stabilised elementary
/// similarity transforms (Gaussian elimination with pivoting), and zeroes the
/// entries below the subdiagonal.
fn hessenberg<T: Scalar, const N: usize>(a: &mut SMatrix<T, N, N>) {
    for m in 1..N.saturating_sub(1) {
        let (mut x, mut pivot) = (T::zero(), m);
        for j in m..N {
            if a[(j, m - 1)].abs() > x.abs() {
                x = a[(j, m - 1)];
                pivot = j;
            }
        }
        if pivot != m {
            for j in (m - 1)..N {
                a.swap((pivot, j), (m, j));
            }
            for j in 0..N {
                a.swap((j, pivot), (j, m));
            }
        }
        if x != T::zero() {
            for i in (m + 1)..N {
                let mut y = a[(i, m - 1)];
                if y != T::zero() {
                    y /= x;
                    a[(i, m - 1)] = y;
                    for j in m..N {
                        let v = a[(m, j)];
                        a[(i, j)] -= y * v;
                    }
                    for j in 0..N {
                        let v = a[(j, i)];
                        a[(j, m)] += y * v;
                    }
                }
            }
        }
    }
    for j in 0..N {
        for i in (j + 2)..N {
            a[(i, j)] = T::zero();
        }
    }
}

/// The eigenvalues (real parts, imaginary parts) of an upper Hessenberg matrix
/// by the Francis double-shift QR iteration, or `None` if an eigenvalue needs
/// more than 60 iterations (exceptional shifts are tried at 10, 20, …).
#[allow(clippy::many_single_char_names)]
fn hessenberg_eigenvalues<T: Scalar, const N: usize>(
    mut a: SMatrix<T, N, N>,
) -> Option<(SVector<T, N>, SVector<T, N>)> {
    // The classical algorithm is written with 1-based indices; `h!(i, j)` keeps
    // them so the code can be checked line by line against its published form.
    macro_rules! h {
        ($i:expr, $j:expr) => {
            a[($i - 1, $j - 1)]
        };
    }
    let mut wr = SVector::<T, N>::zeros();
    let mut wi = SVector::<T, N>::zeros();
    let half: T = constant(0.5);
    let mut anorm = T::zero();
    for i in 1..=N {
        for j in i.saturating_sub(1).max(1)..=N {
            anorm += h!(i, j).abs();
        }
    }
    let mut nn = N;
    let mut t = T::zero();
    while nn >= 1 {
        let mut its = 0;
        loop {
            let mut l = nn;
            while l >= 2 {
                let mut s = h!(l - 1, l - 1).abs() + h!(l, l).abs();
                if s == T::zero() {
                    s = anorm;
                }
                if h!(l, l - 1).abs() + s == s {
                    h!(l, l - 1) = T::zero();
                    break;
                }
                l -= 1;
            }
            let mut x = h!(nn, nn);
            if l == nn {
                // one real root
                wr[nn - 1] = x + t;
                wi[nn - 1] = T::zero();
                nn -= 1;
                break;
            }
            let mut y = h!(nn - 1, nn - 1);
            let mut w = h!(nn, nn - 1) * h!(nn - 1, nn);
            if l == nn - 1 {
                // a 2 × 2 block: two real roots or a complex pair
                let p = half * (y - x);
                let q = p * p + w;
                let z = q.abs().sqrt();
                x += t;
                if q >= T::zero() {
                    let z = p + sign(z, p);
                    wr[nn - 2] = x + z;
                    wr[nn - 1] = if z != T::zero() { x - w / z } else { x + z };
                    wi[nn - 2] = T::zero();
                    wi[nn - 1] = T::zero();
                } else {
                    wr[nn - 2] = x + p;
                    wr[nn - 1] = x + p;
                    wi[nn - 2] = -z;
                    wi[nn - 1] = z;
                }
                nn -= 2;
                break;
            }
            if its == 60 {
                return None;
            }
            if its % 10 == 0 && its > 0 {
                // exceptional shift
                t += x;
                for i in 1..=nn {
                    h!(i, i) -= x;
                }
                let s = h!(nn, nn - 1).abs() + h!(nn - 1, nn - 2).abs();
                x = constant::<T>(0.75) * s;
                y = x;
                w = constant::<T>(-0.4375) * s * s;
            }
            its += 1;
            // Look for two consecutive small subdiagonal elements.
            let mut m = nn - 2;
            let (mut p, mut q, mut r);
            loop {
                let z = h!(m, m);
                r = x - z;
                let s = y - z;
                p = (r * s - w) / h!(m + 1, m) + h!(m, m + 1);
                q = h!(m + 1, m + 1) - z - r - s;
                r = h!(m + 2, m + 1);
                let s = p.abs() + q.abs() + r.abs();
                p /= s;
                q /= s;
                r /= s;
                if m == l {
                    break;
                }
                let u = h!(m, m - 1).abs() * (q.abs() + r.abs());
                let v = p.abs() * (h!(m - 1, m - 1).abs() + z.abs() + h!(m + 1, m + 1).abs());
                if u + v == v {
                    break;
                }
                m -= 1;
            }
            for i in (m + 2)..=nn {
                h!(i, i - 2) = T::zero();
                if i != m + 2 {
                    h!(i, i - 3) = T::zero();
                }
            }
            // Double QR step on rows l..nn and columns m..nn.
            for k in m..nn {
                if k != m {
                    p = h!(k, k - 1);
                    q = h!(k + 1, k - 1);
                    r = T::zero();
                    if k != nn - 1 {
                        r = h!(k + 2, k - 1);
                    }
                    x = p.abs() + q.abs() + r.abs();
                    if x != T::zero() {
                        p /= x;
                        q /= x;
                        r /= x;
                    }
                }
                let s = sign((p * p + q * q + r * r).sqrt(), p);
                if s != T::zero() {
                    if k == m {
                        if l != m {
                            h!(k, k - 1) = -h!(k, k - 1);
                        }
                    } else {
                        h!(k, k - 1) = -s * x;
                    }
                    p += s;
                    x = p / s;
                    y = q / s;
                    let z = r / s;
                    q /= p;
                    r /= p;
                    for j in k..=nn {
                        let mut p = h!(k, j) + q * h!(k + 1, j);
                        if k != nn - 1 {
                            p += r * h!(k + 2, j);
                            h!(k + 2, j) -= p * z;
                        }
                        h!(k + 1, j) -= p * y;
                        h!(k, j) -= p * x;
                    }
                    let mmin = if nn < k + 3 { nn } else { k + 3 };
                    for i in l..=mmin {
                        let mut p = x * h!(i, k) + y * h!(i, k + 1);
                        if k != nn - 1 {
                            p += z * h!(i, k + 2);
                            h!(i, k + 2) -= p * r;
                        }
                        h!(i, k + 1) -= p * q;
                        h!(i, k) -= p;
                    }
                }
            }
            if l + 1 >= nn {
                break;
            }
        }
    }
    Some((wr, wi))
}

/// The eigenvalues of a general square matrix as (real parts, imaginary parts),
/// in no particular order; `None` if the QR iteration does not converge or an
/// entry is not finite.
pub(crate) fn eigenvalues<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
) -> Option<(SVector<T, N>, SVector<T, N>)> {
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut h = *a;
    balance(&mut h);
    hessenberg(&mut h);
    hessenberg_eigenvalues(h).filter(|(re, im)| re.iter().chain(im.iter()).all(|v| v.is_finite()))
}

/// The eigenvalues of the symmetric part of `m`, ascending, by the cyclic
/// Jacobi method shared with the persistence-of-excitation monitor.
pub(crate) fn symmetric_eigenvalues<T: Scalar, const N: usize>(
    m: &SMatrix<T, N, N>,
) -> SVector<T, N> {
    crate::monitor::symmetric_eigen(&m.symmetric_part()).0
}

/// `a⁻¹` and `ln |det a|` by Gauss–Jordan elimination with partial pivoting, or
/// `None` if a pivot is zero or the result is not finite.
pub(crate) fn inverse_and_log_det<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
) -> Option<(SMatrix<T, N, N>, T)> {
    let mut m = *a;
    let mut inv = SMatrix::<T, N, N>::identity();
    let mut log_det = T::zero();
    for col in 0..N {
        let mut pivot = col;
        for row in (col + 1)..N {
            if m[(row, col)].abs() > m[(pivot, col)].abs() {
                pivot = row;
            }
        }
        let d = m[(pivot, col)];
        if d == T::zero() || !d.is_finite() {
            return None;
        }
        if pivot != col {
            m.swap_rows(pivot, col);
            inv.swap_rows(pivot, col);
        }
        log_det += d.abs().ln();
        let scale = T::one() / d;
        for j in 0..N {
            m[(col, j)] *= scale;
            inv[(col, j)] *= scale;
        }
        for row in 0..N {
            if row == col {
                continue;
            }
            let f = m[(row, col)];
            if f == T::zero() {
                continue;
            }
            for j in 0..N {
                let (mv, iv) = (m[(col, j)], inv[(col, j)]);
                m[(row, j)] -= f * mv;
                inv[(row, j)] -= f * iv;
            }
        }
    }
    if inv.iter().all(|v| v.is_finite()) && log_det.is_finite() {
        Some((inv, log_det))
    } else {
        None
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{DMatrix, Matrix2, Matrix3, Matrix4, Matrix6};
    use proptest::prelude::*;

    fn sorted(mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        v
    }

    /// Our eigenvalues and nalgebra's (dynamic, heap-based) agree to a relative
    /// 1e-9 of ‖A‖: both are backward stable, so each eigenvalue of a matrix with
    /// well-separated, non-defective eigenvalues is within a few ε·‖A‖·κ of the
    /// exact one; random matrices have κ far below 1e6.
    fn check_against_nalgebra<const N: usize>(a: &SMatrix<f64, N, N>) {
        let (re, im) = eigenvalues(a).expect("QR iteration converges");
        let ours = sorted(re.iter().copied().zip(im.iter().copied()).collect());
        let theirs = sorted(
            DMatrix::from_column_slice(N, N, a.as_slice())
                .complex_eigenvalues()
                .iter()
                .map(|z| (z.re, z.im))
                .collect(),
        );
        let scale = a.norm().max(1.0);
        for (o, t) in ours.iter().zip(&theirs) {
            assert!(
                (o.0 - t.0).abs() <= 1e-9 * scale && (o.1 - t.1).abs() <= 1e-9 * scale,
                "ours {ours:?} nalgebra {theirs:?}"
            );
        }
    }

    #[test]
    fn eigenvalues_of_known_matrices() {
        // rotation-like block: −1 ± 2i
        let (re, im) = eigenvalues(&Matrix2::<f64>::new(-1.0, 2.0, -2.0, -1.0)).unwrap();
        assert_relative_eq!(re[0], -1.0, epsilon = 1e-14);
        assert_relative_eq!(im[0].abs(), 2.0, epsilon = 1e-14);
        // companion matrix of (s+1)(s+2)(s+3) = s³ + 6s² + 11s + 6
        let c = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0);
        let (re, im) = eigenvalues(&c).unwrap();
        let mut re: Vec<f64> = re.iter().copied().collect();
        re.sort_by(f64::total_cmp);
        // a companion matrix is ill-conditioned for its eigenvalues: 1e-12 allows κ ≈ 1e3
        for (got, want) in re.iter().zip([-3.0, -2.0, -1.0]) {
            assert_relative_eq!(*got, want, epsilon = 1e-12);
        }
        assert!(im.amax() < 1e-12);
        // the gyroscope's structure: two lightly damped oscillators, coupled
        check_against_nalgebra(&Matrix4::new(
            0.0, 1.0, 0.0, 0.0, -1.2, -0.01, -0.05, -0.18, 0.0, 0.0, 0.0, 1.0, -0.05, 0.22, -0.8,
            -0.02,
        ));
        // already triangular, and a zero matrix
        check_against_nalgebra(&Matrix3::new(1.0, 2.0, 3.0, 0.0, 4.0, 5.0, 0.0, 0.0, 6.0));
        check_against_nalgebra(&Matrix3::<f64>::zeros());
        // badly scaled: balancing brings it back to O(1)
        check_against_nalgebra(&Matrix3::new(
            -1.0, 1e6, 0.0, 1e-6, -2.0, 1e-3, 0.0, 1e3, -3.0,
        ));
    }

    #[test]
    fn eigenvalues_reject_non_finite() {
        assert!(eigenvalues(&Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)).is_none());
        assert!(eigenvalues(&Matrix2::new(f64::INFINITY, 0.0, 0.0, 1.0)).is_none());
    }

    #[test]
    fn symmetric_eigenvalues_known() {
        let e = symmetric_eigenvalues(&Matrix2::new(2.0, 1.0, 1.0, 2.0));
        let (lo, hi) = (e.min(), e.max());
        assert_relative_eq!(lo, 1.0, epsilon = 1e-15);
        assert_relative_eq!(hi, 3.0, epsilon = 1e-15);
        // nearly singular: eigenvalues 1e-12 and 2 − 1e-12 of [[1, 1−1e-12], [1−1e-12, 1]]
        let d = 1e-12_f64;
        let e = symmetric_eigenvalues(&Matrix2::new(1.0, 1.0 - d, 1.0 - d, 1.0));
        assert!((e.min() - d).abs() < 1e-15, "{e}");
    }

    #[test]
    fn inverse_and_determinant() {
        let a = Matrix3::new(0.0, 2.0, 1.0, 1.0, 0.0, 0.0, 3.0, 1.0, 4.0);
        let (inv, log_det) = inverse_and_log_det(&a).unwrap();
        assert_relative_eq!(inv * a, Matrix3::identity(), epsilon = 1e-14);
        // det = −2·(4 − 0) + 1·(1 − 0) = −7
        assert_relative_eq!(log_det, 7.0_f64.ln(), epsilon = 1e-14);
        assert!(inverse_and_log_det(&Matrix2::new(1.0, 2.0, 2.0, 4.0)).is_none());
    }

    fn matrix6() -> impl Strategy<Value = Matrix6<f64>> {
        proptest::collection::vec(-3.0..3.0, 36).prop_map(|v| Matrix6::from_column_slice(&v))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn random_eigenvalues_agree_with_nalgebra(a in matrix6()) {
            check_against_nalgebra(&a);
            let a3 = a.fixed_view::<3, 3>(0, 0).into_owned();
            check_against_nalgebra(&a3);
        }

        #[test]
        fn random_symmetric_eigenvalues_agree(a in matrix6()) {
            let s = a.symmetric_part();
            let mut ours: Vec<f64> = symmetric_eigenvalues(&s).iter().copied().collect();
            ours.sort_by(f64::total_cmp);
            let mut theirs: Vec<f64> = DMatrix::from_column_slice(6, 6, s.as_slice())
                .symmetric_eigenvalues().iter().copied().collect();
            theirs.sort_by(f64::total_cmp);
            // both backward stable: eigenvalues agree to a few ε·‖S‖
            for (o, t) in ours.iter().zip(&theirs) {
                prop_assert!((o - t).abs() <= 1e-13 * s.norm().max(1.0));
            }
        }
    }
}
