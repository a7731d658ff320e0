//! `--interleave N`: the framework and the reference timed alternately, N
//! rounds each, for the ratio of their medians.
//!
//! Criterion measures one side for several seconds before it starts the other,
//! and on a shared machine the load drifts in between; alternating puts both
//! sides under the same drift. docs/performance.md quotes both figures.

/// The `N` of `--interleave N` on the command line, if given.
pub fn rounds() -> Option<usize> {
    let args: Vec<String> = std::env::args().collect();
    let at = args.iter().position(|a| a == "--interleave")?;
    let rounds = args.get(at + 1).and_then(|n| n.parse().ok());
    Some(
        rounds
            .filter(|&n| n > 0)
            .expect("--interleave N, with N ≥ 1 rounds"),
    )
}

/// Runs `framework` and `reference` alternately `rounds` times each and prints
/// each side's median and minimum of `time` (in `unit`) and the ratio of the
/// medians.
pub fn compare(
    label: &str,
    rounds: usize,
    unit: &str,
    mut framework: impl FnMut() -> f64,
    mut reference: impl FnMut() -> f64,
) {
    let (mut f, mut r) = (Vec::with_capacity(rounds), Vec::with_capacity(rounds));
    for _ in 0..rounds {
        f.push(framework());
        r.push(reference());
    }
    let (fm, rm) = (median(&mut f), median(&mut r));
    println!(
        "{label}: {rounds} alternating rounds, framework median {fm:.2} {unit} (min {:.2}), \
         reference median {rm:.2} {unit} (min {:.2}), ratio of medians {:.3}",
        f[0],
        r[0],
        fm / rm
    );
}

/// The median; sorts `v` on the way, so `v[0]` is then the minimum.
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    (v[(n - 1) / 2] + v[n / 2]) / 2.0
}
