//! `--interleave N`: two or more sides of a benchmark (the framework and the
//! references, or one thread and two) timed alternately, N rounds each, for
//! the ratio of their medians.
//!
//! Criterion measures one side for several seconds before it starts the other,
//! and on a shared machine the load drifts in between; alternating puts all
//! sides under the same drift. docs/performance.md quotes both figures.

// Each benchmark uses part of this module.
#![allow(dead_code)]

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

/// Runs the sides `a` and `b`, each a name and a timed run, alternately
/// `rounds` times each after one untimed round, and prints each side's median and minimum time (in
/// `unit`) and the ratio of the medians, a over b.
pub fn compare(
    label: &str,
    rounds: usize,
    unit: &str,
    a: (&str, &mut dyn FnMut() -> f64),
    b: (&str, &mut dyn FnMut() -> f64),
) {
    // One untimed round first: the first run of each side pays for page
    // faults and cold caches.
    (a.1)();
    (b.1)();
    let (mut ta, mut tb) = (Vec::with_capacity(rounds), Vec::with_capacity(rounds));
    for _ in 0..rounds {
        ta.push((a.1)());
        tb.push((b.1)());
    }
    let (ma, mb) = (median(&mut ta), median(&mut tb));
    println!(
        "{label}: {rounds} alternating rounds, {} median {ma:.2} {unit} (min {:.2}), \
         {} median {mb:.2} {unit} (min {:.2}), ratio of medians {:.3}",
        a.0,
        ta[0],
        b.0,
        tb[0],
        ma / mb
    );
}

/// Runs every side alternately `rounds` times after one untimed round, and
/// prints each side's median and minimum time (in `unit`) and the ratio of its
/// median to that of the first side.
pub fn compare_all(
    label: &str,
    rounds: usize,
    unit: &str,
    sides: &mut [(&str, &mut dyn FnMut() -> f64)],
) {
    for side in sides.iter_mut() {
        (side.1)();
    }
    let mut times = vec![Vec::with_capacity(rounds); sides.len()];
    for _ in 0..rounds {
        for (side, t) in sides.iter_mut().zip(&mut times) {
            t.push((side.1)());
        }
    }
    let medians: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
    println!("{label}: {rounds} alternating rounds");
    for ((side, t), m) in sides.iter().zip(&times).zip(&medians) {
        println!(
            "  {:<24} median {m:8.2} {unit} (min {:8.2}), / {}: {:.3}",
            side.0,
            t[0],
            sides[0].0,
            m / medians[0]
        );
    }
}

/// The median; sorts `v` on the way, so `v[0]` is then the minimum.
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    (v[(n - 1) / 2] + v[n / 2]) / 2.0
}
