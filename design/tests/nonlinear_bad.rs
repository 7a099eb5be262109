//! The nonlinear checks on deliberately bad or unusual specs: a tiny torque limit shrinks
//! the certified regions drastically (with counterexamples that really violate the
//! condition), non-affine dynamics and missing controllers are reported, never a panic.

use design::nonlinear::{
    CertifiedRegion, NonlinearCheck, PitchPlant, backstepping_point, check_backstepping,
    check_sliding_mode, sliding_point,
};
use model_spec::Spec;

/// The bundled spec's text (read at run time), once per test binary.
fn bundled_text() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        model_spec::spec::bundled_spec_text().expect("the bundled spec is readable")
    })
}

const TORQUE_LINE: &str = r#"C = { unit = "N*m", range = [-5.0, 5.0]"#;

fn spec_from(text: &str) -> Spec {
    match Spec::parse("test.toml", text) {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("the modified spec must validate: {diagnostics:?}"),
    }
}

fn weak_torque_spec() -> Spec {
    assert!(bundled_text().contains(TORQUE_LINE));
    spec_from(&bundled_text().replace(TORQUE_LINE, r#"C = { unit = "N*m", range = [-0.05, 0.05]"#))
}

fn checks(spec: &Spec) -> (NonlinearCheck, NonlinearCheck) {
    match (check_backstepping(spec), check_sliding_mode(spec)) {
        (Some(bs), Some(sm)) => (bs, sm),
        other => panic!("both checks must run: {other:?}"),
    }
}

fn level(check: &NonlinearCheck) -> f64 {
    match check.certified_region {
        CertifiedRegion::SublevelSet { c, .. } => c,
        ref other => panic!("expected a sublevel set, got {other:?}"),
    }
}

#[test]
fn a_tiny_torque_limit_shrinks_the_backstepping_set_with_genuine_counterexamples() {
    let bundled = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("{diagnostics:?}"),
    };
    let (nominal, _) = checks(&bundled);
    let spec = weak_torque_spec();
    let (check, _) = checks(&spec);
    let c = level(&check);
    assert!(
        !check.holds || c < 1e-3 * level(&nominal),
        "c = {c} vs nominal {}: {}",
        level(&nominal),
        check.detail
    );
    assert!(!check.counterexamples.is_empty(), "{}", check.detail);
    let (Ok(plant), Some(gains)) = (
        PitchPlant::from_spec(&spec),
        spec.controllers.backstepping.clone(),
    ) else {
        panic!("plant and gains");
    };
    assert_eq!(plant.torque_range(), [-0.05, 0.05]);
    for counterexample in &check.counterexamples {
        let [theta, rate, z1] = [0, 1, 2].map(|i| counterexample.point[i].1);
        let point = backstepping_point(&plant, &gains, theta, rate, z1, true);
        let Ok(point) = point else {
            panic!("re-evaluation failed: {point:?}");
        };
        assert!(
            point.v2_dot >= 0.0 && (point.e1 != 0.0 || point.e2 != 0.0),
            "{point:?}"
        );
        assert!(
            point.v2 > c,
            "a counterexample inside the certified set: {point:?}"
        );
        assert!(
            point.torque.abs() == 0.05,
            "only saturation can break V̇2 < 0: {point:?}"
        );
    }
}

#[test]
fn a_tiny_torque_limit_breaks_the_reaching_condition_with_genuine_counterexamples() {
    let spec = weak_torque_spec();
    let (_, check) = checks(&spec);
    assert!(!check.holds, "{}", check.detail);
    assert!(!check.counterexamples.is_empty(), "{}", check.detail);
    let (Ok(plant), Some(gains)) = (
        PitchPlant::from_spec(&spec),
        spec.controllers.sliding_mode.clone(),
    ) else {
        panic!("plant and gains");
    };
    for counterexample in &check.counterexamples {
        let [theta, rate] = [0, 1].map(|i| counterexample.point[i].1);
        let point = sliding_point(&plant, &gains, theta, rate, true);
        let Ok(point) = point else {
            panic!("re-evaluation failed: {point:?}");
        };
        assert!(point.s.abs() > gains.sat_limit, "{point:?}");
        assert!(point.s_s_dot >= 0.0, "{point:?}");
        assert_eq!(point.s_s_dot, counterexample.value);
        assert!((-0.6..=0.6).contains(&theta) && (-6.0..=6.0).contains(&rate));
    }
}

#[test]
fn a_one_newton_metre_limit_certifies_less_than_the_whole_box() {
    // With a 1 N·m limit the reaching law cannot hold the corners of the box.
    let text = bundled_text().replace(TORQUE_LINE, r#"C = { unit = "N*m", range = [-1.0, 1.0]"#);
    let spec = spec_from(&text);
    let (_, check) = checks(&spec);
    let CertifiedRegion::Box {
        scale, layer_scale, ..
    } = check.certified_region
    else {
        panic!("expected a box, got {:?}", check.certified_region);
    };
    assert!(scale < 1.0, "{}", check.detail);
    assert_eq!(check.holds, scale > layer_scale);
    assert!(!check.counterexamples.is_empty(), "{}", check.detail);
    for counterexample in &check.counterexamples {
        // Outside the certified box.
        let [theta, rate] = [0, 1].map(|i| counterexample.point[i].1);
        assert!(
            theta.abs() > 0.6 * scale || rate.abs() > 6.0 * scale,
            "{counterexample:?}"
        );
        assert!(counterexample.value >= 0.0);
    }
}

#[test]
fn non_affine_dynamics_are_reported_not_certified() {
    let text = bundled_text().replace(
        r#"theta_dot = "f1 + f2 + g1*C""#,
        r#"theta_dot = "f1 + f2 + g1*C*cos(0.1*C/(Mb*g*L))""#,
    );
    assert_ne!(text, bundled_text());
    let spec = spec_from(&text);
    let (bs, sm) = checks(&spec);
    for check in [&bs, &sm] {
        assert!(!check.holds);
        assert!(check.detail.contains("not affine"), "{}", check.detail);
        assert_eq!(check.certified_region, CertifiedRegion::None);
        assert!(check.counterexamples.is_empty());
    }
}

#[test]
fn missing_controllers_give_none() {
    let text = bundled_text()
        .replace(
            "[controllers.backstepping]",
            "[controllers.unused_backstepping]",
        )
        .replace(
            "[controllers.sliding_mode]",
            "[controllers.unused_sliding_mode]",
        );
    match Spec::parse("test.toml", &text) {
        Ok(spec) => {
            assert!(check_backstepping(&spec).is_none());
            assert!(check_sliding_mode(&spec).is_none());
        }
        // Unknown sections may be rejected by validation; then remove them instead.
        Err(_) => {
            let cut = |text: &str, header: &str| -> String {
                let Some(start) = text.find(header) else {
                    return text.to_string();
                };
                let rest = &text[start + header.len()..];
                let end = rest
                    .find("\n[")
                    .map_or(text.len(), |i| start + header.len() + i + 1);
                format!("{}{}", &text[..start], &text[end..])
            };
            let text = cut(
                &cut(bundled_text(), "[controllers.backstepping]"),
                "[controllers.sliding_mode]",
            );
            let spec = spec_from(&text);
            assert!(check_backstepping(&spec).is_none());
            assert!(check_sliding_mode(&spec).is_none());
        }
    }
}

#[test]
fn with_torque_range_rejects_bad_limits() {
    let spec = match Spec::bundled() {
        Ok(spec) => spec,
        Err(diagnostics) => panic!("{diagnostics:?}"),
    };
    let Ok(plant) = PitchPlant::from_spec(&spec) else {
        panic!("plant");
    };
    assert!(plant.with_torque_range(1.0, -1.0).is_none());
    assert!(plant.with_torque_range(f64::NAN, 1.0).is_none());
    assert!(
        plant
            .with_torque_range(-2.0, 2.0)
            .is_some_and(|p| p.torque_range() == [-2.0, 2.0])
    );
}
