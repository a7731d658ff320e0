//! The settings of a file resolved into matrices of known sizes, checked
//! against each other, before the core's code runs at their sizes.

use std::path::Path;

use nalgebra::{DMatrix, DVector};

use crate::config::{
    IdentifierSpec, IntegratorKind, LawSpec, ModificationSpec, ParSpec, PlantSpec, Rows,
    SignalSpec, SquareSpec,
};
use crate::error::CliError;

/// Largest number of states a scenario or a recorded log may have: the
/// command line runs at run-time sizes (the core's `Dim`-generic code), so
/// this only keeps a typing
/// mistake (a column list run together) from asking for gigabytes: full A and
/// B at 64 states and 32 inputs are 6 144 parameters.
pub const MAX_STATES: usize = 64;
/// Largest number of inputs (see [`MAX_STATES`]).
pub const MAX_INPUTS: usize = 32;

/// The most integrator steps one command may take: at the ~1 µs an 8-state RK4
/// step costs, 10⁸ steps is minutes; a `t_end / dt` beyond it is a typing
/// mistake (a step in the wrong unit), refused before it hangs the command.
/// `paper`, `simulate`, each run of `montecarlo` and `identify` (its steps in
/// all, counted as it goes) are held to it.
pub const MAX_STEPS: f64 = 1e8;

/// The most rows one command may record in memory (and write): 10⁷ rows of a
/// few numbers each is a few GB at most.
pub const MAX_ROWS: f64 = 1e7;

/// The most runs of one `montecarlo` batch: each keeps its result in memory and
/// writes a row of runs.csv (about 150 bytes), so 10⁶ runs is a few hundred MB.
pub const MAX_RUNS: f64 = 1e6;

/// The most integrator steps of one `montecarlo` batch over all its runs: at
/// the ~0.2 µs a gyroscope RK4 step costs, 10¹⁰ steps is about half an hour of
/// one core (the default scenario's 4·10⁴ steps a run allow 250 000 runs).
pub const MAX_BATCH_STEPS: f64 = 1e10;

/// Where a limited count comes from: a key of a file, or a command-line option.
#[derive(Debug, Clone, Copy)]
pub enum Origin<'a> {
    /// The file and the key, as a dotted path.
    Key(&'a Path, &'a str),
    /// The option, such as `--dt`.
    Option(&'static str),
}

/// Refuses a run of more than `limit` steps, rows or runs (`count`, described
/// by `what`), naming the key or the option it came from. A count that is not
/// a number (NaN) is refused too.
pub fn check_count(origin: Origin<'_>, what: &str, count: f64, limit: f64) -> Result<(), CliError> {
    if count <= limit {
        return Ok(());
    }
    let message = format!("gives {count:.3e} {what}, more than the limit of {limit:.0e}");
    Err(match origin {
        Origin::Key(path, key) => CliError::setting(path, key, message),
        Origin::Option(name) => CliError::Argument { name, message },
    })
}

/// Checks 1 ≤ n ≤ 64 and 1 ≤ m ≤ 32 ([`MAX_STATES`], [`MAX_INPUTS`]), the
/// sizes `simulate`, `identify` and `validate` run at, or an error naming `key`.
pub fn check_sizes(path: &Path, key: &str, n: usize, m: usize) -> Result<(), CliError> {
    let (max_n, max_m) = (MAX_STATES, MAX_INPUTS);
    if !(1..=max_n).contains(&n) || !(1..=max_m).contains(&m) {
        return Err(CliError::setting(
            path,
            key,
            format!(
                "{n} states and {m} inputs: supported sizes are 1 to {max_n} states and 1 to {max_m} inputs"
            ),
        ));
    }
    Ok(())
}

/// A matrix from rows, checked to be `rows × cols` and finite.
pub fn matrix(
    path: &Path,
    key: &str,
    given: &Rows,
    rows: usize,
    cols: usize,
) -> Result<DMatrix<f64>, CliError> {
    if given.len() != rows {
        return Err(CliError::setting(
            path,
            key,
            format!(
                "expected {rows}×{cols} (n = {rows}), got {} rows",
                given.len()
            ),
        ));
    }
    for (i, row) in given.iter().enumerate() {
        if row.len() != cols {
            return Err(CliError::setting(
                path,
                key,
                format!(
                    "expected {rows}×{cols}, but row {i} has {} entries",
                    row.len()
                ),
            ));
        }
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(CliError::setting(
                path,
                key,
                format!("entry [{i}][{j}] is not finite"),
            ));
        }
    }
    Ok(DMatrix::from_fn(rows, cols, |i, j| given[i][j]))
}

/// A square matrix from its compact form.
pub fn square(
    path: &Path,
    key: &str,
    spec: &SquareSpec,
    n: usize,
) -> Result<DMatrix<f64>, CliError> {
    match spec {
        SquareSpec::Scalar(c) if c.is_finite() => Ok(DMatrix::identity(n, n) * *c),
        SquareSpec::Scalar(_) => Err(CliError::setting(path, key, "is not finite")),
        SquareSpec::Diagonal(d) => {
            if d.len() != n {
                return Err(CliError::setting(
                    path,
                    key,
                    format!("a diagonal of {} entries, expected {n}", d.len()),
                ));
            }
            if d.iter().any(|v| !v.is_finite()) {
                return Err(CliError::setting(path, key, "has a non-finite entry"));
            }
            Ok(DMatrix::from_diagonal(&DVector::from_column_slice(d)))
        }
        SquareSpec::Full(rows) => matrix(path, key, rows, n, n),
    }
}

/// A linear plant ẋ = Ax + Bu with run-time sizes.
#[derive(Debug, Clone)]
pub struct LinearModel {
    /// A.
    pub a: DMatrix<f64>,
    /// B.
    pub b: DMatrix<f64>,
    /// Whether this is the gyroscope of (2.8), whose rates can be read from Â.
    pub gyroscope: bool,
}

impl LinearModel {
    /// The plant of a scenario.
    pub fn from_spec(path: &Path, spec: &PlantSpec) -> Result<Self, CliError> {
        let gyro = match spec {
            PlantSpec::Linear { a, b } => {
                let n = a.len();
                let m = b.first().map_or(0, Vec::len);
                check_sizes(path, "plant", n, m)?;
                return Ok(Self {
                    a: matrix(path, "plant.a", a, n, n)?,
                    b: matrix(path, "plant.b", b, n, m)?,
                    gyroscope: false,
                });
            }
            PlantSpec::Gyroscope {
                wx2,
                wy2,
                wxy,
                dxx,
                dyy,
                dxy,
                omega_z,
            } => adaptid_mems::Nondimensional {
                wx2: *wx2,
                wy2: *wy2,
                wxy: *wxy,
                dxx: *dxx,
                dyy: *dyy,
                dxy: *dxy,
                omega_z: *omega_z,
            },
            PlantSpec::Paper {} => adaptid_mems::Nondimensional::paper(),
        };
        let (a, b) = (
            gyro.system_matrix(),
            adaptid_mems::Nondimensional::input_matrix(),
        );
        if !a.iter().all(|v| v.is_finite()) {
            return Err(CliError::setting(
                path,
                "plant",
                "a gyroscope parameter is not finite",
            ));
        }
        Ok(Self {
            a: DMatrix::from_column_slice(4, 4, a.as_slice()),
            b: DMatrix::from_column_slice(4, 2, b.as_slice()),
            gyroscope: true,
        })
    }

    /// Number of states.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs.
    pub fn m(&self) -> usize {
        self.b.ncols()
    }
}

/// Which core parameterisation runs.
#[derive(Debug, Clone)]
pub enum ParKind {
    /// `FullMatrix` with this known B.
    FullMatrix(DMatrix<f64>),
    /// `FullAB`.
    FullAb,
    /// `Affine` (also used for masked entries, whose count is known only at run time).
    Affine,
}

/// A parameterisation with run-time sizes, held in the affine form of theory §1
/// (A(θ) = A₀ + Σ θᵢAᵢ, B(θ) = B₀ + Σ θᵢBᵢ) whatever its kind, so that true
/// parameters and initial estimates are found the same way for every kind.
#[derive(Debug, Clone)]
pub struct ParModel {
    /// Which core type runs.
    pub kind: ParKind,
    /// The name in files: full_matrix, full_ab, masked, affine.
    pub label: &'static str,
    /// The output name of each parameter.
    pub names: Vec<String>,
    /// A₀.
    pub a0: DMatrix<f64>,
    /// B₀.
    pub b0: DMatrix<f64>,
    /// (Aᵢ, Bᵢ), one per parameter.
    pub directions: Vec<(DMatrix<f64>, DMatrix<f64>)>,
}

fn unit(rows: usize, cols: usize, r: usize, c: usize) -> DMatrix<f64> {
    let mut e = DMatrix::zeros(rows, cols);
    e[(r, c)] = 1.0;
    e
}

/// Parses an entry name such as `A[1][0]` or `B[3][1]`.
fn parse_entry(s: &str) -> Option<(char, usize, usize)> {
    let s = s.trim();
    let which = s.chars().next()?.to_ascii_uppercase();
    if which != 'A' && which != 'B' {
        return None;
    }
    let rest = s[1..].strip_prefix('[')?;
    let (r, rest) = rest.split_once("][")?;
    let c = rest.strip_suffix(']')?;
    Some((which, r.trim().parse().ok()?, c.trim().parse().ok()?))
}

impl ParModel {
    /// Resolves a parameterisation for `n` states and `m` inputs. `plant` gives the
    /// defaults of the known matrices in a scenario; `identify` has none.
    pub fn from_spec(
        path: &Path,
        spec: &ParSpec,
        n: usize,
        m: usize,
        plant: Option<&LinearModel>,
    ) -> Result<Self, CliError> {
        let zero_a = DMatrix::zeros(n, n);
        let zero_b = DMatrix::zeros(n, m);
        let known = |key: &str,
                     given: &Option<Rows>,
                     default: Option<&DMatrix<f64>>,
                     cols: usize| match (given, default) {
            (Some(rows), _) => matrix(path, key, rows, n, cols),
            (None, Some(d)) => Ok(d.clone()),
            (None, None) => Err(CliError::setting(
                path,
                key,
                "is required here: there is no plant to take it from",
            )),
        };
        match spec {
            ParSpec::FullMatrix { b } => {
                let b = known("parameterisation.b", b, plant.map(|p| &p.b), m)?;
                let mut names = Vec::new();
                let mut directions = Vec::new();
                for i in 0..n {
                    for j in 0..n {
                        names.push(format!("A[{i}][{j}]"));
                        directions.push((unit(n, n, i, j), zero_b.clone()));
                    }
                }
                Ok(Self {
                    kind: ParKind::FullMatrix(b.clone()),
                    label: "full_matrix",
                    names,
                    a0: zero_a,
                    b0: b,
                    directions,
                })
            }
            ParSpec::FullAb {} => {
                let mut names = Vec::new();
                let mut directions = Vec::new();
                for i in 0..n {
                    for j in 0..n {
                        names.push(format!("A[{i}][{j}]"));
                        directions.push((unit(n, n, i, j), zero_b.clone()));
                    }
                }
                for i in 0..n {
                    for j in 0..m {
                        names.push(format!("B[{i}][{j}]"));
                        directions.push((zero_a.clone(), unit(n, m, i, j)));
                    }
                }
                Ok(Self {
                    kind: ParKind::FullAb,
                    label: "full_ab",
                    names,
                    a0: zero_a,
                    b0: zero_b,
                    directions,
                })
            }
            ParSpec::Masked { a0, b0, unknown } => {
                let mut a0 = known("parameterisation.a0", a0, plant.map(|p| &p.a), n)?;
                let mut b0 = known("parameterisation.b0", b0, plant.map(|p| &p.b), m)?;
                if unknown.is_empty() {
                    return Err(CliError::setting(
                        path,
                        "parameterisation.unknown",
                        "lists no entry",
                    ));
                }
                let mut names = Vec::new();
                let mut directions = Vec::new();
                for (k, s) in unknown.iter().enumerate() {
                    let key = format!("parameterisation.unknown[{k}]");
                    let Some((which, r, c)) = parse_entry(s) else {
                        return Err(CliError::setting(
                            path,
                            key,
                            format!("`{s}` is not an entry such as \"A[1][0]\" or \"B[1][0]\""),
                        ));
                    };
                    let cols = if which == 'A' { n } else { m };
                    if r >= n || c >= cols {
                        return Err(CliError::setting(
                            path,
                            key,
                            format!(
                                "`{s}` is outside the {n}×{cols} matrix {which} (indices from 0)"
                            ),
                        ));
                    }
                    let name = format!("{which}[{r}][{c}]");
                    if names.contains(&name) {
                        return Err(CliError::setting(
                            path,
                            key,
                            format!("`{s}` is listed twice"),
                        ));
                    }
                    // As in the core's `Masked`: the known value at an unknown entry is ignored.
                    if which == 'A' {
                        a0[(r, c)] = 0.0;
                        directions.push((unit(n, n, r, c), zero_b.clone()));
                    } else {
                        b0[(r, c)] = 0.0;
                        directions.push((zero_a.clone(), unit(n, m, r, c)));
                    }
                    names.push(name);
                }
                Ok(Self {
                    kind: ParKind::Affine,
                    label: "masked",
                    names,
                    a0,
                    b0,
                    directions,
                })
            }
            ParSpec::Affine {
                a0,
                b0,
                directions: dirs,
            } => {
                let a0 = match a0 {
                    Some(r) => matrix(path, "parameterisation.a0", r, n, n)?,
                    None => zero_a.clone(),
                };
                let b0 = match b0 {
                    Some(r) => matrix(path, "parameterisation.b0", r, n, m)?,
                    None => zero_b.clone(),
                };
                let cap = n * n + n * m;
                if dirs.is_empty() || dirs.len() > cap {
                    return Err(CliError::setting(
                        path,
                        "parameterisation.directions",
                        format!(
                            "{} directions: between 1 and n² + n·m = {cap} are supported (more than the entries of A and B cannot be identified)",
                            dirs.len()
                        ),
                    ));
                }
                let mut names = Vec::new();
                let mut directions = Vec::new();
                for (k, d) in dirs.iter().enumerate() {
                    let key = |s: &str| format!("parameterisation.directions[{k}].{s}");
                    let ai = match &d.a {
                        Some(r) => matrix(path, &key("a"), r, n, n)?,
                        None => zero_a.clone(),
                    };
                    let bi = match &d.b {
                        Some(r) => matrix(path, &key("b"), r, n, m)?,
                        None => zero_b.clone(),
                    };
                    let name = d.name.clone().unwrap_or_else(|| format!("theta{k}"));
                    // estimates.csv has a column `t` and columns `sd_…` and
                    // `eps_…` of its own: a name among them would be read as one.
                    let reserved = name == "t"
                        || ["sd_", "eps_", "gated_"]
                            .iter()
                            .any(|p| name.starts_with(p));
                    if name.trim().is_empty() || reserved {
                        return Err(CliError::setting(
                            path,
                            key("name"),
                            format!(
                                "`{name}` cannot name a parameter: names are not empty, not `t`, and do not begin with `sd_`, `eps_` or `gated_` (estimates.csv's own columns)"
                            ),
                        ));
                    }
                    if names.contains(&name) {
                        return Err(CliError::setting(
                            path,
                            key("name"),
                            format!("`{name}` is used twice"),
                        ));
                    }
                    names.push(name);
                    directions.push((ai, bi));
                }
                Ok(Self {
                    kind: ParKind::Affine,
                    label: "affine",
                    names,
                    a0,
                    b0,
                    directions,
                })
            }
        }
    }

    /// [A₀ B₀], n × (n + m): the known part f₀ = A₀x + B₀u of the model.
    pub fn known(&self) -> DMatrix<f64> {
        let (a0, b0) = (&self.a0, &self.b0);
        let mut known = DMatrix::zeros(a0.nrows(), a0.ncols() + b0.ncols());
        known.columns_mut(0, a0.ncols()).copy_from(a0);
        known.columns_mut(a0.ncols(), b0.ncols()).copy_from(b0);
        known
    }

    /// Number of parameters p.
    pub fn p(&self) -> usize {
        self.directions.len()
    }

    /// The θ with A(θ) = a and B(θ) = b, by least squares on the directions;
    /// `None` if no θ reproduces them to 1e-9 relative (they are outside the
    /// parameterisation's span).
    pub fn project(&self, a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<Vec<f64>> {
        let (n, m) = (self.a0.nrows(), self.b0.ncols());
        let rows = n * n + n * m;
        let flat = |x: &DMatrix<f64>, y: &DMatrix<f64>| {
            DVector::from_iterator(rows, x.iter().copied().chain(y.iter().copied()))
        };
        let target = flat(&(a - &self.a0), &(b - &self.b0));
        let columns: Vec<DVector<f64>> = self
            .directions
            .iter()
            .map(|(ai, bi)| flat(ai, bi))
            .collect();
        let d = DMatrix::from_columns(&columns);
        // Full, full-AB and masked directions each select one entry: read θ off
        // exactly there, rather than through a least-squares solve's rounding.
        let unit_entry = |c: &DVector<f64>| {
            let mut nonzero = c.iter().enumerate().filter(|(_, v)| **v != 0.0);
            match (nonzero.next(), nonzero.next()) {
                (Some((k, v)), None) if *v == 1.0 => Some(k),
                _ => None,
            }
        };
        let theta = match columns
            .iter()
            .map(unit_entry)
            .collect::<Option<Vec<usize>>>()
        {
            Some(entries) => {
                DVector::from_iterator(entries.len(), entries.iter().map(|&k| target[k]))
            }
            None => d.clone().svd(true, true).solve(&target, 1e-12).ok()?,
        };
        let residual = (&d * &theta - &target).amax();
        let scale = target.amax().max(a.amax()).max(b.amax()).max(1.0);
        (residual <= 1e-9 * scale).then(|| theta.iter().copied().collect())
    }
}

/// The Lyapunov weight.
#[derive(Debug, Clone)]
pub enum WeightModel {
    /// Q, P solved from (3.10).
    Q(DMatrix<f64>),
    /// P given.
    P(DMatrix<f64>),
}

/// Γ of size p.
#[derive(Debug, Clone)]
pub enum GammaModel {
    /// γI.
    Scalar(f64),
    /// diag(γ).
    Diagonal(Vec<f64>),
    /// Full Γ.
    Full(DMatrix<f64>),
}

/// The base law and its gains. A new law is one variant here, one in
/// `config::LawSpec` and one in `sized::AnyLaw`.
#[derive(Debug, Clone)]
pub enum BaseLaw {
    /// θ̂̇ = ΓΦᵀPε.
    Lyapunov {
        /// Γ.
        gamma: GammaModel,
    },
    /// The normalised law with weight α.
    NormalisedLyapunov {
        /// Γ.
        gamma: GammaModel,
        /// α.
        alpha: f64,
    },
    /// The normalised gradient on the filtered model.
    NormalisedGradient {
        /// Γ.
        gamma: GammaModel,
        /// The filter pole λ.
        lambda: f64,
        /// α.
        alpha: f64,
    },
    /// Least squares on the filtered model.
    LeastSquares {
        /// Γ₀ (p × p).
        gamma0: DMatrix<f64>,
        /// The filter pole λ.
        lambda: f64,
        /// α.
        alpha: f64,
        /// β and R₀ of bounded forgetting.
        forgetting: Option<(f64, f64)>,
        /// ρ₀ of covariance resetting.
        resetting: Option<f64>,
    },
}

/// A robust modification with its sizes checked (p entries for the sets).
#[derive(Debug, Clone, PartialEq)]
pub enum ModificationModel {
    /// σ.
    FixedSigma(f64),
    /// σ₀, M₀, q₀.
    SwitchingSigma(f64, f64, f64),
    /// ν.
    EModification(f64),
    /// g₀.
    DeadZone(f64),
    /// lo, hi.
    BoxProjection(Vec<f64>, Vec<f64>),
    /// Centre, radius.
    BallProjection(Vec<f64>, f64),
}

/// The adaptive law: a base law and, optionally, a robust modification.
#[derive(Debug, Clone)]
pub struct LawModel {
    /// The base law.
    pub base: BaseLaw,
    /// The modification.
    pub modification: Option<ModificationModel>,
}

impl LawModel {
    /// The name used in files.
    pub fn name(&self) -> &'static str {
        match self.base {
            BaseLaw::Lyapunov { .. } => "lyapunov",
            BaseLaw::NormalisedLyapunov { .. } => "normalised_lyapunov",
            BaseLaw::NormalisedGradient { .. } => "normalised_gradient",
            BaseLaw::LeastSquares { .. } => "least_squares",
        }
    }

    /// The modification's name used in files, if there is one.
    pub fn modification_name(&self) -> Option<&'static str> {
        self.modification.as_ref().map(|m| match m {
            ModificationModel::FixedSigma(_) => "fixed_sigma",
            ModificationModel::SwitchingSigma(..) => "switching_sigma",
            ModificationModel::EModification(_) => "e_modification",
            ModificationModel::DeadZone(_) => "dead_zone",
            ModificationModel::BoxProjection(..) => "box_projection",
            ModificationModel::BallProjection(..) => "ball_projection",
        })
    }

    /// From the file's law table, for p parameters.
    pub fn from_spec(path: &Path, spec: &LawSpec, p: usize) -> Result<Self, CliError> {
        let gamma = |g: &SquareSpec| -> Result<GammaModel, CliError> {
            Ok(match g {
                SquareSpec::Scalar(c) => GammaModel::Scalar(*c),
                SquareSpec::Diagonal(d) if d.len() == p => GammaModel::Diagonal(d.clone()),
                SquareSpec::Diagonal(d) => {
                    return Err(CliError::setting(
                        path,
                        "law.gamma",
                        format!(
                            "a diagonal of {} entries, expected one per parameter ({p})",
                            d.len()
                        ),
                    ))
                }
                SquareSpec::Full(rows) => GammaModel::Full(matrix(path, "law.gamma", rows, p, p)?),
            })
        };
        let positive = |key: &str, name: &'static str, v: f64| {
            adaptid_core::check::ensure_positive(name, v)
                .map_err(|e| CliError::setting(path, key, e.to_string()))
        };
        let filter = |lambda: f64, alpha: f64| -> Result<(), CliError> {
            positive("law.lambda", "λ", lambda)?;
            positive("law.alpha", "α", alpha)
        };
        let base = match spec {
            LawSpec::Lyapunov { gamma: g, .. } => BaseLaw::Lyapunov { gamma: gamma(g)? },
            LawSpec::NormalisedLyapunov {
                gamma: g, alpha, ..
            } => BaseLaw::NormalisedLyapunov {
                gamma: gamma(g)?,
                alpha: *alpha,
            },
            LawSpec::NormalisedGradient {
                gamma: g,
                lambda,
                alpha,
                ..
            } => {
                filter(*lambda, *alpha)?;
                BaseLaw::NormalisedGradient {
                    gamma: gamma(g)?,
                    lambda: *lambda,
                    alpha: *alpha,
                }
            }
            LawSpec::LeastSquares {
                gamma0,
                lambda,
                alpha,
                forgetting,
                resetting,
                ..
            } => {
                filter(*lambda, *alpha)?;
                let gamma0 = square(path, "law.gamma0", gamma0, p)?;
                if let Some(f) = forgetting {
                    positive("law.forgetting.beta", "β", f.beta)?;
                    positive("law.forgetting.bound", "R₀", f.bound)?;
                }
                if let Some(rho) = resetting {
                    positive("law.resetting", "ρ₀", *rho)?;
                }
                BaseLaw::LeastSquares {
                    gamma0,
                    lambda: *lambda,
                    alpha: *alpha,
                    forgetting: forgetting.map(|f| (f.beta, f.bound)),
                    resetting: *resetting,
                }
            }
        };
        let modification = spec
            .modification()
            .map(|m| modification(path, m, p))
            .transpose()?;
        Ok(Self { base, modification })
    }
}

/// A modification checked: its constants positive, its set of p entries.
fn modification(
    path: &Path,
    spec: &ModificationSpec,
    p: usize,
) -> Result<ModificationModel, CliError> {
    use adaptid_core::robust::{DeadZone, EModification, FixedSigma, SwitchingSigma};
    let key = |k: &str| format!("law.modification.{k}");
    let core = |k: &str, r: Result<(), adaptid_core::Error>| {
        r.map_err(|e| CliError::setting(path, key(k), e.to_string()))
    };
    let entries = |k: &str, v: &[f64]| -> Result<(), CliError> {
        if v.len() != p {
            return Err(CliError::setting(
                path,
                key(k),
                format!("{} values, expected one per parameter ({p})", v.len()),
            ));
        }
        match v.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(CliError::setting(
                path,
                key(k),
                format!("entry {i} is not finite"),
            )),
            None => Ok(()),
        }
    };
    Ok(match spec {
        ModificationSpec::FixedSigma { sigma } => {
            core("sigma", FixedSigma::new(*sigma).map(drop))?;
            ModificationModel::FixedSigma(*sigma)
        }
        ModificationSpec::SwitchingSigma { sigma0, m0, q0 } => {
            // Each constant under its own key: the core's checks in its order.
            core(
                "sigma0",
                adaptid_core::check::ensure_positive("σ₀", *sigma0),
            )?;
            core("m0", adaptid_core::check::ensure_positive("M₀", *m0))?;
            core("q0", SwitchingSigma::new(*sigma0, *m0, *q0).map(drop))?;
            ModificationModel::SwitchingSigma(*sigma0, *m0, *q0)
        }
        ModificationSpec::EModification { nu } => {
            core("nu", EModification::new(*nu).map(drop))?;
            ModificationModel::EModification(*nu)
        }
        ModificationSpec::DeadZone { width } => {
            core("width", DeadZone::new(*width).map(drop))?;
            ModificationModel::DeadZone(*width)
        }
        ModificationSpec::BoxProjection { lo, hi } => {
            entries("lo", lo)?;
            entries("hi", hi)?;
            if let Some(i) = (0..p).find(|&i| lo[i] >= hi[i]) {
                return Err(CliError::setting(
                    path,
                    key("lo"),
                    format!(
                        "entry {i}: the lower bound {} is not below the upper bound {}",
                        lo[i], hi[i]
                    ),
                ));
            }
            ModificationModel::BoxProjection(lo.clone(), hi.clone())
        }
        ModificationSpec::BallProjection { centre, radius } => {
            let centre = centre.clone().unwrap_or_else(|| vec![0.0; p]);
            entries("centre", &centre)?;
            core(
                "radius",
                adaptid_core::check::ensure_positive("ball radius", *radius),
            )?;
            ModificationModel::BallProjection(centre, *radius)
        }
    })
}

/// Everything needed to build a `SeriesParallel` once the sizes are fixed.
#[derive(Debug, Clone)]
pub struct IdentifierModel {
    /// The parameterisation.
    pub par: ParModel,
    /// A_m.
    pub a_m: DMatrix<f64>,
    /// Q or P.
    pub weight: WeightModel,
    /// The law.
    pub law: LawModel,
    /// θ̂(0), length p.
    pub theta0: Vec<f64>,
    /// x̂(0), length n.
    pub x_hat0: Vec<f64>,
    /// The integrator.
    pub integrator: IntegratorKind,
}

impl IdentifierModel {
    /// Resolves the identifier table; `theta_true` is known in a scenario only.
    pub fn from_spec(
        path: &Path,
        spec: &IdentifierSpec,
        law: &LawSpec,
        par: ParModel,
        integrator: IntegratorKind,
        theta_true: Option<&[f64]>,
    ) -> Result<Self, CliError> {
        let n = par.a0.nrows();
        let p = par.p();
        let a_m = square(path, "identifier.a_m", &spec.a_m, n)?;
        let weight = match (&spec.q, &spec.p) {
            (Some(_), Some(_)) => {
                return Err(CliError::setting(
                    path,
                    "identifier",
                    "give either `q` or `p`, not both",
                ))
            }
            (Some(q), None) => WeightModel::Q(square(path, "identifier.q", q, n)?),
            (None, Some(pm)) => WeightModel::P(square(path, "identifier.p", pm, n)?),
            (None, None) => WeightModel::Q(DMatrix::identity(n, n)),
        };
        let given = [
            spec.theta0.is_some(),
            spec.a_hat0.is_some() || spec.b_hat0.is_some(),
            spec.initial_scale.is_some(),
        ];
        if given.iter().filter(|g| **g).count() > 1 {
            return Err(CliError::setting(
                path,
                "identifier",
                "give at most one of `theta0`, `a_hat0`/`b_hat0` and `initial_scale`",
            ));
        }
        let theta0 = if let Some(t) = &spec.theta0 {
            if t.len() != p {
                return Err(CliError::setting(
                    path,
                    "identifier.theta0",
                    format!("{} values, expected one per parameter ({p})", t.len()),
                ));
            }
            t.clone()
        } else if spec.a_hat0.is_some() || spec.b_hat0.is_some() {
            let m = par.b0.ncols();
            let a = match &spec.a_hat0 {
                Some(r) => matrix(path, "identifier.a_hat0", r, n, n)?,
                None => par.a0.clone(),
            };
            let b = match &spec.b_hat0 {
                Some(r) => matrix(path, "identifier.b_hat0", r, n, m)?,
                None => par.b0.clone(),
            };
            par.project(&a, &b).ok_or_else(|| {
                CliError::setting(
                    path,
                    "identifier.a_hat0",
                    format!(
                        "no θ of the {} parameterisation gives this Â(0), B̂(0)",
                        par.label
                    ),
                )
            })?
        } else if let Some(s) = spec.initial_scale {
            let Some(theta) = theta_true else {
                return Err(CliError::setting(path, "identifier.initial_scale", "needs the true parameters: use it in a scenario whose plant the parameterisation can represent"));
            };
            theta.iter().map(|t| s * t).collect()
        } else {
            vec![0.0; p]
        };
        if let Some(k) = theta0.iter().position(|v| !v.is_finite()) {
            return Err(CliError::setting(
                path,
                "identifier.theta0",
                format!("entry {k} is not finite"),
            ));
        }
        let x_hat0 = match &spec.x_hat0 {
            Some(x) if x.len() == n && x.iter().all(|v| v.is_finite()) => x.clone(),
            Some(x) => {
                return Err(CliError::setting(
                    path,
                    "identifier.x_hat0",
                    format!("expected {n} finite values, got {}", x.len()),
                ))
            }
            None => vec![0.0; n],
        };
        Ok(Self {
            law: LawModel::from_spec(path, law, p)?,
            par,
            a_m,
            weight,
            theta0,
            x_hat0,
            integrator,
        })
    }
}

/// The excitation: one signal per channel, evaluated with the core's `Sinusoid`.
#[derive(Debug, Clone)]
pub struct ExcitationModel {
    channels: Vec<Vec<adaptid_core::Sinusoid<f64>>>,
}

impl ExcitationModel {
    /// From the file's `[[excitation]]` tables, for m inputs.
    pub fn from_spec(path: &Path, spec: &[SignalSpec], m: usize) -> Result<Self, CliError> {
        if spec.len() != m {
            return Err(CliError::setting(
                path,
                "excitation",
                format!("{} signals, expected one per input ({m})", spec.len()),
            ));
        }
        let mut channels = Vec::new();
        for (k, s) in spec.iter().enumerate() {
            let terms: Vec<_> = match s {
                SignalSpec::Sinusoid {
                    amplitude,
                    frequency,
                    phase,
                } => vec![(*amplitude, *frequency, *phase)],
                SignalSpec::SumOfSinusoids { terms } => terms
                    .iter()
                    .map(|t| (t.amplitude, t.frequency, t.phase))
                    .collect(),
            };
            if terms
                .iter()
                .any(|(a, w, f)| !(a.is_finite() && w.is_finite() && f.is_finite()))
            {
                return Err(CliError::setting(
                    path,
                    format!("excitation[{k}]"),
                    "has a non-finite amplitude, frequency or phase",
                ));
            }
            channels.push(
                terms
                    .into_iter()
                    .map(|(a, w, f)| adaptid_core::Sinusoid::new(a, w).with_phase(f))
                    .collect(),
            );
        }
        Ok(Self { channels })
    }

    /// u_i(t).
    pub fn value(&self, channel: usize, t: f64) -> f64 {
        use adaptid_core::Signal;
        self.channels[channel].iter().map(|s| s.value(t)).sum()
    }
}
