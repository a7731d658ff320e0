//! The reference values of the paper workload at t = 60 (Ω̂(60) and Â(60), in
//! `benches/paper_workload/mod.rs`), against which `paper_bench` chooses each
//! solver's tolerance: a high-accuracy run reproduces them, and two solvers
//! independent of it agree with them far inside the reference accuracy.

#[path = "../benches/paper_workload/mod.rs"]
mod paper_workload;

use adaptid::{Dop853, Dopri5};
use paper_workload::{library, peer, Peer, Run, A_TOLERANCE, OMEGA_TOLERANCE};

/// The run that made the constants: the library's DOP853 at rtol = atol = 1e-13.
fn high_accuracy() -> Run {
    library(Dop853::new(1e-13, 1e-13))
}

/// The constants as Rust source, to paste into `benches/paper_workload/mod.rs`.
fn as_source(run: &Run) -> String {
    let mut s = format!(
        "    pub const OMEGA: f64 = {:e};\n    pub const A: [[f64; 4]; 4] = [\n",
        run.omega.last().unwrap()
    );
    for row in &run.a_final {
        let entries: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
        s += &format!("        [{}],\n", entries.join(", "));
    }
    s + "    ];\n"
}

/// The reference must be far more accurate than the accuracy it is used to
/// judge: the checks below are `margin` times inside it (100: 1e-11 on Ω̂,
/// 1e-10 on Â).
fn assert_near(name: &str, run: &Run, margin: f64) {
    let (omega, a) = run.reference_errors();
    assert!(
        omega <= OMEGA_TOLERANCE / margin && a <= A_TOLERANCE / margin,
        "{name}: |Ω̂ − ref| = {omega:e}, max |Â − ref| = {a:e}; this run gives\n{}",
        as_source(run)
    );
}

/// The high-accuracy run gives the stored values. Not bit for bit: sin and
/// the compiler's contractions may round differently on another platform,
/// and a quarter of a million evaluations turn that into differences of
/// order 1e-13; the margin of 100 below the reference accuracy leaves room
/// for it.
#[test]
fn the_high_accuracy_run_reproduces_the_reference() {
    assert_near("Dop853 at 1e-13", &high_accuracy(), 100.0);
}

/// Two methods independent of the reference run agree with it: the
/// library's DOPRI5 (another pair, another order) at rtol = atol = 1e-12
/// within 1/100 of the reference accuracy (measured: 4e-14 on Ω̂, 5e-13 on
/// Â), and `ode_solvers`' Dopri5 (another implementation, on a hand-written
/// right-hand side) at 1e-12 within 1/10 of it. `ode_solvers` has a rounding
/// floor of its own: its final state is its dense output evaluated at
/// θ ≈ 1, not the step's end, and its Â error stays between 1e-11 and 5.4e-10
/// from rtol 1e-9 to 1e-13 (measured: 2.1e-10 at 1e-12, on entries of size
/// 533). Were the reference off by more than those bounds, both would have
/// to be equally wrong in the same way. (`ode_solvers`' Dop853 cannot serve:
/// its 0.6 tableau has c₁₂ = 0 where DOP853 has 1, which breaks it on a
/// time-dependent right-hand side; see docs/performance.md.)
#[test]
fn independent_solvers_agree_with_the_reference() {
    let own = library(Dopri5::new(1e-12, 1e-12));
    assert_near("library Dopri5 at 1e-12", &own, 100.0);
    let peer_run = peer(Peer::Dopri5, 1e-12, 1e-12).expect("ode_solvers Dopri5 completes");
    assert_near("ode_solvers Dopri5 at 1e-12", &peer_run, 10.0);
}

/// The reference accuracy is not met by accident: a loose run misses it.
#[test]
fn a_loose_run_misses_the_reference_accuracy() {
    let run = library(Dop853::new(1e-4, 1e-4));
    assert!(!run.meets_reference(), "{:?}", run.reference_errors());
}

/// Prints the constants from the high-accuracy run:
/// `cargo test --test paper_reference -- --ignored --nocapture`.
#[test]
#[ignore = "prints the reference constants; run by hand"]
fn print_reference() {
    println!("{}", as_source(&high_accuracy()));
}
