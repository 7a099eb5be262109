//! The linearized sampled loop the firmware runs, for choosing a spec's gains by hand.
//!
//! `cargo run --release -p design --example sampled_loop -- SPEC [law.gain=value ...]`
//!
//! For every pitch law the spec declares (pole placement, LQR, PID, backstepping, sliding
//! mode) it builds the closed loop at upright as the float reference and the firmware compute
//! it, linearized, with ideal (noise-free, unquantized, unbiased) sensors:
//!
//! - the plant under a zero-order hold at `Ts`, the torque of sample k applied from t_k on;
//! - the angle / gyro-bias Kalman filter with the design's gain, its accelerometer angle
//!   compensated with the model's base acceleration under the previous torque;
//! - odometry `x̂ = R·(φ̄_rel + θ̂)` and the backward-difference velocity;
//! - the law (backstepping and sliding mode with the nominal model inversion, inside the
//!   boundary layer), the position PD added after it, the integral updated after use.
//!
//! It prints the spectral radius and the dominant poles `ln(z)/Ts` nominally, the worst
//! spectral radius over the vertices of the spec's uncertainty box (plant perturbed, the
//! controller's model nominal), and the range of a loop-gain factor on the torque for which
//! the nominal loop stays stable (the gain margin). The yaw PD gets the same treatment.
//!
//! This is an aid for hand-tuning (it is how `model-spec/robots/pocket.toml` got its PID gains),
//! not a certificate: `twsbr design`'s certificates are the proofs. `law.gain=value`
//! arguments override a spec gain for a trial without editing the spec: `pid.kp`, `pid.ki`,
//! `pid.kd`, `backstepping.k1`, `.k2`, `.c1`, `sliding_mode.tau`, `.k`, `position.kp`,
//! `.kd`, `yaw.kp`, `.kd`.

use design::linalg::{Complex, eigenvalues, zoh};
use design::plant::LinearPlant;
use model_spec::Spec;
use model_spec::spec::PositionCombine;
use nalgebra::{DMatrix, DVector};

/// The loop-gain factors scanned for the gain margin, as powers of ten.
const MARGIN_SCAN: std::ops::RangeInclusive<i32> = -100..=100;

/// Every gain the analysis uses, from the spec and its design, overridable by argument.
#[derive(Clone, Debug)]
struct Gains {
    pole_placement: Option<[f64; 4]>,
    lqr: Option<[f64; 4]>,
    pid: Option<[f64; 3]>,
    backstepping: Option<[f64; 3]>,
    sliding_mode: Option<[f64; 2]>,
    position: [f64; 2],
    combine: PositionCombine,
    yaw: Option<[f64; 2]>,
    kalman: [f64; 2],
}

/// A pitch law of the analysis.
#[derive(Clone, Copy, Debug)]
enum Law {
    FullState([f64; 4]),
    Pid([f64; 3]),
    Backstepping([f64; 3]),
    SlidingMode([f64; 2]),
}

/// The plant at one parameter point, and the controller's nominal model.
struct Models {
    /// The true plant, balance subsystem [θ, θ̇, x, ẋ] under C.
    a: DMatrix<f64>,
    b: DVector<f64>,
    /// The true wheel radius.
    wheel_radius: f64,
    /// The nominal model the controller inverts and compensates with.
    a_nominal: DMatrix<f64>,
    b_nominal: DVector<f64>,
    wheel_radius_nominal: f64,
    gravity: f64,
    ts: f64,
}

/// The loop's state: plant [θ, θ̇, x, ẋ], filter θ̂, b̂, odometry x̂ and ẋ̂ of the last sample,
/// the integral, the last torque.
const N: usize = 10;

/// One sample of the linearized loop: the state after sample k from the state after k − 1.
fn step(models: &Models, law: Law, gains: &Gains, loop_gain: f64, s: &[f64; N]) -> [f64; N] {
    let (ts, g) = (models.ts, models.gravity);
    let p = [s[0], s[1], s[2], s[3]];
    let [
        theta_prev,
        bias_prev,
        x_prev,
        x_dot_prev,
        integral,
        torque_prev,
    ] = [s[4], s[5], s[6], s[7], s[8], s[9]];
    let row = |a: &DMatrix<f64>, i: usize, v: &[f64; 4]| (0..4).map(|j| a[(i, j)] * v[j]).sum();
    // The accelerometer sees the base acceleration under the torque held so far.
    let x_ddot: f64 = row(&models.a, 3, &p) + models.b[3] * loop_gain * torque_prev;
    let a_x = g * p[0] - x_ddot;
    let omega = p[1];
    let prior = theta_prev + ts * (omega - bias_prev);
    let around = [prior, omega - bias_prev, x_prev, x_dot_prev];
    let x_ddot_model: f64 = row(&models.a_nominal, 3, &around) + models.b_nominal[3] * torque_prev;
    let innovation = (a_x + x_ddot_model) / g - prior;
    let theta = prior + gains.kalman[0] * innovation;
    let bias = bias_prev + gains.kalman[1] * innovation;
    let theta_dot = omega - bias;
    // Encoders count the wheel angle relative to the body with the true radius.
    let phi = p[2] / models.wheel_radius - p[0];
    let x = models.wheel_radius_nominal * (phi + theta);
    let x_dot = (x - x_prev) / ts;
    let estimate = [theta, theta_dot, x, x_dot];
    let position = gains.position[0] * x + gains.position[1] * x_dot;
    let f: f64 = row(&models.a_nominal, 1, &estimate);
    let g1 = models.b_nominal[1];
    let combine = |law: f64| match gains.combine {
        PositionCombine::Additive => law + position,
        PositionCombine::Printed => law,
    };
    let torque = match law {
        Law::FullState(k) => -(0..4).map(|i| k[i] * estimate[i]).sum::<f64>(),
        Law::Pid([kp, ki, kd]) => kp * theta + kd * theta_dot - ki * integral + position,
        Law::Backstepping([k1, k2, c1]) => {
            let e1 = -theta;
            let e2 = k1 * e1 + c1 * integral - theta_dot;
            combine(((1.0 + c1 - k1 * k1) * e1 + (k1 + k2) * e2 - k1 * c1 * integral - f) / g1)
        }
        Law::SlidingMode([tau, k]) => {
            let (e, e_dot) = (-theta, -theta_dot);
            combine((-f + (k * (tau * e_dot + e) + e_dot) / tau) / g1)
        }
    };
    let integral_next = match law {
        Law::Pid(_) | Law::Backstepping(_) => integral - ts * theta,
        _ => 0.0,
    };
    let (ad, bd) = zoh(
        &models.a,
        &DMatrix::from_column_slice(4, 1, models.b.as_slice()),
        ts,
    )
    .expect("a finite plant discretizes");
    let mut next = [0.0; N];
    for i in 0..4 {
        next[i] = row(&ad, i, &p) + bd[(i, 0)] * loop_gain * torque;
    }
    next[4..].copy_from_slice(&[theta, bias, x, x_dot, integral_next, torque]);
    next
}

/// The closed-loop matrix, column by column from the (linear) step on unit vectors.
fn closed_loop(models: &Models, law: Law, gains: &Gains, loop_gain: f64) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(N, N);
    for j in 0..N {
        let mut unit = [0.0; N];
        unit[j] = 1.0;
        let column = step(models, law, gains, loop_gain, &unit);
        for i in 0..N {
            m[(i, j)] = column[i];
        }
    }
    m
}

/// How close to z = 1 an eigenvalue counts as the conserved mode of a pitch integral.
const CONSERVED_TOLERANCE: f64 = 1e-7;

/// The spectral radius without the conserved mode at z = 1: with the position loop closed,
/// the integral of the pitch is a function of the plant's state (θ̈ and ẍ are both affine in
/// the torque, so a combination of θ̇ and ẋ integrates θ alone), so a law with a pitch
/// integral (PID, backstepping) always has an eigenvalue at exactly 1 and converges to a
/// line of equilibria; `twsbr design`'s PID certificate says the same.
fn radius(poles: &[Complex<f64>]) -> f64 {
    poles
        .iter()
        .filter(|z| (*z - Complex::new(1.0, 0.0)).norm() > CONSERVED_TOLERANCE)
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// Whether the loop has the conserved mode at z = 1.
fn conserved(poles: &[Complex<f64>]) -> bool {
    poles
        .iter()
        .any(|z| (*z - Complex::new(1.0, 0.0)).norm() <= CONSERVED_TOLERANCE)
}

/// The slowest poles as ln(z)/Ts (the four of largest modulus, one of each conjugate pair).
fn dominant(poles: &[Complex<f64>], ts: f64) -> String {
    let mut sorted: Vec<Complex<f64>> = poles
        .iter()
        .copied()
        .filter(|z| z.im >= 0.0 && (*z - Complex::new(1.0, 0.0)).norm() > CONSERVED_TOLERANCE)
        .collect();
    sorted.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    sorted
        .iter()
        .take(4)
        .map(|z| {
            let s = z.ln() / ts;
            if s.im.abs() < 1e-9 {
                format!("{:.2}", s.re)
            } else {
                format!("{:.2}±{:.2}j", s.re, s.im)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The stable range of the loop-gain factor around 1, or None when 1 itself is unstable.
fn gain_margin(stable: impl Fn(f64) -> bool) -> Option<(f64, f64)> {
    if !stable(1.0) {
        return None;
    }
    let factor = |i: i32| 10f64.powf(f64::from(i) / 100.0);
    let low = (*MARGIN_SCAN.start()..=0)
        .rev()
        .take_while(|&i| stable(factor(i)))
        .last()
        .map_or(1.0, factor);
    let high = (0..=*MARGIN_SCAN.end())
        .take_while(|&i| stable(factor(i)))
        .last()
        .map_or(1.0, factor);
    Some((low, high))
}

fn parameter_vertices(spec: &Spec) -> Vec<Vec<(String, f64)>> {
    let mut vertices = vec![Vec::new()];
    for (name, parameter) in &spec.parameters {
        if let Some(spread) = parameter.uncertainty {
            vertices = vertices
                .into_iter()
                .flat_map(|vertex: Vec<(String, f64)>| {
                    [-1.0, 1.0].map(|level| {
                        let mut next = vertex.clone();
                        next.push((name.clone(), parameter.value + level * spread));
                        next
                    })
                })
                .collect();
        }
    }
    vertices
}

fn balance(spec: &Spec, parameter: &dyn Fn(&str) -> Option<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let plant = LinearPlant::upright_with(spec, parameter)
        .expect("a validated spec linearizes")
        .subsystem(&spec.balance_subsystem());
    (plant.a, plant.b.column(0).into_owned())
}

fn gains_of(spec: &Spec, overrides: &[(String, f64)]) -> Gains {
    let report = design::design(spec);
    if spec
        .controllers
        .position
        .as_ref()
        .is_some_and(|p| !p.own.is_empty())
    {
        eprintln!(
            "note: some laws have position gains of their own; this example runs every law with the shared ones (0 when there are none)"
        );
    }
    let four = |k: &[f64]| <[f64; 4]>::try_from(k).ok();
    let c = &spec.controllers;
    let mut gains = Gains {
        pole_placement: report
            .controllers
            .pole_placement
            .as_ref()
            .and_then(|d| four(&d.k)),
        lqr: report
            .controllers
            .lqr
            .as_ref()
            .and_then(|d| four(&d.k_discrete)),
        pid: c.pid.as_ref().map(|p| [p.kp, p.ki, p.kd]),
        backstepping: c.backstepping.as_ref().map(|b| [b.k1, b.k2, b.c1]),
        sliding_mode: c.sliding_mode.as_ref().map(|s| [s.tau, s.k]),
        // One position PD for every law: the shared gains (this example predates laws with
        // position gains of their own, and says so below when the spec has them).
        position: c
            .position
            .as_ref()
            .and_then(|p| p.shared)
            .map_or([0.0, 0.0], |g| [g.kp, g.kd]),
        combine: c
            .position
            .as_ref()
            .map_or(PositionCombine::Additive, |p| p.combine),
        yaw: c.yaw.as_ref().map(|y| [y.kp, y.kd]),
        kalman: report
            .kalman
            .as_ref()
            .and_then(|k| <[f64; 2]>::try_from(k.gain.as_slice()).ok())
            .expect("the spec's Kalman filter designs"),
    };
    for (name, value) in overrides {
        let slot = match name.as_str() {
            "pid.kp" => gains.pid.as_mut().map(|g| &mut g[0]),
            "pid.ki" => gains.pid.as_mut().map(|g| &mut g[1]),
            "pid.kd" => gains.pid.as_mut().map(|g| &mut g[2]),
            "backstepping.k1" => gains.backstepping.as_mut().map(|g| &mut g[0]),
            "backstepping.k2" => gains.backstepping.as_mut().map(|g| &mut g[1]),
            "backstepping.c1" => gains.backstepping.as_mut().map(|g| &mut g[2]),
            "sliding_mode.tau" => gains.sliding_mode.as_mut().map(|g| &mut g[0]),
            "sliding_mode.k" => gains.sliding_mode.as_mut().map(|g| &mut g[1]),
            "position.kp" => Some(&mut gains.position[0]),
            "position.kd" => Some(&mut gains.position[1]),
            "yaw.kp" => gains.yaw.as_mut().map(|g| &mut g[0]),
            "yaw.kd" => gains.yaw.as_mut().map(|g| &mut g[1]),
            _ => None,
        };
        match slot {
            Some(slot) => *slot = *value,
            None => eprintln!("warning: {name} is not a gain this spec declares; ignored"),
        }
    }
    gains
}

/// The yaw loop [δ, δ̇, δ̂ of the last sample]: Cd = −kp·δ̂ − kd·(δ̂ − δ̂_prev)/Ts.
fn yaw_loop(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    gains: [f64; 2],
    ts: f64,
    gain: f64,
) -> DMatrix<f64> {
    let (ad, bd) = zoh(a, b, ts).expect("a finite plant discretizes");
    let mut m = DMatrix::zeros(3, 3);
    for j in 0..3 {
        let mut s = [0.0; 3];
        s[j] = 1.0;
        let delta = s[0];
        let torque = -gains[0] * delta - gains[1] * (delta - s[2]) / ts;
        for i in 0..2 {
            m[(i, j)] = ad[(i, 0)] * s[0] + ad[(i, 1)] * s[1] + bd[(i, 0)] * gain * torque;
        }
        m[(2, j)] = delta;
    }
    m
}

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: sampled_loop SPEC [law.gain=value ...]");
        std::process::exit(2);
    };
    let spec = Spec::load(std::path::Path::new(&path)).unwrap_or_else(|diagnostics| {
        eprintln!("{diagnostics}");
        std::process::exit(2);
    });
    let overrides: Vec<(String, f64)> = args
        .map(|arg| {
            let parsed = arg
                .split_once('=')
                .and_then(|(name, value)| Some((name.to_string(), value.parse().ok()?)));
            parsed.unwrap_or_else(|| {
                eprintln!("error: `{arg}` is not law.gain=value");
                std::process::exit(2);
            })
        })
        .collect();
    let gains = gains_of(&spec, &overrides);
    let ts = spec.target.sample_time;
    let gravity = spec.parameter("g").expect("g is a required parameter");
    let nominal = |name: &str| spec.parameter(name);
    let (a_nominal, b_nominal) = balance(&spec, &nominal);
    let wheel_radius_nominal = spec.parameter("R").expect("R is a required parameter");
    let models_at = |point: &[(String, f64)]| {
        let value = |name: &str| {
            point
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, v)| *v)
                .or_else(|| spec.parameter(name))
        };
        let (a, b) = balance(&spec, &value);
        Models {
            a,
            b,
            wheel_radius: value("R").unwrap_or(wheel_radius_nominal),
            a_nominal: a_nominal.clone(),
            b_nominal: b_nominal.clone(),
            wheel_radius_nominal,
            gravity,
            ts,
        }
    };
    let nominal_models = models_at(&[]);
    let vertices: Vec<Models> = parameter_vertices(&spec)
        .iter()
        .map(|point| models_at(point))
        .collect();
    println!("sampled loop of {path} at Ts = {ts} s (ideal sensors, linearized at upright)");
    println!(
        "position PD kp = {}, kd = {} ({:?}); Kalman L = {:?}",
        gains.position[0], gains.position[1], gains.combine, gains.kalman
    );
    let laws = [
        ("pole_placement", gains.pole_placement.map(Law::FullState)),
        ("lqr", gains.lqr.map(Law::FullState)),
        ("pid", gains.pid.map(Law::Pid)),
        ("backstepping", gains.backstepping.map(Law::Backstepping)),
        ("sliding_mode", gains.sliding_mode.map(Law::SlidingMode)),
    ];
    for (name, law) in laws {
        let Some(law) = law else { continue };
        let spectral = |models: &Models, gain: f64| {
            eigenvalues(&closed_loop(models, law, &gains, gain)).expect("finite loop")
        };
        let poles = spectral(&nominal_models, 1.0);
        let worst = vertices
            .iter()
            .map(|models| radius(&spectral(models, 1.0)))
            .fold(0.0, f64::max);
        let margin = gain_margin(|gain| radius(&spectral(&nominal_models, gain)) < 1.0);
        println!(
            "{name:>14}: {law:?}\n{:>16}spectral radius {:.6} nominal{}, {:.6} worst of {} vertices; \
             gain margin {}\n{:>16}slowest poles ln(z)/Ts: {}",
            "",
            radius(&poles),
            if conserved(&poles) {
                " (and the conserved mode at z = 1)"
            } else {
                ""
            },
            worst,
            vertices.len(),
            margin.map_or("none (unstable)".into(), |(low, high)| format!(
                "[{low:.3}, {high:.3}]"
            )),
            "",
            dominant(&poles, ts),
        );
    }
    if let (Some(yaw), Some(subsystem)) = (gains.yaw, spec.yaw_subsystem()) {
        let plant = LinearPlant::upright_with(&spec, &nominal)
            .expect("a validated spec linearizes")
            .subsystem(&subsystem);
        let poles =
            |gain| eigenvalues(&yaw_loop(&plant.a, &plant.b, yaw, ts, gain)).expect("finite");
        let margin = gain_margin(|gain| radius(&poles(gain)) < 1.0);
        println!(
            "{:>14}: kp = {}, kd = {}\n{:>16}spectral radius {:.6}; gain margin {}\n{:>16}poles ln(z)/Ts: {}",
            "yaw",
            yaw[0],
            yaw[1],
            "",
            radius(&poles(1.0)),
            margin.map_or("none (unstable)".into(), |(low, high)| format!(
                "[{low:.3}, {high:.3}]"
            )),
            "",
            dominant(&poles(1.0), ts),
        );
    }
}
