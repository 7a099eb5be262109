//! `<law>.ultimate_bound` on the bundled robot with the sensors' quantization as the error
//! sources: the ℓ₁ sums against the impulse responses simulated sample by sample, the line
//! of equilibria of PID (its pitch bounded, its position not), a source the loop does not
//! have refused with its name, and the steady deviation of any signal or memory
//! (`ErrorResponse::deviation`) against the same simulation.

use std::path::Path;

use design::implemented::ultimate::{
    ErrorResponse, ErrorSource, sensor_quantization, ultimate_bound,
};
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
    simulated_point_l1(spec, gains, law, "theta", at, samples)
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

/// A signal's or memory's impulse response to a unit error at `at`, simulated on the
/// linearized loop for `samples` samples and summed in absolute value.
fn simulated_point_l1(
    spec: &Spec,
    gains: &LoopGains,
    law: PitchLaw,
    point: &str,
    at: &str,
    samples: usize,
) -> f64 {
    let built = ImplementedLoop::build(spec, gains, law, Scope::Full).expect("the loop builds");
    let linear = built
        .program
        .linearize_with_errors(&[at], false)
        .expect("it linearizes");
    let n = linear.n;
    let next = linear.next_without_saturation();
    let a = next.columns(0, n).into_owned();
    // The point as a row over [ξ; e]: a memory's unit row, or a signal's linearization.
    let row = match built.program.state_index(point) {
        Some(index) => {
            let mut row = nalgebra::DMatrix::zeros(1, n + 1);
            row[(0, index)] = 1.0;
            row
        }
        None => linear.without_saturation(linear.signal_row(point).expect("a signal")),
    };
    // y(0) = d·e(0); then y(k) = c·ξ(k) with ξ(1) = E.
    let mut sum = row[(0, n)].abs();
    let mut state: DVector<f64> = next.column(n).into_owned();
    let c = row.columns(0, n).into_owned();
    for _ in 0..samples {
        sum += (&c * &state)[(0, 0)].abs();
        state = &a * &state;
    }
    sum
}

#[test]
fn a_points_steady_deviation_is_the_sum_of_its_simulated_impulse_responses() {
    let (spec, gains) = bundled();
    let sources = sensor_quantization(&spec);
    let law = PitchLaw::PolePlacement;
    let response = ErrorResponse::new(&spec, &gains, law, &sources).expect("it linearizes");
    // The pitch's deviation is the certificate's pitch bound.
    let theta = response.deviation("theta", &sources).expect("a pitch");
    let bound = ultimate_bound(&spec, &gains, law, &sources);
    assert_eq!(theta.bound, bound.theta);
    assert_eq!(theta.upright, 0.0);
    // A memory (the filter's held pitch) and a signal that reads gravity upright.
    for point in ["@theta_hat", "@accel_z", "@total"] {
        let deviation = response.deviation(point, &sources).expect("a point");
        let simulated: f64 = sources
            .iter()
            .map(|s| s.bound * simulated_point_l1(&spec, &gains, law, point, &s.at, 20_000))
            .sum();
        let bound = deviation.bound.expect("bounded");
        assert!(
            bound >= simulated && bound <= simulated * (1.0 + 1e-6) + 1e-15,
            "{point}: {bound:e} against the simulated {simulated:e}"
        );
        if point == "@accel_z" {
            let g = spec.parameter("g").expect("gravity");
            assert!((deviation.upright - g).abs() < 1e-9, "{deviation:?}");
        }
    }
    // Another set of sources than the loop was built with, and a point it lacks.
    assert!(response.deviation("theta", &sources[1..]).is_err());
    assert!(response.deviation("@no_such_point", &sources).is_err());
}
