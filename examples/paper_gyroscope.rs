//! The paper's MEMS gyroscope, identified twice: with the full-matrix
//! parameterisation of the paper (all 16 entries of A unknown, Ω̂ read off Â)
//! and with the physical parameterisation θ = (ω_x², ω_y², ω_xy, d_xx, d_yy,
//! d_xy, Ω_z) (7 unknowns, Ω̂ = θ̂₆).
//!
//! Both runs are the paper's Section 4 scenario ([`PaperStudy`]): the
//! nondimensional gyroscope of (4.2), A_m = −20 I, θ̂(0) = 0.9 θ,
//! u = (400 sin 2t, 400 sin 10t), the unnormalised law (3.6) with P = 100 I and
//! Γ = I, RK4 over T = 60 (one time unit is 1 ms). Prints, for each
//! parameterisation, |Ω̂(T) − Ω|/Ω, the 2 % settle time of Ω̂, its overshoot and
//! max |Â(T) − A|, and checks them.
//!
//! ```sh
//! cargo run --release --example paper_gyroscope            # dt = 1e-4, as the paper's study
//! cargo run --release --example paper_gyroscope -- --quick # dt = 1e-3
//! ```

use adaptid::mems::{PaperStudy, Scales, StudyParameterisation, Summary};

/// The headline figures of both runs.
#[derive(Debug, Clone, Copy)]
pub struct Figures {
    /// The full-matrix run (16 unknowns).
    pub full: Summary,
    /// The physical run (7 unknowns).
    pub physical: Summary,
}

/// Runs both identifications; `quick` uses a ten times coarser step.
pub fn run(quick: bool) -> Result<Figures, adaptid::Error> {
    // dt = 1e-3 is what the P sweep uses up to p = 100; the study's default
    // 1e-4 changes the settle times by less than the 0.01 recording interval.
    let dt = if quick { 1e-3 } else { 1e-4 };
    let study = |parameterisation| PaperStudy {
        dt,
        parameterisation,
        ..PaperStudy::default()
    };
    let full = study(StudyParameterisation::FullMatrix).run()?.summary;
    let physical = study(StudyParameterisation::Physical).run()?.summary;
    println!("MEMS gyroscope, paper scenario: P = 100 I, T = 60, dt = {dt:e}");
    println!(
        "{:<26} {:>10} {:>14} {:>12} {:>11} {:>15}",
        "parameterisation", "Ω̂(T)", "|Ω̂ − Ω|/Ω", "2 % settle", "overshoot", "max |Â − A|"
    );
    for (name, s) in [
        ("full matrix (16 unknowns)", &full),
        ("physical (7 unknowns)", &physical),
    ] {
        let settle = s
            .settle_time_2pct
            .map_or("never".to_string(), |t| format!("{t:.2}"));
        println!(
            "{name:<26} {:>10.6} {:>14.3e} {settle:>12} {:>10.1}% {:>15.3e}",
            s.omega_hat_final,
            relative_error(s),
            100.0 * s.overshoot,
            s.max_abs_a_error
        );
    }
    // One nondimensional rate unit is ω₀ = 1000 rad/s (theory §6).
    let omega0 = Scales::paper().omega0();
    println!(
        "Ω̂(T) in rad/s: full matrix {:.4}, physical {:.4} (true {:.1})",
        full.omega_hat_final * omega0,
        physical.omega_hat_final * omega0,
        full.omega_true * omega0
    );
    Ok(Figures { full, physical })
}

/// |Ω̂(T) − Ω|/Ω.
pub fn relative_error(s: &Summary) -> f64 {
    (s.omega_hat_final - s.omega_true).abs() / s.omega_true
}

/// The claims the example makes, checked on its own figures.
pub fn check(f: &Figures) -> Result<(), String> {
    for (name, s) in [("full matrix", &f.full), ("physical", &f.physical)] {
        // Both have settled into the 2 % band well before T = 60 ...
        let settle = s
            .settle_time_2pct
            .ok_or(format!("{name}: Ω̂ never settled"))?;
        if settle > 45.0 {
            return Err(format!("{name}: settle time {settle} > 45"));
        }
        // ... and end far inside it (the noise-free estimate keeps converging).
        if relative_error(s) > 2e-3 {
            return Err(format!("{name}: |Ω̂ − Ω|/Ω = {:e}", relative_error(s)));
        }
    }
    Ok(())
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let quick = std::env::args().any(|a| a == "--quick");
    check(&run(quick)?)?;
    Ok(())
}
