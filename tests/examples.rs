//! Every example of `examples/` in its short-horizon mode, checked by its own
//! `check`: the claims an example prints are the claims it asserts, so a
//! regression in the library makes both the example and this test fail.
//!
//! The examples are included as modules; their `main` is unused here.

#[allow(dead_code)]
#[path = "../examples/paper_gyroscope.rs"]
mod paper_gyroscope;

#[allow(dead_code)]
#[path = "../examples/mass_spring_damper.rs"]
mod mass_spring_damper;

#[allow(dead_code)]
#[path = "../examples/dc_motor.rs"]
mod dc_motor;

#[allow(dead_code)]
#[path = "../examples/two_mass.rs"]
mod two_mass;

#[allow(dead_code)]
#[path = "../examples/unstable_normalised.rs"]
mod unstable_normalised;

#[allow(dead_code)]
#[path = "../examples/tracking.rs"]
mod tracking;

#[test]
fn paper_gyroscope_quick() {
    let figures = paper_gyroscope::run(true).unwrap();
    paper_gyroscope::check(&figures).unwrap();
}

#[test]
fn mass_spring_damper_quick() {
    let figures = mass_spring_damper::run(true).unwrap();
    mass_spring_damper::check(&figures).unwrap();
}

#[test]
fn dc_motor_quick() {
    let figures = dc_motor::run(true).unwrap();
    dc_motor::check(&figures).unwrap();
    // The constants read back from θ̂ are those of the motor, to the accuracy
    // of θ̂ itself: each is a product or ratio of at most four entries of θ̂
    // (b = θ₄θ₂/(θ₅θ₃)), so to first order its relative error is at most four
    // times the worst of theirs; five leaves room for the second order.
    let (t, e) = (figures.truth, figures.estimate);
    let tolerance = 5.0 * dc_motor::worst_relative_error(&figures);
    for (name, truth, estimate) in [
        ("R", t.r, e.r),
        ("L", t.l, e.l),
        ("K", t.k, e.k),
        ("J", t.j, e.j),
        ("b", t.b, e.b),
    ] {
        assert!(
            approx::relative_eq!(estimate, truth, max_relative = tolerance),
            "{name}: {estimate} against {truth}"
        );
    }
}

#[test]
fn two_mass_quick() {
    let figures = two_mass::run(true).unwrap();
    two_mass::check(&figures).unwrap();
}

#[test]
fn unstable_normalised_quick_and_its_figure() {
    let figures = unstable_normalised::run(true).unwrap();
    unstable_normalised::check(&figures).unwrap();
    let dir = std::env::temp_dir().join(format!("adaptid-examples-{}", std::process::id()));
    let path = unstable_normalised::write_figure(&figures, &dir).unwrap();
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("normalised"));
    std::fs::remove_dir_all(&dir).unwrap();

    // The check is not vacuous: with the two laws' results swapped it fails.
    let mut swapped = figures.clone();
    for case in &mut swapped.cases {
        std::mem::swap(&mut case.unnormalised, &mut case.normalised);
    }
    assert!(unstable_normalised::check(&swapped).is_err());
}

#[test]
fn tracking_quick() {
    let figures = tracking::run(true).unwrap();
    tracking::check(&figures).unwrap();
    // A forgetting estimator as poor as pure least squares would be caught.
    let poor = tracking::Figures {
        forgetting: figures.pure_ls,
        ..figures
    };
    assert!(tracking::check(&poor).is_err());
}
