//! `adaptid montecarlo SCENARIO.toml --runs N --seed S`: many identifications of
//! the gyroscope with spread plant parameters, initial estimates and noise, run
//! in parallel, and the statistics of how they settle.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use std::collections::BTreeMap;

use adaptid_mems::{Nondimensional, Physical, Scales};
use adaptid_montecarlo::gyroscope::{GyroscopeRun, GyroscopeScenario, LANES};
use adaptid_montecarlo::outcome::{study_statistics, Excitation, Outcome};
use adaptid_montecarlo::physical::{ParameterSpread, PhysicalParameter, PhysicalStudy, Shape};
use adaptid_montecarlo::{
    histogram_svg, Distribution, MonteCarlo, MonteCarloError, Progress, Quantiles,
};
use clap::Args;
use serde::{Deserialize, Serialize};

use crate::config::{self, PlantSpec};
use crate::error::CliError;
use crate::identifiability::{Gram, Identifiability, MAX_CONDITION};
use crate::model::{check_count, Origin, MAX_BATCH_STEPS, MAX_RUNS, MAX_STEPS};
use crate::output;

/// Options of `montecarlo`.
#[derive(Debug, Clone, Args)]
pub struct MonteCarloArgs {
    /// The Monte Carlo scenario (TOML): nominal gyroscope, spreads, noise, horizon.
    pub scenario: PathBuf,
    /// Number of identifications (at least 1).
    #[arg(long)]
    pub runs: usize,
    /// Seed of the batch; run i draws from stream i of it, so results do not
    /// depend on the number of threads.
    #[arg(long)]
    pub seed: u64,
    /// Worker threads (1 to 1024); rayon's global pool (one per core) by default.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output folder for summary.json, runs.csv and the histograms.
    #[arg(long, default_value = "out/montecarlo")]
    pub out: PathBuf,
    /// Print the summary as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Read and check the scenario, then stop without running it.
    #[arg(long)]
    pub check: bool,
    /// Run only shard I of K (0 ≤ I < K): the runs ⌊I·N/K⌋ .. ⌊(I+1)·N/K⌋,
    /// each drawing from its global index, written as shard.json and runs.csv
    /// for `adaptid merge`.
    #[arg(long, value_name = "I/K", value_parser = parse_shard, conflicts_with = "emit_slurm")]
    pub shard: Option<Shard>,
    /// Write the batch as Slurm job scripts into DIR instead of running it: a
    /// job array of `--shards` K tasks, task I running `--shard I/K`, and a
    /// merge job into `--out` once they all succeeded (DIR/submit.sh submits both).
    #[arg(long, value_name = "DIR", requires = "shards", conflicts_with_all = ["check", "json"])]
    pub emit_slurm: Option<PathBuf>,
    /// K, the shards (array tasks) of `--emit-slurm`; each task gets `--threads`
    /// CPUs (1 by default).
    #[arg(long, value_name = "K", requires = "emit_slurm")]
    pub shards: Option<usize>,
    /// An sbatch option for both jobs of `--emit-slurm`, written as an `#SBATCH`
    /// line (repeatable): `--sbatch=--partition=short --sbatch=--time=01:00:00`.
    #[arg(
        long,
        value_name = "OPTION",
        requires = "emit_slurm",
        allow_hyphen_values = true
    )]
    pub sbatch: Vec<String>,
}

/// The shard of `--shard I/K`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I, from 0.
    pub index: usize,
    /// K, at least 1.
    pub count: usize,
}

/// Parses `I/K`, 0 ≤ I < K.
fn parse_shard(text: &str) -> Result<Shard, String> {
    let (i, k) = text
        .split_once('/')
        .ok_or_else(|| format!("`{text}` is not I/K, such as 0/4"))?;
    let number = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|e| format!("`{v}` in `{text}`: {e}"))
    };
    let (index, count) = (number(i)?, number(k)?);
    if count == 0 || index >= count {
        return Err(format!("`{text}`: I/K needs 0 ≤ I < K"));
    }
    Ok(Shard { index, count })
}

/// `sample_interval`, a key of earlier scenario files: it set how often Ω̂ was
/// sampled for the settle time, which then depended on it (and was made up
/// when the interval reached t_end). Reading it is an error at its line and
/// column that says so, rather than an unknown key; the type has no value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RemovedSampleInterval {}

impl<'de> Deserialize<'de> for RemovedSampleInterval {
    fn deserialize<D: serde::Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
        Err(serde::de::Error::custom(
            "`sample_interval` is no longer used: the settle time is read at every step of dt; remove the key",
        ))
    }
}

/// A Monte Carlo scenario file. Every key is optional and defaults to the
/// runner's [`GyroscopeScenario::default`].
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloConfig {
    /// Relative spread of the couplings ω_xy and d_xy (uniform in ±s).
    pub coupling_spread: Option<f64>,
    /// Relative spread of the true rate Ω_z.
    pub rate_spread: Option<f64>,
    /// Relative spread of each entry of Â(0) around 0.9·A_nominal.
    pub estimate_spread: Option<f64>,
    /// σ of the Gaussian measurement noise on each state.
    pub noise_std: Option<f64>,
    /// P = p_gain·I.
    pub p_gain: Option<f64>,
    /// Horizon of each run.
    pub t_end: Option<f64>,
    /// RK4 step.
    pub dt: Option<f64>,
    /// A key of earlier versions, refused where it stands: never set, so
    /// never read (the leading `_`).
    #[serde(rename = "sample_interval")]
    _sample_interval: Option<RemovedSampleInterval>,
    /// Relative band around Ω_z for the settle time.
    pub settle_band: Option<f64>,
    /// The nominal gyroscope: `type = "paper"` (the default) or `type = "gyroscope"`
    /// with the seven nondimensional parameters.
    pub plant: Option<PlantSpec>,
    /// The nominal gyroscope in SI units (instead of `[plant]`); each key
    /// left out is the paper's value (4.1).
    pub physical: Option<PhysicalConfig>,
    /// q₀ and ω₀ of the nondimensionalisation of `[physical]`.
    pub scales: Option<ScalesConfig>,
    /// The spread of each SI parameter, by name.
    #[serde(default, deserialize_with = "spread_table")]
    pub spread: Option<Vec<(PhysicalParameter, SpreadConfig)>>,
}

/// `[physical]`: m in kg, k in N/m, d in N·s/m, Ω_z in rad/s.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PhysicalConfig {
    pub mass: Option<f64>,
    pub k_xx: Option<f64>,
    pub k_yy: Option<f64>,
    pub k_xy: Option<f64>,
    pub d_xx: Option<f64>,
    pub d_yy: Option<f64>,
    pub d_xy: Option<f64>,
    pub omega_z: Option<f64>,
}

/// `[scales]`: q₀ in m and ω₀ in rad/s (the paper's 1 µm and 1000 rad/s by default).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScalesConfig {
    /// q₀, m.
    pub q0: Option<f64>,
    /// ω₀, rad/s.
    pub omega0: Option<f64>,
}

/// One entry of `[spread]`: `{ relative = 0.05 }` or `{ absolute = 0.5 }`
/// (SI units), with `distribution = "uniform"` (the default; the width is
/// the half-width) or `"normal"` (the width is the standard deviation).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpreadConfig {
    /// Width relative to the nominal value.
    pub relative: Option<f64>,
    /// Width in the parameter's SI unit.
    pub absolute: Option<f64>,
    /// The shape.
    pub distribution: Option<ShapeConfig>,
}

/// `distribution` of a spread.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
#[allow(missing_docs)]
pub enum ShapeConfig {
    Uniform,
    Normal,
}

/// `[spread]` by parameter name; an unknown name is an error naming
/// `spread.<name>` and the names allowed (located at the table by the reader).
fn spread_table<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Option<Vec<(PhysicalParameter, SpreadConfig)>>, D::Error> {
    let table = BTreeMap::<String, SpreadConfig>::deserialize(d)?;
    let mut out: Vec<(PhysicalParameter, SpreadConfig)> = Vec::with_capacity(table.len());
    for (name, spread) in table {
        let p = PhysicalParameter::from_name(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "spread.{name}: unknown parameter, expected one of {}",
                PhysicalParameter::names()
            ))
        })?;
        out.push((p, spread));
    }
    out.sort_by_key(|(p, _)| *p);
    Ok(Some(out))
}

impl MonteCarloConfig {
    /// The SI study of `[physical]`, `[scales]` and `[spread]`, if any of them is given.
    fn study(&self, path: &Path) -> Result<Option<PhysicalStudy>, CliError> {
        if self.physical.is_none() && self.scales.is_none() && self.spread.is_none() {
            return Ok(None);
        }
        if self.plant.is_some() {
            return Err(CliError::setting(
                path,
                "plant",
                "give the nominal gyroscope either as [plant] (nondimensional) or as [physical] (SI units), not both",
            ));
        }
        let c = self.physical.clone().unwrap_or_default();
        let d = Physical::paper();
        let nominal = Physical {
            mass: c.mass.unwrap_or(d.mass),
            k_xx: c.k_xx.unwrap_or(d.k_xx),
            k_yy: c.k_yy.unwrap_or(d.k_yy),
            k_xy: c.k_xy.unwrap_or(d.k_xy),
            d_xx: c.d_xx.unwrap_or(d.d_xx),
            d_yy: c.d_yy.unwrap_or(d.d_yy),
            d_xy: c.d_xy.unwrap_or(d.d_xy),
            omega_z: c.omega_z.unwrap_or(d.omega_z),
            ..d
        };
        let sc = self.scales.clone().unwrap_or_default();
        let paper = Scales::paper();
        let scales = Scales::new(
            sc.q0.unwrap_or(paper.q0()),
            sc.omega0.unwrap_or(paper.omega0()),
        )
        .map_err(|e| CliError::setting(path, "scales", e.to_string()))?;
        let mut study = PhysicalStudy::new(nominal, scales);
        for (p, spread) in self.spread.iter().flatten() {
            let key = format!("spread.{}", p.name());
            let (relative, width) = match (spread.relative, spread.absolute) {
                (Some(w), None) => (true, w),
                (None, Some(w)) => (false, w),
                _ => {
                    return Err(CliError::setting(
                        path,
                        key,
                        "give exactly one of `relative` and `absolute`",
                    ))
                }
            };
            let shape = match spread.distribution {
                None | Some(ShapeConfig::Uniform) => Shape::Uniform,
                Some(ShapeConfig::Normal) => Shape::Normal,
            };
            study.set(
                *p,
                ParameterSpread {
                    shape,
                    relative,
                    width,
                },
            );
        }
        study.validate().map_err(|e| match e {
            MonteCarloError::OutOfRange { name, value, .. } => CliError::setting(
                path,
                name,
                format!("{value} is out of range: a width must be finite and ≥ 0"),
            ),
            MonteCarloError::NominalPhysical(e) => CliError::setting(
                path,
                format!("physical.{}", physical_key(&e)),
                e.to_string(),
            ),
            other => CliError::setting(path, "physical", other.to_string()),
        })?;
        Ok(Some(study))
    }

    /// The runner's scenario, checked.
    pub fn scenario(&self, path: &Path) -> Result<GyroscopeScenario, CliError> {
        let study = self.study(path)?;
        let d = match study {
            Some(study) => GyroscopeScenario::of_physical(study)
                .map_err(|e| CliError::setting(path, "physical", e.to_string()))?,
            None => GyroscopeScenario::default(),
        };
        let nominal = match self.plant.as_ref() {
            None if study.is_some() => d.nominal,
            None | Some(PlantSpec::Paper {}) => Nondimensional::paper(),
            Some(&PlantSpec::Gyroscope {
                wx2,
                wy2,
                wxy,
                dxx,
                dyy,
                dxy,
                omega_z,
            }) => Nondimensional {
                wx2,
                wy2,
                wxy,
                dxx,
                dyy,
                dxy,
                omega_z,
            },
            Some(PlantSpec::Linear { .. }) => {
                return Err(CliError::setting(
                    path,
                    "plant.type",
                    "a Monte Carlo scenario needs a gyroscope: \"paper\" or \"gyroscope\"",
                ))
            }
        };
        let g = &nominal;
        for (key, v) in [
            ("plant.wx2", g.wx2),
            ("plant.wy2", g.wy2),
            ("plant.wxy", g.wxy),
            ("plant.dxx", g.dxx),
            ("plant.dyy", g.dyy),
            ("plant.dxy", g.dxy),
            ("plant.omega_z", g.omega_z),
        ] {
            if !v.is_finite() {
                return Err(CliError::setting(path, key, format!("{v} is not finite")));
            }
        }
        let scenario = GyroscopeScenario {
            nominal,
            coupling_spread: self.coupling_spread.unwrap_or(d.coupling_spread),
            rate_spread: self.rate_spread.unwrap_or(d.rate_spread),
            estimate_spread: self.estimate_spread.unwrap_or(d.estimate_spread),
            noise_std: self.noise_std.unwrap_or(d.noise_std),
            p_gain: self.p_gain.unwrap_or(d.p_gain),
            t_end: self.t_end.unwrap_or(d.t_end),
            dt: self.dt.unwrap_or(d.dt),
            settle_band: self.settle_band.unwrap_or(d.settle_band),
            noise_seed: None,
            physical: study,
        };
        scenario.validate().map_err(|e| match e {
            MonteCarloError::OutOfRange {
                name,
                value,
                expected,
            } => CliError::setting(path, name, format!("{value} is out of range: {expected}")),
            MonteCarloError::Identification(adaptid_core::Error::NotPositive { name, value }) => {
                CliError::setting(path, name, format!("{value} must be finite and > 0"))
            }
            other => CliError::setting(path, "scenario", other.to_string()),
        })?;
        check_count(
            Origin::Key(path, "dt"),
            "steps per run (t_end / dt)",
            scenario.t_end / scenario.dt,
            MAX_STEPS,
        )?;
        if nominal.omega_z == 0.0 {
            // The final error is relative to Ω_z.
            return Err(CliError::setting(
                path,
                "plant.omega_z",
                "must be non-zero: the errors are relative to it",
            ));
        }
        Ok(scenario)
    }
}

/// The key of `[physical]` a [`adaptid_mems::PhysicalError`] is about
/// (`stiffness` and `damping` name the 2×2 matrices).
fn physical_key(e: &adaptid_mems::PhysicalError) -> &'static str {
    use adaptid_mems::PhysicalError as E;
    match e {
        E::NonFinite { name, .. }
        | E::NotPositive { name, .. }
        | E::NegativeDamping { name, .. } => name,
        E::NotPositiveDefinite { name, .. } => name,
        _ => "",
    }
}

/// The scenario as run, echoed in `summary.json` (and `shard.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioReport {
    /// The nominal gyroscope's nondimensional parameters.
    pub nominal: NominalReport,
    /// See [`MonteCarloConfig`].
    pub coupling_spread: f64,
    /// See [`MonteCarloConfig`].
    pub rate_spread: f64,
    /// See [`MonteCarloConfig`].
    pub estimate_spread: f64,
    /// See [`MonteCarloConfig`].
    pub noise_std: f64,
    /// See [`MonteCarloConfig`].
    pub p_gain: f64,
    /// See [`MonteCarloConfig`].
    pub t_end: f64,
    /// See [`MonteCarloConfig`].
    pub dt: f64,
    /// See [`MonteCarloConfig`].
    pub settle_band: f64,
    /// The SI study, when the scenario has one (absent otherwise, so that a
    /// scenario without it writes the files it always wrote).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physical: Option<PhysicalReport>,
}

/// The SI study as run: the nominal gyroscope, the scales and the spreads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicalReport {
    /// The nominal SI parameters, by [`PhysicalParameter`] name.
    pub nominal: BTreeMap<String, f64>,
    /// q₀, m.
    pub q0: f64,
    /// ω₀, rad/s.
    pub omega0: f64,
    /// The spreads, in [`PhysicalParameter::ALL`] order.
    pub spread: Vec<SpreadReport>,
}

/// One spread of [`PhysicalReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpreadReport {
    /// The parameter.
    pub parameter: String,
    /// "uniform" or "normal".
    pub distribution: String,
    /// Relative (else absolute, SI units).
    pub relative: bool,
    /// Half-width (uniform) or standard deviation (normal).
    pub width: f64,
}

impl From<&PhysicalStudy> for PhysicalReport {
    fn from(s: &PhysicalStudy) -> Self {
        Self {
            nominal: PhysicalParameter::ALL
                .iter()
                .map(|p| (p.name().to_string(), p.get(&s.nominal)))
                .collect(),
            q0: s.scales.q0(),
            omega0: s.scales.omega0(),
            spread: PhysicalParameter::ALL
                .iter()
                .filter_map(|&p| {
                    s.spread[p as usize].map(|w| SpreadReport {
                        parameter: p.name().to_string(),
                        distribution: w.shape.name().to_string(),
                        relative: w.relative,
                        width: w.width,
                    })
                })
                .collect(),
        }
    }
}

impl PhysicalReport {
    /// The study this report was made of; `Err` names what does not read back.
    pub fn study(&self) -> Result<PhysicalStudy, String> {
        let mut nominal = Physical::paper();
        for p in PhysicalParameter::ALL {
            let v = self
                .nominal
                .get(p.name())
                .ok_or_else(|| format!("physical.nominal.{} is missing", p.name()))?;
            p.set(&mut nominal, *v);
        }
        if self.nominal.len() != PhysicalParameter::ALL.len() {
            return Err("physical.nominal has unknown parameters".into());
        }
        let scales = Scales::new(self.q0, self.omega0).map_err(|e| e.to_string())?;
        let mut study = PhysicalStudy::new(nominal, scales);
        for s in &self.spread {
            let p = PhysicalParameter::from_name(&s.parameter)
                .ok_or_else(|| format!("spread {}: unknown parameter", s.parameter))?;
            let shape = match s.distribution.as_str() {
                "uniform" => Shape::Uniform,
                "normal" => Shape::Normal,
                other => return Err(format!("spread {}: distribution {other}", s.parameter)),
            };
            study.set(
                p,
                ParameterSpread {
                    shape,
                    relative: s.relative,
                    width: s.width,
                },
            );
        }
        Ok(study)
    }
}

/// The seven nondimensional parameters of (2.8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalReport {
    /// ω_x².
    pub wx2: f64,
    /// ω_y².
    pub wy2: f64,
    /// ω_xy.
    pub wxy: f64,
    /// d_xx.
    pub dxx: f64,
    /// d_yy.
    pub dyy: f64,
    /// d_xy.
    pub dxy: f64,
    /// Ω_z.
    pub omega_z: f64,
}

impl From<&GyroscopeScenario> for ScenarioReport {
    fn from(s: &GyroscopeScenario) -> Self {
        let g = &s.nominal;
        Self {
            nominal: NominalReport {
                wx2: g.wx2,
                wy2: g.wy2,
                wxy: g.wxy,
                dxx: g.dxx,
                dyy: g.dyy,
                dxy: g.dxy,
                omega_z: g.omega_z,
            },
            coupling_spread: s.coupling_spread,
            rate_spread: s.rate_spread,
            estimate_spread: s.estimate_spread,
            noise_std: s.noise_std,
            p_gain: s.p_gain,
            t_end: s.t_end,
            dt: s.dt,
            settle_band: s.settle_band,
            physical: s.physical.as_ref().map(PhysicalReport::from),
        }
    }
}

impl ScenarioReport {
    /// The runner's scenario this report was made of (the CLI never sets
    /// `noise_seed`); `Err` says what of its SI study does not read back.
    pub fn scenario(&self) -> Result<GyroscopeScenario, String> {
        let g = &self.nominal;
        Ok(GyroscopeScenario {
            nominal: Nondimensional {
                wx2: g.wx2,
                wy2: g.wy2,
                wxy: g.wxy,
                dxx: g.dxx,
                dyy: g.dyy,
                dxy: g.dxy,
                omega_z: g.omega_z,
            },
            coupling_spread: self.coupling_spread,
            rate_spread: self.rate_spread,
            estimate_spread: self.estimate_spread,
            noise_std: self.noise_std,
            p_gain: self.p_gain,
            t_end: self.t_end,
            dt: self.dt,
            settle_band: self.settle_band,
            noise_seed: None,
            physical: self
                .physical
                .as_ref()
                .map(PhysicalReport::study)
                .transpose()?,
        })
    }

    /// Every setting by name, in a fixed order: what the shard fingerprint
    /// hashes. The SI study's come after the 16 others, as `physical.<name>`,
    /// `scales.q0`, `scales.omega0` and
    /// `spread.<name>.<relative|absolute>.<uniform|normal>`.
    pub fn settings(&self) -> Vec<(String, f64)> {
        let g = &self.nominal;
        let mut all: Vec<(String, f64)> = [
            ("nominal.wx2", g.wx2),
            ("nominal.wy2", g.wy2),
            ("nominal.wxy", g.wxy),
            ("nominal.dxx", g.dxx),
            ("nominal.dyy", g.dyy),
            ("nominal.dxy", g.dxy),
            ("nominal.omega_z", g.omega_z),
            ("coupling_spread", self.coupling_spread),
            ("rate_spread", self.rate_spread),
            ("estimate_spread", self.estimate_spread),
            ("noise_std", self.noise_std),
            ("p_gain", self.p_gain),
            ("t_end", self.t_end),
            ("dt", self.dt),
            ("settle_band", self.settle_band),
        ]
        .into_iter()
        .map(|(n, v)| (n.to_string(), v))
        .collect();
        if let Some(p) = &self.physical {
            for (name, v) in &p.nominal {
                all.push((format!("physical.{name}"), *v));
            }
            all.push(("scales.q0".into(), p.q0));
            all.push(("scales.omega0".into(), p.omega0));
            for s in &p.spread {
                let kind = if s.relative { "relative" } else { "absolute" };
                all.push((
                    format!("spread.{}.{kind}.{}", s.parameter, s.distribution),
                    s.width,
                ));
            }
        }
        all
    }
}

/// A distribution's statistics; infinite values (runs that never settled) are
/// written as `null`, and counted in `infinite`.
#[derive(Debug, Clone, Serialize)]
pub struct DistributionReport {
    /// Values.
    pub count: usize,
    /// Infinite values among them.
    pub infinite: usize,
    /// Median.
    pub median: Option<f64>,
    /// 5 % quantile.
    pub q05: Option<f64>,
    /// 95 % quantile.
    pub q95: Option<f64>,
    /// Smallest value.
    pub min: Option<f64>,
    /// Largest value.
    pub max: Option<f64>,
    /// Mean.
    pub mean: Option<f64>,
    /// The sample standard deviation (n − 1); `null` below two values or
    /// with an infinite one.
    pub std_dev: Option<f64>,
    /// The standard error of the mean, std_dev/√count.
    pub standard_error: Option<f64>,
    /// The 95 % interval of the mean (Student's t, count − 1 degrees of
    /// freedom); `null` below four values or with an infinite one.
    pub mean_ci95: Option<[f64; 2]>,
}

impl From<&Distribution> for DistributionReport {
    fn from(d: &Distribution) -> Self {
        let f = |v: f64| v.is_finite().then_some(v);
        Self {
            count: d.count,
            infinite: d.infinite,
            median: f(d.median),
            q05: f(d.q05),
            q95: f(d.q95),
            min: f(d.min),
            max: f(d.max),
            mean: f(d.mean),
            std_dev: d.std_dev,
            standard_error: d.standard_error,
            mean_ci95: d.mean_ci95.map(|(lo, hi)| [lo, hi]),
        }
    }
}

/// The identifiability of a batch: each successful run's report (as
/// `simulate` writes it, on G = Σ ΦᵀΦ·dt of its noisy samples and the change of
/// Â over the last 10 % of the run), counted over the runs.
#[derive(Debug, Clone, Serialize)]
pub struct BatchIdentifiability {
    /// cond G of the successful runs (`null` entries for singular G, counted
    /// in `infinite`).
    pub condition: Option<DistributionReport>,
    /// λ_min of G of the successful runs.
    pub lambda_min: Option<DistributionReport>,
    /// The condition number beyond which G counts as ill-conditioned.
    pub max_condition: f64,
    /// Runs with a poorly excited direction (rank-deficient or cond G > max_condition).
    pub poorly_excited_runs: usize,
    /// Runs whose Â still moved at the end.
    pub drifting_runs: usize,
    /// Each parameter not identified (on a poorly excited direction, or still
    /// drifting) in some run, with the number of such runs, most first.
    pub not_identified: Vec<(String, usize)>,
    /// The warning, when some run did not identify some parameter.
    pub warning: Option<String>,
}

/// The names of θ = vec A, row-major, as `simulate` names them (made once:
/// every row of a merge needs them).
fn parameter_names() -> &'static [String] {
    static NAMES: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    NAMES.get_or_init(|| {
        (0..4)
            .flat_map(|i| (0..4).map(move |j| format!("A[{i}][{j}]")))
            .collect()
    })
}

/// One run's report, as `simulate` makes it.
fn run_identifiability(run: &GyroscopeRun, names: &[String], duration: f64) -> Identifiability {
    let g = run.regressor_gram();
    let gram = Gram::from_matrix(
        nalgebra::DMatrix::from_fn(16, 16, |r, c| g[(r, c)]),
        duration,
    );
    let row_major =
        |m: &nalgebra::Matrix4<f64>| -> Vec<f64> { (0..16).map(|k| m[(k / 4, k % 4)]).collect() };
    gram.report_change(names, &row_major(&run.a_hat), &row_major(&run.late_change))
}

/// What the batch statistics keep of one run's report.
fn excitation(report: &Identifiability) -> Excitation {
    let names = parameter_names();
    let not_identified = report.not_identified().iter().fold(0u16, |mask, n| {
        mask | names.iter().position(|m| m == n).map_or(0, |k| 1u16 << k)
    });
    Excitation {
        condition: report.condition,
        lambda_min: report.lambda_min,
        poorly_excited: !report.poorly_excited.is_empty(),
        drifting: !report.drifting.is_empty(),
        not_identified,
    }
}

fn batch_identifiability(reports: &[Excitation], runs: usize) -> BatchIdentifiability {
    let condition: Vec<f64> = reports
        .iter()
        .map(|r| r.condition.unwrap_or(f64::INFINITY))
        .collect();
    let lambda_min: Vec<f64> = reports.iter().map(|r| r.lambda_min).collect();
    let names = parameter_names();
    let mut counts: Vec<(String, usize)> = (0..16)
        .map(|k| {
            let runs = reports
                .iter()
                .filter(|r| r.not_identified & (1 << k) != 0)
                .count();
            (names[k].clone(), runs)
        })
        .filter(|(_, k)| *k > 0)
        .collect();
    counts.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    let poorly_excited_runs = reports.iter().filter(|r| r.poorly_excited).count();
    let drifting_runs = reports.iter().filter(|r| r.drifting).count();
    let warning = (poorly_excited_runs + drifting_runs > 0).then(|| {
        let listed: Vec<String> = counts
            .iter()
            .take(8)
            .map(|(n, k)| format!("{n} ({k} runs)"))
            .collect();
        let mut why = Vec::new();
        if poorly_excited_runs > 0 {
            why.push(format!(
                "{poorly_excited_runs} of {runs} runs had a poorly excited direction of the regressor Gram matrix (condition > {MAX_CONDITION:e} or rank-deficient)"
            ));
        }
        if drifting_runs > 0 {
            why.push(format!(
                "{drifting_runs} of {runs} runs were still drifting over the last 10 % of the run"
            ));
        }
        format!(
            "{}; not identified in those runs: {}{}",
            why.join(" and "),
            listed.join(", "),
            if counts.len() > 8 { ", …" } else { "" }
        )
    });
    BatchIdentifiability {
        condition: Distribution::of(&condition).ok().map(|d| (&d).into()),
        lambda_min: Distribution::of(&lambda_min).ok().map(|d| (&d).into()),
        max_condition: MAX_CONDITION,
        poorly_excited_runs,
        drifting_runs,
        not_identified: counts,
        warning,
    }
}

/// The keys of `summary.json` for `montecarlo`.
#[derive(Debug, Clone, Serialize)]
pub struct MonteCarloSummary {
    /// "montecarlo".
    pub command: &'static str,
    /// The scenario file.
    pub scenario_file: String,
    /// Identifications run.
    pub runs: usize,
    /// The batch seed.
    pub seed: u64,
    /// Worker threads, if set (else rayon's global pool).
    pub threads: Option<usize>,
    /// Runs the identifier rejected (their error is in runs.csv).
    pub failed: usize,
    /// Runs whose Ω̂ never stayed in the band by t_end.
    pub unsettled: usize,
    /// Settle time of Ω̂ into the band (unsettled runs count as infinite);
    /// `null` if every run failed.
    pub settle_time: Option<DistributionReport>,
    /// |Ω̂ − Ω_z|/|Ω_z| at t_end.
    pub omega_error: Option<DistributionReport>,
    /// max|Â − A|/max|A| at t_end.
    pub a_error: Option<DistributionReport>,
    /// Whether the runs identified A: the regressor Gram matrix and the late
    /// drift of each successful run, summarised over the batch.
    pub identifiability: BatchIdentifiability,
    /// With an SI study: quantiles over the successful runs of the settle
    /// time, the Ω̂ error, each entry of Â(T) and each drawn parameter.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quantiles: Option<QuantilesReport>,
    /// With an SI study: for the settle time and the Ω̂ error, how much each
    /// spread moves it, largest |ρ| first.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensitivity: Option<Vec<SensitivityReport>>,
    /// The scenario as run.
    pub scenario: ScenarioReport,
    /// What the statistics may not stand for, as printed after `WARNING:`:
    /// the identifiability warning, runs that had not settled, runs that failed.
    pub warnings: Vec<String>,
    /// The files written in the output folder.
    pub files: Vec<String>,
}

/// The warnings of a batch of `runs` runs, `failed` of them failed and
/// `unsettled` of the others not settled into `band` by `t_end`.
fn batch_warnings(
    identifiability: &BatchIdentifiability,
    (runs, failed, unsettled): (usize, usize, usize),
    band: f64,
    t_end: f64,
) -> Vec<String> {
    let mut warnings: Vec<String> = identifiability.warning.iter().cloned().collect();
    if unsettled > 0 {
        warnings.push(format!(
            "{unsettled} of {} runs have not settled: their Ω̂ was outside the band settle_band = {band} (relative) around Ω_z at t = {t_end}, so it has not converged (their settle time counts as infinite); a longer t_end or another p_gain",
            runs - failed,
        ));
    }
    if failed > 0 {
        warnings.push(format!(
            "{failed} of {runs} runs failed; the statistics above are of the others only"
        ));
    }
    warnings
}

/// Quantiles at `levels`; `null` for +∞ (runs that never settled) and for
/// a statistic with no run.
#[derive(Debug, Clone, Serialize)]
pub struct QuantilesReport {
    /// The levels p of Q(p).
    pub levels: [f64; 5],
    /// Settle time.
    pub settle_time: Option<Vec<Option<f64>>>,
    /// |Ω̂ − Ω|/|Ω| at T.
    pub omega_error: Option<Vec<Option<f64>>>,
    /// Each entry `A[i][j]` of Â(T).
    pub a_hat: BTreeMap<String, Vec<Option<f64>>>,
    /// Each spread parameter's drawn values, SI units.
    pub drawn: BTreeMap<String, Vec<Option<f64>>>,
}

/// One row of the sensitivity table.
#[derive(Debug, Clone, Serialize)]
pub struct SensitivityReport {
    /// "settle_time" or "omega_error".
    pub outcome: &'static str,
    /// The spread parameter.
    pub parameter: &'static str,
    /// Spearman's rank correlation over the successful runs.
    pub spearman: Option<f64>,
    /// Standardised coefficient of the joint linear fit on every spread.
    pub standardised: Option<f64>,
    /// R² of that fit.
    pub r2: Option<f64>,
    /// Runs in the fit (the settled ones, for the settle time).
    pub fit_runs: usize,
}

fn quantile_values(q: &Quantiles) -> Vec<Option<f64>> {
    q.values
        .iter()
        .map(|v| v.is_finite().then_some(*v))
        .collect()
}

/// One run's result as the files hold it: the run (its Gram matrix symmetric
/// by construction) or the message of its error.
pub type RunResult = Result<GyroscopeRun, String>;

/// A run as runs.csv keeps it: X made exactly symmetric from its upper
/// triangle (the only half runs.csv writes), the error as its message.
fn as_written(run: Result<GyroscopeRun, MonteCarloError>) -> RunResult {
    match run {
        Ok(mut r) => {
            for i in 0..4 {
                for j in 0..i {
                    r.state_gram[(i, j)] = r.state_gram[(j, i)];
                }
            }
            Ok(r)
        }
        Err(e) => Err(e.to_string()),
    }
}

/// Runs `montecarlo`.
pub fn montecarlo(args: &MonteCarloArgs) -> Result<ExitCode, CliError> {
    let path = args.scenario.as_path();
    let cfg: MonteCarloConfig = config::load(path)?;
    let scenario = cfg.scenario(path)?;
    let batch = MonteCarlo::new(args.runs, args.seed).progress(Progress::Hidden);
    let range = match args.shard {
        Some(s) if args.runs > 0 => batch.shard(s.index, s.count),
        _ => 0..args.runs,
    };
    if let (Some(dir), Some(shards)) = (&args.emit_slurm, args.shards) {
        // Each task is checked as its shard will be: the largest has ⌈N/K⌉ runs.
        check_batch(args, args.runs.div_ceil(shards.max(1)), &scenario)?;
        check_threads(args.threads)?;
        return super::slurm::emit(args, dir, shards);
    }
    let steps = check_batch(args, range.len(), &scenario)?;
    check_threads(args.threads)?;
    if args.check {
        let shard = args.shard.map_or(String::new(), |s| {
            format!(" of which shard {}/{} runs {range:?}", s.index, s.count)
        });
        println!(
            "{}: ok ({} runs of {steps} steps{shard})",
            path.display(),
            args.runs,
        );
        return Ok(ExitCode::SUCCESS);
    }
    let pool = thread_pool(args.threads)?;
    output::create_dir(&args.out)?;

    let runs: Vec<RunResult> = run_batch(&batch, range.clone(), &scenario, pool.as_ref())
        .into_iter()
        .map(as_written)
        .collect();
    let scenario_file = path.display().to_string();
    if let Some(shard) = args.shard {
        return super::shard::write_shard(
            &args.out,
            &scenario,
            &scenario_file,
            (args.runs, args.seed),
            shard,
            range,
            &runs,
        );
    }
    let batch = Batch {
        scenario: &scenario,
        scenario_file,
        seed: args.seed,
        threads: args.threads,
    };
    let reports = reports(&runs, scenario.t_end);
    write_runs(&args.out.join("runs.csv"), 0, &runs, &reports, &scenario)?;
    let outcomes = outcomes(&runs, &reports);
    write_summary(&args.out, &batch, &outcomes, args.json)
}

/// The outcomes of the runs, with their reports (`None` for a failed run).
pub fn outcomes(runs: &[RunResult], reports: &[Option<Identifiability>]) -> Vec<Option<Outcome>> {
    runs.iter()
        .zip(reports)
        .map(|(run, report)| match (run, report) {
            (Ok(r), Some(id)) => Some(Outcome::of_run(r, excitation(id))),
            _ => None,
        })
        .collect()
}

/// What the files of a whole batch say of it besides its runs.
pub struct Batch<'a> {
    /// The scenario as run.
    pub scenario: &'a GyroscopeScenario,
    /// The scenario file, as given.
    pub scenario_file: String,
    /// The batch seed.
    pub seed: u64,
    /// `--threads`, if given.
    pub threads: Option<usize>,
}

/// The per-run identifiability reports of `runs` (`None` for a failed run),
/// in run order; each depends on its run alone, so they are made in parallel.
pub fn reports(runs: &[RunResult], t_end: f64) -> Vec<Option<Identifiability>> {
    use rayon::prelude::*;
    let names = parameter_names();
    runs.par_iter()
        .map(|r| {
            r.as_ref()
                .ok()
                .map(|run| run_identifiability(run, names, t_end))
        })
        .collect()
}

/// Writes the histograms and summary.json of a whole batch from its runs'
/// outcomes in index order (`None` for a failed run), prints the report and
/// returns the exit code: the one path of `montecarlo` and of `merge` (runs.csv
/// is written before), so that a merge of shards writes the files of the
/// single-machine run byte for byte.
pub fn write_summary(
    out: &Path,
    batch: &Batch<'_>,
    outcomes: &[Option<Outcome>],
    json: bool,
) -> Result<ExitCode, CliError> {
    let scenario = batch.scenario;
    let mut files = vec!["summary.json".to_string(), "runs.csv".to_string()];
    let ok: Vec<Outcome> = outcomes.iter().flatten().copied().collect();
    let settle: Vec<f64> = ok
        .iter()
        .map(|r| r.settle_time.unwrap_or(f64::INFINITY))
        .collect();
    let omega: Vec<f64> = ok.iter().map(|r| r.omega_error.abs()).collect();
    let a: Vec<f64> = ok.iter().map(|r| r.a_error).collect();
    let stats = (|| {
        Ok::<_, MonteCarloError>((
            Distribution::of(&settle)?,
            Distribution::of(&omega)?,
            Distribution::of(&a)?,
        ))
    })()
    .ok();
    // A figure that cannot be written is reported after summary.json is: the
    // batch's statistics are not lost to a plotting fault.
    let figures = write_histograms(out, &ok, scenario.settle_band, &mut files);
    let study = scenario
        .physical
        .as_ref()
        .filter(|_| !ok.is_empty())
        .map(|study| study_statistics(&ok, study));
    let quantiles = study.as_ref().map(|s| QuantilesReport {
        levels: adaptid_montecarlo::LEVELS,
        settle_time: s.settle_time.as_ref().map(quantile_values),
        omega_error: s.omega_error.as_ref().map(quantile_values),
        a_hat: s
            .a_hat
            .iter()
            .zip(parameter_names())
            .map(|(q, n)| (n.clone(), quantile_values(q)))
            .collect(),
        drawn: s
            .drawn
            .iter()
            .map(|(p, q)| (p.name().to_string(), quantile_values(q)))
            .collect(),
    });
    let sensitivity = study.as_ref().map(|s| {
        s.sensitivity
            .iter()
            .map(|r| SensitivityReport {
                outcome: r.outcome,
                parameter: r.parameter.name(),
                spearman: r.spearman,
                standardised: r.standardised,
                r2: r.r2,
                fit_runs: r.fit_runs,
            })
            .collect()
    });
    let failed = outcomes.len() - ok.len();
    let unsettled = ok.iter().filter(|r| r.settle_time.is_none()).count();
    let identifiability = batch_identifiability(
        &ok.iter().map(|o| o.excitation).collect::<Vec<_>>(),
        outcomes.len(),
    );
    let warnings = batch_warnings(
        &identifiability,
        (outcomes.len(), failed, unsettled),
        scenario.settle_band,
        scenario.t_end,
    );
    let summary = MonteCarloSummary {
        command: "montecarlo",
        scenario_file: batch.scenario_file.clone(),
        runs: outcomes.len(),
        seed: batch.seed,
        threads: batch.threads,
        failed,
        unsettled,
        settle_time: stats.as_ref().map(|s| (&s.0).into()),
        omega_error: stats.as_ref().map(|s| (&s.1).into()),
        a_error: stats.as_ref().map(|s| (&s.2).into()),
        identifiability,
        quantiles,
        sensitivity,
        scenario: scenario.into(),
        warnings,
        files,
    };
    output::write_json(&out.join("summary.json"), &summary)?;
    figures?;
    if json {
        let text = serde_json::to_string_pretty(&summary)
            .map_err(|e| CliError::write(&out.join("summary.json"), e))?;
        println!("{text}");
    } else {
        report(&summary, out);
    }
    // A failed run (diverged, a step beyond the stability limit, the
    // divergence bound on θ̂) makes the batch's statistics those of the runs
    // that survived: not a result to trust silently.
    if summary.failed > 0 {
        eprintln!(
            "error: {} of {} runs failed (their errors are in {}); the statistics are of the other {}",
            summary.failed,
            summary.runs,
            out.join("runs.csv").display(),
            ok.len()
        );
    }
    Ok(if summary.failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// Refuses an empty batch, and one too big to finish (or to hold), by
/// `--check` too; returns the steps of each run.
/// A shard's steps are limited by its own `runs_here` runs; the run count of
/// the whole batch by [`MAX_RUNS`] (a merge holds them all).
fn check_batch(
    args: &MonteCarloArgs,
    runs_here: usize,
    scenario: &GyroscopeScenario,
) -> Result<f64, CliError> {
    if args.runs == 0 {
        return Err(CliError::Argument {
            name: "--runs",
            message: "must be at least 1".into(),
        });
    }
    // A batch too big to finish (or to hold) is refused, by `--check` too.
    let steps = (scenario.t_end / scenario.dt).ceil();
    check_count(Origin::Option("--runs"), "runs", args.runs as f64, MAX_RUNS)?;
    check_count(
        Origin::Option("--runs"),
        &format!("steps in all ({runs_here} runs of {steps} steps)"),
        runs_here as f64 * steps,
        MAX_BATCH_STEPS,
    )?;
    Ok(steps)
}

/// The most worker threads `--threads` starts: far more than any machine's
/// cores, and few enough to start at once (each holds a stack).
pub const MAX_THREADS: usize = 1024;

/// `--threads` is 1 to [`MAX_THREADS`].
fn check_threads(threads: Option<usize>) -> Result<(), CliError> {
    let message = match threads {
        Some(0) => "must be at least 1".to_string(),
        Some(k) if k > MAX_THREADS => format!(
            "{k} is more than {MAX_THREADS}; {} processors are available here, and the results do not depend on the threads",
            std::thread::available_parallelism().map_or(1, |n| n.get())
        ),
        _ => return Ok(()),
    };
    Err(CliError::Argument {
        name: "--threads",
        message,
    })
}

/// The pool of `--threads`, or `None` for rayon's global pool.
fn thread_pool(threads: Option<usize>) -> Result<Option<rayon::ThreadPool>, CliError> {
    check_threads(threads)?;
    Ok(match threads {
        Some(k) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(k)
                .build()
                .map_err(|e| CliError::Argument {
                    name: "--threads",
                    message: format!("cannot start {k} threads: {e}"),
                })?,
        ),
        None => None,
    })
}

/// Runs `range` of the batch on `pool` (or the global pool), in run order.
fn run_batch(
    batch: &MonteCarlo,
    range: std::ops::Range<usize>,
    scenario: &GyroscopeScenario,
    pool: Option<&rayon::ThreadPool>,
) -> Vec<Result<GyroscopeRun, MonteCarloError>> {
    // The bar is the one of every command (the runner's own is off), drawn
    // on a terminal for a batch of the runner's `LONG_BATCH` runs or more.
    let bar = output::progress_bar(
        range.len() as u64,
        MonteCarlo::LONG_BATCH as u64,
        "montecarlo",
    );
    // Four runs at a time on the batched loop (`adaptid_core::batch`), each
    // bit for bit its scalar run; a run that leaves it reruns on its own.
    let work = || {
        batch.run_range_chunked(range.clone(), LANES, |first, rngs| {
            let runs = scenario.run_chunk(first, rngs);
            bar.inc(runs.len() as u64);
            runs
        })
    };
    let runs = match pool {
        Some(pool) => pool.install(work),
        None => work(),
    };
    bar.finish_and_clear();
    runs
}

/// The histograms of the settle time (band `settle_band`) and the final
/// errors of the runs `ok`, each added to `files` when it has a finite value to show.
fn write_histograms(
    out: &Path,
    ok: &[Outcome],
    settle_band: f64,
    files: &mut Vec<String>,
) -> Result<(), CliError> {
    let settle: Vec<f64> = ok
        .iter()
        .map(|r| r.settle_time.unwrap_or(f64::INFINITY))
        .collect();
    let omega: Vec<f64> = ok.iter().map(|r| r.omega_error * 100.0).collect();
    let a: Vec<f64> = ok.iter().map(|r| r.a_error).collect();
    let band = settle_band * 100.0;
    for (name, values, caption, x) in [
        (
            "settle_time.svg",
            &settle,
            format!("Settle time of Ω̂, {band} % band"),
            "t",
        ),
        (
            "omega_error.svg",
            &omega,
            "Final error of Ω̂".to_string(),
            "(Ω̂ − Ω)/Ω at T, %",
        ),
        (
            "a_error.svg",
            &a,
            "Final error of Â".to_string(),
            "max|Â − A|/max|A| at T",
        ),
    ] {
        // A histogram needs one finite value: with none (every run failed, or
        // none settled) the figure is left out and the summary says so in `files`.
        match histogram_svg(values, 30, &caption, x) {
            Ok(svg) => {
                let file = out.join(name);
                std::fs::write(&file, svg).map_err(|e| CliError::write(&file, e))?;
                files.push(name.to_string());
            }
            Err(MonteCarloError::EmptySample { .. }) => {}
            Err(e) => return Err(CliError::write(&out.join(name), e)),
        }
    }
    Ok(())
}

/// The columns of runs.csv: the first twelve, then X's upper triangle
/// `state_gram[i][j]` (i ≤ j), `a_hat[i][j]` and `late_change[i][j]`: with
/// them a row holds every value the summary and the histograms are made of.
/// Made once: every row written or read needs them. A scenario with an SI
/// study adds one column `physical.<name>` per spread parameter
/// ([`columns_of`]).
pub fn columns() -> &'static [String] {
    static COLUMNS: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    COLUMNS.get_or_init(make_columns)
}

/// The spread parameters of a scenario, whose drawn values runs.csv adds.
fn spread_of(scenario: &GyroscopeScenario) -> Vec<PhysicalParameter> {
    scenario
        .physical
        .as_ref()
        .map_or(Vec::new(), PhysicalStudy::spread_parameters)
}

/// The columns of the runs.csv of `scenario`: [`columns`], then the drawn
/// value of each spread parameter.
pub fn columns_of(scenario: &GyroscopeScenario) -> Vec<String> {
    let mut names = columns().to_vec();
    names.extend(
        spread_of(scenario)
            .iter()
            .map(|p| format!("physical.{}", p.name())),
    );
    names
}

fn make_columns() -> Vec<String> {
    let mut names: Vec<String> = [
        "index",
        "wxy",
        "dxy",
        "omega_z",
        "settle_time",
        "omega_hat",
        "omega_error",
        "a_error",
        "gram_lambda_min",
        "gram_condition",
        "not_identified",
        "error",
    ]
    .map(String::from)
    .to_vec();
    names.extend(upper().map(|(i, j)| format!("state_gram[{i}][{j}]")));
    for m in ["a_hat", "late_change"] {
        names.extend((0..16).map(|k| format!("{m}[{}][{}]", k / 4, k % 4)));
    }
    names
}

/// The 10 entries (i, j), i ≤ j, of a symmetric 4×4 matrix, row by row.
fn upper() -> impl Iterator<Item = (usize, usize)> {
    (0..4).flat_map(|i| (i..4).map(move |j| (i, j)))
}

/// The fields of run `index`'s row; empty ones for what a failed run lacks.
fn record(
    index: usize,
    run: &RunResult,
    report: Option<&Identifiability>,
    spread: &[PhysicalParameter],
) -> Vec<String> {
    // `{}` prints the shortest decimal that parses back to the same f64.
    let base = columns().len();
    let mut fields = vec![String::new(); base + spread.len()];
    fields[0] = index.to_string();
    match (run, report) {
        (Ok(r), Some(id)) => {
            let head = [
                r.plant.wxy.to_string(),
                r.plant.dxy.to_string(),
                r.plant.omega_z.to_string(),
                r.settle_time.map_or(String::new(), |t| t.to_string()),
                r.omega_hat.to_string(),
                r.omega_error.to_string(),
                r.a_error.to_string(),
                id.lambda_min.to_string(),
                id.condition.map_or("inf".to_string(), |c| c.to_string()),
                id.not_identified().join(" "),
            ];
            let tail = upper()
                .map(|(i, j)| r.state_gram[(i, j)])
                .chain((0..16).map(|k| r.a_hat[(k / 4, k % 4)]))
                .chain((0..16).map(|k| r.late_change[(k / 4, k % 4)]))
                .map(|v| v.to_string());
            for (field, value) in fields[1..11].iter_mut().zip(head) {
                *field = value;
            }
            for (field, value) in fields[12..base].iter_mut().zip(tail) {
                *field = value;
            }
            if let Some(g) = &r.physical {
                for (field, p) in fields[base..].iter_mut().zip(spread) {
                    *field = p.get(g).to_string();
                }
            }
        }
        (run, _) => {
            fields[11] = run
                .as_ref()
                .err()
                .map_or("no identifiability report".to_string(), |e| e.clone());
        }
    }
    fields
}

/// The run of a row of runs.csv (fields as [`columns_of`]), its plant's other
/// parameters the scenario's `nominal` ones (without an SI study the runs
/// spread only ω_xy, d_xy and Ω_z), or those of its drawn SI gyroscope:
/// exactly the run [`record`] wrote. `Err` names the bad field.
pub fn parse_record(
    fields: &csv::StringRecord,
    scenario: &GyroscopeScenario,
) -> Result<(usize, RunResult), (usize, String)> {
    let names = columns_of(scenario);
    let base = columns().len();
    if fields.len() != names.len() {
        return Err((
            1,
            format!("{} fields, {} expected", fields.len(), names.len()),
        ));
    }
    let number = |k: usize| -> Result<f64, (usize, String)> {
        fields[k]
            .parse::<f64>()
            .map_err(|e| (k + 1, format!("`{}`: `{}`: {e}", names[k], &fields[k])))
    };
    let index = fields[0]
        .parse::<usize>()
        .map_err(|e| (1, format!("`index`: `{}`: {e}", &fields[0])))?;
    if !fields[11].is_empty() {
        return Ok((index, Err(fields[11].to_string())));
    }
    let (mut plant, physical) = match &scenario.physical {
        Some(study) => {
            let mut g = study.nominal;
            for (k, p) in spread_of(scenario).into_iter().enumerate() {
                p.set(&mut g, number(base + k)?);
            }
            let plant = study
                .model(index, &g)
                .map_err(|e| (base + 1, e.to_string()))?;
            (plant, Some(g))
        }
        None => (scenario.nominal, None),
    };
    plant.wxy = number(1)?;
    plant.dxy = number(2)?;
    plant.omega_z = number(3)?;
    let settle_time = if fields[4].is_empty() {
        None
    } else {
        Some(number(4)?)
    };
    let mut state_gram = nalgebra::Matrix4::zeros();
    for (k, (i, j)) in upper().enumerate() {
        let v = number(12 + k)?;
        state_gram[(i, j)] = v;
        state_gram[(j, i)] = v;
    }
    let matrix = |at: usize| -> Result<nalgebra::Matrix4<f64>, (usize, String)> {
        let mut m = nalgebra::Matrix4::zeros();
        for k in 0..16 {
            m[(k / 4, k % 4)] = number(at + k)?;
        }
        Ok(m)
    };
    Ok((
        index,
        Ok(GyroscopeRun {
            plant,
            settle_time,
            omega_hat: number(5)?,
            omega_error: number(6)?,
            a_error: number(7)?,
            a_hat: matrix(22)?,
            late_change: matrix(38)?,
            state_gram,
            physical,
        }),
    ))
}

/// [`parse_record`], then a check that the row is the one `montecarlo` writes
/// of the run it gives, field for field (with the identifiability columns it
/// recomputes over a horizon `t_end`): a shard edited or written otherwise is
/// refused rather than merged into files that differ from the single run's.
/// Returns the run with its identifiability report (`None` for a failed run).
pub fn reread_record(
    fields: &csv::StringRecord,
    scenario: &GyroscopeScenario,
) -> Result<(usize, RunResult, Option<Identifiability>), (usize, String)> {
    let (index, run) = parse_record(fields, scenario)?;
    let report = run
        .as_ref()
        .ok()
        .map(|r| run_identifiability(r, parameter_names(), scenario.t_end));
    let again = record(index, &run, report.as_ref(), &spread_of(scenario));
    let names = columns_of(scenario);
    for (k, (read, written)) in fields.iter().zip(&again).enumerate() {
        if read != written {
            return Err((
                k + 1,
                format!(
                    "`{}` is `{read}` where `montecarlo` writes `{written}` for this run",
                    names[k]
                ),
            ));
        }
    }
    Ok((index, run, report))
}

/// runs.csv: one row per run, in run order from index `start`.
pub fn write_runs(
    path: &Path,
    start: usize,
    runs: &[RunResult],
    reports: &[Option<Identifiability>],
    scenario: &GyroscopeScenario,
) -> Result<(), CliError> {
    let file = std::fs::File::create(path).map_err(|e| CliError::write(path, e))?;
    write_rows(
        std::io::BufWriter::new(file),
        start,
        runs,
        reports,
        scenario,
    )
    .map(|_| ())
    .map_err(|e| CliError::write(path, e))
}

/// The bytes of runs.csv into `to` (header first), returned when flushed.
pub fn write_rows<W: std::io::Write>(
    to: W,
    start: usize,
    runs: &[RunResult],
    reports: &[Option<Identifiability>],
    scenario: &GyroscopeScenario,
) -> Result<W, csv::Error> {
    let spread = spread_of(scenario);
    let mut w = csv::Writer::from_writer(to);
    w.write_record(columns_of(scenario))?;
    for (k, (run, report)) in runs.iter().zip(reports).enumerate() {
        w.write_record(record(start + k, run, report.as_ref(), &spread))?;
    }
    w.into_inner()
        .map_err(|e| csv::Error::from(std::io::Error::other(e.to_string())))
}

/// The header line of the runs.csv of `scenario`, as [`write_rows`] writes it.
pub fn header_of(scenario: &GyroscopeScenario) -> Vec<u8> {
    write_rows(Vec::new(), 0, &[], &[], scenario).unwrap_or_default()
}

fn report(s: &MonteCarloSummary, out: &Path) {
    println!(
        "montecarlo: {} runs (seed {}), {} failed, {} not settled by t = {}",
        s.runs, s.seed, s.failed, s.unsettled, s.scenario.t_end
    );
    let show = |v: Option<f64>| v.map_or("inf".to_string(), |v| format!("{v:.4e}"));
    for (name, d) in [
        ("settle time", &s.settle_time),
        ("|Ω̂ − Ω|/|Ω| at T", &s.omega_error),
        ("max|Â − A|/max|A| at T", &s.a_error),
    ] {
        if let Some(d) = d {
            println!(
                "  {name:24} median {}   5 % {}   95 % {}",
                show(d.median),
                show(d.q05),
                show(d.q95)
            );
        }
    }
    if let Some(q) = &s.quantiles {
        let row = |v: &Vec<Option<f64>>| v.iter().map(|&x| show(x)).collect::<Vec<_>>().join("  ");
        println!("  quantiles (5, 25, 50, 75, 95 %) of the drawn parameters, SI units:");
        for (name, v) in &q.drawn {
            println!("    {name:10} {}", row(v));
        }
    }
    if let Some(table) = &s.sensitivity {
        println!("  sensitivity (Spearman ρ; standardised coefficient β of the joint linear fit):");
        for r in table {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:+.3}"));
            println!(
                "    {:12} {:8} ρ {:>7}   β {:>7}   (R² {}, {} runs)",
                r.outcome,
                r.parameter,
                f(r.spearman),
                f(r.standardised),
                r.r2.map_or("-".to_string(), |v| format!("{v:.3}")),
                r.fit_runs
            );
        }
    }
    let id = &s.identifiability;
    if let Some(c) = &id.condition {
        println!(
            "  identifiability: Gram condition median {}   95 % {}   max {}",
            show(c.median),
            show(c.q95),
            show(c.max)
        );
    }
    for w in &s.warnings {
        println!("  WARNING: {w}");
    }
    println!("  wrote {} in {}", s.files.join(", "), out.display());
}

#[cfg(test)]
mod tests {
    use super::*;
    use adaptid_montecarlo::run_rng;
    use nalgebra::Matrix4;

    #[test]
    fn sample_interval_is_refused_at_its_line() {
        let err = config::parse::<MonteCarloConfig>(
            Path::new("mc.toml"),
            "t_end = 5.0\nsample_interval = 0.01\n",
        )
        .unwrap_err()
        .to_string();
        assert!(err.starts_with("mc.toml:2:"), "{err}");
        assert!(err.contains("`sample_interval` is no longer used"), "{err}");
        // Absent, it is `None` as every other key.
        let cfg: MonteCarloConfig = config::parse(Path::new("mc.toml"), "t_end = 5.0\n").unwrap();
        assert!(cfg._sample_interval.is_none());
    }

    #[test]
    fn the_warnings_name_the_unsettled_and_the_failed_runs() {
        let id = batch_identifiability(&[], 0);
        assert!(batch_warnings(&id, (4, 0, 0), 0.02, 40.0).is_empty());
        let w = batch_warnings(&id, (5, 1, 3), 0.02, 40.0);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].starts_with("3 of 4 runs have not settled"), "{}", w[0]);
        assert!(
            w[0].contains("settle_band = 0.02") && w[0].contains("t = 40"),
            "{}",
            w[0]
        );
        assert!(w[1].starts_with("1 of 5 runs failed"), "{}", w[1]);
    }

    fn a_run() -> GyroscopeRun {
        let scenario = GyroscopeScenario {
            t_end: 2.0,
            ..GyroscopeScenario::default()
        };
        scenario.run(0, &mut run_rng(3, 0)).unwrap()
    }

    #[test]
    fn a_state_never_excited_leaves_its_column_of_a_unidentified() {
        // X = diag(1, 1, 1, 0): x₃ never moved, so A[i][3] is not seen in any row.
        let mut run = a_run();
        run.state_gram = Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, 1.0, 1.0, 0.0));
        run.late_change = Matrix4::zeros();
        let names = parameter_names();
        let report = run_identifiability(&run, names, 2.0);
        assert_eq!(report.rank, 12);
        assert_eq!(report.poorly_excited.len(), 4);
        let batch = batch_identifiability(&[excitation(&report)], 1);
        assert_eq!(batch.poorly_excited_runs, 1);
        let weak: Vec<&str> = batch
            .not_identified
            .iter()
            .map(|(n, _)| n.as_str())
            .collect();
        assert_eq!(weak, ["A[0][3]", "A[1][3]", "A[2][3]", "A[3][3]"]);
        assert!(batch
            .warning
            .unwrap()
            .contains("1 of 1 runs had a poorly excited direction"));
    }

    #[test]
    fn a_well_excited_settled_run_has_no_warning() {
        let mut run = a_run();
        run.state_gram = Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, 2.0, 3.0, 4.0));
        run.late_change = Matrix4::zeros();
        let report = run_identifiability(&run, parameter_names(), 2.0);
        assert_eq!(report.condition, Some(4.0));
        let batch = batch_identifiability(&[excitation(&report)], 1);
        assert!(batch.warning.is_none() && batch.not_identified.is_empty());
    }
}
