//! Bad configurations, generated: every one is a typed error that names the
//! offending quantity, never a panic, and every good one is accepted.
//!
//! Each test prints (with `--nocapture`) how many cases it tried, how many were
//! rejected with the expected error, how many valid ones were accepted and how
//! many panicked, and asserts them. `PROPTEST_CASES` raises the number of
//! generated cases (default [`DEFAULT_CASES`]).

use std::panic::{catch_unwind, AssertUnwindSafe};

use adaptid_core::param::Entry;
use adaptid_core::*;
use nalgebra::{Matrix2, Matrix2x1, Matrix3, Matrix3x1, SMatrix, Vector1, Vector2, Vector4};
use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Generated cases per test when `PROPTEST_CASES` is not set: enough to hit
/// every branch of the checks, small enough for the CI budget.
const DEFAULT_CASES: usize = 200;

fn cases() -> usize {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_CASES)
}

/// `count` values of `strategy` from a fixed seed, so that the printed counts
/// are the same on every run.
fn generate<S: Strategy>(strategy: S, count: usize) -> Vec<S::Value> {
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    (0..count)
        .map(|_| strategy.new_tree(&mut runner).unwrap().current())
        .collect()
}

/// What one case came to.
enum Verdict {
    /// Rejected with the expected typed error naming the bad value.
    Rejected,
    /// A valid input, accepted.
    Accepted,
    /// Anything else: a wrong error, a bad input accepted, a good one refused.
    Wrong(String),
}

/// Counts of one test.
struct Tally {
    name: &'static str,
    tried: usize,
    rejected: usize,
    accepted: usize,
    panicked: usize,
    wrong: Vec<String>,
}

impl Tally {
    fn new(name: &'static str) -> Self {
        Self {
            name,
            tried: 0,
            rejected: 0,
            accepted: 0,
            panicked: 0,
            wrong: Vec::new(),
        }
    }

    fn case(&mut self, f: impl FnOnce() -> Verdict) {
        self.tried += 1;
        match catch_unwind(AssertUnwindSafe(f)) {
            Ok(Verdict::Rejected) => self.rejected += 1,
            Ok(Verdict::Accepted) => self.accepted += 1,
            Ok(Verdict::Wrong(why)) => self.wrong.push(why),
            Err(_) => self.panicked += 1,
        }
    }

    /// Prints the counts and checks them: no panic, no wrong outcome, and at
    /// least `min_rejected` rejections (so that the generator did make bad input).
    fn finish(self, min_rejected: usize) {
        println!(
            "robustness config/{}: tried {}, rejected with a clear error {}, valid accepted {}, panicked {}",
            self.name, self.tried, self.rejected, self.accepted, self.panicked
        );
        assert_eq!(self.panicked, 0, "{}: panics", self.name);
        assert!(self.wrong.is_empty(), "{}: {:#?}", self.name, self.wrong);
        assert!(
            self.rejected >= min_rejected,
            "{}: only {} rejections",
            self.name,
            self.rejected
        );
        assert_eq!(self.tried, self.rejected + self.accepted);
    }
}

/// Rejected if `result` is an error for which `expected` holds and whose
/// message contains `needle`; wrong otherwise.
fn expect_err<V: std::fmt::Debug>(
    result: Result<V, Error>,
    expected: impl Fn(&Error) -> bool,
    needle: &str,
) -> Verdict {
    match result {
        Err(e) if expected(&e) && e.to_string().contains(needle) => Verdict::Rejected,
        Err(e) => Verdict::Wrong(format!(
            "unexpected error `{e}` (wanted one naming {needle})"
        )),
        Ok(v) => Verdict::Wrong(format!("accepted bad input: {v:?}")),
    }
}

type Par3 = FullMatrix<f64, 3, 1, 9>;
type Par2 = FullMatrix<f64, 2, 1, 4>;

fn par3() -> Par3 {
    Par3::new(Matrix3x1::new(0.0, 0.0, 1.0)).unwrap()
}

fn par2() -> Par2 {
    Par2::new(Matrix2x1::new(0.0, 1.0)).unwrap()
}

fn unit_law<const P: usize>() -> Lyapunov<f64, P> {
    Lyapunov::new(AdaptationGain::scalar(1.0).unwrap())
}

/// Largest real part among the eigenvalues of `a`.
fn max_real_part(a: &Matrix3<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn entries(lo: f64, hi: f64, len: usize) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(lo..hi, len)
}

/// Random 3×3 A_m: the builder must refuse exactly those with an eigenvalue in
/// the closed right half-plane, and report that eigenvalue's real part.
#[test]
fn a_reference_model_that_is_not_hurwitz_is_refused() {
    let mut tally = Tally::new("A_m not Hurwitz (random 3×3)");
    // A shift of up to −3·I around entries in [−2, 2) puts about half the
    // matrices on each side of the boundary.
    let strategy = (entries(-2.0, 2.0, 9), -3.0..1.0f64)
        .prop_map(|(v, s)| Matrix3::from_column_slice(&v) + Matrix3::identity() * s);
    for a_m in generate(strategy, cases()) {
        let lead = max_real_part(&a_m);
        if lead.abs() < 1e-6 {
            continue; // too close to the boundary to say which side rounding puts it
        }
        tally.case(|| {
            let result = SeriesParallel::builder(a_m, par3(), unit_law::<9>()).build();
            if lead < 0.0 {
                return match result {
                    Ok(_) => Verdict::Accepted,
                    // A Hurwitz A_m can still give an ill-conditioned P; never silently.
                    Err(e @ Error::NotPositiveDefinite { .. }) if lead > -1e-3 => {
                        let _ = e;
                        Verdict::Accepted
                    }
                    Err(e) => Verdict::Wrong(format!("Hurwitz A_m refused: {e}")),
                };
            }
            match result {
                // The reported real part is the leading eigenvalue's, to rounding
                // of the eigenvalue solver (relative 1e-8 of the matrix scale).
                Err(Error::NotHurwitz {
                    name: "A_m",
                    max_real_part,
                }) if (max_real_part - lead).abs() <= 1e-8 * (1.0 + a_m.norm()) => {
                    Verdict::Rejected
                }
                Err(e) => Verdict::Wrong(format!("wrong error for A_m (lead {lead}): {e}")),
                Ok(_) => Verdict::Wrong(format!("non-Hurwitz A_m accepted (lead {lead})")),
            }
        });
    }
    tally.finish(cases() / 10);
}

/// A 2×2 weight that is bad in one of four ways: asymmetric, indefinite,
/// semidefinite (singular) or with a NaN/∞ entry.
#[derive(Debug, Clone, Copy)]
enum BadWeight {
    Asymmetric(Matrix2<f64>),
    Indefinite(Matrix2<f64>),
    Singular(Matrix2<f64>),
    NonFinite(Matrix2<f64>, usize),
}

impl BadWeight {
    fn matrix(&self) -> Matrix2<f64> {
        match *self {
            Self::Asymmetric(m)
            | Self::Indefinite(m)
            | Self::Singular(m)
            | Self::NonFinite(m, _) => m,
        }
    }

    /// Whether `e` is the error this defect must give for the weight called `name`.
    fn explains(&self, e: &Error, name: &str) -> bool {
        match (self, e) {
            (Self::Asymmetric(_), Error::NotSymmetric { name: n, .. }) => *n == name,
            (
                Self::Indefinite(_) | Self::Singular(_),
                Error::NotPositiveDefinite {
                    name: n,
                    min_eigenvalue,
                },
            ) => *n == name && *min_eigenvalue <= 1e-12,
            (Self::NonFinite(_, k), Error::NonFinite { name: n, index }) => {
                *n == name && index == k
            }
            _ => false,
        }
    }
}

fn bad_weight() -> impl Strategy<Value = BadWeight> {
    let sym = (0.1..5.0f64, 0.1..5.0f64, -1.0..1.0f64);
    proptest::prop_oneof![
        // Symmetric part fine, off-diagonals differ by at least 1e-3.
        (sym.clone(), 1e-3..1.0f64).prop_map(|((a, d, c), skew)| BadWeight::Asymmetric(
            Matrix2::new(a + 2.0, c, c + skew, d + 2.0)
        )),
        // Eigenvalues λ₁ > 0 > λ₂ rotated by φ.
        (0.1..5.0f64, -5.0..-1e-3f64, 0.0..3.1f64)
            .prop_map(|(l1, l2, phi)| BadWeight::Indefinite(rotated(l1, l2, phi))),
        // vvᵀ with small integers: exactly singular in floating point. (A rotated
        // diag(λ, 0) is only singular to rounding, and its computed smallest
        // eigenvalue may be +1e-17: the checks rightly take such a matrix as given.)
        (-20i32..20, 1i32..20).prop_map(|(a, b)| {
            let (a, b) = (f64::from(a), f64::from(b));
            BadWeight::Singular(Matrix2::new(a * a, a * b, a * b, b * b))
        }),
        (
            0..4usize,
            proptest::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
        )
            .prop_map(|(k, v)| {
                let mut m = Matrix2::identity();
                m[k] = v;
                if k == 1 || k == 2 {
                    m[3 - k] = v; // keep it "symmetric" so that finiteness is what fails
                }
                // The first non-finite entry in column-major order.
                BadWeight::NonFinite(m, if k == 2 { 1 } else { k })
            }),
    ]
}

fn rotated(l1: f64, l2: f64, phi: f64) -> Matrix2<f64> {
    let (s, c) = phi.sin_cos();
    let r = Matrix2::new(c, -s, s, c);
    r * Matrix2::new(l1, 0.0, 0.0, l2) * r.transpose()
}

/// Q and P that are not symmetric positive definite, and Γ₀ of least squares
/// and a full Γ likewise: the error names the matrix and the defect.
#[test]
fn weights_that_are_not_symmetric_positive_definite_are_refused() {
    let mut tally = Tally::new("Q, P, Γ, Γ₀ not SPD (asymmetric/indefinite/singular/NaN)");
    for w in generate(bad_weight(), cases()) {
        let m = w.matrix();
        tally.case(|| {
            let r = SeriesParallel::builder(-Matrix2::identity(), par2(), unit_law::<4>())
                .q(m)
                .build();
            match r {
                Err(e) if w.explains(&e, "Q") => Verdict::Rejected,
                Err(e) => Verdict::Wrong(format!("Q {w:?}: {e}")),
                Ok(_) => Verdict::Wrong(format!("Q {w:?} accepted")),
            }
        });
        tally.case(|| {
            let r = SeriesParallel::builder(-Matrix2::identity(), par2(), unit_law::<4>())
                .p(m)
                .build();
            match r {
                Err(e) if w.explains(&e, "P") => Verdict::Rejected,
                Err(e) => Verdict::Wrong(format!("P {w:?}: {e}")),
                Ok(_) => Verdict::Wrong(format!("P {w:?} accepted")),
            }
        });
        tally.case(|| match AdaptationGain::<f64, 2>::full(m) {
            Err(e) if w.explains(&e, "Γ") => Verdict::Rejected,
            Err(e) => Verdict::Wrong(format!("Γ {w:?}: {e}")),
            Ok(_) => Verdict::Wrong(format!("Γ {w:?} accepted")),
        });
        tally.case(|| match LeastSquares::<f64, 2>::new(m, 1.0, 1.0) {
            Err(e) if w.explains(&e, "Γ₀") => Verdict::Rejected,
            Err(e) => Verdict::Wrong(format!("Γ₀ {w:?}: {e}")),
            Ok(_) => Verdict::Wrong(format!("Γ₀ {w:?} accepted")),
        });
    }
    tally.finish(4 * cases());
}

/// A number that is not finite and positive: 0, negative, tiny negative, NaN, ±∞.
fn not_positive() -> impl Strategy<Value = f64> {
    proptest::prop_oneof![
        -1e6..=0.0f64,
        Just(-0.0),
        Just(-f64::MIN_POSITIVE),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
    ]
}

use proptest::strategy::Just;

fn plant2() -> LinearPlant<f64, 2, 1> {
    LinearPlant::new(Matrix2::new(0.0, 1.0, -4.0, -0.4), Matrix2x1::new(0.0, 1.0)).unwrap()
}

fn id2() -> SeriesParallel<f64, Par2, Lyapunov<f64, 4>, 2, 1, 4> {
    SeriesParallel::builder(-2.0 * Matrix2::identity(), par2(), unit_law::<4>())
        .build()
        .unwrap()
}

/// The oscillator simulation every scalar setting is tried on.
type Sim2 = Simulation<
    f64,
    LinearPlant<f64, 2, 1>,
    PerChannel<Sinusoid<f64>, 1>,
    Par2,
    Lyapunov<f64, 4>,
    FixedStep<Rk4>,
    2,
    1,
    4,
>;

fn sim2() -> Sim2 {
    Simulation::new(plant2(), PerChannel([Sinusoid::new(1.0, 1.0)]), id2())
        .dt(0.01)
        .t_end(0.1)
}

fn not_positive_named(name: &'static str) -> impl Fn(&Error) -> bool {
    move |e| matches!(e, Error::NotPositive { name: n, .. } if *n == name)
}

/// Scalars that must be finite and > 0: dt and T of the simulation and of an
/// online update, every gain and filter constant, every stop condition and the
/// adaptive integrator's tolerances. The error names the setting.
#[test]
fn scalar_settings_that_are_not_finite_and_positive_are_refused() {
    let mut tally = Tally::new("dt, T, tolerances, gains, filter constants ≤ 0 or non-finite");
    for v in generate(not_positive(), cases()) {
        tally.case(|| {
            expect_err(
                sim2().dt(v).run().map(|_| ()),
                not_positive_named("dt"),
                "dt",
            )
        });
        tally.case(|| {
            expect_err(
                sim2().t_end(v).run().map(|_| ()),
                not_positive_named("t_end"),
                "t_end",
            )
        });
        tally.case(|| {
            expect_err(
                sim2().record_every(v).run().map(|_| ()),
                not_positive_named("record interval"),
                "record interval",
            )
        });
        tally.case(|| {
            expect_err(
                sim2().bound_estimate(v).run().map(|_| ()),
                not_positive_named("estimate bound"),
                "estimate bound",
            )
        });
        tally.case(|| {
            expect_err(
                sim2().stop_when_converged(1e-3, v).run().map(|_| ()),
                not_positive_named("convergence window"),
                "convergence window",
            )
        });
        // Dopri5: rtol ≤ 0 and atol ≤ 0, through the simulation and directly.
        tally.case(|| {
            expect_err(
                sim2().solver(Dopri5::new(v, 1e-9)).run().map(|_| ()),
                not_positive_named("rtol"),
                "rtol",
            )
        });
        tally.case(|| {
            let mut solver = Dopri5::new(1e-6, v);
            expect_err(
                solver
                    .solve(
                        &mut |_t, y: &Vector1<f64>| -y,
                        0.0,
                        &Vector1::new(1.0),
                        1.0,
                        0.1,
                        &mut (),
                    )
                    .map(|_| ()),
                not_positive_named("atol"),
                "atol",
            )
        });
        tally.case(|| {
            let mut solver = FixedStep(Rk4);
            expect_err(
                solver
                    .solve(
                        &mut |_t, y: &Vector1<f64>| -y,
                        0.0,
                        &Vector1::new(1.0),
                        1.0,
                        v,
                        &mut (),
                    )
                    .map(|_| ()),
                |e| matches!(e, Error::NotPositive { .. }),
                "step",
            )
        });
        tally.case(|| {
            let mut id = id2();
            let before = *id.state();
            let r = id
                .update(&mut Rk4, &Vector2::new(1.0, 0.0), &Vector1::new(0.0), v)
                .map(|_| ());
            if *id.state() != before {
                return Verdict::Wrong("a refused update changed the state".into());
            }
            expect_err(r, not_positive_named("dt"), "dt")
        });
        tally.case(|| {
            expect_err(
                AdaptationGain::<f64, 4>::scalar(v),
                |e| matches!(e, Error::NotPositive { .. }),
                "Γ",
            )
        });
        tally.case(|| {
            expect_err(
                AdaptationGain::<f64, 2>::diagonal(Vector2::new(1.0, v)),
                |e| {
                    matches!(
                        e,
                        Error::NotPositive { .. }
                            | Error::NonFinite { .. }
                            | Error::NotPositiveDefinite { .. }
                    )
                },
                "Γ",
            )
        });
        tally.case(|| {
            expect_err(
                NormalisedLyapunov::<f64, 4>::new(AdaptationGain::scalar(1.0).unwrap(), v),
                not_positive_named("α"),
                "α",
            )
        });
        tally.case(|| {
            expect_err(
                LeastSquares::<f64, 2>::new(Matrix2::identity(), v, 1.0),
                not_positive_named("λ"),
                "λ",
            )
        });
        tally.case(|| expect_err(Forgetting::new(v, 1e3), not_positive_named("β"), "β"));
        tally.case(|| {
            expect_err(
                LeastSquares::<f64, 2>::new(Matrix2::identity(), 1.0, 1.0)
                    .unwrap()
                    .with_resetting(v),
                not_positive_named("ρ₀"),
                "ρ₀",
            )
        });
    }
    tally.finish(15 * cases());
}

/// Non-finite entries in every vector and matrix a user hands in.
#[test]
fn non_finite_matrices_and_vectors_are_refused_with_their_index() {
    let mut tally = Tally::new("NaN/∞ in A, B, θ̂(0), x̂(0), x(0), θ");
    let strategy = (
        0..4usize,
        proptest::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
    );
    for (k, v) in generate(strategy, cases()) {
        let mut a = Matrix2::new(0.0, 1.0, -4.0, -0.4);
        a[k] = v;
        let mut theta = Vector4::zeros();
        theta[k] = v;
        let mut x2 = Vector2::zeros();
        x2[k % 2] = v;
        let is = |name: &'static str, index: usize| {
            move |e: &Error| *e == Error::NonFinite { name, index }
        };
        tally.case(|| {
            expect_err(
                LinearPlant::new(a, Matrix2x1::new(0.0, 1.0)),
                is("A", k),
                "A",
            )
        });
        tally.case(|| {
            expect_err(
                LinearPlant::new(Matrix2::zeros(), Matrix2x1::new(0.0, v)),
                is("B", 1),
                "B",
            )
        });
        tally.case(|| expect_err(Par2::new(Matrix2x1::new(v, 1.0)), is("B", 0), "B"));
        tally.case(|| {
            expect_err(
                SeriesParallel::builder(-Matrix2::identity(), par2(), unit_law::<4>())
                    .initial_estimate(theta)
                    .build(),
                is("θ̂(0)", k),
                "θ̂(0)",
            )
        });
        tally.case(|| {
            expect_err(
                SeriesParallel::builder(-Matrix2::identity(), par2(), unit_law::<4>())
                    .initial_state(x2)
                    .build(),
                |e| matches!(e, Error::NonFinite { index, .. } if *index == k % 2),
                "x̂",
            )
        });
        tally.case(|| {
            expect_err(
                sim2().initial_plant_state(x2).run().map(|_| ()),
                is("x(0)", k % 2),
                "x(0)",
            )
        });
        tally.case(|| {
            expect_err(
                sim2().true_parameters(theta).run().map(|_| ()),
                is("θ", k),
                "θ",
            )
        });
        tally.case(|| {
            let mut a_m = -Matrix2::identity();
            a_m[k] = v;
            expect_err(
                SeriesParallel::builder(a_m, par2(), unit_law::<4>()).build(),
                |e| matches!(e, Error::NonFinite { .. } | Error::NotHurwitz { .. }),
                "A_m",
            )
        });
    }
    tally.finish(8 * cases());
}

/// Masked parameterisations: entries out of range or repeated, at any position.
/// (Every other size is a const generic: a mismatch does not compile.)
#[test]
fn masked_entries_out_of_range_or_repeated_are_refused() {
    let mut tally = Tally::new("masked entries out of range or repeated");
    let entry = (0..2usize, 0..4usize, 0..3usize).prop_map(|(m, r, c)| {
        if m == 0 {
            Entry::A(r, c)
        } else {
            Entry::B(r, c)
        }
    });
    for list in generate(proptest::collection::vec(entry, 3), cases()) {
        let entries: [Entry; 3] = [list[0], list[1], list[2]];
        let in_range = |e: &Entry| match *e {
            Entry::A(r, c) => r < 3 && c < 3,
            Entry::B(r, c) => r < 3 && c < 1,
        };
        let first_bad =
            (0..3).find(|&k| !in_range(&entries[k]) || entries[..k].contains(&entries[k]));
        tally.case(|| {
            let r = Masked::<f64, 3, 1, 3>::new(Matrix3::zeros(), Matrix3x1::zeros(), entries);
            match (first_bad, r) {
                (None, Ok(_)) => Verdict::Accepted,
                (Some(k), Err(Error::InvalidEntry { index, reason })) if index == k => {
                    let _ = reason;
                    Verdict::Rejected
                }
                (None, Err(e)) => Verdict::Wrong(format!("{entries:?} refused: {e}")),
                (Some(k), other) => Verdict::Wrong(format!(
                    "{entries:?}: wanted entry {k} refused, got {other:?}"
                )),
            }
        });
    }
    tally.finish(cases() / 4);
}

/// A given P must also make Q = −(A_mᵀP + PA_m) positive definite; random P > 0
/// against a strongly non-normal A_m are refused with the implied Q named.
#[test]
fn a_p_whose_implied_q_is_indefinite_is_refused() {
    let mut tally = Tally::new("P > 0 with an indefinite implied Q");
    // With P = I, Q = [[2, −3], [−3, 2]] is indefinite; other P go either way.
    let a_m = SMatrix::<f64, 2, 2>::new(-1.0, 3.0, 0.0, -1.0);
    for (l1, l2, phi) in generate((0.1..5.0f64, 0.1..5.0f64, 0.0..3.1f64), cases()) {
        let p = rotated(l1, l2, phi);
        let q = -(a_m.transpose() * p + p * a_m);
        let q_pd = q.symmetric_eigenvalues().min() > 1e-9;
        tally.case(|| {
            let r = SeriesParallel::builder(a_m, par2(), unit_law::<4>())
                .p(p)
                .build();
            match (q_pd, r) {
                (true, Ok(_)) => Verdict::Accepted,
                (false, Err(Error::NotPositiveDefinite { name, .. })) if name.starts_with('Q') => {
                    Verdict::Rejected
                }
                (_, Err(e)) => Verdict::Wrong(format!("P {p:?}: {e}")),
                (false, Ok(_)) => Verdict::Wrong(format!("P {p:?} with indefinite Q accepted")),
            }
        });
    }
    tally.finish(cases() / 2);
}
