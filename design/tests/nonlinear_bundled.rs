//! The nonlinear certificates on the bundled spec: both hold on a non-trivial region, and
//! the region they certify really satisfies the condition at random points (soundness
//! spot checks in `f64`, on the spec's own expression of the pitch acceleration).

use std::time::Instant;

use design::nonlinear::{
    CertifiedRegion, NonlinearCheck, PitchPlant, backstepping_point, check_backstepping,
    check_sliding_mode, sliding_point,
};
use model_spec::Spec;
use model_spec::spec::{Backstepping, SlidingMode};

/// A deterministic generator of uniform numbers in [0, 1) (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn symmetric(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

struct Bundled {
    plant: PitchPlant,
    backstepping: Backstepping,
    sliding: SlidingMode,
    bs_check: NonlinearCheck,
    sm_check: NonlinearCheck,
}

fn bundled() -> Bundled {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the bundled spec must validate: {diagnostics:?}"),
    };
    let plant = match PitchPlant::from_spec(&spec) {
        Ok(plant) => plant,
        Err(reason) => panic!("the pitch plant must extract: {reason}"),
    };
    let (Some(backstepping), Some(sliding)) = (
        spec.controllers.backstepping.clone(),
        spec.controllers.sliding_mode.clone(),
    ) else {
        panic!("the bundled spec declares both nonlinear controllers");
    };
    let (Some(bs_check), Some(sm_check)) = (check_backstepping(&spec), check_sliding_mode(&spec))
    else {
        panic!("both checks must run on the bundled spec");
    };
    Bundled {
        plant,
        backstepping,
        sliding,
        bs_check,
        sm_check,
    }
}

#[test]
fn the_pitch_plant_matches_the_linearization() {
    let b = bundled();
    // ∂f/∂θ at upright is A21 = 73.61502, g(0) is B2 = -16.99083 (shared/notes/model.md).
    let h = 1e-6;
    let slope = (b.plant.drift(h, 0.0).unwrap_or(f64::NAN)
        - b.plant.drift(-h, 0.0).unwrap_or(f64::NAN))
        / (2.0 * h);
    assert!((slope - 73.61502).abs() < 1e-4, "∂f/∂θ = {slope}");
    let gain = b.plant.input_gain(0.0, 0.0).unwrap_or(f64::NAN);
    assert!((gain + 16.99083).abs() < 1e-4, "g(0) = {gain}");
    assert_eq!(b.plant.torque_range(), [-5.0, 5.0]);
    assert!(
        b.plant.affinity().contains("symbolic"),
        "{}",
        b.plant.affinity()
    );
}

#[test]
fn backstepping_holds_on_a_non_trivial_sublevel_set() {
    let b = bundled();
    let check = &b.bs_check;
    assert!(check.holds, "{}", check.detail);
    let CertifiedRegion::SublevelSet {
        c,
        theta0_max,
        c_region,
    } = check.certified_region
    else {
        panic!("expected a sublevel set, got {:?}", check.certified_region);
    };
    // The sublevel set reaching the declared |θ̇| ≤ 6 rad/s is c = 36/(2·300.1).
    assert!(
        (c_region - 36.0 / 600.2).abs() < 1e-9,
        "c_region = {c_region}"
    );
    // Saturation makes V̇2 > 0 somewhere from about c = 0.053 on (the counterexamples).
    assert!(c > 0.045 && c < 0.0535, "c = {c}");
    let expected_theta0 = (2.0 * c / (1.0 + 17.0_f64 * 17.0)).sqrt();
    assert!((theta0_max - expected_theta0).abs() < 1e-9);
    assert!(
        theta0_max.to_degrees() > 1.0,
        "θ0 = {}°",
        theta0_max.to_degrees()
    );
    assert!(check.margin < 0.0, "margin {}", check.margin);
    assert!(check.cells_checked > 100);
    assert!(check.detail.contains("LaSalle"), "{}", check.detail);
    assert!(
        check.detail.contains("negative semidefinite"),
        "{}",
        check.detail
    );
}

#[test]
fn backstepping_counterexamples_beyond_the_certified_set_are_genuine() {
    let b = bundled();
    let CertifiedRegion::SublevelSet { c, .. } = b.bs_check.certified_region else {
        panic!("expected a sublevel set");
    };
    assert!(
        !b.bs_check.counterexamples.is_empty(),
        "{}",
        b.bs_check.detail
    );
    for counterexample in &b.bs_check.counterexamples {
        let names: Vec<&str> = counterexample
            .point
            .iter()
            .map(|(n, _)| n.as_str())
            .collect();
        assert_eq!(names, ["theta", "theta_dot", "z1"]);
        let [theta, rate, z1] = [0, 1, 2].map(|i| counterexample.point[i].1);
        let point = backstepping_point(&b.plant, &b.backstepping, theta, rate, z1, true);
        let Ok(point) = point else {
            panic!("re-evaluation failed: {point:?}");
        };
        assert!(point.v2_dot >= 0.0, "{point:?}");
        assert_eq!(point.v2_dot, counterexample.value);
        assert!(point.e1 != 0.0 || point.e2 != 0.0);
        // It must lie outside the certified set, and the torque must be saturated there.
        assert!(point.v2 > c, "counterexample inside Ω_c: {point:?}");
        assert!(point.torque.abs() == 5.0, "{point:?}");
        assert!((-0.6..=0.6).contains(&theta) && (-6.0..=6.0).contains(&rate));
    }
}

#[test]
fn backstepping_certificate_is_sound_at_random_points() {
    let b = bundled();
    let CertifiedRegion::SublevelSet { c, .. } = b.bs_check.certified_region else {
        panic!("expected a sublevel set");
    };
    let Backstepping { k1, c1, .. } = b.backstepping;
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut saturated = 0;
    let mut checked = 0;
    for i in 0..6000 {
        // A random direction, and a radius biased to the boundary where saturation occurs.
        let (u, v, w) = (rng.symmetric(), rng.symmetric(), rng.symmetric());
        let norm = (u * u + v * v + w * w).sqrt();
        if !(1e-3..=1.0).contains(&norm) {
            continue;
        }
        let radius = if i % 2 == 0 {
            rng.next()
        } else {
            0.9 + 0.1 * rng.next()
        };
        let scale = radius / norm;
        let e1 = (2.0 * c).sqrt() * u * scale;
        let e2 = (2.0 * c).sqrt() * v * scale;
        let z1 = (2.0 * c / c1).sqrt() * w * scale;
        let (theta, rate) = (-e1, k1 * e1 + c1 * z1 - e2);
        let point = backstepping_point(&b.plant, &b.backstepping, theta, rate, z1, true);
        let Ok(point) = point else {
            panic!("evaluation failed: {point:?}");
        };
        if point.v2 > c {
            continue;
        }
        checked += 1;
        if point.torque != point.torque_demand {
            saturated += 1;
        }
        let e_sq = point.e1 * point.e1 + point.e2 * point.e2;
        assert!(
            point.v2_dot < 0.0 && point.v2_dot <= b.bs_check.margin * e_sq + 1e-12,
            "V̇2 = {} at {point:?}",
            point.v2_dot
        );
        assert!((-0.6..=0.6).contains(&theta) && (-6.0..=6.0).contains(&rate));
    }
    assert!(checked > 2000, "{checked}");
    assert!(saturated > 0, "the certified set reaches the torque limit");
    // On the z1 axis (e1 = e2 = 0) V̇2 vanishes: the LaSalle case.
    for z1 in [-0.09, -0.02, 0.05, 0.09] {
        let point = backstepping_point(&b.plant, &b.backstepping, 0.0, c1 * z1, z1, true);
        let Ok(point) = point else {
            panic!("evaluation failed: {point:?}");
        };
        assert!(point.v2_dot.abs() <= 1e-12, "{point:?}");
    }
}

#[test]
fn sliding_mode_holds_on_the_whole_declared_box() {
    let b = bundled();
    let check = &b.sm_check;
    assert!(check.holds, "{}", check.detail);
    let CertifiedRegion::Box {
        scale,
        theta,
        theta_dot,
        layer_scale,
    } = check.certified_region
    else {
        panic!("expected a box, got {:?}", check.certified_region);
    };
    assert_eq!(scale, 1.0);
    assert_eq!(theta, [-0.6, 0.6]);
    assert_eq!(theta_dot, [-6.0, 6.0]);
    // max |S| = 0.21·6 + 0.6 = 1.86 over the box, so the layer |S| ≤ 0.4 fills s < 0.215.
    assert!((layer_scale - 0.4 / 1.86).abs() < 1e-12);
    assert!(check.margin < 0.0);
    assert!(check.counterexamples.is_empty());
    assert!(check.cells_checked > 0);
}

#[test]
fn sliding_mode_certificate_is_sound_at_random_points() {
    let b = bundled();
    let SlidingMode { sat_limit, .. } = b.sliding;
    let mut rng = Rng(0x0123_4567_89AB_CDEF);
    let mut checked = 0;
    let mut saturated = 0;
    for _ in 0..20000 {
        let (theta, rate) = (0.6 * rng.symmetric(), 6.0 * rng.symmetric());
        let point = sliding_point(&b.plant, &b.sliding, theta, rate, true);
        let Ok(point) = point else {
            panic!("evaluation failed: {point:?}");
        };
        if point.s.abs() <= sat_limit {
            continue;
        }
        checked += 1;
        if point.torque != point.torque_demand {
            saturated += 1;
        }
        assert!(
            point.s_s_dot < 0.0 && point.s_s_dot <= b.sm_check.margin + 1e-12,
            "{point:?}"
        );
    }
    assert!(checked > 5000, "{checked}");
    assert!(saturated > 0, "the declared box reaches the torque limit");
}

#[test]
fn both_checks_are_fast() {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("{diagnostics:?}"),
    };
    let start = Instant::now();
    let results = [check_backstepping(&spec), check_sliding_mode(&spec)];
    let elapsed = start.elapsed();
    assert!(results.iter().all(|r| r.as_ref().is_some_and(|c| c.holds)));
    // The design budget is about 150 ms per check in release; debug builds are far slower.
    if !cfg!(debug_assertions) {
        assert!(elapsed.as_millis() < 600, "{elapsed:?}");
    }
}
