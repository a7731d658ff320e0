//! The innovation check (`adaptid_core::outlier::InnovationCheck`, `push` and
//! `test`) against a plain-sort reference written here, on random streams
//! built to hit its edges: heavy ties, few distinct values, zeros of both
//! signs and subnormals, drift and steps, ±MAX, NaN singly and in bursts,
//! ±infinity, glitches, and probes exactly at median ± k·scale and a few ulps
//! either side. At every sample the flagged component and its value, scale
//! and ratio must agree to the bit (two NaNs count as equal), for `push`, for
//! `test` before it and for `test` on a value never pushed; in f64 and f32,
//! at k from 10⁻³ to 1000.
//!
//! The case count fits CI; after a change to the check run more locally:
//!
//! ```sh
//! OUTLIER_SEEDS=400 OUTLIER_STEPS=3000 cargo test -p adaptid-core --test outlier_differential
//! ```

use adaptid_core::outlier::{InnovationCheck, Outlier, WINDOW};
use adaptid_core::scalar::{constant, to_f64};
use adaptid_core::Scalar;
use nalgebra::{ComplexField, DVector, Dyn};

const MAD_TO_SIGMA: f64 = 1.482_602_218_505_602;

// ---------------------------------------------------------------- rng
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

// ---------------------------------------------------------------- reference
/// The module's documented plain sort (insertion sort with `>`): on NaN-free
/// input an ordinary stable sort; with NaN it fixes the (arbitrary) order the
/// slow path of the module uses, which the reference must match bitwise.
fn plain_sort<T: PartialOrd + Copy>(v: &mut [T]) {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 && v[j - 1] > v[j] {
            v.swap(j - 1, j);
            j -= 1;
        }
    }
}

fn middle<T: Scalar>(s: &[T]) -> T {
    let two = T::one() + T::one();
    (s[WINDOW / 2 - 1] + s[WINDOW / 2]) / two
}

/// Median and MAD of a window given in ring-slot order. `wrong` takes the
/// upper of the two middle values as the median instead of their mean: the
/// negative control's reference.
fn reference_stats<T: Scalar>(ring: &[T; WINDOW], wrong: bool) -> (T, T) {
    let mut sorted = *ring;
    plain_sort(&mut sorted);
    if wrong {
        let median = sorted[WINDOW / 2];
        let mut dev = sorted.map(|v| ComplexField::abs(v - median));
        plain_sort(&mut dev);
        return (median, middle(&dev));
    }
    let median = middle(&sorted);
    let mut dev = sorted.map(|v| ComplexField::abs(v - median));
    plain_sort(&mut dev);
    let mad = middle(&dev);
    // Independent cross-check where the order is total: std's sort.
    let has_nan = ring.iter().any(|v| v.partial_cmp(v).is_none());
    if !has_nan {
        let mut s2 = *ring;
        s2.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let m2 = middle(&s2);
        assert!(m2 == median || (is_nan(m2) && is_nan(median)));
        let mut d2 = s2.map(|v| ComplexField::abs(v - m2));
        if d2.iter().all(|d| d.partial_cmp(d).is_some()) {
            d2.sort_by(|a, b| a.partial_cmp(b).unwrap());
            assert!(to_f64(middle(&d2)).to_bits() == to_f64(mad).to_bits());
        }
    }
    (median, mad)
}

struct Reference<T> {
    k: T,
    wrong: bool,
    rings: Vec<[T; WINDOW]>,
    len: usize,
    next: usize,
}

impl<T: Scalar> Reference<T> {
    fn new(k: T, n: usize, wrong: bool) -> Self {
        Self {
            k,
            wrong,
            rings: vec![[T::zero(); WINDOW]; n],
            len: 0,
            next: 0,
        }
    }
    fn test(&self, e: &[T]) -> Option<Outlier> {
        if self.len < WINDOW {
            return None;
        }
        for (i, ring) in self.rings.iter().enumerate() {
            let (median, mad) = reference_stats(ring, self.wrong);
            let scale = mad * constant::<T>(MAD_TO_SIGMA);
            if scale.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
                continue;
            }
            let distance = ComplexField::abs(e[i] - median);
            if distance > self.k * scale || !e[i].is_finite() {
                return Some(Outlier {
                    index: i,
                    value: to_f64(e[i]),
                    scale: to_f64(scale),
                    ratio: to_f64(distance / scale),
                    floored: false,
                });
            }
        }
        None
    }
    fn push(&mut self, e: &[T]) -> Option<Outlier> {
        let r = self.test(e);
        for (ring, &v) in self.rings.iter_mut().zip(e) {
            ring[self.next] = v;
        }
        self.next = (self.next + 1) % WINDOW;
        self.len = (self.len + 1).min(WINDOW);
        r
    }
    fn stats(&self, i: usize) -> Option<(T, T)> {
        (self.len == WINDOW).then(|| reference_stats(&self.rings[i], self.wrong))
    }
}

fn same_f(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}
fn same(a: &Option<Outlier>, b: &Option<Outlier>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => {
            a.index == b.index
                && same_f(a.value, b.value)
                && same_f(a.scale, b.scale)
                && same_f(a.ratio, b.ratio)
        }
        _ => false,
    }
}

// ---------------------------------------------------------------- generators
#[derive(Clone, Copy, Debug)]
enum Mode {
    Noise,
    Ties,
    FewDistinct,
    Zeros,
    Drift,
    Step,
    Quantized,
    Extreme,
    HalfSame,
    Tri,
}
const MODES: [Mode; 11] = [
    Mode::Noise,
    Mode::Ties,
    Mode::FewDistinct,
    Mode::Zeros,
    Mode::Drift,
    Mode::Step,
    Mode::Quantized,
    Mode::Extreme,
    Mode::HalfSame,
    Mode::Tri,
    Mode::Tri,
];

struct Gen {
    mode: Mode,
    scale: f64,
    level: f64,
    set: [f64; 4],
    p_nan: f64,
    p_inf: f64,
    p_glitch: f64,
    p_probe: f64,
    burst: usize,
}

impl Gen {
    fn new(rng: &mut Rng, emin: f64, emax: f64) -> Self {
        let mode = MODES[rng.below(MODES.len() as u64) as usize];
        let scale = 10f64.powf(emin + (emax - emin) * rng.unit());
        let pick = |rng: &mut Rng| match rng.below(6) {
            0 => 0.0,
            1 => -0.0,
            2 => 1.0,
            3 => -1.0,
            4 => (rng.below(5) as f64) - 2.0,
            _ => 2.0 * rng.unit() - 1.0,
        };
        let set = [pick(rng), pick(rng), pick(rng), pick(rng)];
        let nanny = rng.chance(0.3);
        Gen {
            mode,
            scale,
            level: 0.0,
            set,
            p_nan: if nanny {
                [0.0005, 0.003, 0.02][rng.below(3) as usize]
            } else {
                0.0
            },
            p_inf: if rng.chance(0.3) {
                [0.0005, 0.003, 0.02][rng.below(3) as usize]
            } else {
                0.0
            },
            p_glitch: [0.0, 0.002, 0.02][rng.below(3) as usize],
            p_probe: [0.0, 0.1, 0.4][rng.below(3) as usize],
            burst: 0,
        }
    }

    fn base(&mut self, rng: &mut Rng, t: usize) -> f64 {
        let s = self.scale;
        match self.mode {
            Mode::Noise => s * (2.0 * rng.unit() - 1.0),
            Mode::Ties => {
                if rng.chance(0.7) {
                    s * self.set[rng.below(4) as usize]
                } else {
                    s * (2.0 * rng.unit() - 1.0)
                }
            }
            Mode::FewDistinct => {
                let m = if rng.chance(0.5) { 2 } else { 3 };
                s * self.set[rng.below(m) as usize]
            }
            Mode::Zeros => match rng.below(5) {
                0 => 0.0,
                1 => -0.0,
                2 => s * (2.0 * rng.unit() - 1.0),
                3 => s * 1e-3 * (2.0 * rng.unit() - 1.0),
                _ => {
                    if rng.chance(0.5) {
                        5e-324
                    } else {
                        -5e-324
                    }
                }
            },
            Mode::Drift => {
                s * ((0.01 * t as f64).sin() * 3.0
                    + 0.001 * t as f64
                    + 0.3 * (2.0 * rng.unit() - 1.0))
            }
            Mode::Step => {
                if rng.chance(0.004) {
                    self.level =
                        (rng.below(21) as f64 - 10.0) * [1.0, 10.0, 1e6][rng.below(3) as usize];
                }
                s * (self.level + (2.0 * rng.unit() - 1.0))
            }
            Mode::Quantized => s * ((2.0 * rng.unit() - 1.0) * 3.0).round() / 4.0,
            Mode::Extreme => match rng.below(8) {
                0 => f64::MAX,
                1 => -f64::MAX,
                2 => 1e308 * (2.0 * rng.unit() - 1.0),
                3 => f64::MIN_POSITIVE,
                4 => 5e-324 * rng.below(5) as f64,
                _ => s * (2.0 * rng.unit() - 1.0),
            },
            Mode::Tri => {
                // {-a, 0, a} with counts near the quarter boundaries, where the
                // MAD floor is tight (MAD == floor).
                let u = rng.unit();
                let p = 0.23 + 0.06 * ((t / 500) % 3) as f64;
                let v = if u < p {
                    -1.0
                } else if u < 1.0 - p {
                    0.0
                } else {
                    1.0
                };
                if rng.chance(0.02) {
                    s * v * (1.0 + 1e-9)
                } else {
                    s * v
                }
            }
            Mode::HalfSame => {
                if rng.chance(0.5) {
                    s * self.set[0]
                } else {
                    s * (2.0 * rng.unit() - 1.0)
                }
            }
        }
    }
}

/// NaN is the one value not ordered against itself.
fn is_nan<T: PartialOrd>(v: T) -> bool {
    v.partial_cmp(&v).is_none()
}

/// The next f64 above a finite `x` (`f64::next_up`, within the crate's MSRV).
fn next_up(x: f64) -> f64 {
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let bits = x.to_bits();
    f64::from_bits(if x > 0.0 { bits + 1 } else { bits - 1 })
}

/// Value just around `x` by `ulps` steps (towards +inf for positive).
fn nudge(x: f64, ulps: i64) -> f64 {
    if !x.is_finite() || ulps == 0 {
        return x;
    }
    let mut y = x;
    for _ in 0..ulps.abs() {
        y = if ulps > 0 { next_up(y) } else { -next_up(-y) };
    }
    y
}

fn draw<T: Scalar>(
    rng: &mut Rng,
    g: &mut Gen,
    t: usize,
    reference: &Reference<T>,
    i: usize,
    k: f64,
) -> f64 {
    if g.burst > 0 {
        g.burst -= 1;
        return f64::NAN;
    }
    if rng.chance(g.p_nan) {
        if rng.chance(0.2) {
            g.burst = rng.below(80) as usize;
        }
        return f64::NAN;
    }
    if rng.chance(g.p_inf) {
        return if rng.chance(0.5) {
            f64::INFINITY
        } else {
            f64::NEG_INFINITY
        };
    }
    if rng.chance(g.p_glitch) {
        return g.scale * 1e6 * if rng.chance(0.5) { 1.0 } else { -1.0 };
    }
    if rng.chance(g.p_probe) {
        if let Some((m, mad)) = reference.stats(i) {
            let (m, mad) = (to_f64(m), to_f64(mad));
            let scale = mad * MAD_TO_SIGMA;
            let sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
            let base = match rng.below(4) {
                0 => m + sign * k * scale,
                1 => m + sign * k * scale * (1.0 + 1e-12 * (2.0 * rng.unit() - 1.0)),
                2 => to_f64(reference.rings[i][rng.below(WINDOW as u64) as usize]),
                _ => m,
            };
            return nudge(base, rng.below(5) as i64 - 2);
        }
    }
    let v = g.base(rng, t);
    if rng.chance(0.01) {
        // switch the mode mid-run
        g.mode = MODES[rng.below(MODES.len() as u64) as usize];
    }
    v
}

/// One stream of `steps` samples of `n` components at threshold `k`, values
/// scaled by 10^[emin, emax]: the counts of flagged and compared samples, or
/// the first mismatch with the reference (`wrong` for the control's).
fn run<T: Scalar>(
    seed: u64,
    (n, k, steps): (usize, f64, usize),
    (emin, emax): (f64, f64),
    wrong: bool,
) -> Result<(usize, usize), String> {
    let mut rng = Rng(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ (n as u64) ^ k.to_bits());
    let kt: T = constant(k);
    let mut check = InnovationCheck::<T, Dyn>::with_states(kt, Dyn(n)).unwrap();
    let mut reference = Reference::<T>::new(kt, n, wrong);
    let mut gens: Vec<Gen> = (0..n).map(|_| Gen::new(&mut rng, emin, emax)).collect();
    let mut history: Vec<Vec<f64>> = Vec::new();
    let (mut flagged, mut compared) = (0, 0);
    for t in 0..steps {
        let e64: Vec<f64> = (0..n)
            .map(|i| draw(&mut rng, &mut gens[i], t, &reference, i, k))
            .collect();
        let e: Vec<T> = e64.iter().map(|&v| constant::<T>(v)).collect();
        history.push(e64.clone());
        let ev = DVector::from_vec(e.clone());
        let expected = reference.test(&e);
        let tested = check.test(&ev);
        // Also a second probe value through `test` only (never pushed).
        let probe: Vec<T> = e.iter().map(|&v| v * constant::<T>(1.5)).collect();
        let tp_exp = reference.test(&probe);
        let tp_got = check.test(&DVector::from_vec(probe.clone()));
        let got = check.push(&ev);
        let pushed_ref = reference.push(&e);
        assert!(same(&expected, &pushed_ref));
        let ok = same(&got, &expected) && same(&tested, &expected) && same(&tp_got, &tp_exp);
        if !ok {
            let lo = history.len().saturating_sub(WINDOW + 1);
            return Err(format!(
                "MISMATCH seed {seed} n {n} k {k} step {t} ({}):\n  push {got:?}\n  test {tested:?}\n  want {expected:?}\n  probe test {tp_got:?} want {tp_exp:?}\n  last samples: {:?}",
                std::any::type_name::<T>(),
                &history[lo..]
            ));
        }
        compared += 1;
        flagged += usize::from(expected.is_some());
    }
    Ok((flagged, compared))
}

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Every seed × state count × threshold against the reference, value ranges
/// 10^[emin, emax] chosen by the seed: the counts of flagged and compared
/// samples, after asserting the sweep is not vacuous.
fn sweep<T: Scalar>(seeds: usize, states: &[usize], ranges: &[(f64, f64)]) {
    let steps = env("OUTLIER_STEPS", 3000);
    let (mut flagged, mut compared) = (0, 0);
    for seed in 0..seeds.max(1) as u64 {
        for &n in states {
            for &k in &[1e-3, 0.5, 1.0, 6.0, 1000.0] {
                let range = ranges[seed as usize % ranges.len()];
                let (f, c) =
                    run::<T>(seed, (n, k, steps), range, false).unwrap_or_else(|m| panic!("{m}"));
                flagged += f;
                compared += c;
            }
        }
    }
    let name = std::any::type_name::<T>();
    eprintln!("{name}: {compared} samples compared, {flagged} flagged");
    // Not vacuous: the streams' glitches and probes are flagged.
    assert!(flagged > compared / 1000, "{flagged} of {compared} flagged");
}

#[test]
fn differential_f64() {
    let ranges = [
        (-300.0, 300.0),
        (-5.0, 5.0),
        (-310.0, -300.0),
        (300.0, 308.0),
    ];
    sweep::<f64>(env("OUTLIER_SEEDS", 8), &[1, 2, 3, 5], &ranges);
}

#[test]
fn differential_f32() {
    sweep::<f32>(env("OUTLIER_SEEDS", 8) / 4, &[1, 3], &[(-40.0, 38.0)]);
}

/// Negative control: the same comparison against a reference whose median is
/// the upper of the two middle values finds a mismatch, so the comparison
/// sees a median off by half a step.
#[test]
fn a_wrong_reference_is_caught() {
    for k in [1.0, 6.0] {
        let caught =
            (0..4u64).any(|seed| run::<f64>(seed, (2, k, 3000), (-5.0, 5.0), true).is_err());
        assert!(caught, "k = {k}: a median off by half a step went unseen");
    }
}

/// Length mismatch is the one documented panic; every other input must not.
#[test]
#[should_panic(expected = "one entry per state")]
fn wrong_length_panics_as_documented() {
    let mut check = InnovationCheck::<f64, Dyn>::with_states(6.0, Dyn(2)).unwrap();
    check.push(&DVector::from_element(3, 0.0));
}

#[test]
fn zero_states() {
    let mut check = InnovationCheck::<f64, Dyn>::with_states(6.0, Dyn(0)).unwrap();
    for _ in 0..200 {
        assert!(check.push(&DVector::zeros(0)).is_none());
        assert!(check.test(&DVector::zeros(0)).is_none());
    }
}
