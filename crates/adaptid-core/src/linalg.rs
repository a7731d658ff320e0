//! Dense linear algebra on square matrices of any nalgebra dimension `D: Dim`:
//! static (`Const<N>`, without allocation) or dynamic (`Dyn`, on the heap).
//!
//! nalgebra's general eigen-solvers and its `Schur` need `DimSub<U1>` bounds that
//! a generic `Const<N>` does not satisfy. The construction-time checks (Hurwitz,
//! positive definiteness) and the Lyapunov solver need only two classical
//! algorithms, written here once for every dimension:
//!
//! - the real Schur form A = U·T·Uᵀ of a general matrix, with its eigenvalues:
//!   Householder reduction to Hessenberg form and the Francis double-shift QR
//!   iteration with accumulated transformations and standardised 2 × 2 blocks
//!   (the LAPACK `gehrd`/`orghr`/`lahqr`/`lanv2` sequence, unblocked), after
//!   Parlett–Reinsch balancing when only the eigenvalues are wanted;
//! - eigenvalues of a symmetric matrix: the cyclic Jacobi method.
//!
//! Every loop has a fixed iteration limit, so these functions never hang on
//! adversarial input; failure is reported as `None`.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};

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
fn balance<T: Scalar, D: Dim>(a: &mut OMatrix<T, D, D>)
where
    DefaultAllocator: Allocator<D, D>,
{
    let n = a.nrows();
    let radix: T = constant(2.0);
    let radix2 = radix * radix;
    let threshold: T = constant(0.95);
    // Each sweep either rescales or terminates; 64 sweeps is far beyond what a
    // finite matrix needs (scale factors are powers of two within the exponent range).
    for _ in 0..64 {
        let mut done = true;
        for i in 0..n {
            let (mut c, mut r) = (T::zero(), T::zero());
            for j in 0..n {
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
                for j in 0..n {
                    a[(i, j)] *= g;
                }
                for j in 0..n {
                    a[(j, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
}

/// A Householder reflector I − β·v·vᵀ of length `L` (2 or 3) that maps `x` to
/// a multiple of the first unit vector; β = 0 (the identity) for x = 0. The
/// vector is scaled by its largest entry first, so no square over- or underflows.
fn householder<T: Scalar, const L: usize>(x: [T; L]) -> ([T; L], T) {
    let scale = x.iter().fold(T::zero(), |m, v| m.max(v.abs()));
    if scale == T::zero() {
        return (x, T::zero());
    }
    let mut v = x.map(|v| v / scale);
    let norm = v.iter().fold(T::zero(), |s, v| s + *v * *v).sqrt();
    // v₀ − α with α = −sign(v₀)·|v|: an addition of like signs, no cancellation.
    v[0] += sign(norm, v[0]);
    let vv = v.iter().fold(T::zero(), |s, v| s + *v * *v);
    (v, constant::<T>(2.0) / vv)
}

/// Rows `r..r + L` of `m` ← (I − βvvᵀ)·rows, for the columns `cols`.
fn reflect_rows<T: Scalar, D: Dim, const L: usize>(
    m: &mut OMatrix<T, D, D>,
    r: usize,
    v: &[T; L],
    beta: T,
    cols: core::ops::Range<usize>,
) where
    DefaultAllocator: Allocator<D, D>,
{
    for j in cols {
        let s = (0..L).fold(T::zero(), |s, i| s + v[i] * m[(r + i, j)]) * beta;
        for i in 0..L {
            m[(r + i, j)] -= s * v[i];
        }
    }
}

/// Columns `c..c + L` of `m` ← columns·(I − βvvᵀ), for the rows `rows`.
fn reflect_cols<T: Scalar, D: Dim, const L: usize>(
    m: &mut OMatrix<T, D, D>,
    c: usize,
    v: &[T; L],
    beta: T,
    rows: core::ops::Range<usize>,
) where
    DefaultAllocator: Allocator<D, D>,
{
    for i in rows {
        let s = (0..L).fold(T::zero(), |s, j| s + m[(i, c + j)] * v[j]) * beta;
        for j in 0..L {
            m[(i, c + j)] -= s * v[j];
        }
    }
}

/// Rows `i` and `i + 1` of `m` ← [c s; −s c]·rows, for the columns `cols`
/// (the BLAS `rot` on two rows).
fn rotate_rows<T: Scalar, D: Dim>(
    m: &mut OMatrix<T, D, D>,
    i: usize,
    c: T,
    s: T,
    cols: core::ops::Range<usize>,
) where
    DefaultAllocator: Allocator<D, D>,
{
    for j in cols {
        let (x, y) = (m[(i, j)], m[(i + 1, j)]);
        m[(i, j)] = c * x + s * y;
        m[(i + 1, j)] = c * y - s * x;
    }
}

/// Columns `j` and `j + 1` of `m` ← columns·[c −s; s c], for the rows `rows`.
fn rotate_cols<T: Scalar, D: Dim>(
    m: &mut OMatrix<T, D, D>,
    j: usize,
    c: T,
    s: T,
    rows: core::ops::Range<usize>,
) where
    DefaultAllocator: Allocator<D, D>,
{
    for i in rows {
        let (x, y) = (m[(i, j)], m[(i, j + 1)]);
        m[(i, j)] = c * x + s * y;
        m[(i, j + 1)] = c * y - s * x;
    }
}

/// The standardised Schur factorisation of a real 2 × 2 block (LAPACK's `lanv2`):
/// `[a b; c d] = [cs −sn; sn cs]·[a' b'; c' d']·[cs sn; −sn cs]` where either
/// c' = 0 (two real eigenvalues a', d') or a' = d' and b'·c' < 0 (the complex
/// pair a' ± i√|b'c'|). Returns (a', b', c', d', cs, sn).
#[allow(clippy::many_single_char_names)]
fn standardise_2x2<T: Scalar>(a: T, b: T, c: T, d: T) -> (T, T, T, T, T, T) {
    let (zero, one, half) = (T::zero(), T::one(), constant::<T>(0.5));
    let eps = T::default_epsilon();
    if c == zero {
        return (a, b, c, d, one, zero);
    }
    if b == zero {
        // swap rows and columns
        return (d, -c, zero, a, zero, one);
    }
    if a - d == zero && sign(one, b) != sign(one, c) {
        return (a, b, c, d, one, zero);
    }
    let temp = a - d;
    let p = half * temp;
    let bcmax = b.abs().max(c.abs());
    let bcmis = b.abs().min(c.abs()) * sign(one, b) * sign(one, c);
    let scale = p.abs().max(bcmax);
    let z = (p / scale) * p + (bcmax / scale) * bcmis;
    if z >= constant::<T>(4.0) * eps {
        // Real eigenvalues: a' and d', computed without cancellation.
        let z = p + sign(scale.sqrt() * z.sqrt(), p);
        let a1 = d + z;
        let d1 = d - (bcmax / z) * bcmis;
        let tau = c.hypot(z);
        return (a1, b - c, zero, d1, z / tau, c / tau);
    }
    // Complex eigenvalues, or real (almost) equal ones: make the diagonal equal.
    let sigma = b + c;
    let tau = sigma.hypot(temp);
    let mut cs = (half * (one + sigma.abs() / tau)).sqrt();
    let mut sn = -(p / (tau * cs)) * sign(one, sigma);
    let (aa, bb) = (a * cs + b * sn, -a * sn + b * cs);
    let (cc, dd) = (c * cs + d * sn, -c * sn + d * cs);
    let mut b1 = bb * cs + dd * sn;
    let mut c1 = -aa * sn + cc * cs;
    let mid = half * ((aa * cs + cc * sn) + (-bb * sn + dd * cs));
    let (mut a1, mut d1) = (mid, mid);
    if c1 != zero {
        if b1 != zero {
            if sign(one, b1) == sign(one, c1) {
                // real eigenvalues after all: reduce to upper triangular form
                let (sab, sac) = (b1.abs().sqrt(), c1.abs().sqrt());
                let p = sign(sab * sac, c1);
                let tau = one / (b1 + c1).abs().sqrt();
                a1 = mid + p;
                d1 = mid - p;
                b1 -= c1;
                c1 = zero;
                let (cs1, sn1) = (sab * tau, sac * tau);
                let t = cs * cs1 - sn * sn1;
                sn = cs * sn1 + sn * cs1;
                cs = t;
            }
        } else {
            b1 = -c1;
            c1 = zero;
            let t = cs;
            cs = -sn;
            sn = t;
        }
    }
    (a1, b1, c1, d1, cs, sn)
}

/// (T, U) of a real Schur form A = U·T·Uᵀ.
pub(crate) type SchurForm<T, D> = (OMatrix<T, D, D>, OMatrix<T, D, D>);

/// The real Schur decomposition `a = U·T·Uᵀ`: `U` orthogonal, `T` upper
/// quasi-triangular with 1 × 1 blocks (real eigenvalues) and standardised
/// 2 × 2 blocks (complex pairs: equal diagonal, off-diagonal of opposite signs),
/// every entry below them exactly zero.
///
/// Householder reduction to Hessenberg form, then the Francis double-shift QR
/// iteration with the transformations applied to all of T and accumulated in U
/// (the LAPACK `gehrd`/`orghr`/`lahqr` sequence, unblocked). A subdiagonal entry
/// is set to zero once it is negligible by the Ahues–Tisseur test at relative
/// level `deflation` (ε for an accurate factorisation); `None` if an eigenvalue
/// needs more than 30·max(10, N) iterations or an entry is not finite. Both
/// parts are orthogonal transformations, so the factorisation is backward
/// stable: U·T·Uᵀ = a + E with ‖E‖ a small multiple of ε‖a‖.
#[allow(clippy::many_single_char_names)]
pub(crate) fn real_schur<T: Scalar, D: Dim>(
    a: &OMatrix<T, D, D>,
    deflation: T,
) -> Option<SchurForm<T, D>>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    let (d, _) = a.shape_generic();
    let n = a.nrows();
    let mut h = a.clone();
    let mut u = OMatrix::<T, D, D>::identity_generic(d, d);
    let zero = T::zero();
    let mut x = OVector::<T, D>::zeros_generic(d, U1);
    // Hessenberg reduction: the reflector of step k zeroes column k below k + 1.
    for k in 0..n.saturating_sub(2) {
        x.fill(zero);
        let len = n - k - 1;
        for i in 0..len {
            x[i] = h[(k + 1 + i, k)];
        }
        // A reflector of length `len` held in a vector of the full size (zeros past `len`).
        let (v, beta) = householder_n(&x, len);
        if beta == zero {
            continue;
        }
        for j in k..n {
            let s = (0..len).fold(zero, |s, i| s + v[i] * h[(k + 1 + i, j)]) * beta;
            for i in 0..len {
                h[(k + 1 + i, j)] -= s * v[i];
            }
        }
        for r in 0..n {
            let s = (0..len).fold(zero, |s, j| s + h[(r, k + 1 + j)] * v[j]) * beta;
            for j in 0..len {
                h[(r, k + 1 + j)] -= s * v[j];
            }
            let s = (0..len).fold(zero, |s, j| s + u[(r, k + 1 + j)] * v[j]) * beta;
            for j in 0..len {
                u[(r, k + 1 + j)] -= s * v[j];
            }
        }
        for i in (k + 2)..n {
            h[(i, k)] = zero;
        }
    }

    // The smallest normal number (zero in f32, where it underflows) times N/ε.
    let small = constant::<T>(f64::MIN_POSITIVE) * constant::<T>(n as f64) / deflation;
    let max_its = 30 * n.max(10);
    let (three_quarters, exceptional): (T, T) = (constant(0.75), constant(-0.4375));
    // The active window is rows and columns l..=i; everything below and to the
    // right of it is already in Schur form.
    let mut i = n;
    while i > 0 {
        let i_last = i - 1;
        let mut its = 0;
        loop {
            // Look for a negligible subdiagonal entry h[k][k−1], k = i_last … 1.
            let mut l = 0;
            for k in (1..=i_last).rev() {
                let hk = h[(k, k - 1)].abs();
                if hk <= small {
                    l = k;
                    break;
                }
                let mut tst = h[(k - 1, k - 1)].abs() + h[(k, k)].abs();
                if tst == zero {
                    if k >= 2 {
                        tst += h[(k - 1, k - 2)].abs();
                    }
                    if k < i_last {
                        tst += h[(k + 1, k)].abs();
                    }
                }
                if hk <= deflation * tst {
                    // Ahues & Tisseur (1997): a sharper test for graded matrices.
                    let up = h[(k - 1, k)].abs();
                    let (ab, ba) = (hk.max(up), hk.min(up));
                    let diff = (h[(k - 1, k - 1)] - h[(k, k)]).abs();
                    let (aa, bb) = (h[(k, k)].abs().max(diff), h[(k, k)].abs().min(diff));
                    let s = aa + ab;
                    if ba * (ab / s) <= small.max(deflation * (bb * (aa / s))) {
                        l = k;
                        break;
                    }
                }
            }
            if l > 0 {
                h[(l, l - 1)] = zero;
            }
            if l == i_last {
                // a 1 × 1 block has converged
                i -= 1;
                break;
            }
            if l + 1 == i_last {
                // a 2 × 2 block has converged: standardise it
                let k = l;
                let (a1, b1, c1, d1, cs, sn) =
                    standardise_2x2(h[(k, k)], h[(k, k + 1)], h[(k + 1, k)], h[(k + 1, k + 1)]);
                h[(k, k)] = a1;
                h[(k, k + 1)] = b1;
                h[(k + 1, k)] = c1;
                h[(k + 1, k + 1)] = d1;
                rotate_rows(&mut h, k, cs, sn, (k + 2)..n);
                rotate_cols(&mut h, k, cs, sn, 0..k);
                rotate_cols(&mut u, k, cs, sn, 0..n);
                i -= 2;
                break;
            }
            if its == max_its {
                return None;
            }
            its += 1;
            // The shifts: the eigenvalues of the trailing 2 × 2 block, or ad-hoc
            // ones every tenth iteration to break a cycle.
            let (h11, h12, h21, h22) = if its % 20 == 10 {
                let s = h[(l + 1, l)].abs() + h[(l + 2, l + 1)].abs();
                let h11 = three_quarters * s + h[(l, l)];
                (h11, exceptional * s, s, h11)
            } else if its % 20 == 0 {
                let s = h[(i_last, i_last - 1)].abs() + h[(i_last - 1, i_last - 2)].abs();
                let h11 = three_quarters * s + h[(i_last, i_last)];
                (h11, exceptional * s, s, h11)
            } else {
                (
                    h[(i_last - 1, i_last - 1)],
                    h[(i_last - 1, i_last)],
                    h[(i_last, i_last - 1)],
                    h[(i_last, i_last)],
                )
            };
            let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
            let (mut rt1r, mut rt1i, mut rt2r, mut rt2i) = (zero, zero, zero, zero);
            if s != zero {
                let (h11, h12, h21, h22) = (h11 / s, h12 / s, h21 / s, h22 / s);
                let tr = (h11 + h22) * constant::<T>(0.5);
                let det = (h11 - tr) * (h22 - tr) - h12 * h21;
                let rtdisc = det.abs().sqrt();
                if det >= zero {
                    // a complex conjugate pair
                    rt1r = tr * s;
                    rt2r = rt1r;
                    rt1i = rtdisc * s;
                    rt2i = -rt1i;
                } else {
                    // two real shifts: use the one nearer h22 twice
                    let (r1, r2) = (tr + rtdisc, tr - rtdisc);
                    let r = if (r1 - h22).abs() <= (r2 - h22).abs() {
                        r1
                    } else {
                        r2
                    } * s;
                    rt1r = r;
                    rt2r = r;
                }
            }
            // First column of (H − σ₁)(H − σ₂), scaled.
            let m = l;
            let h21s = h[(m + 1, m)];
            let s = (h[(m, m)] - rt2r).abs() + rt2i.abs() + h21s.abs();
            let h21s = h21s / s;
            let mut x = h21s * h[(m, m + 1)] + (h[(m, m)] - rt1r) * ((h[(m, m)] - rt2r) / s)
                - rt1i * (rt2i / s);
            let mut y = h21s * (h[(m, m)] + h[(m + 1, m + 1)] - rt1r - rt2r);
            let mut z = h21s * h[(m + 2, m + 1)];
            // Chase the bulge down the window.
            for k in m..=(i_last - 2) {
                let (v, beta) = householder([x, y, z]);
                if beta != zero {
                    let q = if k > m { k - 1 } else { m };
                    reflect_rows(&mut h, k, &v, beta, q..n);
                    let r = (k + 3).min(i_last);
                    reflect_cols(&mut h, k, &v, beta, 0..(r + 1));
                    reflect_cols(&mut u, k, &v, beta, 0..n);
                    if k > m {
                        h[(k + 1, k - 1)] = zero;
                        h[(k + 2, k - 1)] = zero;
                    }
                }
                x = h[(k + 1, k)];
                y = h[(k + 2, k)];
                if k + 3 <= i_last {
                    z = h[(k + 3, k)];
                }
            }
            let k = i_last - 1;
            let (v, beta) = householder([x, y]);
            if beta != zero {
                reflect_rows(&mut h, k, &v, beta, (k - 1)..n);
                reflect_cols(&mut h, k, &v, beta, 0..(i_last + 1));
                reflect_cols(&mut u, k, &v, beta, 0..n);
                h[(k + 1, k - 1)] = zero;
            }
            if !h.iter().all(|v| v.is_finite()) {
                return None;
            }
        }
    }
    Some((h, u))
}

/// [`householder`] for a vector held in the first `len` entries of a vector of the full size.
fn householder_n<T: Scalar, D: Dim>(x: &OVector<T, D>, len: usize) -> (OVector<T, D>, T)
where
    DefaultAllocator: Allocator<D>,
{
    let scale = x.as_slice()[..len]
        .iter()
        .fold(T::zero(), |m, v| m.max(v.abs()));
    let mut v = OVector::<T, D>::zeros_generic(x.shape_generic().0, U1);
    if scale == T::zero() {
        return (v, T::zero());
    }
    for i in 0..len {
        v[i] = x[i] / scale;
    }
    let norm = v.as_slice()[..len]
        .iter()
        .fold(T::zero(), |s, v| s + *v * *v)
        .sqrt();
    let v0 = v[0];
    v[0] += sign(norm, v0);
    let vv = v.as_slice()[..len]
        .iter()
        .fold(T::zero(), |s, v| s + *v * *v);
    (v, constant::<T>(2.0) / vv)
}

/// The eigenvalues (real parts, imaginary parts) of a quasi-triangular `t` from
/// [`real_schur`], in the order of its diagonal.
pub(crate) fn schur_eigenvalues<T: Scalar, D: Dim>(
    t: &OMatrix<T, D, D>,
) -> (OVector<T, D>, OVector<T, D>)
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (d, _) = t.shape_generic();
    let n = t.nrows();
    let mut re = OVector::<T, D>::zeros_generic(d, U1);
    let mut im = OVector::<T, D>::zeros_generic(d, U1);
    let mut k = 0;
    while k < n {
        if k + 1 < n && t[(k + 1, k)] != T::zero() {
            let w = t[(k, k + 1)].abs().sqrt() * t[(k + 1, k)].abs().sqrt();
            re[k] = t[(k, k)];
            re[k + 1] = t[(k + 1, k + 1)];
            im[k] = w;
            im[k + 1] = -w;
            k += 2;
        } else {
            re[k] = t[(k, k)];
            k += 1;
        }
    }
    (re, im)
}

/// The eigenvalues of a general square matrix as (real parts, imaginary parts),
/// in no particular order; `None` if the QR iteration does not converge or an
/// entry is not finite.
///
/// Balancing first (an exact diagonal similarity), then the real Schur form of
/// [`real_schur`]: every step after balancing is orthogonal, so the computed
/// eigenvalues are the exact ones of a matrix within a few ε of the balanced one.
pub(crate) fn eigenvalues<T: Scalar, D: Dim>(
    a: &OMatrix<T, D, D>,
) -> Option<(OVector<T, D>, OVector<T, D>)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut b = a.clone();
    balance(&mut b);
    let (t, _) = real_schur(&b, T::default_epsilon())?;
    let (re, im) = schur_eigenvalues(&t);
    re.iter()
        .chain(im.iter())
        .all(|v| v.is_finite())
        .then_some((re, im))
}

/// The spectral abscissa of `a` (largest real part of the computed eigenvalues)
/// and a radius that bounds how far the true eigenvalues can be from the computed
/// ones; `None` if the QR iteration does not converge or an entry is not finite.
///
/// The computed Schur form T of the balanced matrix B is exact for a nearby
/// B + E, and ‖E‖ is measured (‖U·T·Uᵀ − B‖_F + ‖B‖_F·(‖UᵀU − I‖_F + N·ε)). By
/// Henrici's theorem (Golub & Van Loan, Thm 7.2.3) every eigenvalue of B, hence
/// of `a`, is within max(θ, θ^(1/N)) of a computed one, θ = ‖E‖·Σₖ₌₀^{N−1} νᵏ,
/// where ν = (‖T‖_F² − Σ|λᵢ|²)^(1/2) ≥ ‖N‖₂ is T's departure from normality.
/// For a normal matrix the radius is at rounding level; for a strongly
/// non-normal one it can exceed the abscissa, and then the sign of the
/// abscissa is not determined by the matrix as stored.
pub(crate) fn abscissa_with_radius<T: Scalar, D: Dim>(a: &OMatrix<T, D, D>) -> Option<(T, T)>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let n = a.nrows();
    if n == 0 {
        return Some((-T::one(), T::zero()));
    }
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    let (d, _) = a.shape_generic();
    let mut b = a.clone();
    balance(&mut b);
    let eps = T::default_epsilon();
    let (t, u) = real_schur(&b, eps)?;
    let (re, im) = schur_eigenvalues(&t);
    let abscissa = re.max();
    let orthogonality = (u.transpose() * &u - OMatrix::<T, D, D>::identity_generic(d, d)).norm();
    let norm_b = b.norm();
    let e = (&u * &t * u.transpose() - &b).norm()
        + norm_b * (orthogonality + eps * constant::<T>(n as f64));
    let spectrum = re
        .iter()
        .zip(im.iter())
        .fold(T::zero(), |s, (r, i)| s + *r * *r + *i * *i);
    let nu = (t.norm_squared() - spectrum).max(T::zero()).sqrt();
    let (mut theta, mut power) = (T::zero(), T::one());
    for _ in 0..n {
        theta += power;
        power *= nu;
    }
    theta *= e;
    let radius = theta.max(theta.powf(T::one() / constant::<T>(n as f64)));
    (abscissa.is_finite() && radius.is_finite()).then_some((abscissa, radius))
}

/// Eigenvalues (ascending) and orthonormal eigenvectors (the columns, in the
/// same order) of a symmetric matrix, by the cyclic Jacobi method.
///
/// Jacobi works for any size (a static one without allocating), and is accurate to
/// rounding in every eigenvalue relative to ‖S‖; only the symmetric part
/// (S + Sᵀ)/2 is used.
///
/// ```
/// use adaptid_core::linalg::symmetric_eigen;
/// use nalgebra::Matrix2;
/// let (values, vectors) = symmetric_eigen(&Matrix2::new(2.0_f64, 1.0, 1.0, 2.0));
/// assert!((values[0] - 1.0).abs() < 1e-15 && (values[1] - 3.0).abs() < 1e-15);
/// let v = vectors.column(1);
/// assert!((v[0].abs() - 0.5_f64.sqrt()).abs() < 1e-15 && (v[0] - v[1]).abs() < 1e-15);
/// ```
///
/// # Panics
/// For a dynamic matrix that is not square, as nalgebra's own decompositions.
pub fn symmetric_eigen<T: Scalar, D: Dim>(s: &OMatrix<T, D, D>) -> (OVector<T, D>, OMatrix<T, D, D>)
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let half = constant::<T>(0.5);
    let hundred = constant::<T>(100.0);
    let (d, _) = s.shape_generic();
    let p_size = s.nrows();
    let mut a = (s + s.transpose()) * half;
    let mut v = OMatrix::<T, D, D>::identity_generic(d, d);
    // Cyclic Jacobi converges quadratically; 64 sweeps is far beyond what any
    // finite symmetric matrix needs (typically 6 to 10).
    for _ in 0..64 {
        let mut rotated = false;
        for p in 0..p_size {
            for q in (p + 1)..p_size {
                let apq = a[(p, q)];
                if apq == T::zero() {
                    continue;
                }
                let (app, aqq) = (a[(p, p)], a[(q, q)]);
                // An off-diagonal entry below rounding of both diagonal entries is zero.
                let tiny = hundred * apq.abs();
                if app.abs() + tiny == app.abs() && aqq.abs() + tiny == aqq.abs() {
                    a[(p, q)] = T::zero();
                    a[(q, p)] = T::zero();
                    continue;
                }
                rotated = true;
                // The rotation that zeroes a_pq, t = tan φ the smaller root of
                // t² + 2θt − 1 = 0 (Golub & Van Loan, §8.5).
                let theta = (aqq - app) / (apq + apq);
                let sign = if theta >= T::zero() {
                    T::one()
                } else {
                    -T::one()
                };
                let t = sign / (theta.abs() + (theta * theta + T::one()).sqrt());
                let c = T::one() / (t * t + T::one()).sqrt();
                let sn = t * c;
                for k in 0..p_size {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - sn * akq;
                    a[(k, q)] = sn * akp + c * akq;
                }
                for k in 0..p_size {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - sn * aqk;
                    a[(q, k)] = sn * apk + c * aqk;
                }
                a[(p, q)] = T::zero();
                a[(q, p)] = T::zero();
                for k in 0..p_size {
                    let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                    v[(k, p)] = c * vkp - sn * vkq;
                    v[(k, q)] = sn * vkp + c * vkq;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    // Sort ascending by insertion: the size is small and this keeps it allocation-free.
    let mut values = OVector::<T, D>::from_fn_generic(d, U1, |i, _| a[(i, i)]);
    for i in 1..p_size {
        let mut j = i;
        while j > 0 && values[j - 1] > values[j] {
            values.swap_rows(j - 1, j);
            v.swap_columns(j - 1, j);
            j -= 1;
        }
    }
    (values, v)
}

/// The eigenvalues of the symmetric part of `m`, ascending, by the cyclic
/// Jacobi method ([`symmetric_eigen`], shared with the persistence-of-excitation
/// monitor).
pub(crate) fn symmetric_eigenvalues<T: Scalar, D: Dim>(m: &OMatrix<T, D, D>) -> OVector<T, D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    symmetric_eigen(&m.symmetric_part()).0
}

/// The largest real part among the eigenvalues of a square matrix (its spectral
/// abscissa), computed from all N eigenvalues by the QR algorithm.
///
/// For a non-finite (or a dynamic, non-square) matrix the result is NaN. Should the QR iteration fail to
/// converge (it needs more than 30·max(10, N) iterations for one eigenvalue, which does not
/// happen for matrices met in practice), the result is the largest eigenvalue of
/// the symmetric part (A + Aᵀ)/2, an upper bound on the spectral abscissa: a
/// Hurwitz test on it can only err on the safe side.
///
/// ```
/// use adaptid_core::linalg::spectral_abscissa;
/// use nalgebra::Matrix2;
/// // eigenvalues −1 ± 2i
/// let a = Matrix2::<f64>::new(-1.0, 2.0, -2.0, -1.0);
/// assert!((spectral_abscissa(&a) + 1.0).abs() < 1e-12);
/// ```
pub fn spectral_abscissa<T: Scalar, D: Dim>(a: &OMatrix<T, D, D>) -> T
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    if a.nrows() != a.ncols() {
        // Only a dynamic matrix can be non-square; it has no eigenvalues.
        return constant(f64::NAN);
    }
    if a.nrows() == 0 {
        // An empty (0 × 0) matrix has no eigenvalues and is vacuously Hurwitz.
        return -T::one();
    }
    if !a.iter().all(|v| v.is_finite()) {
        return constant(f64::NAN);
    }
    match eigenvalues(a) {
        Some((re, _)) => re.max(),
        None => symmetric_eigenvalues(a).max(),
    }
}

/// Calls `$f::<C>` when `$len` is 1 to 8 (the row length a fixed-size array,
/// unrolled) and `$any` otherwise: the same sums either way.
macro_rules! by_length {
    ($len:expr, $f:ident, $any:expr, ($($arg:expr),*)) => {
        match $len {
            1 => $f::<_, 1>($($arg),*),
            2 => $f::<_, 2>($($arg),*),
            3 => $f::<_, 3>($($arg),*),
            4 => $f::<_, 4>($($arg),*),
            5 => $f::<_, 5>($($arg),*),
            6 => $f::<_, 6>($($arg),*),
            7 => $f::<_, 7>($($arg),*),
            8 => $f::<_, 8>($($arg),*),
            _ => $any,
        }
    };
}

/// `out ← A x` for a column-major `a` of `out.len()` rows and `x.len()`
/// columns, by columns as nalgebra's `gemv` forms it (the same sums in the
/// same order), on slices: at run-time sizes nalgebra's strided loops cost
/// more than the products at a few states. Up to eight rows the column is a
/// fixed-size array (unrolled); the same sums either way.
#[inline(always)]
pub(crate) fn mat_vec_into<T: crate::Scalar>(out: &mut [T], a: &[T], x: &[T]) {
    // As nalgebra's product would, a mismatch panics rather than truncates.
    assert_eq!(a.len(), out.len() * x.len(), "matrix and vector sizes");
    if out.is_empty() {
        return;
    }
    by_length!(out.len(), mat_vec_rows, mat_vec_any(out, a, x), (out, a, x));
}

/// [`mat_vec_into`] for `R` rows.
#[inline(always)]
fn mat_vec_rows<T: crate::Scalar, const R: usize>(out: &mut [T], a: &[T], x: &[T]) {
    let out: &mut [T; R] = out.try_into().expect("out has R rows");
    let mut cols = a.chunks_exact(R).zip(x.iter());
    match cols.next() {
        Some((col, &x0)) => {
            let col: &[T; R] = col.try_into().expect("a column has R rows");
            for r in 0..R {
                out[r] = col[r] * x0;
            }
        }
        None => out.iter_mut().for_each(|o| *o = T::zero()),
    }
    for (col, &xj) in cols {
        let col: &[T; R] = col.try_into().expect("a column has R rows");
        for r in 0..R {
            out[r] += col[r] * xj;
        }
    }
}

/// [`mat_vec_into`] for any number of rows (at least one).
#[inline(always)]
fn mat_vec_any<T: crate::Scalar>(out: &mut [T], a: &[T], x: &[T]) {
    let n = out.len();
    let mut cols = a.chunks_exact(n).zip(x.iter());
    match cols.next() {
        Some((col, &x0)) => {
            for (o, &aij) in out.iter_mut().zip(col) {
                *o = aij * x0;
            }
        }
        None => out.iter_mut().for_each(|o| *o = T::zero()),
    }
    for (col, &xj) in cols {
        for (o, &aij) in out.iter_mut().zip(col) {
            *o += aij * xj;
        }
    }
}

/// `out[i] += Σⱼ rows[i·c + j]·v[j]` with c = `v.len()`: each row's sum
/// formed from zero in j's order, then added (a row-major matrix times `v`).
#[inline(always)]
pub(crate) fn add_row_dots<T: crate::Scalar>(out: &mut [T], rows: &[T], v: &[T]) {
    assert!(rows.len() >= out.len() * v.len(), "matrix and vector sizes");
    by_length!(
        v.len(),
        add_row_dots_fixed,
        add_row_dots_any(out, rows, v),
        (out, rows, v)
    );
}

#[inline(always)]
fn add_row_dots_fixed<T: crate::Scalar, const C: usize>(out: &mut [T], rows: &[T], v: &[T]) {
    let v: &[T; C] = v.try_into().expect("v has C entries");
    for (o, row) in out.iter_mut().zip(rows.chunks_exact(C)) {
        let row: &[T; C] = row.try_into().expect("a row has C entries");
        let mut acc = T::zero();
        for j in 0..C {
            acc += row[j] * v[j];
        }
        *o += acc;
    }
}

#[inline(always)]
fn add_row_dots_any<T: crate::Scalar>(out: &mut [T], rows: &[T], v: &[T]) {
    let c = v.len().max(1);
    for (o, row) in out.iter_mut().zip(rows.chunks_exact(c)) {
        let mut acc = T::zero();
        for (&t, &vj) in row.iter().zip(v) {
            acc += t * vj;
        }
        *o += acc;
    }
}

/// `rows[i·c + j] = v[i]·x[j]` with c = `x.len()`: vec(v xᵀ), row-major.
#[inline(always)]
pub(crate) fn outer_rows<T: crate::Scalar>(rows: &mut [T], v: &[T], x: &[T]) {
    assert_eq!(rows.len(), v.len() * x.len(), "outer product sizes");
    by_length!(
        x.len(),
        outer_rows_fixed,
        outer_rows_any(rows, v, x),
        (rows, v, x)
    );
}

#[inline(always)]
fn outer_rows_fixed<T: crate::Scalar, const C: usize>(rows: &mut [T], v: &[T], x: &[T]) {
    let x: &[T; C] = x.try_into().expect("x has C entries");
    for (row, &vi) in rows.chunks_exact_mut(C).zip(v) {
        let row: &mut [T; C] = row.try_into().expect("a row has C entries");
        for j in 0..C {
            row[j] = vi * x[j];
        }
    }
}

#[inline(always)]
fn outer_rows_any<T: crate::Scalar>(rows: &mut [T], v: &[T], x: &[T]) {
    for (row, &vi) in rows.chunks_exact_mut(x.len().max(1)).zip(v) {
        for (o, &xj) in row.iter_mut().zip(x) {
            *o = vi * xj;
        }
    }
}

/// `f(&mut out[i], a[i], b[i])` for every i, the three of one length: an
/// unrolled loop up to eight entries (the states of most plants), a plain
/// one beyond.
#[inline(always)]
pub(crate) fn zip3<T: Copy>(out: &mut [T], a: &[T], b: &[T], f: impl FnMut(&mut T, T, T)) {
    assert!(a.len() == out.len() && b.len() == out.len(), "vector sizes");
    by_length!(
        out.len(),
        zip3_fixed,
        zip3_any(out, a, b, f),
        (out, a, b, f)
    );
}

#[inline(always)]
fn zip3_fixed<T: Copy, const C: usize>(
    out: &mut [T],
    a: &[T],
    b: &[T],
    mut f: impl FnMut(&mut T, T, T),
) {
    let out: &mut [T; C] = out.try_into().expect("out has C entries");
    let a: &[T; C] = a.try_into().expect("a has C entries");
    let b: &[T; C] = b.try_into().expect("b has C entries");
    for i in 0..C {
        f(&mut out[i], a[i], b[i]);
    }
}

#[inline(always)]
fn zip3_any<T: Copy>(out: &mut [T], a: &[T], b: &[T], mut f: impl FnMut(&mut T, T, T)) {
    for (o, (&a, &b)) in out.iter_mut().zip(a.iter().zip(b)) {
        f(o, a, b);
    }
}

#[cfg(all(test, feature = "std"))]
pub(crate) mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{DMatrix, Matrix2, Matrix3, Matrix4, Matrix6, SMatrix, Vector3, Vector4};
    use proptest::prelude::*;

    /// A deterministic n × n matrix with entries in [−1, 1) (a 64-bit LCG), so
    /// that the dynamic-size tests need no generator state.
    pub(crate) fn lcg_matrix(n: usize, seed: u64) -> DMatrix<f64> {
        let mut state = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        DMatrix::from_fn(n, n, |_, _| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        })
    }

    /// The algorithms are written once over `D: Dim`, and every one of their
    /// operations is entry-wise, so a dynamic matrix gets the very numbers its
    /// static twin gets: the same eigenvalues, Schur form and Jacobi vectors.
    #[test]
    fn dynamic_sizes_give_the_static_numbers_to_the_bit() {
        for seed in 0..20 {
            let d = lcg_matrix(6, seed);
            let s = Matrix6::from_column_slice(d.as_slice());
            assert_eq!(spectral_abscissa(&d), spectral_abscissa(&s));
            let (dr, di) = eigenvalues(&d).unwrap();
            let (sr, si) = eigenvalues(&s).unwrap();
            assert_eq!(
                (dr.as_slice(), di.as_slice()),
                (sr.as_slice(), si.as_slice())
            );
            let (dt, du) = real_schur(&d, f64::EPSILON).unwrap();
            let (st, su) = real_schur(&s, f64::EPSILON).unwrap();
            assert_eq!(
                (dt.as_slice(), du.as_slice()),
                (st.as_slice(), su.as_slice())
            );
            let sym = &d + d.transpose();
            let (dv, dw) = symmetric_eigen(&sym);
            let (sv, sw) = symmetric_eigen(&Matrix6::from_column_slice(sym.as_slice()));
            assert_eq!(
                (dv.as_slice(), dw.as_slice()),
                (sv.as_slice(), sw.as_slice())
            );
        }
    }

    /// At the sizes the command line reaches (32 states, and the 1 536
    /// parameters' symmetric matrices far beyond a stack value), the spectral
    /// abscissa agrees with nalgebra's Schur-based eigenvalues to 1e-9 of ‖A‖
    /// (both backward stable; the rightmost eigenvalue of these matrices is
    /// well conditioned), and Jacobi's eigen-decomposition reconstructs a
    /// symmetric 64 × 64 matrix to 1e-12 of its norm.
    #[test]
    fn large_dynamic_matrices() {
        for (n, seed) in [(1, 3), (9, 4), (17, 5), (32, 6)] {
            let a = lcg_matrix(n, seed);
            let theirs = a
                .complex_eigenvalues()
                .iter()
                .map(|z| z.re)
                .fold(f64::NEG_INFINITY, f64::max);
            let ours = spectral_abscissa(&a);
            assert!(
                (ours - theirs).abs() <= 1e-9 * a.norm(),
                "n = {n}: {ours} vs {theirs}"
            );
        }
        let b = lcg_matrix(64, 7);
        let s = &b + b.transpose();
        let (values, vectors) = symmetric_eigen(&s);
        assert!(values.as_slice().windows(2).all(|w| w[0] <= w[1]));
        let rebuilt = &vectors * DMatrix::from_diagonal(&values) * vectors.transpose();
        assert!((rebuilt - &s).norm() <= 1e-12 * s.norm());
        let orthogonality = vectors.transpose() * &vectors - DMatrix::identity(64, 64);
        assert!(orthogonality.norm() <= 1e-12);
    }

    #[test]
    fn a_non_square_dynamic_matrix_has_no_abscissa() {
        assert!(spectral_abscissa(&DMatrix::<f64>::zeros(3, 2)).is_nan());
        assert_eq!(spectral_abscissa(&DMatrix::<f64>::zeros(0, 0)), -1.0);
    }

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

    /// U orthogonal, U·T·Uᵀ = A to rounding, T quasi-triangular with standardised
    /// 2 × 2 blocks (equal diagonal, off-diagonal entries of opposite signs).
    fn check_schur<const N: usize>(a: &SMatrix<f64, N, N>) {
        let (t, u) = real_schur(a, f64::EPSILON).expect("QR iteration converges");
        let scale = a.norm().max(f64::MIN_POSITIVE);
        assert!((u.transpose() * u - SMatrix::<f64, N, N>::identity()).norm() < 1e-14 * N as f64);
        assert!((u * t * u.transpose() - a).norm() <= 1e-14 * N as f64 * scale);
        let mut k = 0;
        while k < N {
            for i in (k + 2)..N {
                assert_eq!(t[(i, k)], 0.0, "T[{i}][{k}] below the blocks");
            }
            if k + 1 < N && t[(k + 1, k)] != 0.0 {
                assert_eq!(t[(k, k)], t[(k + 1, k + 1)]);
                assert!(t[(k, k + 1)] * t[(k + 1, k)] < 0.0);
                if k + 2 < N {
                    assert_eq!(t[(k + 2, k + 1)], 0.0, "two 2 × 2 blocks overlap");
                }
                k += 2;
            } else {
                k += 1;
            }
        }
    }

    #[test]
    fn schur_form_of_known_matrices() {
        check_schur(&Matrix2::new(-1.0, 2.0, -2.0, -1.0));
        check_schur(&Matrix3::new(
            0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0,
        ));
        check_schur(&Matrix3::<f64>::zeros());
        check_schur(&Matrix4::new(
            0.0, 1.0, 0.0, 0.0, -1.2, -0.01, -0.05, -0.18, 0.0, 0.0, 0.0, 1.0, -0.05, 0.22, -0.8,
            -0.02,
        ));
        // a 2 × 2 block with real eigenvalues is split: [[1, 4], [1, 1]] has 3 and −1
        let (t, _) = real_schur(&Matrix2::new(1.0, 4.0, 1.0, 1.0), f64::EPSILON).unwrap();
        assert_eq!(t[(1, 0)], 0.0);
        let mut d = [t[(0, 0)], t[(1, 1)]];
        d.sort_by(f64::total_cmp);
        assert_relative_eq!(d[0], -1.0, epsilon = 1e-15);
        assert_relative_eq!(d[1], 3.0, epsilon = 1e-15);
        assert!(real_schur(&Matrix2::new(f64::NAN, 0.0, 0.0, 1.0), f64::EPSILON).is_none());
    }

    #[test]
    fn eigenvalue_radius_is_small_for_normal_and_large_for_non_normal_matrices() {
        // normal (a rotation-scaling): the radius is at rounding level (θ^(1/2), θ ≈ ε)
        let (abscissa, radius) =
            abscissa_with_radius(&Matrix2::<f64>::new(-1.0, 2.0, -2.0, -1.0)).unwrap();
        assert_relative_eq!(abscissa, -1.0, epsilon = 1e-14);
        assert!(radius < 1e-7, "{radius:e}");
        // a Jordan-like block with coupling 1e12, rotated by 30°: its double
        // eigenvalue −1 moves by √(ε·1e12·1e12) ≈ 1e4 under rounding, and the radius
        // says so
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let r = Matrix2::new(c, -s, s, c);
        let a = r * Matrix2::new(-1.0, 1e12, 0.0, -1.0) * r.transpose();
        let (_, radius) = abscissa_with_radius(&a).unwrap();
        assert!(radius > 1.0, "{radius:e}");
    }

    fn matrix6() -> impl Strategy<Value = Matrix6<f64>> {
        proptest::collection::vec(-3.0..3.0, 36).prop_map(|v| Matrix6::from_column_slice(&v))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn random_eigenvalues_agree_with_nalgebra(a in matrix6()) {
            check_schur(&a);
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

    #[test]
    fn jacobi_matches_nalgebra_on_random_symmetric_matrices() {
        // A fixed LCG so the test needs no RNG crate; 50 matrices of size 6.
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..50 {
            let b = SMatrix::<f64, 6, 6>::from_fn(|_, _| next());
            let s = b * b.transpose();
            let (values, vectors) = symmetric_eigen(&s);
            let reference = DMatrix::from_column_slice(6, 6, s.as_slice()).symmetric_eigen();
            let mut expected: Vec<f64> = reference.eigenvalues.iter().copied().collect();
            expected.sort_by(f64::total_cmp);
            for (got, want) in values.iter().zip(&expected) {
                // Both are backward stable: eigenvalues agree to a few ulps of ‖S‖ ≲ 3.
                assert!((got - want).abs() < 1e-13, "{got} vs {want}");
            }
            // S V = V Λ and VᵀV = I, to rounding.
            let residual = s * vectors - vectors * SMatrix::from_diagonal(&values);
            assert!(residual.amax() < 1e-13);
            assert!((vectors.transpose() * vectors - SMatrix::identity()).amax() < 1e-13);
        }
    }

    #[test]
    fn jacobi_handles_diagonal_and_repeated_eigenvalues() {
        let (values, vectors) =
            symmetric_eigen(&Matrix3::from_diagonal(&Vector3::new(3.0, 1.0, 2.0)));
        assert_eq!(values, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(vectors.column(0).into_owned(), Vector3::new(0.0, 1.0, 0.0));
        let (values, _) = symmetric_eigen(&(2.0 * Matrix4::<f64>::identity()));
        assert_eq!(values, Vector4::repeat(2.0));
    }
}
