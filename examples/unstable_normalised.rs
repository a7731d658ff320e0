//! An unstable plant under a bounded feedback input: where the normalised
//! Lyapunov law is needed, and what makes the unnormalised one fail.
//!
//! The plant is ẋ = (a + δ(t)) x + u with a = 0.5 unknown (B = 1 known), and
//! the input is a saturated feedback plus a probing sine,
//! u = −sat(0.3x, ±1) + sin 2t, bounded by 2: too weak to hold the plant, so
//! x grows like e^{0.5t} from x(0) = 1 and the regressor Φ = x is unbounded.
//! The identifier is fed the samples (x_k, u_k) every dt = 10⁻⁴ (as from a data
//! logger), until |x| passes 10⁴.
//!
//! δ(t) is a zero-mean fluctuation of the plant's own coefficient (seeded
//! Gaussian, standard deviation 1, a new value each sample): a disturbance
//! δx that grows with the state, as unmodelled dynamics or a parameter that
//! jitters do. Two cases:
//!
//! - δ = 0, the ideal plant: both laws keep θ̂ bounded. For the unnormalised law
//!   V = εᵀPε + θ̃ᵀΓ⁻¹θ̃ has V̇ = −εᵀQε ≤ 0 whatever x does (theory §2), so
//!   |θ̃| ≤ √(γV(0)); an unbounded regressor alone does not make it diverge.
//! - δ ≠ 0: the disturbance pumps V. Unnormalised, V̇ = −εᵀQε + 2εᵀPδx has no
//!   bound independent of x, and θ̂ swings further as |x| grows; normalised,
//!   the extra −2n_s²εᵀPε with n_s² = αx² gives V̇ ≤ pδ²/(2α), a bound that
//!   does not grow with x, and θ̂ stays near a.
//!
//! Prints max |θ̂ − a| per decade of |x| for both laws and both cases, checks
//! the contrast, and writes the figure `unstable_normalised.svg` into the
//! folder given with `--out` (default `target/examples`).
//!
//! ```sh
//! cargo run --release --example unstable_normalised -- --out out
//! cargo run --release --example unstable_normalised -- --quick
//! ```

use std::path::{Path, PathBuf};

use adaptid::mems::noise::GaussianNoise;
use adaptid::nalgebra::{Matrix1, Vector1};
use adaptid::{
    AdaptationGain, AdaptiveLaw, FullMatrix, Integrator, Lyapunov, NormalisedLyapunov, Rk4,
    SeriesParallel,
};
use adaptid_plot::{Figure, Panel, Series};

/// The true coefficient a.
pub const A: f64 = 0.5;
/// The sample interval.
pub const DT: f64 = 1e-4;
/// The run stops when |x| passes this.
pub const X_MAX: f64 = 1e4;
/// The normalisation weight α of n_s² = α(x² + u²).
///
/// The damping n_s²ε it adds is integrated explicitly, so RK4 needs
/// α·|x|²·dt < 2.78 over the run: 10⁻⁴·10⁸·10⁻⁴ = 1 at |x| = 10⁴.
pub const ALPHA: f64 = 1e-4;

/// One law on one disturbance sequence.
#[derive(Debug, Clone)]
pub struct Run {
    /// max |θ̂ − a| over the samples with |x| in [10ᵏ, 10ᵏ⁺¹), k = 0 … 3.
    pub by_decade: [f64; 4],
    /// max |θ̂| over the run.
    pub max_abs: f64,
    /// (t, θ̂) every 10 ms, for the figure.
    pub series: Vec<(f64, f64)>,
}

/// Both laws on one disturbance sequence.
#[derive(Debug, Clone)]
pub struct Case {
    /// The seed of δ, `None` for the ideal plant.
    pub seed: Option<u64>,
    /// The unnormalised law.
    pub unnormalised: Run,
    /// The normalised law.
    pub normalised: Run,
    /// (t, log₁₀|x|) every 10 ms, for the figure.
    pub log_x: Vec<(f64, f64)>,
}

/// Every case the example ran: the ideal plant first.
#[derive(Debug, Clone)]
pub struct Figures {
    /// The ideal plant, then one case per disturbance seed.
    pub cases: Vec<Case>,
}

/// Runs one law on the plant with disturbance seed `seed` (none: δ = 0).
fn simulate<L>(law: L, seed: Option<u64>) -> Result<(Run, Vec<(f64, f64)>), adaptid::Error>
where
    L: AdaptiveLaw<f64, nalgebra::Const<1>, nalgebra::Const<1>, nalgebra::Const<1>>,
{
    let parameterisation = FullMatrix::<f64, 1, 1, 1>::new(Matrix1::new(1.0))?;
    // A_m = −2, Q = 1, so P = 1/4; θ̂(0) = 0: nothing known about a.
    let mut identifier =
        SeriesParallel::builder(Matrix1::new(-2.0), parameterisation, law).build()?;
    let mut delta = seed.map(GaussianNoise::new);
    let mut x: f64 = 1.0;
    let mut run = Run {
        by_decade: [0.0; 4],
        max_abs: 0.0,
        series: Vec::new(),
    };
    let mut log_x = Vec::new();
    let mut k = 0usize;
    while x.abs() < X_MAX {
        let t = k as f64 * DT;
        let u = -(0.3 * x).clamp(-1.0, 1.0) + (2.0 * t).sin();
        let theta = identifier.update(&mut Rk4, &Vector1::new(x), &Vector1::new(u), DT)?[0];
        let decade = x.abs().log10().floor().clamp(0.0, 3.0) as usize;
        run.by_decade[decade] = run.by_decade[decade].max((theta - A).abs());
        run.max_abs = run.max_abs.max(theta.abs());
        if k % 100 == 0 {
            run.series.push((t + DT, theta));
            log_x.push((t, x.abs().log10()));
        }
        // The plant over the sample, δ held: ẋ = (a + δ)x + u.
        let d = delta.as_mut().map_or(0.0, GaussianNoise::sample);
        x = Rk4.step(
            &mut |_, s: &Vector1<f64>| Vector1::new((A + d) * s[0] + u),
            t,
            &Vector1::new(x),
            DT,
        )[0];
        k += 1;
    }
    Ok((run, log_x))
}

/// Both laws on one case.
fn case(seed: Option<u64>) -> Result<Case, adaptid::Error> {
    let gain = || AdaptationGain::scalar(1.0);
    let (unnormalised, log_x) = simulate(Lyapunov::new(gain()?), seed)?;
    let (normalised, _) = simulate(NormalisedLyapunov::new(gain()?, ALPHA)?, seed)?;
    Ok(Case {
        seed,
        unnormalised,
        normalised,
        log_x,
    })
}

/// Runs the ideal plant and the disturbed one (seeds 1, 2, 3; `quick`: seed 1).
pub fn run(quick: bool) -> Result<Figures, adaptid::Error> {
    let seeds: &[u64] = if quick { &[1] } else { &[1, 2, 3] };
    let mut cases = vec![case(None)?];
    for &seed in seeds {
        cases.push(case(Some(seed))?);
    }
    println!("ẋ = (a + δ)x + u, a = {A}, u = −sat(0.3x, ±1) + sin 2t, dt = {DT:e}, until |x| > {X_MAX:e}");
    println!("max |θ̂ − a| over the samples with |x| in each decade:");
    println!(
        "{:<14} {:<14} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "δ", "law", "[1, 10)", "[10, 1e2)", "[1e2, 1e3)", "[1e3, 1e4)", "max |θ̂|"
    );
    for c in &cases {
        let name = c
            .seed
            .map_or("0 (ideal)".to_string(), |s| format!("seed {s}"));
        for (law, r) in [
            ("unnormalised", &c.unnormalised),
            ("normalised", &c.normalised),
        ] {
            let d = r.by_decade;
            println!(
                "{name:<14} {law:<14} {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e}",
                d[0], d[1], d[2], d[3], r.max_abs
            );
        }
    }
    Ok(Figures { cases })
}

/// The claims the example makes, checked on its own figures.
pub fn check(f: &Figures) -> Result<(), String> {
    let ideal = &f.cases[0];
    // The ideal plant: V never grows, so |θ̂ − a| ≤ √(γV(0)) with
    // V(0) = pε(0)² + θ̃(0)²/γ = 0.25·1² + 0.5² (x̂(0) = 0, θ̂(0) = 0, γ = 1):
    // 0.71. Measured 0.5, the start; up to 1e-2 after it.
    for (law, r) in [
        ("unnormalised", &ideal.unnormalised),
        ("normalised", &ideal.normalised),
    ] {
        let worst = r.by_decade.iter().copied().fold(0.0, f64::max);
        if worst > (0.25 + A * A).sqrt() {
            return Err(format!(
                "ideal plant, {law}: |θ̂ − a| reached {worst:e}, above the V(0) bound"
            ));
        }
    }
    for c in &f.cases[1..] {
        let (u, n) = (&c.unnormalised.by_decade, &c.normalised.by_decade);
        // Disturbed: in the last decade the unnormalised estimate is at least
        // ten times further off than the normalised one (measured 23–31×) ...
        if u[3] < 10.0 * n[3] {
            return Err(format!(
                "seed {:?}: unnormalised {:e} is not ten times the normalised {:e} for |x| ≥ 1e3",
                c.seed, u[3], n[3]
            ));
        }
        // ... it grows with |x|, at least twice as far off as in the decade
        // before (measured 9–19×) ...
        if u[3] < 2.0 * u[2] {
            return Err(format!(
                "seed {:?}: unnormalised error did not grow with |x|: {:e} then {:e}",
                c.seed, u[2], u[3]
            ));
        }
        // ... while the normalised one does not keep pace (measured 1.3–1.4×).
        if n[3] > 2.0 * n[2] {
            return Err(format!(
                "seed {:?}: normalised error grew with |x|: {:e} then {:e}",
                c.seed, n[2], n[3]
            ));
        }
    }
    Ok(())
}

/// Writes `unstable_normalised.svg` into `dir`: θ̂(t) of both laws on the
/// first disturbed case and on the ideal plant, and log₁₀|x(t)|.
pub fn write_figure(f: &Figures, dir: &Path) -> Result<PathBuf, Box<dyn std::error::Error>> {
    std::fs::create_dir_all(dir)?;
    let path = dir.join("unstable_normalised.svg");
    let (ideal, disturbed) = (&f.cases[0], &f.cases[1]);
    let truth = |c: &Case| Series::new("a", c.log_x.iter().map(|&(t, _)| (t, A)).collect());
    let figure =
        Figure::new("Unstable plant ẋ = (a + δ)x + u under bounded feedback: θ̂ of both laws")
            .panel(
                Panel::new("disturbed plant (δ seed 1)", "t", "θ̂")
                    .series(Series::new(
                        "unnormalised",
                        disturbed.unnormalised.series.clone(),
                    ))
                    .series(Series::new(
                        "normalised",
                        disturbed.normalised.series.clone(),
                    ))
                    .series(truth(disturbed)),
            )
            .panel(
                Panel::new("ideal plant (δ = 0)", "t", "θ̂")
                    .series(Series::new(
                        "unnormalised",
                        ideal.unnormalised.series.clone(),
                    ))
                    .series(Series::new("normalised", ideal.normalised.series.clone()))
                    .series(truth(ideal)),
            )
            .panel(
                Panel::new("the state grows without bound", "t", "log₁₀ |x|")
                    .series(Series::new("log₁₀ |x|", disturbed.log_x.clone())),
            );
    figure.write_svg(&path)?;
    Ok(path)
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let out = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1))
        .map_or_else(|| PathBuf::from("target/examples"), PathBuf::from);
    let figures = run(quick)?;
    check(&figures)?;
    println!("wrote {}", write_figure(&figures, &out)?.display());
    Ok(())
}
