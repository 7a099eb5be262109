//! `<law>.ultimate_bound` on the bundled robot with the sensors' quantization as the error
//! sources: the ℓ₁ sums against the impulse responses simulated sample by sample, the line
//! of equilibria of PID (its pitch bounded, its position not), and a source the loop does
//! not have refused with its name.

use std::path::Path;

use design::implemented::ultimate::{ErrorSource, sensor_quantization, ultimate_bound};
use design::implemented::{ImplementedLoop, LoopGains, PitchLaw, Scope};
use model_spec::Spec;
use nalgebra::DVector;

fn bundled() -> (Spec, LoopGains) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../model-spec/robots/asac2011.toml");
    let spec = Spec::load(&path).unwrap_or_else(|d| panic!("the bundled spec validates:\n{d}"));
    let report = design::design(&spec);
    let kalman = report.kalman.as_ref().expect("a Kalman design");
    let gains = design::loop_gains(kalman, report.controllers.pole_placement.as_ref());
    (spec, gains)
}

/// The pitch's impulse response to a unit error at `at`, simulated for `samples` samples
/// on the linearized loop, summed in absolute value: a lower bound of its ℓ₁ norm.
fn simulated_l1(spec: &Spec, gains: &LoopGains, law: PitchLaw, at: &str, samples: usize) -> f64 {
    let built = ImplementedLoop::build(spec, gains, law, Scope::Full).expect("the loop builds");
    let linear = built
        .program
        .linearize_with_errors(&[at], false)
        .expect("it linearizes");
    let n = linear.n;
    let next = linear.next_without_saturation();
    let a = next.columns(0, n).into_owned();
    let theta = built.program.state_index("theta").expect("a pitch state");
    let mut state: DVector<f64> = next.column(n).into_owned();
    let mut sum = 0.0;
    for _ in 0..samples {
        sum += state[theta].abs();
        state = &a * &state;
    }
    sum
}

#[test]
fn each_sources_share_is_its_bound_times_the_simulated_l1_norm_of_its_impulse_response() {
    let (spec, gains) = bundled();
    let sources = sensor_quantization(&spec);
    assert!(sources.len() >= 4, "{sources:?}");
    for law in [PitchLaw::PolePlacement, PitchLaw::SlidingMode] {
        let bound = ultimate_bound(&spec, &gains, law, &sources);
        assert!(bound.certificate.holds, "{}", bound.certificate.detail);
        let theta = bound.theta.expect("a pitch bound");
        assert_eq!(bound.certificate.theta_bound_deg, Some(theta.to_degrees()));
        let mut total = 0.0;
        for (source, (name, share)) in sources.iter().zip(&bound.theta_contributions) {
            assert_eq!(&source.name, name);
            // The response decays at the loop's slowest rate (ρ ≈ 0.995 per sample), so
            // 20 000 samples leave nothing a relative 1e-6 would see.
            let simulated = source.bound * simulated_l1(&spec, &gains, law, &source.at, 20_000);
            assert!(
                *share >= simulated && *share <= simulated * (1.0 + 1e-6) + 1e-15,
                "{law:?} {name}: share {share:e} against simulated {simulated:e}"
            );
            total += share;
        }
        assert!((total - theta).abs() <= 1e-12 * theta, "{total} vs {theta}");
    }
}

#[test]
fn pids_pitch_is_bounded_but_an_error_on_its_integral_moves_it_along_its_line() {
    let (spec, gains) = bundled();
    let integral = [ErrorSource {
        name: "pid.state integral".into(),
        at: "@z".into(),
        bound: 1e-6,
    }];
    let bound = ultimate_bound(&spec, &gains, PitchLaw::Pid, &integral);
    // The pitch and the torque do not see the line; the position does.
    assert!(
        bound.theta.is_some_and(|t| t > 0.0),
        "{}",
        bound.certificate.detail
    );
    assert!(bound.torque.is_some(), "{}", bound.certificate.detail);
    assert_eq!(bound.x, None, "{}", bound.certificate.detail);
    assert!(!bound.certificate.holds);
    assert!(
        bound.certificate.detail.contains("line of equilibria"),
        "{}",
        bound.certificate.detail
    );
}

#[test]
fn a_source_the_loop_does_not_have_is_refused_by_name() {
    let (spec, gains) = bundled();
    let stray = [ErrorSource {
        name: "stray.output".into(),
        at: "@no_such_signal".into(),
        bound: 1e-3,
    }];
    let bound = ultimate_bound(&spec, &gains, PitchLaw::PolePlacement, &stray);
    assert!(!bound.certificate.holds);
    assert!(
        bound.certificate.detail.contains("stray.output")
            && bound.certificate.detail.contains("@no_such_signal"),
        "{}",
        bound.certificate.detail
    );
}
