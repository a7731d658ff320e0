//! The adaptive Dormand–Prince 8(5,3) method with step-size control and a
//! 7th-order dense output.
//!
//! The method, its error estimator and its continuous extension are those of
//! E. Hairer's Fortran code DOP853 (the version distributed with Hairer,
//! Nørsett and Wanner, *Solving Ordinary Differential Equations I*, 2nd ed.,
//! Springer 1993, where Chapter II describes the method, its embedded
//! estimates and its dense output); the coefficients below are the ones
//! published with that code, in its notation (aᵢⱼ, bᵢ, bhhᵢ, erᵢ, dᵢⱼ).
// The coefficients are kept with all the digits of the published code, so that
// they can be checked against it digit for digit; the compiler rounds them.
#![allow(clippy::excessive_precision)]

use core::fmt;

use crate::adaptive::{self, Attempt, Controller, Interpolant, Method, Settings, Step};
use crate::scalar::constant;
use crate::state::{ErrorSum, Tolerance};
use crate::{Control, Error, OdeState, Scalar, Solution, Solver};

// Nodes cᵢ of the twelve stages of a step (c₁ = 0, c₁₂ = 1) and of the three
// extra stages of the dense output (c₁₄, c₁₅, c₁₆).
const C2: f64 = 0.526001519587677318785587544488e-01;
const C3: f64 = 0.789002279381515978178381316732e-01;
const C4: f64 = 0.118350341907227396726757197510e+00;
const C5: f64 = 0.281649658092772603273242802490e+00;
const C6: f64 = 0.333333333333333333333333333333e+00;
const C7: f64 = 0.25e+00;
const C8: f64 = 0.307692307692307692307692307692e+00;
const C9: f64 = 0.651282051282051282051282051282e+00;
const C10: f64 = 0.6e+00;
const C11: f64 = 0.857142857142857142857142857142e+00;
const C14: f64 = 0.1e+00;
const C15: f64 = 0.2e+00;
const C16: f64 = 0.777777777777777777777777777778e+00;

// The 8th-order weights bᵢ (b₂ … b₅ are zero).
const B1: f64 = 5.42937341165687622380535766363e-2;
const B6: f64 = 4.45031289275240888144113950566e0;
const B7: f64 = 1.89151789931450038304281599044e0;
const B8: f64 = -5.8012039600105847814672114227e0;
const B9: f64 = 3.1116436695781989440891606237e-1;
const B10: f64 = -1.52160949662516078556178806805e-1;
const B11: f64 = 2.01365400804030348374776537501e-1;
const B12: f64 = 4.47106157277725905176885569043e-2;

// The 3rd-order estimator: b − bhh on k₁, k₉, k₁₂.
const BHH1: f64 = 0.244094488188976377952755905512e+00;
const BHH2: f64 = 0.733846688281611857341361741547e+00;
const BHH3: f64 = 0.220588235294117647058823529412e-01;

// The 5th-order estimator's weights (8th minus 5th order), on k₁, k₆ … k₁₂.
const ER1: f64 = 0.1312004499419488073250102996e-01;
const ER6: f64 = -0.1225156446376204440720569753e+01;
const ER7: f64 = -0.4957589496572501915214079952e+00;
const ER8: f64 = 0.1664377182454986536961530415e+01;
const ER9: f64 = -0.3503288487499736816886487290e+00;
const ER10: f64 = 0.3341791187130174790297318841e+00;
const ER11: f64 = 0.8192320648511571246570742613e-01;
const ER12: f64 = -0.2235530786388629525884427845e-01;

// The stage coefficients aᵢⱼ (zeros left out).
const A21: f64 = 5.26001519587677318785587544488e-2;
const A31: f64 = 1.97250569845378994544595329183e-2;
const A32: f64 = 5.91751709536136983633785987549e-2;
const A41: f64 = 2.95875854768068491816892993775e-2;
const A43: f64 = 8.87627564304205475450678981324e-2;
const A51: f64 = 2.41365134159266685502369798665e-1;
const A53: f64 = -8.84549479328286085344864962717e-1;
const A54: f64 = 9.24834003261792003115737966543e-1;
const A61: f64 = 3.7037037037037037037037037037e-2;
const A64: f64 = 1.70828608729473871279604482173e-1;
const A65: f64 = 1.25467687566822425016691814123e-1;
const A71: f64 = 3.7109375e-2;
const A74: f64 = 1.70252211019544039314978060272e-1;
const A75: f64 = 6.02165389804559606850219397283e-2;
const A76: f64 = -1.7578125e-2;
const A81: f64 = 3.70920001185047927108779319836e-2;
const A84: f64 = 1.70383925712239993810214054705e-1;
const A85: f64 = 1.07262030446373284651809199168e-1;
const A86: f64 = -1.53194377486244017527936158236e-2;
const A87: f64 = 8.27378916381402288758473766002e-3;
const A91: f64 = 6.24110958716075717114429577812e-1;
const A94: f64 = -3.36089262944694129406857109825e0;
const A95: f64 = -8.68219346841726006818189891453e-1;
const A96: f64 = 2.75920996994467083049415600797e1;
const A97: f64 = 2.01540675504778934086186788979e1;
const A98: f64 = -4.34898841810699588477366255144e1;
const A101: f64 = 4.77662536438264365890433908527e-1;
const A104: f64 = -2.48811461997166764192642586468e0;
const A105: f64 = -5.90290826836842996371446475743e-1;
const A106: f64 = 2.12300514481811942347288949897e1;
const A107: f64 = 1.52792336328824235832596922938e1;
const A108: f64 = -3.32882109689848629194453265587e1;
const A109: f64 = -2.03312017085086261358222928593e-2;
const A111: f64 = -9.3714243008598732571704021658e-1;
const A114: f64 = 5.18637242884406370830023853209e0;
const A115: f64 = 1.09143734899672957818500254654e0;
const A116: f64 = -8.14978701074692612513997267357e0;
const A117: f64 = -1.85200656599969598641566180701e1;
const A118: f64 = 2.27394870993505042818970056734e1;
const A119: f64 = 2.49360555267965238987089396762e0;
const A1110: f64 = -3.0467644718982195003823669022e0;
const A121: f64 = 2.27331014751653820792359768449e0;
const A124: f64 = -1.05344954667372501984066689879e1;
const A125: f64 = -2.00087205822486249909675718444e0;
const A126: f64 = -1.79589318631187989172765950534e1;
const A127: f64 = 2.79488845294199600508499808837e1;
const A128: f64 = -2.85899827713502369474065508674e0;
const A129: f64 = -8.87285693353062954433549289258e0;
const A1210: f64 = 1.23605671757943030647266201528e1;
const A1211: f64 = 6.43392746015763530355970484046e-1;

// The extra stages of the dense output.
const A141: f64 = 5.61675022830479523392909219681e-2;
const A147: f64 = 2.53500210216624811088794765333e-1;
const A148: f64 = -2.46239037470802489917441475441e-1;
const A149: f64 = -1.24191423263816360469010140626e-1;
const A1410: f64 = 1.5329179827876569731206322685e-1;
const A1411: f64 = 8.20105229563468988491666602057e-3;
const A1412: f64 = 7.56789766054569976138603589584e-3;
const A1413: f64 = -8.298e-3;
const A151: f64 = 3.18346481635021405060768473261e-2;
const A156: f64 = 2.83009096723667755288322961402e-2;
const A157: f64 = 5.35419883074385676223797384372e-2;
const A158: f64 = -5.49237485713909884646569340306e-2;
const A1511: f64 = -1.08347328697249322858509316994e-4;
const A1512: f64 = 3.82571090835658412954920192323e-4;
const A1513: f64 = -3.40465008687404560802977114492e-4;
const A1514: f64 = 1.41312443674632500278074618366e-1;
const A161: f64 = -4.28896301583791923408573538692e-1;
const A166: f64 = -4.69762141536116384314449447206e0;
const A167: f64 = 7.68342119606259904184240953878e0;
const A168: f64 = 4.06898981839711007970213554331e0;
const A169: f64 = 3.56727187455281109270669543021e-1;
const A1613: f64 = -1.39902416515901462129418009734e-3;
const A1614: f64 = 2.9475147891527723389556272149e0;
const A1615: f64 = -9.15095847217987001081870187138e0;

// The dense output's coefficients dᵢⱼ (rows 4 to 7 of Hairer's `cont`), on
// k₁, k₆ … k₁₆.
const D4: [f64; 12] = [
    -0.84289382761090128651353491142e+01,
    0.56671495351937776962531783590e+00,
    -0.30689499459498916912797304727e+01,
    0.23846676565120698287728149680e+01,
    0.21170345824450282767155149946e+01,
    -0.87139158377797299206789907490e+00,
    0.22404374302607882758541771650e+01,
    0.63157877876946881815570249290e+00,
    -0.88990336451333310820698117400e-01,
    0.18148505520854727256656404962e+02,
    -0.91946323924783554000451984436e+01,
    -0.44360363875948939664310572000e+01,
];
const D5: [f64; 12] = [
    0.10427508642579134603413151009e+02,
    0.24228349177525818288430175319e+03,
    0.16520045171727028198505394887e+03,
    -0.37454675472269020279518312152e+03,
    -0.22113666853125306036270938578e+02,
    0.77334326684722638389603898808e+01,
    -0.30674084731089398182061213626e+02,
    -0.93321305264302278729567221706e+01,
    0.15697238121770843886131091075e+02,
    -0.31139403219565177677282850411e+02,
    -0.93529243588444783865713862664e+01,
    0.35816841486394083752465898540e+02,
];
const D6: [f64; 12] = [
    0.19985053242002433820987653617e+02,
    -0.38703730874935176555105901742e+03,
    -0.18917813819516756882830838328e+03,
    0.52780815920542364900561016686e+03,
    -0.11573902539959630126141871134e+02,
    0.68812326946963000169666922661e+01,
    -0.10006050966910838403183860980e+01,
    0.77771377980534432092869265740e+00,
    -0.27782057523535084065932004339e+01,
    -0.60196695231264120758267380846e+02,
    0.84320405506677161018159903784e+02,
    0.11992291136182789328035130030e+02,
];
const D7: [f64; 12] = [
    -0.25693933462703749003312586129e+02,
    -0.15418974869023643374053993627e+03,
    -0.23152937917604549567536039109e+03,
    0.35763911791061412378285349910e+03,
    0.93405324183624310003907691704e+02,
    -0.37458323136451633156875139351e+02,
    0.10409964950896230045147246184e+03,
    0.29840293426660503123344363579e+02,
    -0.43533456590011143754432175058e+02,
    0.96324553959188282948394950600e+02,
    -0.39177261675615439165231486172e+02,
    -0.14972683625798562581422125276e+03,
];

// The stages by row, 0-based (k[0] = k₁ … k[15] = k₁₆): the node cᵢ and the
// non-zero aᵢⱼ as (j, aᵢⱼ). Row 12 is k₁₃ = f(t + h, y₁), formed from y₁
// itself; rows 13 to 15 are the dense output's extra stages.
const NODES: [f64; 16] = [
    0.0, C2, C3, C4, C5, C6, C7, C8, C9, C10, C11, 1.0, 1.0, C14, C15, C16,
];
const ROWS: [&[(usize, f64)]; 16] = [
    &[],
    &[(0, A21)],
    &[(0, A31), (1, A32)],
    &[(0, A41), (2, A43)],
    &[(0, A51), (2, A53), (3, A54)],
    &[(0, A61), (3, A64), (4, A65)],
    &[(0, A71), (3, A74), (4, A75), (5, A76)],
    &[(0, A81), (3, A84), (4, A85), (5, A86), (6, A87)],
    &[(0, A91), (3, A94), (4, A95), (5, A96), (6, A97), (7, A98)],
    &[
        (0, A101),
        (3, A104),
        (4, A105),
        (5, A106),
        (6, A107),
        (7, A108),
        (8, A109),
    ],
    &[
        (0, A111),
        (3, A114),
        (4, A115),
        (5, A116),
        (6, A117),
        (7, A118),
        (8, A119),
        (9, A1110),
    ],
    &[
        (0, A121),
        (3, A124),
        (4, A125),
        (5, A126),
        (6, A127),
        (7, A128),
        (8, A129),
        (9, A1210),
        (10, A1211),
    ],
    &[],
    &[
        (0, A141),
        (6, A147),
        (7, A148),
        (8, A149),
        (9, A1410),
        (10, A1411),
        (11, A1412),
        (12, A1413),
    ],
    &[
        (0, A151),
        (5, A156),
        (6, A157),
        (7, A158),
        (10, A1511),
        (11, A1512),
        (12, A1513),
        (13, A1514),
    ],
    &[
        (0, A161),
        (5, A166),
        (6, A167),
        (7, A168),
        (8, A169),
        (12, A1613),
        (13, A1614),
        (14, A1615),
    ],
];
// The stages that the weights, the estimators and the dense output use.
const B: [(usize, f64); 8] = [
    (0, B1),
    (5, B6),
    (6, B7),
    (7, B8),
    (8, B9),
    (9, B10),
    (10, B11),
    (11, B12),
];
const ER: [(usize, f64); 8] = [
    (0, ER1),
    (5, ER6),
    (6, ER7),
    (7, ER8),
    (8, ER9),
    (9, ER10),
    (10, ER11),
    (11, ER12),
];
const DENSE_STAGES: [usize; 12] = [0, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15];

// Step-size controller: Hairer's DOP853 safety factor and bounds on h_new/h
// (0.333 and 6), and his PI (Lund-stabilised) form h_new = h·0.9·err^(−α)·
// err_old^β with α = 1/8 − 0.2β. His code takes β as a setting (default 0);
// here it is 0.04, as in Dopri5: on the paper's gyroscope workload, whose
// error estimate swings from step to step with the forcing's phase, β = 0
// rejects 23 % of its attempted steps and needs 77 400 evaluations to reach
// the reference accuracy of docs/performance.md, β = 0.04 rejects 16 % and
// needs 66 200 (`paper_bench --sweep`).
const SAFETY: f64 = 0.9;
const SHRINK_LIMIT: f64 = 0.333;
const GROW_LIMIT: f64 = 6.0;
const BETA: f64 = 0.04;
const EXPONENT: f64 = 1.0 / 8.0 - 0.2 * BETA;

/// Dormand–Prince 8(5,3): an explicit Runge–Kutta method of order 8 with
/// step-size control on Hairer's combined 5th- and 3rd-order error estimate,
/// and a 7th-order dense output so that outputs fall on requested times
/// without shortening steps. For smooth problems at tight tolerances it takes
/// far fewer steps than [`Dopri5`](crate::Dopri5).
///
/// The local error is measured as in Hairer's DOP853: with e₅ and e₃ the two
/// embedded estimates and scᵢ = atol + rtol·max(|y₀ᵢ|, |y₁ᵢ|),
/// err = Σ(e₅ᵢ/scᵢ)² / √(n·(Σ(e₅ᵢ/scᵢ)² + 0.01·Σ(e₃ᵢ/scᵢ)²)), and a step is
/// accepted when err ≤ 1. The next step follows Hairer's PI controller,
/// h·min(6, max(0.333, 0.9·err^(−α)·err_old^β)), α = 1/8 − 0.2β, β = 0.04.
/// Each step costs 12 evaluations (11 for a rejected one); a step with an
/// output inside it costs 3 more for the dense output. Defaults: rtol = 1e-6,
/// atol = 1e-9, no minimum step beyond rounding, no maximum step, an initial
/// step chosen automatically (Hairer's `hinit` for order 8), at most
/// 1 000 000 attempted steps.
///
/// ```
/// use adaptid_core::{Dop853, End, Solver};
/// use nalgebra::Vector2;
/// // An undamped oscillator over ten periods.
/// let mut solver = Dop853::new(1e-10, 1e-12);
/// let f = &mut |_t, y: &Vector2<f64>| Vector2::new(y[1], -y[0]);
/// let t_end = 20.0 * std::f64::consts::PI;
/// let sol = solver.solve(f, 0.0, &Vector2::new(1.0, 0.0), t_end, 0.0, &mut ())?;
/// assert_eq!(sol.end, End::Reached);
/// assert!((sol.y[0] - 1.0).abs() < 1e-8);
/// // Eleven evaluations per attempted step, one more per accepted step (f at
/// // its end, the next step's first), plus f(t0, y0) and one to choose the
/// // initial step.
/// let s = sol.statistics;
/// assert_eq!(s.rhs_evaluations, 11 * (s.steps + s.rejected_steps) + s.steps + 2);
/// # Ok::<(), adaptid_core::Error>(())
/// ```
#[derive(Clone, Copy, PartialEq)]
pub struct Dop853<T> {
    settings: Settings<T>,
}

impl<T: fmt::Debug> fmt::Debug for Dop853<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.settings.debug("Dop853", f)
    }
}

impl<T: Scalar> Default for Dop853<T> {
    fn default() -> Self {
        Self::new(constant(1e-6), constant(1e-9))
    }
}

impl<T: Scalar> Dop853<T> {
    /// The method with relative tolerance `rtol` and absolute tolerance `atol`
    /// (both > 0, `rtol` at most 1; checked when it runs).
    ///
    /// ```
    /// use adaptid_core::{Dop853, End, Solver};
    /// use nalgebra::Vector1;
    /// // ẏ = −y: the solution at t = 1 within the tolerances.
    /// let sol = Dop853::new(1e-8, 1e-10).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())?;
    /// assert_eq!(sol.end, End::Reached);
    /// assert!((sol.y[0] - (-1.0_f64).exp()).abs() < 1e-8);
    /// // A bad tolerance is an error when it runs.
    /// assert!(Dop853::new(1e-8, 0.0).solve(&mut |_t, y: &Vector1<f64>| -y, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ()).is_err());
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn new(rtol: T, atol: T) -> Self {
        Self {
            settings: Settings::new(rtol, atol),
        }
    }

    /// The smallest step allowed (≥ 0); below it the run ends in
    /// [`StepFailure::StepSizeUnderflow`](crate::StepFailure::StepSizeUnderflow). A step that no longer changes `t`
    /// in floating point always counts as an underflow.
    ///
    /// ```
    /// use adaptid_core::{Dop853, End, Solver, StepFailure};
    /// use nalgebra::Vector1;
    /// // ẏ = y² blows up at t = 1: error control shrinks the step until it hits the minimum.
    /// let sol = Dop853::new(1e-8, 1e-10).min_step(1e-6)
    ///     .solve(&mut |_t, y: &Vector1<f64>| y.component_mul(y), 0.0, &Vector1::new(1.0), 2.0, 0.0, &mut ())?;
    /// assert!(matches!(sol.end, End::Failed(StepFailure::StepSizeUnderflow { .. })));
    /// assert!(sol.t < 1.0 && sol.t > 0.99);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn min_step(mut self, min_step: T) -> Self {
        self.settings.min_step = min_step;
        self
    }

    /// The largest step allowed (> 0).
    ///
    /// ```
    /// use adaptid_core::{Dop853, Solver};
    /// use nalgebra::Vector1;
    /// // A constant right-hand side is integrated exactly in one step, unless capped.
    /// let sol = Dop853::new(1e-6, 1e-9).max_step(0.1)
    ///     .solve(&mut |_t, _y: &Vector1<f64>| Vector1::new(1.0), 0.0, &Vector1::new(0.0), 1.0, 0.0, &mut ())?;
    /// assert!(sol.statistics.steps >= 10);
    /// assert!((sol.y[0] - 1.0).abs() < 1e-14);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn max_step(mut self, max_step: T) -> Self {
        self.settings.max_step = Some(max_step);
        self
    }

    /// The first step to try (> 0), instead of the automatic choice.
    ///
    /// ```
    /// use adaptid_core::{Dop853, Solver};
    /// use nalgebra::Vector1;
    /// let f = &mut |_t, y: &Vector1<f64>| -y;
    /// let auto = Dop853::new(1e-8, 1e-10).solve(f, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())?;
    /// let given = Dop853::new(1e-8, 1e-10).initial_step(1e-3).solve(f, 0.0, &Vector1::new(1.0), 1.0, 0.0, &mut ())?;
    /// // The automatic choice costs one extra evaluation.
    /// let s = given.statistics;
    /// assert_eq!(s.rhs_evaluations, 11 * (s.steps + s.rejected_steps) + s.steps + 1);
    /// assert!((auto.y[0] - given.y[0]).abs() < 1e-8);
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn initial_step(mut self, initial_step: T) -> Self {
        self.settings.initial_step = Some(initial_step);
        self
    }

    /// The most steps (accepted and rejected) to attempt; beyond it the run
    /// ends in [`StepFailure::TooManySteps`](crate::StepFailure::TooManySteps).
    ///
    /// ```
    /// use adaptid_core::{Dop853, End, Solver, StepFailure};
    /// use nalgebra::Vector1;
    /// let sol = Dop853::new(1e-10, 1e-12).max_steps(5)
    ///     .solve(&mut |t: f64, _y: &Vector1<f64>| Vector1::new((10.0 * t).cos()), 0.0, &Vector1::new(0.0), 10.0, 0.0, &mut ())?;
    /// assert!(matches!(sol.end, End::Failed(StepFailure::TooManySteps { steps: 5, .. })));
    /// # Ok::<(), adaptid_core::Error>(())
    /// ```
    pub fn max_steps(mut self, max_steps: usize) -> Self {
        self.settings.max_steps = max_steps;
        self
    }

    /// The tolerances.
    ///
    /// ```
    /// use adaptid_core::{state::Tolerance, Dop853};
    /// assert_eq!(Dop853::new(1e-6, 1e-9).tolerance(), Tolerance { rtol: 1e-6, atol: 1e-9 });
    /// ```
    pub fn tolerance(&self) -> Tolerance<T> {
        self.settings.tolerance()
    }
}

/// The continuous extension of one accepted step (Hairer's `contd8`):
/// y(t0 + θh) = c₀ + θ(c₁ + θ′(c₂ + θ(c₃ + θ′(c₄ + θ(c₅ + θ′(c₆ + θc₇)))))),
/// θ′ = 1 − θ, 7th-order accurate.
#[derive(Debug, Clone)]
struct Dense<T, S> {
    t0: T,
    h: T,
    c: [S; 8],
}

impl<T: Scalar, S: OdeState<Scalar = T>> Interpolant<T, S> for Dense<T, S> {
    fn at(&self, t: T) -> S {
        let s = (t - self.t0) / self.h;
        let s1 = T::one() - s;
        let c = &self.c;
        let mut acc = c[6].clone();
        acc.axpy(s, &c[7]);
        for (i, factor) in [(5, s1), (4, s), (3, s1), (2, s), (1, s1), (0, s)] {
            let mut next = c[i].clone();
            next.axpy(factor, &acc);
            acc = next;
        }
        acc
    }
}

/// The stages a step keeps (k[0] = k₁, f at its start, … k[15] = k₁₆;
/// k[12] = f(t + h, y₁), first same as last, is the next step's k₁) and the
/// buffers of its stage state and 8th-order increment. Copies of y₀ until
/// the first step fills them.
struct Stages<S> {
    k: [S; 16],
    stage: S,
    increment: S,
}

impl<S: Clone> Stages<S> {
    fn new(y0: &S) -> Self {
        Self {
            k: core::array::from_fn(|_| y0.clone()),
            stage: y0.clone(),
            increment: y0.clone(),
        }
    }
}

impl<T: Scalar, S: OdeState<Scalar = T>> Method<T, S> for Stages<S> {
    const ORDER: u32 = 8;
    const CONTROLLER: Controller = Controller::Pi {
        safety: SAFETY,
        shrink_limit: SHRINK_LIMIT,
        grow_limit: GROW_LIMIT,
        alpha: EXPONENT,
        beta: BETA,
    };
    const DENSE_OUTPUT: bool = true;
    type Dense = Dense<T, S>;

    fn start(&mut self, f0: S) {
        self.k[0] = f0;
    }

    fn attempt<F>(&mut self, rhs: &mut F, step: &Step<'_, T, S>, y_new: &mut S) -> Attempt<T>
    where
        F: FnMut(T, &S) -> S,
    {
        let c = constant::<T>;
        let (t, y, h, t_new) = (step.t, step.y, step.h, step.t_new);
        let Self {
            k,
            stage,
            increment,
        } = self;
        // The stages in one loop, so that `f` has a single call site and
        // is inlined (as in `Rk4::step`): k₂ … k₁₂; then the error test;
        // then, for an accepted step, k₁₃ at (t_new, y₁); then, when an
        // output falls inside the step, the dense output's k₁₄ … k₁₆.
        let mut s = 1;
        let mut stage_error = T::zero();
        loop {
            let at = if s == 12 {
                stage.assign(y_new);
                t_new
            } else {
                stage.assign(y);
                for &(j, a) in ROWS[s] {
                    stage.axpy(h * c(a), &k[j]);
                }
                if s == 11 {
                    t_new
                } else {
                    t + c(NODES[s]) * h
                }
            };
            let rate = rhs(at, stage);
            k[s].assign(&rate);
            s += 1;
            if s == 12 {
                // Σ bᵢkᵢ, the 8th-order increment: y₁ = y₀ + h·Σ bᵢkᵢ.
                increment.assign(&k[0]);
                increment.axpy(c(B1) - T::one(), &k[0]);
                for &(j, b) in &B[1..] {
                    increment.axpy(c(b), &k[j]);
                }
                y_new.assign(y);
                y_new.axpy(h, increment);
                // The two embedded estimates, each times h.
                let mut e5 = k[0].scaled(h * c(ER1));
                for &(j, e) in &ER[1..] {
                    e5.axpy(h * c(e), &k[j]);
                }
                let mut e3 = increment.scaled(h);
                e3.axpy(-h * c(BHH1), &k[0]);
                e3.axpy(-h * c(BHH2), &k[8]);
                e3.axpy(-h * c(BHH3), &k[11]);
                let (mut sum5, mut sum3) = (ErrorSum::default(), ErrorSum::default());
                e5.accumulate_error(y, y_new, step.tol, &mut sum5);
                e3.accumulate_error(y, y_new, step.tol, &mut sum3);
                // Hairer's combination: the 5th-order estimate, damped
                // where the 3rd-order one says the step is far from the
                // asymptotic regime.
                let mut deno = sum5.sum_sq + c(0.01) * sum3.sum_sq;
                if deno <= T::zero() {
                    deno = T::one();
                }
                let err = sum5.sum_sq / (c(sum5.components as f64) * deno).sqrt();
                if !(y_new.all_finite() && err.is_finite()) {
                    return Attempt::NonFinite;
                }
                if err > T::one() {
                    return Attempt::Norm(err);
                }
                stage_error = err;
            } else if s == 13 {
                // f at the new point: the next step's k₁ and part of the
                // dense output, evaluated only for an accepted step.
                if !k[12].all_finite() {
                    return Attempt::NonFinite;
                }
                if !step.dense {
                    return Attempt::Norm(stage_error);
                }
            } else if s == 16 {
                return Attempt::Norm(stage_error);
            }
        }
    }

    fn dense_output(&self, step: &Step<'_, T, S>, y_new: &S) -> Option<Dense<T, S>> {
        let c = constant::<T>;
        let (y, h, k) = (step.y, step.h, &self.k);
        let mut ydiff = y_new.clone();
        ydiff.axpy(-T::one(), y);
        let mut bspl = k[0].scaled(h);
        bspl.axpy(-T::one(), &ydiff);
        let mut c3 = ydiff.clone();
        c3.axpy(-h, &k[12]);
        c3.axpy(-T::one(), &bspl);
        let row = |d: &[f64; 12]| {
            let mut out = k[0].scaled(h * c(d[0]));
            for (&dj, &j) in d.iter().zip(&DENSE_STAGES).skip(1) {
                out.axpy(h * c(dj), &k[j]);
            }
            out
        };
        Some(Dense {
            t0: step.t,
            h,
            c: [
                y.clone(),
                ydiff,
                bspl,
                c3,
                row(&D4),
                row(&D5),
                row(&D6),
                row(&D7),
            ],
        })
    }

    fn advance<F>(&mut self, rhs: &mut F, t: T, y: &S, first_same_as_last: bool)
    where
        F: FnMut(T, &S) -> S,
    {
        if first_same_as_last {
            let (first, rest) = self.k.split_at_mut(1);
            first[0].assign(&rest[11]);
        } else {
            // k₁₃ is f at the uncorrected state.
            let rate = rhs(t, y);
            self.k[0].assign(&rate);
        }
    }
}

impl<T: Scalar> Solver<T> for Dop853<T> {
    fn is_adaptive(&self) -> bool {
        true
    }

    fn solve<S, F, C>(
        &mut self,
        f: &mut F,
        t0: T,
        y0: &S,
        t_end: T,
        _step: T,
        control: &mut C,
    ) -> Result<Solution<T, S>, Error>
    where
        S: OdeState<Scalar = T>,
        F: FnMut(T, &S) -> S,
        C: Control<T, S>,
    {
        self.settings.check(t0, y0, t_end)?;
        let mut stages = Stages::new(y0);
        Ok(adaptive::solve(
            &self.settings,
            &mut stages,
            f,
            t0,
            y0,
            t_end,
            control,
        ))
    }
}
