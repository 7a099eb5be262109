//! The firmware's sample step, written as a [`LoopProgram`] from the spec and the design.
//!
//! Every line mirrors `codegen/src/firmware.rs` (the modules) and `codegen/src/balancer/`
//! (how they are wired), in real arithmetic and with ideal sensors (no noise, bias or
//! quantization; the encoders count exactly), balancing at the origin (θ_ref = 0,
//! x_ref = 0, δ_ref = 0). Per sample, in order:
//!
//! 1. the sensors at t_k: the gyro reads its state; the accelerometer at the axle reads
//!    `a_x = g·sinθ − ẍ·cosθ`, `a_z = g·cosθ + ẍ·sinθ`, with ẍ the spec's `x_dot` equation
//!    under the inputs held over the last sample (verify's timing);
//! 2. the Kalman filter: `θ⁻ = θ̂ + Ts·(ω − b̂)`, the compensation
//!    `ẍ̂ = F_ẋ(θ⁻, ω − b̂, C_prev)` (nominal parameters, C_prev the total torque commanded
//!    last sample), `θ_acc = atan2(a_x + ẍ̂·cosθ⁻, max(a_z − ẍ̂·sinθ⁻, floor))`, the update
//!    with the design's gain, `θ̇̂ = ω − b̂⁺`;
//! 3. odometry from the encoders (relative to the body) with the *estimated* pitch,
//!    `x̂ = R·(φ_rel + θ̂)`, and one-sample differences for the rates; then, when the spec
//!    has one, the accelerometer-bias observer, whose corrected pitch the laws see;
//! 4. the pitch law (pole placement with its clamped position part; PID with its
//!    integrator; backstepping with its integrator and the spec's f, g inversion; sliding
//!    mode), then the position PD added after it (`combine = "additive"`), then the yaw PD
//!    and the wheel split with the wheel torque limits;
//! 5. the plant over `[t_k, t_k+1)` under the applied torques; the memories
//!    (`torque_prev`, `x_prev`, `delta_prev`, the filter's θ̂ and b̂, the integrators) take
//!    their new values.
//!
//! The plant may be given other parameters than the controller (the robust certificate's
//! vertices): the controller always uses the nominal ones, as the firmware does.
//!
//! The limits that are firmware constants rather than spec entries today are
//! [`FirmwareLimits`]; the root test `implemented_loop_matches_the_firmware` holds them
//! equal to the ones codegen writes.

use model_spec::Spec;
use model_spec::expr::{Expr, Func};
use model_spec::interval::Interval;
use model_spec::spec::AccelBiasObserver;

use super::program::{Clamp, ClampKind, LoopProgram, LoopState, SampledPlant, Signal, Update};
use super::{ImplementedError, PitchLaw, Scope};
use crate::plant::LinearPlant;
use crate::rigorous::interval_matrix::{IntervalMatrix, is_exact_zero};

/// The firmware's limits that the loop's clamps use, from the spec's entries (each with
/// its documented, derived default in `model_spec::spec::defaults`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FirmwareLimits {
    /// The floor on the compensated up-axis acceleration, m/s² (`estimator.accel_z_floor`).
    pub accel_z_floor: f64,
    /// The largest heading error the yaw PD acts on, rad (`commands.max_heading_error`).
    pub yaw_error: f64,
    /// The clamp on the backstepping integral z1, rad·s
    /// (`controllers.backstepping.integral_limit`; 0 when the law is not declared).
    pub backstepping_integral: f64,
    /// The clamp on the PID integral, rad·s (`controllers.pid.integral_limit`; 0 when the
    /// law is not declared).
    pub pid_integral: f64,
    /// The clamp on the gyro-bias estimate, rad/s (`estimator.bias_limit`).
    pub gyro_bias: f64,
}

impl FirmwareLimits {
    /// The limits the firmware of this spec uses.
    pub fn of(spec: &Spec) -> FirmwareLimits {
        let controllers = &spec.controllers;
        FirmwareLimits {
            accel_z_floor: spec.estimator.accel_z_floor,
            yaw_error: spec.commands.max_heading_error,
            backstepping_integral: controllers
                .backstepping
                .as_ref()
                .map_or(0.0, |b| b.integral_limit),
            pid_integral: controllers.pid.as_ref().map_or(0.0, |p| p.integral_limit),
            gyro_bias: spec.estimator.bias_limit,
        }
    }
}

/// The ZOH enclosure block by block: the states split into the connected components of
/// A's exactly-nonzero entries, each discretized with the inputs that reach it, so that the
/// decoupling (yaw from balance) stays exact zeros in the enclosure (one exponential of the
/// whole would spread its remainder bound over every entry).
fn structured_zoh_enclosure(
    a: &IntervalMatrix,
    b: &IntervalMatrix,
    ts: f64,
) -> Result<(IntervalMatrix, IntervalMatrix), String> {
    let (n, m) = (a.nrows(), b.ncols());
    let pattern =
        nalgebra::DMatrix::from_fn(
            n,
            n,
            |i, j| {
                if is_exact_zero(a.get(i, j)) { 0.0 } else { 1.0 }
            },
        );
    let mut ad = IntervalMatrix::zeros(n, n);
    let mut bd = IntervalMatrix::zeros(n, m);
    for states in super::certify::decoupled_blocks(&[&pattern]) {
        let inputs: Vec<usize> = (0..m)
            .filter(|&j| states.iter().any(|&i| !is_exact_zero(b.get(i, j))))
            .collect();
        let (block_ad, block_bd) = crate::rigorous::expm::zoh_enclosure(
            &a.select(&states, &states),
            &b.select(&states, &inputs),
            ts,
        )
        .map_err(|error| error.to_string())?;
        for (r, &i) in states.iter().enumerate() {
            for (c, &j) in states.iter().enumerate() {
                ad.set(i, j, block_ad.get(r, c));
            }
            for (c, &j) in inputs.iter().enumerate() {
                bd.set(i, j, block_bd.get(r, c));
            }
        }
    }
    Ok((ad, bd))
}

/// The gains the loop uses that the design computes (the others are spec entries).
#[derive(Clone, Debug, PartialEq)]
pub struct LoopGains {
    /// The Kalman filter's measurement-update gain `[L_θ, L_b]`.
    pub kalman: [f64; 2],
    /// The pole-placement gain on `[θ, θ̇, x, ẋ]`, `u = −K·x`, when designed.
    pub pole_placement: Option<Vec<f64>>,
}

/// The signal of the total torque command, where the rigorous reduction opens the loop: the
/// integral and the position only reach the rest of the step through it.
pub const TOTAL_TORQUE: &str = "@total";

fn var(name: &str) -> Expr {
    Expr::var(name)
}

fn num(value: f64) -> Expr {
    Expr::num(value)
}

fn add(a: Expr, b: Expr) -> Expr {
    Expr::add(a, b)
}

fn sub(a: Expr, b: Expr) -> Expr {
    Expr::sub(a, b)
}

fn mul(a: Expr, b: Expr) -> Expr {
    Expr::mul(a, b)
}

fn scaled(k: f64, e: Expr) -> Expr {
    Expr::mul(num(k), e)
}

fn sin(e: Expr) -> Expr {
    Expr::call(Func::Sin, vec![e])
}

fn cos(e: Expr) -> Expr {
    Expr::call(Func::Cos, vec![e])
}

/// The signals and states being written.
struct Writer {
    states: Vec<LoopState>,
    signals: Vec<Signal>,
}

impl Writer {
    fn signal(&mut self, name: &str, expr: Expr, clamp: Option<Clamp>, doc: &str) -> Expr {
        self.signals.push(Signal {
            name: name.into(),
            expr: expr.simplify(),
            clamp,
            doc: doc.into(),
        });
        var(name)
    }

    fn memory(&mut self, name: &str, next: &str, tracks: Option<&str>, doc: &str) {
        self.states.push(LoopState {
            name: name.into(),
            update: Update::Signal(next.into()),
            tracks: tracks.map(String::from),
            doc: doc.into(),
        });
    }
}

impl Writer {
    /// The pitch-error integral `@z` of the integrating laws (PID, backstepping's z1):
    /// `@z_next = @z + Ts·e1`, held within ±`limit` (the law's anti-windup), remembered
    /// for the next sample.
    fn pitch_integral(&mut self, e1: Expr, ts: f64, limit: f64, law: &str) {
        self.signal(
            "@z_next",
            add(var("@z"), scaled(ts, e1)),
            symmetric_idle(limit, &format!("{law} anti-windup")),
            "the integral after this sample",
        );
        self.memory(
            "@z",
            "@z_next",
            None,
            &format!("{law}'s integral of the pitch error"),
        );
    }
}

fn idle(lo: f64, hi: f64, reason: &str) -> Option<Clamp> {
    Some(Clamp {
        lo,
        hi,
        kind: ClampKind::Idle(reason.into()),
    })
}

fn saturation(lo: f64, hi: f64, channel: &str) -> Option<Clamp> {
    Some(Clamp {
        lo,
        hi,
        kind: ClampKind::Saturation(channel.into()),
    })
}

fn symmetric_idle(limit: f64, reason: &str) -> Option<Clamp> {
    idle(-limit.abs(), limit.abs(), reason)
}

/// The firmware's `accel_bias` (the law is [`AccelBiasObserver`]'s) on the filter's pitch,
/// rate and odometry's velocity: the corrected pitch `θ̂ − δ̂`, with p and δ̂ remembered.
/// The learning weight `max(0, 1 − (θ̂/window)²)` is 1 at upright with zero slope.
fn accel_bias_observer(
    w: &mut Writer,
    observer: &AccelBiasObserver,
    ts: f64,
    [theta, rate, velocity]: [&Expr; 3],
    (t_lo, t_hi): (f64, f64),
    q_bound: f64,
) -> Expr {
    let q = w.signal(
        "@q",
        add(
            scaled(observer.velocity_weight, velocity.clone()),
            scaled(observer.rate_weight, rate.clone()),
        ),
        None,
        "q = c_v·ẋ̂ + c_w·θ̇̂, whose rate is θ on the linearized plant",
    );
    let discrepancy = w.signal(
        "@discrepancy",
        sub(q, var("@offset_integral")),
        None,
        "q − p",
    );
    let learned = w.signal(
        "@learned",
        discrepancy.clone(),
        symmetric_idle(observer.discrepancy_limit, "offset learning rate"),
        "the discrepancy the offset learns from",
    );
    let scaled_pitch = scaled(1.0 / observer.window, theta.clone());
    let weight = w.signal(
        "@weight",
        sub(num(1.0), mul(scaled_pitch.clone(), scaled_pitch)),
        idle(0.0, f64::INFINITY, "learning window"),
        "learning weight 1 − (θ̂/window)²",
    );
    let corrected = w.signal(
        "@theta_corrected",
        sub(theta.clone(), var("@offset")),
        idle(t_lo, t_hi, "pitch range"),
        "pitch with the offset removed θ̂ − δ̂",
    );
    w.signal(
        "@offset_integral_next",
        add(
            add(var("@offset_integral"), scaled(ts, corrected.clone())),
            scaled(ts * observer.discrepancy_gain, discrepancy),
        ),
        symmetric_idle(q_bound, "range of q"),
        "p after this sample",
    );
    w.signal(
        "@offset_next",
        sub(
            var("@offset"),
            scaled(ts * observer.offset_gain, mul(weight, learned)),
        ),
        symmetric_idle(observer.offset_limit, "offset estimate range"),
        "δ̂ after this sample",
    );
    w.memory(
        "@offset_integral",
        "@offset_integral_next",
        None,
        "the observer's integral p of the corrected pitch",
    );
    w.memory(
        "@offset",
        "@offset_next",
        None,
        "the observer's pitch offset δ̂",
    );
    // The module's output as the laws receive it, named apart from the value the
    // integral's update uses (see `@x_est`).
    w.signal(
        "@theta_observed",
        corrected,
        None,
        "the observer's pitch output θ̂ − δ̂",
    )
}

/// The pitch dynamics split as the nonlinear laws use it: `f(θ, θ̇) = θ̈|_{C=0}` and
/// `g(θ) = ∂θ̈/∂C`, nominal parameters, with `theta` and `theta_dot` replaced by the given
/// expressions ([`Spec::affine_pitch_dynamics`], as the firmware's).
fn law_dynamics(spec: &Spec, theta: &Expr, rate: &Expr) -> Result<(Expr, Expr), ImplementedError> {
    let (f, g) = spec
        .affine_pitch_dynamics()
        .map_err(ImplementedError::Dynamics)?;
    let at = |e: &Expr| {
        e.substitute(&|name: &str| match name {
            "theta" => Some(theta.clone()),
            "theta_dot" => Some(rate.clone()),
            _ => None,
        })
    };
    Ok((at(&f), at(&g)))
}

/// A state's declared range.
fn range(spec: &Spec, name: &str) -> Result<[f64; 2], ImplementedError> {
    spec.state_index(name)
        .map(|i| spec.states[i].range)
        .ok_or_else(|| ImplementedError::MissingRole(format!("state `{name}`")))
}

fn parameter(
    lookup: &dyn Fn(&str) -> Option<f64>,
    name: &str,
    what: &str,
) -> Result<f64, ImplementedError> {
    lookup(name)
        .ok_or_else(|| ImplementedError::MissingRole(format!("parameter `{name}` ({what})")))
}

/// Writes the sample step of `law` for `spec`, with the plant's parameters from
/// `plant_parameter` and the controller's nominal.
pub fn program(
    spec: &Spec,
    gains: &LoopGains,
    law: PitchLaw,
    scope: Scope,
    plant_parameter: &dyn Fn(&str) -> Option<f64>,
) -> Result<LoopProgram, ImplementedError> {
    let nominal = |name: &str| spec.parameter(name);
    let ts = spec.target.sample_time;
    let limits = FirmwareLimits::of(spec);
    let yaw_states = spec.yaw_subsystem();
    let yaw_controlled = spec.controllers.yaw.is_some() && yaw_states.is_some();
    let keep_yaw = scope == Scope::Full && yaw_controlled;
    let held_at_zero: Vec<String> = match (&yaw_states, scope) {
        (Some(yaw), Scope::Balance) => yaw.states.iter().cloned().chain(["Cd".into()]).collect(),
        _ => Vec::new(),
    };
    let zeroed = |e: &Expr| {
        e.substitute(&|name: &str| {
            held_at_zero
                .iter()
                .any(|h| h == name)
                .then_some(Expr::Num(0.0))
        })
    };

    // The plant: every spec state (but the yaw states held at zero in the balance scope).
    let plant_states: Vec<String> = spec
        .states
        .iter()
        .map(|s| s.name.clone())
        .filter(|name| !held_at_zero.contains(name))
        .collect();
    let plant_inputs_names: Vec<String> = spec
        .inputs
        .iter()
        .map(|u| u.name.clone())
        .filter(|name| !held_at_zero.contains(name))
        .collect();
    let with_plant_parameters = |e: &Expr| {
        zeroed(&spec.expand(e)).substitute(&|name: &str| plant_parameter(name).map(Expr::Num))
    };
    let dynamics: Vec<Expr> = plant_states
        .iter()
        .filter_map(|name| spec.state_index(name))
        .map(|i| with_plant_parameters(&spec.states[i].derivative).simplify())
        .collect();
    if scope == Scope::Balance
        && let Some(yaw) = &yaw_states
    {
        // The yaw states stay at zero only if their dynamics vanish there.
        for name in &yaw.states {
            let index = spec.state_index(name).unwrap_or(0);
            let derivative = with_plant_parameters(&spec.states[index].derivative).simplify();
            if derivative != Expr::Num(0.0) {
                return Err(ImplementedError::Coupled(format!(
                    "with the yaw states and Cd at zero, d{name}/dt = {derivative}, not 0: yaw is not decoupled from the balance"
                )));
            }
        }
    }
    // The parameters are exact f64 numbers here, so their enclosures are points.
    let linear = LinearPlant::upright_enclosed(spec, plant_parameter, &|name| {
        plant_parameter(name).map(Interval::point)
    })
    .map_err(|error| ImplementedError::Dynamics(error.to_string()))?;
    let state_index: Vec<usize> = plant_states
        .iter()
        .filter_map(|n| spec.state_index(n))
        .collect();
    let input_index: Vec<usize> = plant_inputs_names
        .iter()
        .filter_map(|n| spec.input_index(n))
        .collect();
    let a = nalgebra::DMatrix::from_fn(state_index.len(), state_index.len(), |i, j| {
        linear.a[(state_index[i], state_index[j])]
    });
    let b = nalgebra::DMatrix::from_fn(state_index.len(), input_index.len(), |i, j| {
        linear.b[(state_index[i], input_index[j])]
    });
    let zoh = crate::linalg::zoh(&a, &b, ts)
        .map_err(|error| ImplementedError::Dynamics(error.to_string()))?;
    let zoh_enclosure = linear.enclosure.and_then(|(a, b)| {
        structured_zoh_enclosure(
            &a.select(&state_index, &state_index),
            &b.select(&state_index, &input_index),
            ts,
        )
    });
    let plant = SampledPlant::new(
        dynamics,
        plant_states.clone(),
        plant_inputs_names.clone(),
        zoh,
        zoh_enclosure,
        ts,
    )
    .map_err(ImplementedError::Dynamics)?;

    let mut w = Writer {
        states: plant_states
            .iter()
            .map(|name| LoopState {
                name: name.clone(),
                update: Update::Plant,
                tracks: None,
                doc: format!("plant state `{name}`"),
            })
            .collect(),
        signals: Vec::new(),
    };

    // 1. Sensors. The accelerometer sees the base acceleration under the inputs held over
    // the last sample: the inputs the x_dot equation uses are memories of the loop.
    let x_dot_index = spec
        .state_index("x_dot")
        .ok_or_else(|| ImplementedError::MissingRole("state `x_dot`".into()))?;
    let x_ddot = with_plant_parameters(&spec.states[x_dot_index].derivative);
    let held_inputs: Vec<String> = plant_inputs_names
        .iter()
        .filter(|name| x_ddot.depends_on(name))
        .cloned()
        .collect();
    let held = |name: &str| format!("@u_prev.{name}");
    let x_ddot = x_ddot.substitute(&|name: &str| {
        held_inputs
            .iter()
            .any(|h| h == name)
            .then(|| var(&held(name)))
    });
    let gravity = plant_parameter("g").unwrap_or(9.80665);
    let sensors = &spec.sensors;
    let measures = spec
        .state_index(&sensors.gyro.measures)
        .map(|i| spec.states[i].name.clone())
        .ok_or_else(|| {
            ImplementedError::MissingRole(format!("the gyro's state `{}`", sensors.gyro.measures))
        })?;
    let omega = w.signal(
        "@omega",
        var(&measures),
        symmetric_idle(sensors.gyro.full_scale, "gyro ADC range"),
        "gyro rate (ideal sensor)",
    );
    let base = w.signal(
        "@x_ddot",
        x_ddot,
        None,
        "base acceleration at t_k under the inputs held over the last sample",
    );
    let accel_fs = sensors.accelerometer.full_scale;
    let accel_x = w.signal(
        "@accel_x",
        sub(
            scaled(gravity, sin(var("theta"))),
            mul(base.clone(), cos(var("theta"))),
        ),
        symmetric_idle(accel_fs, "accelerometer ADC range"),
        "forward-axis specific force at the axle",
    );
    let accel_z = w.signal(
        "@accel_z",
        add(
            scaled(gravity, cos(var("theta"))),
            mul(base, sin(var("theta"))),
        ),
        symmetric_idle(accel_fs, "accelerometer ADC range"),
        "up-axis specific force at the axle",
    );

    // 2. The Kalman filter with the accelerometer compensation.
    let [l_theta, l_bias] = gains.kalman;
    let rate = w.signal(
        "@rate",
        sub(omega.clone(), var("@bias")),
        None,
        "bias-corrected rate ω − b̂",
    );
    let theta_pred = w.signal(
        "@theta_pred",
        add(var("@theta_hat"), scaled(ts, rate.clone())),
        None,
        "predicted pitch θ⁻ = θ̂ + Ts·(ω − b̂)",
    );
    let predicted = spec
        .expand(&spec.states[x_dot_index].derivative)
        .substitute(&|name: &str| nominal(name).map(Expr::Num));
    let stray: Vec<String> = predicted
        .free_variables()
        .into_iter()
        .filter(|v| !matches!(v.as_str(), "theta" | "theta_dot" | "C"))
        .collect();
    if !stray.is_empty() {
        return Err(ImplementedError::Dynamics(format!(
            "the accelerometer compensation evaluates x_ddot from theta, theta_dot and C only, but it depends on {}",
            stray.join(", ")
        )));
    }
    let predicted = predicted.substitute(&|name: &str| match name {
        "theta" => Some(theta_pred.clone()),
        "theta_dot" => Some(rate.clone()),
        "C" => Some(var("@torque_prev")),
        _ => None,
    });
    let base_hat = w.signal(
        "@x_ddot_hat",
        predicted,
        None,
        "base acceleration the model predicts at (θ⁻, ω − b̂, C_prev)",
    );
    let up = w.signal(
        "@accel_z_comp",
        sub(accel_z, mul(base_hat.clone(), sin(theta_pred.clone()))),
        idle(
            limits.accel_z_floor,
            f64::INFINITY,
            "a_z floor of the compensated angle",
        ),
        "compensated up-axis acceleration",
    );
    let theta_acc = w.signal(
        "@theta_acc",
        Expr::call(
            Func::Atan2,
            vec![add(accel_x, mul(base_hat, cos(theta_pred.clone()))), up],
        ),
        None,
        "compensated accelerometer angle",
    );
    let innovation = w.signal(
        "@innovation",
        sub(theta_acc, theta_pred.clone()),
        None,
        "innovation",
    );
    let theta_new = w.signal(
        "@theta_new",
        add(theta_pred, scaled(l_theta, innovation.clone())),
        None,
        "corrected pitch θ̂⁺",
    );
    let bias_new = w.signal(
        "@bias_new",
        add(var("@bias"), scaled(l_bias, innovation)),
        None,
        "corrected bias b̂⁺",
    );
    let [t_lo, t_hi] = range(spec, "theta")?;
    let [r_lo, r_hi] = range(spec, "theta_dot")?;
    w.signal(
        "@theta_hat_next",
        theta_new.clone(),
        idle(t_lo, t_hi, "filter state range"),
        "θ̂ kept",
    );
    w.signal(
        "@bias_next",
        bias_new.clone(),
        symmetric_idle(limits.gyro_bias, "gyro-bias estimate range"),
        "b̂ kept",
    );
    let theta_est = w.signal(
        "@theta_est",
        theta_new,
        idle(t_lo, t_hi, "pitch estimate range"),
        "pitch estimate θ̂",
    );
    let rate_est = w.signal(
        "@rate_est",
        sub(omega, bias_new),
        idle(r_lo, r_hi, "pitch-rate estimate range"),
        "pitch-rate estimate θ̇̂ = ω − b̂⁺",
    );
    w.memory(
        "@theta_hat",
        "@theta_hat_next",
        Some("theta"),
        "the filter's pitch estimate",
    );
    w.memory(
        "@bias",
        "@bias_next",
        None,
        "the filter's gyro-bias estimate",
    );

    // 3. Odometry, with the estimated pitch.
    let r_nominal = parameter(&nominal, "R", "wheel radius")?;
    let r_plant = parameter(plant_parameter, "R", "wheel radius")?;
    let [x_lo, x_hi] = range(spec, "x")?;
    let [v_lo, v_hi] = range(spec, "x_dot")?;
    let x_now = w.signal(
        "@x_now",
        add(
            sub(
                scaled(r_nominal / r_plant, var("x")),
                scaled(r_nominal, var("theta")),
            ),
            scaled(r_nominal, theta_est.clone()),
        ),
        idle(x_lo, x_hi, "position range"),
        "position x̂ = R·(φ_rel + θ̂)",
    );
    let x_step = w.signal(
        "@x_step",
        sub(x_now.clone(), var("@x_prev")),
        idle(v_lo * ts, v_hi * ts, "velocity range times Ts"),
        "position change over one sample",
    );
    let x_dot_est = w.signal(
        "@x_dot_est",
        scaled(1.0 / ts, x_step),
        None,
        "velocity by differencing",
    );
    w.memory(
        "@x_prev",
        "@x_now",
        Some("x"),
        "odometry's previous position",
    );
    // Odometry's outputs as the laws receive them: the same values, named apart from
    // the signals odometry differences, so that an output's rounding (the ultimate
    // bound's error sources) reaches the laws alone.
    let x_now = w.signal("@x_est", x_now, None, "odometry's position output x̂");
    // 3b. The accelerometer-bias observer, when the spec has one: the laws see its pitch.
    let theta_est = match &spec.estimator.accel_bias {
        Some(observer) => accel_bias_observer(
            &mut w,
            observer,
            ts,
            [&theta_est, &rate_est, &x_dot_est],
            (t_lo, t_hi),
            observer.q_bound([v_lo, v_hi], [r_lo, r_hi]),
        ),
        None => theta_est,
    };
    let yaw_signals = if keep_yaw {
        let d_nominal = parameter(&nominal, "D", "wheel distance")?;
        let d_plant = parameter(plant_parameter, "D", "wheel distance")?;
        let [d_lo, d_hi] = range(spec, "delta")?;
        let [dd_lo, dd_hi] = range(spec, "delta_dot")?;
        let delta_now = w.signal(
            "@delta_now",
            scaled(r_nominal * d_plant / (r_plant * d_nominal), var("delta")),
            idle(d_lo, d_hi, "heading range"),
            "heading δ̂ = R·(φ_R − φ_L)/D",
        );
        let delta_step = w.signal(
            "@delta_step",
            sub(delta_now.clone(), var("@delta_prev")),
            idle(dd_lo * ts, dd_hi * ts, "yaw-rate range times Ts"),
            "heading change over one sample",
        );
        let delta_dot_est = w.signal(
            "@delta_dot_est",
            scaled(1.0 / ts, delta_step),
            None,
            "yaw rate by differencing",
        );
        w.memory(
            "@delta_prev",
            "@delta_now",
            Some("delta"),
            "odometry's previous heading",
        );
        let delta_now = w.signal("@delta_est", delta_now, None, "odometry's heading output δ̂");
        Some((delta_now, delta_dot_est))
    } else {
        None
    };

    // 4. The pitch law and the position loop.
    let torque = spec
        .input_index("C")
        .map(|i| spec.inputs[i].range)
        .ok_or_else(|| ImplementedError::MissingRole("input `C`".into()))?;
    let position = spec.controllers.position.as_ref();
    let position_clamp = position.map(|p| p.clamp_torque(&spec.actuators).abs());
    let pitch_limit = |w: &mut Writer, expr: Expr| {
        w.signal(
            "@pitch_torque",
            expr,
            saturation(torque[0], torque[1], "pitch torque limit"),
            "pitch torque C_T, clamped to the range of C",
        )
    };
    let e1 = Expr::neg(theta_est.clone());
    let pitch_torque = match law {
        PitchLaw::PolePlacement => {
            let k = gains.pole_placement.as_deref().ok_or_else(|| {
                ImplementedError::MissingGain("the design has no pole-placement gain".into())
            })?;
            let &[k0, k1, k2, k3] = k else {
                return Err(ImplementedError::MissingGain(format!(
                    "expected a pole-placement gain on [theta, theta_dot, x, x_dot], got {} entries",
                    k.len()
                )));
            };
            let position_part = Expr::neg(add(
                scaled(k2, x_now.clone()),
                scaled(k3, x_dot_est.clone()),
            ));
            let position_part = w.signal(
                "@position_part",
                position_part,
                position_clamp.and_then(|c| saturation(-c, c, "position clamp")),
                "the law's position part −K3·x̂ − K4·ẋ̂, clamped like the position loop",
            );
            pitch_limit(
                &mut w,
                add(
                    Expr::neg(add(
                        scaled(k0, theta_est.clone()),
                        scaled(k1, rate_est.clone()),
                    )),
                    position_part,
                ),
            )
        }
        PitchLaw::Pid => {
            let pid =
                spec.controllers.pid.as_ref().ok_or_else(|| {
                    ImplementedError::MissingGain("the spec has no PID gains".into())
                })?;
            let torque = add(
                add(
                    scaled(pid.kp, theta_est.clone()),
                    scaled(-pid.ki, var("@z")),
                ),
                scaled(pid.kd, rate_est.clone()),
            );
            let out = pitch_limit(&mut w, torque);
            w.pitch_integral(e1, ts, limits.pid_integral, "PID");
            out
        }
        PitchLaw::Backstepping => {
            let gains = spec.controllers.backstepping.as_ref().ok_or_else(|| {
                ImplementedError::MissingGain("the spec has no backstepping gains".into())
            })?;
            let (k1, k2, c1) = (gains.k1, gains.k2, gains.c1);
            let (f, g) = law_dynamics(spec, &theta_est, &rate_est)?;
            let e2 = sub(
                add(scaled(k1, e1.clone()), scaled(c1, var("@z"))),
                rate_est.clone(),
            );
            let numerator = sub(
                add(scaled(1.0 + c1 - k1 * k1, e1.clone()), scaled(k1 + k2, e2)),
                add(scaled(k1 * c1, var("@z")), f),
            );
            let out = pitch_limit(&mut w, Expr::div(numerator, g));
            w.pitch_integral(e1, ts, limits.backstepping_integral, "backstepping");
            out
        }
        PitchLaw::SlidingMode => {
            let gains = spec.controllers.sliding_mode.as_ref().ok_or_else(|| {
                ImplementedError::MissingGain("the spec has no sliding-mode gains".into())
            })?;
            if gains.tau == 0.0 {
                return Err(ImplementedError::MissingGain(
                    "sliding mode needs tau != 0".into(),
                ));
            }
            let (f, g) = law_dynamics(spec, &theta_est, &rate_est)?;
            let surface = w.signal(
                "@surface",
                add(scaled(-gains.tau, rate_est.clone()), e1),
                symmetric_idle(gains.sat_limit, "sliding-mode boundary layer"),
                "sliding surface S = τ·ė + e, inside the boundary layer (sat linear)",
            );
            let numerator = sub(
                scaled(
                    1.0 / gains.tau,
                    sub(scaled(gains.k, surface), rate_est.clone()),
                ),
                f,
            );
            pitch_limit(&mut w, Expr::div(numerator, g))
        }
    };
    let additive =
        position.is_some_and(|p| p.combine == model_spec::spec::PositionCombine::Additive);
    let total = match (law, position, position_clamp) {
        (PitchLaw::PolePlacement, _, _) | (_, None, _) => pitch_torque,
        (_, Some(_), _) if !additive => pitch_torque,
        (_, Some(position), clamp) => {
            // The law's own gains when it has them (the firmware runs those inside the
            // law, with the same clamp and the same sum), else the shared ones.
            let gains = position.gains(law.name()).ok_or_else(|| {
                ImplementedError::MissingGain(format!(
                    "no position gains for {} (the design of controllers.position.poles failed)",
                    law.name()
                ))
            })?;
            let position_torque = w.signal(
                "@position_torque",
                add(scaled(gains.kp, x_now), scaled(gains.kd, x_dot_est)),
                clamp.and_then(|c| saturation(-c, c, "position clamp")),
                "position PD C_X = kp·(x̂ − x_ref) + kd·ẋ̂, clamped",
            );
            add(pitch_torque, position_torque)
        }
    };
    let total = w.signal(TOTAL_TORQUE, total, None, "total torque C = C_T + C_X");
    w.memory(
        "@torque_prev",
        TOTAL_TORQUE,
        None,
        "the total torque commanded last sample (compensation)",
    );

    // 5. Yaw, the wheel split and the applied torques.
    let wheel = spec.actuators.wheel.torque_limit;
    let mut plant_inputs: Vec<Option<String>> = vec![None; plant_inputs_names.len()];
    let c_slot = plant_inputs_names.iter().position(|n| n == "C");
    let cd_slot = plant_inputs_names.iter().position(|n| n == "Cd");
    match yaw_signals {
        Some((delta_now, delta_dot_est)) => {
            let yaw = spec
                .controllers
                .yaw
                .as_ref()
                .map_or((0.0, 0.0), |y| (y.kp, y.kd));
            let cd_range = spec
                .input_index("Cd")
                .map(|i| spec.inputs[i].range)
                .ok_or_else(|| ImplementedError::MissingRole("input `Cd`".into()))?;
            let error = w.signal(
                "@delta_error",
                Expr::neg(delta_now),
                symmetric_idle(limits.yaw_error, "yaw error limit"),
                "heading error δ_ref − δ̂",
            );
            let cd = w.signal(
                "@cd",
                sub(scaled(yaw.0, error), scaled(yaw.1, delta_dot_est)),
                saturation(cd_range[0], cd_range[1], "yaw torque limit"),
                "yaw PD Cd",
            );
            let left = w.signal(
                "@left",
                scaled(0.5, sub(total.clone(), cd.clone())),
                saturation(-wheel, wheel, "left wheel torque limit"),
                "left wheel torque",
            );
            let right = w.signal(
                "@right",
                scaled(0.5, add(total, cd)),
                saturation(-wheel, wheel, "right wheel torque limit"),
                "right wheel torque",
            );
            w.signal(
                "@C",
                add(left.clone(), right.clone()),
                None,
                "applied C = CL + CR",
            );
            w.signal("@Cd", sub(right, left), None, "applied Cd = CR − CL");
            if let Some(slot) = c_slot {
                plant_inputs[slot] = Some("@C".into());
            }
            if let Some(slot) = cd_slot {
                plant_inputs[slot] = Some("@Cd".into());
            }
        }
        None => {
            // No yaw torque: both wheels get C/2, so the wheel limits bound C at twice one.
            w.signal(
                "@C",
                total,
                saturation(-2.0 * wheel, 2.0 * wheel, "wheel torque limits"),
                "applied C = CL + CR with Cd = 0",
            );
            if let Some(slot) = c_slot {
                plant_inputs[slot] = Some("@C".into());
            }
        }
    }
    for name in &held_inputs {
        let slot = plant_inputs_names.iter().position(|n| n == name);
        match slot.and_then(|slot| plant_inputs[slot].clone()) {
            Some(source) => w.memory(
                &held(name),
                &source,
                (name == "C").then_some("@torque_prev"),
                &format!("input `{name}` held over the last sample"),
            ),
            None => {
                return Err(ImplementedError::Dynamics(format!(
                    "the accelerometer sees input `{name}`, which no part of the firmware drives"
                )));
            }
        }
    }
    Ok(LoopProgram {
        states: w.states,
        signals: w.signals,
        plant,
        plant_inputs,
    })
}
