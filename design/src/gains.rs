//! Gains: pole placement, LQR, the PID multi-loop in state space, the yaw PD, and the
//! angle/gyro-bias Kalman filter.
//!
//! Every gain uses the convention u = −K·x on its subsystem's state vector, in the order the
//! spec lists the states. Each design is checked after it is computed (closed-loop poles,
//! Riccati residuals), and a design that cannot be made is a [`DesignError`], which the
//! report shows as a failed step rather than a crash.

use model_spec::Spec;
use model_spec::spec::{PolePlacement, Subsystem};
use nalgebra::{Complex, DMatrix};
use serde::Serialize;

use crate::DesignError;
use crate::linalg::{self, ackermann, eigenvalues, kalman_steady};
use crate::plant::{DiscretePlant, LinearPlant, rows};
use crate::rigorous::interval_matrix::IntervalMatrix;
use crate::rigorous::{DiscretizationEnclosure, LoopEnclosure};
use model_spec::interval::Interval;

/// A pole as `[re, im]`, the JSON layout of every report.
pub type PolePair = [f64; 2];

/// Poles as `[re, im]` pairs.
pub fn pole_pairs(poles: &[Complex<f64>]) -> Vec<PolePair> {
    poles.iter().map(|p| [p.re + 0.0, p.im + 0.0]).collect()
}

/// Discrete poles z mapped to continuous ones, s = ln(z)/Ts, for reading them against the
/// requested continuous poles.
pub fn continuous_equivalent(poles: &[Complex<f64>], ts: f64) -> Vec<Complex<f64>> {
    poles.iter().map(|z| z.ln() / ts).collect()
}

/// A designed pole-placement gain.
#[derive(Clone, Debug, Serialize)]
pub struct PolePlacementDesign {
    /// The subsystem's states, in gain order.
    pub states: Vec<String>,
    /// The gain, u = −K·x.
    #[serde(rename = "K")]
    pub k: Vec<f64>,
    /// The requested continuous poles.
    pub requested_poles: Vec<PolePair>,
    /// eig(A − B·K), continuous.
    pub closed_loop_poles: Vec<PolePair>,
    /// Worst distance between requested and achieved poles.
    pub max_pole_error: f64,
    /// eig(Ad − Bd·K), with the gain applied at the sample time.
    pub discrete_closed_loop_poles: Vec<PolePair>,
    /// Spectral radius of Ad − Bd·K.
    pub discrete_spectral_radius: f64,
    /// Condition number of the controllability matrix.
    pub controllability_condition: f64,
}

/// Places the requested poles on the continuous subsystem (Ackermann) and checks the
/// sampled loop.
pub fn design_pole_placement(
    plant: &LinearPlant,
    discrete: &DiscretePlant,
    controller: &PolePlacement,
) -> Result<PolePlacementDesign, DesignError> {
    let requested: Vec<Complex<f64>> = controller
        .poles
        .iter()
        .map(|p| Complex::new(p.re, p.im))
        .collect();
    let placement = ackermann(&plant.a, &plant.b, &requested).map_err(DesignError::Linalg)?;
    let discrete_poles =
        eigenvalues(&(&discrete.ad - &discrete.bd * &placement.k)).map_err(DesignError::Linalg)?;
    Ok(PolePlacementDesign {
        states: plant.state_names.clone(),
        k: placement.k.iter().copied().collect(),
        requested_poles: pole_pairs(&requested),
        closed_loop_poles: pole_pairs(&placement.achieved_poles),
        max_pole_error: placement.max_pole_error,
        discrete_spectral_radius: discrete_poles.iter().map(|z| z.norm()).fold(0.0, f64::max),
        discrete_closed_loop_poles: pole_pairs(&discrete_poles),
        controllability_condition: placement.controllability_condition,
    })
}

/// A designed LQR gain, continuous and discrete.
#[derive(Clone, Debug, Serialize)]
pub struct LqrDesign {
    /// The subsystem's states, in gain order.
    pub states: Vec<String>,
    /// Continuous LQR gain, u = −K·x.
    #[serde(rename = "K")]
    pub k: Vec<f64>,
    /// eig(A − B·K).
    pub closed_loop_poles: Vec<PolePair>,
    /// Relative residual of the continuous Riccati equation.
    pub care_residual: f64,
    /// Discrete LQR gain on (Ad, Bd) with weights Q·Ts, R·Ts (the sampled cost to first order).
    #[serde(rename = "K_discrete")]
    pub k_discrete: Vec<f64>,
    /// eig(Ad − Bd·K_discrete).
    pub discrete_closed_loop_poles: Vec<PolePair>,
    /// Relative residual of the discrete Riccati equation.
    pub dare_residual: f64,
}

/// Continuous and discrete LQR on a subsystem with diagonal weights.
pub fn design_lqr(
    plant: &LinearPlant,
    discrete: &DiscretePlant,
    q_diagonal: &[f64],
    r: f64,
) -> Result<LqrDesign, DesignError> {
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(q_diagonal));
    let r = DMatrix::from_element(1, 1, r);
    let continuous = linalg::care(&plant.a, &plant.b, &q, &r).map_err(DesignError::Linalg)?;
    let sampled = linalg::dare(
        &discrete.ad,
        &discrete.bd,
        &(&q * discrete.ts),
        &(&r * discrete.ts),
    )
    .map_err(DesignError::Linalg)?;
    Ok(LqrDesign {
        states: plant.state_names.clone(),
        k: continuous.gain.iter().copied().collect(),
        closed_loop_poles: pole_pairs(&continuous.closed_loop_poles),
        care_residual: continuous.residual_relative,
        k_discrete: sampled.gain.iter().copied().collect(),
        discrete_closed_loop_poles: pole_pairs(&sampled.closed_loop_poles),
        dare_residual: sampled.residual_relative,
    })
}

/// A linear loop in discrete state space: x⁺ = A_cl·x, with the feedback it came from.
#[derive(Clone, Debug)]
pub struct DiscreteLoop {
    /// A short name for reports.
    pub name: String,
    /// Open-loop state matrix (plant plus controller states).
    pub a: DMatrix<f64>,
    /// Open-loop input matrix.
    pub b: DMatrix<f64>,
    /// The feedback, u = −K·x.
    pub k: DMatrix<f64>,
    /// The state names of the loop.
    pub state_names: Vec<String>,
    /// Interval enclosures of `a` and `b`, or why there are none.
    pub enclosure: Result<OpenLoopEnclosure, String>,
}

/// Interval enclosures of a loop's open-loop matrices.
#[derive(Clone, Debug)]
pub struct OpenLoopEnclosure {
    /// Encloses the open-loop A.
    pub a: IntervalMatrix,
    /// Encloses the open-loop B.
    pub b: IntervalMatrix,
    /// The discretization whose Ad, Bd are the top-left block of `a` and the top rows of `b`.
    pub discretization: Option<DiscretizationEnclosure>,
}

impl DiscreteLoop {
    /// The loop's enclosure closed with its own gain, for a rigorous proof.
    pub fn loop_enclosure(&self, label: &str) -> Result<LoopEnclosure, String> {
        let open = self.enclosure.as_ref().map_err(Clone::clone)?;
        Ok(LoopEnclosure {
            label: label.into(),
            a: open.a.clone(),
            b: open.b.clone(),
            gain: crate::rigorous::interval_matrix::IntervalMatrix::from_points(&self.k),
            discretization: open.discretization.clone(),
        })
    }

    /// The closed-loop matrix A − B·K.
    pub fn closed_loop(&self) -> DMatrix<f64> {
        &self.a - &self.b * &self.k
    }

    /// The same loop with another feedback gain (for quantized gains).
    pub fn with_gain(&self, k: DMatrix<f64>) -> DiscreteLoop {
        DiscreteLoop { k, ..self.clone() }
    }
}

/// The PID multi-loop in state space with its integrator, and what the design found.
#[derive(Clone, Debug, Serialize)]
pub struct PidDesign {
    /// States of the augmented loop: the balance states and the integral of the pitch error.
    pub states: Vec<String>,
    /// The augmented feedback, u = −K·[θ, θ̇, x, ẋ, z], z = Σ Ts·(θ_ref − θ).
    #[serde(rename = "K")]
    pub k: Vec<f64>,
    /// eig of the discrete closed loop.
    pub discrete_closed_loop_poles: Vec<PolePair>,
    /// Their continuous equivalents ln(z)/Ts.
    pub closed_loop_poles: Vec<PolePair>,
}

/// The PID multi-loop (pitch PID plus position PD) written in state space.
///
/// C = C_T + C_X with C_T = −(kp·e + ki·z + kd·ė), e = −θ, ė = −θ̇ (the derivative acts on
/// the measured rate, so a reference step gives no derivative kick), and
/// C_X = −(kpx·(−x) + kdx·(−ẋ)). The integrator is z⁺ = z + Ts·e, forward Euler as the
/// firmware runs it.
pub fn pid_loop(spec: &Spec, balance: &DiscretePlant) -> Option<DiscreteLoop> {
    let pid = spec.controllers.pid.as_ref()?;
    let position = spec.controllers.position.as_ref()?.gains("pid")?;
    let n = balance.ad.nrows();
    let mut a = DMatrix::zeros(n + 1, n + 1);
    a.view_mut((0, 0), (n, n)).copy_from(&balance.ad);
    a[(n, n)] = 1.0;
    a[(n, 0)] = -balance.ts;
    let mut b = DMatrix::zeros(n + 1, 1);
    b.view_mut((0, 0), (n, 1)).copy_from(&balance.bd);
    // u = kp·θ + kd·θ̇ + kpx·x + kdx·ẋ − ki·z, so −K = [kp, kd, kpx, kdx, −ki].
    let k = DMatrix::from_row_slice(
        1,
        n + 1,
        &[-pid.kp, -pid.kd, -position.kp, -position.kd, pid.ki],
    );
    let mut state_names: Vec<String> = spec.balance_subsystem().states;
    state_names.push("z_theta".into());
    let enclosure = balance.enclosure.as_ref().map_err(Clone::clone).map(|d| {
        let mut a = IntervalMatrix::zeros(n + 1, n + 1);
        a.set_block(0, 0, &d.ad);
        a.set(n, n, Interval::point(1.0));
        a.set(n, 0, Interval::point(-balance.ts));
        let mut b = IntervalMatrix::zeros(n + 1, 1);
        b.set_block(0, 0, &d.bd);
        OpenLoopEnclosure {
            a,
            b,
            discretization: Some(d.clone()),
        }
    });
    Some(DiscreteLoop {
        name: "pid".into(),
        a,
        b,
        k,
        state_names,
        enclosure,
    })
}

/// Closed-loop figures of the PID loop.
pub fn design_pid(pid: &DiscreteLoop, ts: f64) -> Result<PidDesign, DesignError> {
    let poles = eigenvalues(&pid.closed_loop()).map_err(DesignError::Linalg)?;
    Ok(PidDesign {
        states: pid.state_names.clone(),
        k: pid.k.iter().copied().collect(),
        closed_loop_poles: pole_pairs(&continuous_equivalent(&poles, ts)),
        discrete_closed_loop_poles: pole_pairs(&poles),
    })
}

/// The pole-placement gain as a discrete loop on the balance subsystem.
pub fn pole_placement_loop(discrete: &DiscretePlant, design: &PolePlacementDesign) -> DiscreteLoop {
    DiscreteLoop {
        name: "pole_placement".into(),
        a: discrete.ad.clone(),
        b: discrete.bd.clone(),
        k: DMatrix::from_row_slice(1, design.k.len(), &design.k),
        state_names: design.states.clone(),
        enclosure: discrete
            .enclosure
            .as_ref()
            .map_err(Clone::clone)
            .map(|d| OpenLoopEnclosure {
                a: d.ad.clone(),
                b: d.bd.clone(),
                discretization: Some(d.clone()),
            }),
    }
}

/// The yaw PD's closed loop.
#[derive(Clone, Debug, Serialize)]
pub struct YawDesign {
    /// The gain on [δ, δ̇], u = −K·x.
    #[serde(rename = "K")]
    pub k: Vec<f64>,
    /// eig(A − B·K), continuous.
    pub closed_loop_poles: Vec<PolePair>,
}

/// The yaw PD, Cd = kp·(δ_ref − δ) + kd·(δ̇_ref − δ̇), on the yaw subsystem.
pub fn design_yaw(spec: &Spec, plant: &LinearPlant) -> Option<Result<YawDesign, DesignError>> {
    let yaw = spec.controllers.yaw.as_ref()?;
    let subsystem: Subsystem = spec.yaw_subsystem()?;
    let block = plant.subsystem(&subsystem);
    let k = DMatrix::from_row_slice(1, 2, &[yaw.kp, yaw.kd]);
    Some(
        eigenvalues(&(&block.a - &block.b * &k))
            .map(|poles| YawDesign {
                k: vec![yaw.kp, yaw.kd],
                closed_loop_poles: pole_pairs(&poles),
            })
            .map_err(DesignError::Linalg),
    )
}

/// The steady-state angle/gyro-bias Kalman filter.
#[derive(Clone, Debug, Serialize)]
pub struct KalmanDesign {
    /// Measurement-update gain [L_θ, L_b]: x⁺ = x⁻ + L·(θ_acc − θ⁻).
    pub gain: Vec<f64>,
    /// Filter state matrix on [θ, b]: θ⁻ = θ + Ts·(ω_gyro − b).
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Process-noise covariance per step, diag(q_angle·Ts, q_bias·Ts).
    #[serde(rename = "Q")]
    pub q: Vec<Vec<f64>>,
    /// Measurement variance of the accelerometer angle.
    #[serde(rename = "R")]
    pub r: f64,
    /// Steady-state prior covariance.
    pub p_prior: Vec<Vec<f64>>,
    /// Relative residual of the DARE.
    pub dare_residual: f64,
    /// Poles of the estimation error.
    pub error_poles: Vec<PolePair>,
}

/// The discrete steady-state Kalman gain of the angle/gyro-bias filter, from the DARE.
///
/// State [θ, b]: θ⁻ = θ + Ts·(ω − b), b⁻ = b; the accelerometer angle measures θ. The
/// spectral densities of the spec are integrated over one sample: Q = diag(q_θ, q_b)·Ts.
pub fn design_kalman(spec: &Spec) -> Result<KalmanDesign, DesignError> {
    let ts = spec.target.sample_time;
    let a = DMatrix::from_row_slice(2, 2, &[1.0, -ts, 0.0, 1.0]);
    let c = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
    let q = DMatrix::from_row_slice(
        2,
        2,
        &[
            spec.estimator.q_angle * ts,
            0.0,
            0.0,
            spec.estimator.q_bias * ts,
        ],
    );
    let r = DMatrix::from_element(1, 1, spec.estimator.r_angle);
    let kalman = kalman_steady(&a, &c, &q, &r).map_err(DesignError::Linalg)?;
    Ok(KalmanDesign {
        gain: kalman.gain.iter().copied().collect(),
        a: rows(&a),
        q: rows(&q),
        r: spec.estimator.r_angle,
        p_prior: rows(&kalman.p_prior),
        dare_residual: kalman.residual,
        error_poles: pole_pairs(&kalman.error_poles),
    })
}
