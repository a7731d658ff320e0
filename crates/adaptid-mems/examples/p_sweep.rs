//! The paper's claim tested: "the regulating time [of Ω̂] is about 10 seconds,
//! and the overshoot is approximately 49 %", for a P it does not give.
//!
//! Sweeps the Lyapunov weight of the law Ȧ̂ = Pεxᵀ over the paper's scenario
//! and prints, per P, a markdown table row:
//!
//! - settle time: the time after which Ω̂ stays within 2 % of Ω = 0.1 (read
//!   at every step), or "–" if it has not settled by T = 60;
//! - overshoot: (max Ω̂ − Ω)/Ω over the steps at t > 0;
//! - dt: the RK4 step, 1e-3 up to p = 100 and 0.1/p beyond (the adaptation
//!   stiffens as p grows);
//! - Δ(dt): the largest change of the recorded Ω̂ when dt is halved, the
//!   integration error of the row (RK4 is fourth order, so the error at dt is
//!   about 16/15 of this).
//!
//! With `--stiff`, every row with p > 100 runs the L-stable RODAS4 at
//! rtol 1e-7, atol 1e-10 instead (its steps set by accuracy, not by the
//! stiffness; the dt column then says so), and Δ is the change of Ω̂ when
//! both tolerances are divided by 10. docs/performance.md times the
//! p = 10⁴ row both ways.
//!
//! Sweeps: P = p·I over a logarithmic range for the full-matrix estimate and
//! for the physical parameterisation (Ω_z estimated directly), and a diagonal
//! P = diag(1, p_x, 1, p_y). With A_m = −20·I and a diagonal P every row of Â
//! adapts on its own (ε̇ᵢ = −20 εᵢ − (Ãx)ᵢ and Ȧ̂ᵢ = Pᵢᵢ εᵢ xᵀ), so Ω̂ =
//! (`Â[1][3]` − `Â[3][1]`)/4 depends only on the velocity rows' weights p_x = P₁₁ and
//! p_y = P₃₃; the sweep checks this too. Writes `p_sweep.svg` into the folder
//! given as the first argument (default `out/`).
//!
//! ```sh
//! cargo run --release -p adaptid-mems --example p_sweep -- out
//! cargo run --release -p adaptid-mems --example p_sweep -- out --stiff
//! ```

use std::path::PathBuf;

use adaptid_mems::{PaperStudy, StudyParameterisation, StudyResult, StudySolver};
use adaptid_plot::{Figure, Panel, Series};

/// The step for a weight whose largest entry is `p_max`: 1e-3 up to p = 100,
/// then shrinking as 1/p. The adaptation's fastest mode grows like √p·|x|
/// (docs/guide.md), so this is cautious, kept so that every row's Δ(dt) stays
/// small and the published table stays reproducible. It divides the
/// recording interval 0.01 exactly, so runs at dt and dt/2 record at the same times.
fn step_for(p_max: f64) -> f64 {
    let wanted = 1e-3 * (100.0 / p_max).min(1.0);
    RECORD / (RECORD / wanted).ceil()
}

const RECORD: f64 = 0.01;

/// RODAS4's relative tolerance for the rows of `--stiff` (atol = 1e-3·rtol):
/// every recorded Ω̂ within about 2e-5 of RK4's at p = 10⁴ (tests/stiff_study.rs).
const STIFF_RTOL: f64 = 1e-7;

struct Row {
    label: String,
    result: StudyResult,
    /// The method of the row, for the dt column.
    method: String,
    dt_change: f64,
}

fn rodas4(rtol: f64) -> StudySolver {
    StudySolver::Rodas4 {
        rtol,
        atol: 1e-3 * rtol,
    }
}

fn run(study: PaperStudy, label: String, stiff: bool) -> Result<Row, adaptid_core::Error> {
    let p_max = study.weight()?.diagonal().max();
    let dt = step_for(p_max);
    let (coarse, fine, method) = if stiff && p_max > 100.0 {
        let coarse = PaperStudy {
            solver: rodas4(STIFF_RTOL),
            ..study
        }
        .run()?;
        let fine = PaperStudy {
            solver: rodas4(STIFF_RTOL / 10.0),
            ..study
        }
        .run()?;
        (coarse, fine, format!("RODAS4 {STIFF_RTOL:.0e}"))
    } else {
        let coarse = PaperStudy { dt, ..study }.run()?;
        let fine = PaperStudy {
            dt: dt / 2.0,
            ..study
        }
        .run()?;
        (coarse, fine, format!("{dt:.1e}"))
    };
    let dt_change = coarse
        .samples
        .iter()
        .zip(&fine.samples)
        .map(|(a, b)| {
            // The same recording instants, or the comparison means nothing.
            assert!((a.t - b.t).abs() < 1e-9, "{} vs {}", a.t, b.t);
            (a.omega_hat - b.omega_hat).abs()
        })
        .fold(0.0, f64::max);
    Ok(Row {
        label,
        result: coarse,
        method,
        dt_change,
    })
}

/// Three significant digits, for the labels of a logarithmic sweep.
fn round3(p: f64) -> f64 {
    let scale = 10f64.powi(2 - p.log10().floor() as i32);
    (p * scale).round() / scale
}

fn print_table(title: &str, rows: &[Row], stiff: bool) {
    println!("\n{title}\n");
    let change = if stiff { "Δ(dt or tol)" } else { "Δ(dt)" };
    println!("| P | dt | settle time (2 %) | overshoot | peak Ω̂ | \\|Ω̂(60) − Ω\\| | {change} |");
    println!("|---|---|---|---|---|---|---|");
    for r in rows {
        let s = &r.result.summary;
        let settle = s
            .settle_time_2pct
            .map_or("–".to_string(), |t| format!("{t:.2}"));
        if let adaptid_core::Termination::Diverged { time } = r.result.termination {
            println!(
                "| {} | {} | diverged at t = {time} | | | | |",
                r.label, r.method
            );
            continue;
        }
        println!(
            "| {} | {} | {settle} | {:.0} % | {:.3} | {:.1e} | {:.1e} |",
            r.label,
            r.method,
            100.0 * s.overshoot,
            s.peak_omega_hat,
            (s.omega_hat_final - s.omega_true).abs(),
            r.dt_change,
        );
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let stiff = std::env::args().any(|a| a == "--stiff");
    let out = PathBuf::from(
        std::env::args()
            .skip(1)
            .find(|a| a != "--stiff")
            .unwrap_or_else(|| "out".into()),
    );
    std::fs::create_dir_all(&out)?;
    // p = 10^(−1 + k/4): 0.1 … 10⁴, four points a decade.
    let gains: Vec<f64> = (0..=20)
        .map(|k| 10f64.powf(-1.0 + k as f64 / 4.0))
        .collect();
    let base = PaperStudy::default();

    let mut full = Vec::new();
    let mut physical = Vec::new();
    for &p in &gains {
        full.push(run(
            PaperStudy { p_gain: p, ..base },
            format!("{}·I", round3(p)),
            stiff,
        )?);
        physical.push(run(
            PaperStudy {
                p_gain: p,
                parameterisation: StudyParameterisation::Physical,
                ..base
            },
            format!("{}·I", round3(p)),
            stiff,
        )?);
    }
    print_table("Full-matrix estimate (the paper's), P = p·I", &full, stiff);
    print_table(
        "Physical parameterisation θ = (ω_x², ω_y², ω_xy, d_xx, d_yy, d_xy, Ω_z), P = p·I",
        &physical,
        stiff,
    );

    let diag_gains = [30.0, 100.0, 300.0, 1000.0, 3000.0];
    let mut diagonal = Vec::new();
    for &py in &diag_gains {
        for &px in &diag_gains {
            let study = PaperStudy {
                p_diagonal: Some([1.0, px, 1.0, py]),
                ..base
            };
            diagonal.push(run(study, format!("diag(1, {px}, 1, {py})"), stiff)?);
        }
    }
    print_table(
        "Full-matrix estimate, P = diag(1, p_x, 1, p_y)",
        &diagonal,
        stiff,
    );
    // The position rows' weights do not touch Ω̂: diag(1, 300, 1, 300) against 300·I.
    let same = PaperStudy {
        p_diagonal: Some([1.0, 300.0, 1.0, 300.0]),
        dt: step_for(300.0),
        ..base
    }
    .run()?;
    let reference = PaperStudy {
        p_gain: 300.0,
        dt: step_for(300.0),
        ..base
    }
    .run()?;
    let gap = same
        .samples
        .iter()
        .zip(&reference.samples)
        .map(|(a, b)| (a.omega_hat - b.omega_hat).abs())
        .fold(0.0, f64::max);
    println!("\nmax |Ω̂(diag(1, 300, 1, 300)) − Ω̂(300·I)| over the run: {gap:.1e}");

    let points = |rows: &[Row], f: &dyn Fn(&StudyResult) -> Option<f64>| -> Vec<(f64, f64)> {
        rows.iter()
            .zip(&gains)
            .filter_map(|(r, &p)| f(&r.result).map(|v| (p, v)))
            .collect()
    };
    let settle = |r: &StudyResult| r.summary.settle_time_2pct;
    let over = |r: &StudyResult| Some(100.0 * r.summary.overshoot);
    let mut settle_diag = Panel::new(
        "P = diag(1, p_x, 1, p_y): settle time against p_x",
        "p_x",
        "settle time (units of 1/ω₀ = 1 ms)",
    )
    .log_x();
    let mut over_diag = Panel::new(
        "P = diag(1, p_x, 1, p_y): overshoot against p_x",
        "p_x",
        "overshoot (max Ω̂ − Ω)/Ω (%)",
    )
    .log_x();
    for (j, &py) in diag_gains.iter().enumerate() {
        let rows = &diagonal[j * diag_gains.len()..(j + 1) * diag_gains.len()];
        let line = |f: &dyn Fn(&StudyResult) -> Option<f64>| {
            rows.iter()
                .zip(&diag_gains)
                .filter_map(|(r, &px)| f(&r.result).map(|v| (px, v)))
                .collect()
        };
        settle_diag = settle_diag.series(Series::new(format!("p_y = {py}"), line(&settle)));
        over_diag = over_diag.series(Series::new(format!("p_y = {py}"), line(&over)));
    }
    let paper_band = |v: f64| {
        Series::new(
            "the paper's figure",
            vec![(gains[0], v), (gains[gains.len() - 1], v)],
        )
    };
    Figure::new("Ω̂ settle time (2 % band) and overshoot against P, T = 60")
        .panel(
            Panel::new(
                "P = p·I: settle time",
                "p",
                "settle time (units of 1/ω₀ = 1 ms)",
            )
            .log_x()
            .series(Series::new("full matrix", points(&full, &settle)))
            .series(Series::new("physical θ", points(&physical, &settle)))
            .series(paper_band(10.0)),
        )
        .panel(
            Panel::new("P = p·I: overshoot", "p", "overshoot (max Ω̂ − Ω)/Ω (%)")
                .log_x()
                .series(Series::new("full matrix", points(&full, &over)))
                .series(Series::new("physical θ", points(&physical, &over)))
                .series(paper_band(49.0)),
        )
        .panel(settle_diag)
        .panel(over_diag)
        .write_svg(&out.join("p_sweep.svg"))?;
    println!("wrote {}", out.join("p_sweep.svg").display());
    Ok(())
}
