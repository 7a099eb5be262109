//! Adapters that plug the generated firmware ([`crate::asac2011`]) into the harness: one
//! per module, and the whole `Balancer` once per pitch law, plus the `Balancer` replaying
//! the recorded closed-loop sensor stream.
//!
//! Each module adapter reads its inputs in the order of the module's `Inputs` struct, with
//! the ranges its item docs declare (`*_MIN..=*_MAX`), and writes its outputs in the order
//! of `Outputs`. The module's `State` lives in the adapter, so every run is one sequence
//! from `State::INIT`.

use crate::asac2011::balancer::{self, PitchLaw, SensorReadings};
use crate::asac2011::{
    accel_angle, backstepping, kalman, kalman_init, odometry, pid, pole_placement, position,
    sliding_mode, torque_split, yaw,
};
use crate::{Controller, MAX_OUT, Range, Role, Source, VEC_WORDS, image};

/// Defines the adapter `$adapter` of generated module `$m`: input words in the order
/// given, each of type `i16` or `u16` and declared range `$m::$lo..=$m::$hi`; output words
/// in the order given.
macro_rules! module_adapter {
    (
        $(#[$doc:meta])*
        $adapter:ident = $m:ident,
        inputs { $($field:ident: $ty:ident = $lo:ident ..= $hi:ident),* $(,)? },
        outputs { $($out:ident),* $(,)? }
    ) => {
        $(#[$doc])*
        pub struct $adapter($m::State);

        impl Controller for $adapter {
            const NAME: &'static str = stringify!($m);
            const INPUTS: &'static [Range] = &[$(Range::$ty($m::$lo, $m::$hi)),*];
            const N_OUT: usize = [$(stringify!($out)),*].len();
            const ROLE: Role = Role::Generated;
            fn new() -> Self {
                $adapter($m::State::INIT)
            }
            fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
                let mut word = 0;
                $(
                    // The word's bit pattern, reinterpreted as the field's type.
                    let $field = x[word] as $ty;
                    word += 1;
                )*
                let out = $m::step(&mut self.0, &$m::Inputs { $($field),* });
                let mut slot = 0;
                $(
                    u[slot] = out.$out as i16;
                    slot += 1;
                )*
                let _ = (word, slot);
            }
        }
    };
}

module_adapter! {
    /// `accel_angle`: the uncompensated accelerometer angle for the first sample
    /// (stateless).
    AccelAngle = accel_angle,
    inputs {
        accel_x_code: u16 = ACCEL_X_CODE_MIN..=ACCEL_X_CODE_MAX,
        accel_z_code: u16 = ACCEL_Z_CODE_MIN..=ACCEL_Z_CODE_MAX,
    },
    outputs { theta_raw }
}

module_adapter! {
    /// `kalman_init`: the first-sample pitch estimate from the accelerometer angle
    /// (stateless).
    KalmanInit = kalman_init,
    inputs {
        theta_raw: i16 = THETA_RAW_MIN..=THETA_RAW_MAX,
    },
    outputs { theta }
}

module_adapter! {
    /// `kalman`: the pitch Kalman filter with accelerometer compensation (state: θ̂, b̂).
    Kalman = kalman,
    inputs {
        gyro_code: u16 = GYRO_CODE_MIN..=GYRO_CODE_MAX,
        accel_x_code: u16 = ACCEL_X_CODE_MIN..=ACCEL_X_CODE_MAX,
        accel_z_code: u16 = ACCEL_Z_CODE_MIN..=ACCEL_Z_CODE_MAX,
        torque_prev: i16 = TORQUE_PREV_MIN..=TORQUE_PREV_MAX,
    },
    outputs { theta, theta_dot }
}

module_adapter! {
    /// `odometry`: position, heading and their rates from the wheel counts (state: the
    /// previous position and heading).
    Odometry = odometry,
    inputs {
        wheel_left: i16 = WHEEL_LEFT_MIN..=WHEEL_LEFT_MAX,
        wheel_right: i16 = WHEEL_RIGHT_MIN..=WHEEL_RIGHT_MAX,
        theta: i16 = THETA_MIN..=THETA_MAX,
    },
    outputs { x, x_dot, delta, delta_dot }
}

module_adapter! {
    /// `pole_placement`: full-state feedback.
    PolePlacement = pole_placement,
    inputs {
        theta: i16 = THETA_MIN..=THETA_MAX,
        theta_dot: i16 = THETA_DOT_MIN..=THETA_DOT_MAX,
        theta_ref: i16 = THETA_REF_MIN..=THETA_REF_MAX,
        x_error: i16 = X_ERROR_MIN..=X_ERROR_MAX,
        x_dot: i16 = X_DOT_MIN..=X_DOT_MAX,
    },
    outputs { torque }
}

module_adapter! {
    /// `position`: the position PD.
    Position = position,
    inputs {
        x_error: i16 = X_ERROR_MIN..=X_ERROR_MAX,
        x_dot: i16 = X_DOT_MIN..=X_DOT_MAX,
    },
    outputs { torque }
}

module_adapter! {
    /// `pid`: the pitch PID (state: the integral).
    Pid = pid,
    inputs {
        theta: i16 = THETA_MIN..=THETA_MAX,
        theta_dot: i16 = THETA_DOT_MIN..=THETA_DOT_MAX,
        theta_ref: i16 = THETA_REF_MIN..=THETA_REF_MAX,
    },
    outputs { torque }
}

module_adapter! {
    /// `backstepping`: PD-backstepping (state: the error integral z1).
    Backstepping = backstepping,
    inputs {
        theta: i16 = THETA_MIN..=THETA_MAX,
        theta_dot: i16 = THETA_DOT_MIN..=THETA_DOT_MAX,
        theta_ref: i16 = THETA_REF_MIN..=THETA_REF_MAX,
    },
    outputs { torque }
}

module_adapter! {
    /// `sliding_mode`: PD-sliding mode (stateless).
    SlidingMode = sliding_mode,
    inputs {
        theta: i16 = THETA_MIN..=THETA_MAX,
        theta_dot: i16 = THETA_DOT_MIN..=THETA_DOT_MAX,
        theta_ref: i16 = THETA_REF_MIN..=THETA_REF_MAX,
    },
    outputs { torque }
}

module_adapter! {
    /// `yaw`: the yaw PD.
    Yaw = yaw,
    inputs {
        delta_error: i16 = DELTA_ERROR_MIN..=DELTA_ERROR_MAX,
        rate_ref: i16 = RATE_REF_MIN..=RATE_REF_MAX,
        delta_dot: i16 = DELTA_DOT_MIN..=DELTA_DOT_MAX,
    },
    outputs { torque }
}

module_adapter! {
    /// `torque_split`: total and difference torque to the two wheels.
    TorqueSplit = torque_split,
    inputs {
        total: i16 = TOTAL_MIN..=TOTAL_MAX,
        difference: i16 = DIFFERENCE_MIN..=DIFFERENCE_MAX,
    },
    outputs { left, right }
}

/// The `Balancer`'s sensor words: gyro and accelerometer ADC codes (declared ranges from
/// the Kalman filter's inputs), the two free-running 16-bit encoder counters.
const READINGS: [Range; 5] = [
    Range::u16(kalman::GYRO_CODE_MIN, kalman::GYRO_CODE_MAX),
    Range::u16(kalman::ACCEL_X_CODE_MIN, kalman::ACCEL_X_CODE_MAX),
    Range::u16(kalman::ACCEL_Z_CODE_MIN, kalman::ACCEL_Z_CODE_MAX),
    Range::u16(0, u16::MAX),
    Range::u16(0, u16::MAX),
];

/// The `Balancer`'s words in random runs: the readings, then a command word and its
/// argument (see [`command_of`]).
const BALANCER_INPUTS: [Range; 7] = [
    READINGS[0],
    READINGS[1],
    READINGS[2],
    READINGS[3],
    READINGS[4],
    Range::FULL_I16,
    Range::FULL_I16,
];

/// The readings of vector words 0..5.
fn readings(x: &[i16; VEC_WORDS]) -> SensorReadings {
    SensorReadings {
        gyro: x[0] as u16,
        accel_x: x[1] as u16,
        accel_z: x[2] as u16,
        encoder_left: x[3] as u16,
        encoder_right: x[4] as u16,
    }
}

/// The command a vector gives before its step: one vector in 64 (low six bits of `word`
/// zero) carries one, its kind chosen by the next bits, its argument `arg` (raw; the
/// `Balancer` clamps leans and rates itself).
fn command_of(word: i16, arg: i16) -> Option<balancer::Command> {
    use balancer::Command;
    let w = word as u16;
    if w & 0x3f != 0 {
        return None;
    }
    Some(match (w >> 6) % 6 {
        0 => Command::Balance,
        1 => Command::Forward { lean: arg },
        2 => Command::Backward { lean: arg },
        3 => Command::TurnLeft { rate: arg },
        4 => Command::TurnRight { rate: arg },
        _ => Command::GoTo { x: arg },
    })
}

/// Defines a `Balancer` adapter for one pitch law on random readings and commands.
macro_rules! balancer_adapter {
    ($(#[$doc:meta])* $adapter:ident, $name:literal, $law:ident) => {
        $(#[$doc])*
        pub struct $adapter(balancer::Balancer);

        impl Controller for $adapter {
            const NAME: &'static str = $name;
            const INPUTS: &'static [Range] = &BALANCER_INPUTS;
            const N_OUT: usize = 2;
            const ROLE: Role = Role::Generated;
            const IMAGES: u8 = image::BALANCERS;
            fn new() -> Self {
                $adapter(balancer::Balancer::new(PitchLaw::$law))
            }
            fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
                if let Some(command) = command_of(x[5], x[6]) {
                    self.0.command(command);
                }
                let torques = self.0.step(&readings(x));
                u[0] = torques.left;
                u[1] = torques.right;
            }
        }
    };
}

balancer_adapter! {
    /// The whole `Balancer` step with pole placement: filter, odometry, law, split.
    BalancerPolePlacement, "balancer_pole_placement", PolePlacement
}
balancer_adapter! {
    /// The whole `Balancer` step with the PID multi-loop (and the position PD).
    BalancerPid, "balancer_pid", Pid
}
balancer_adapter! {
    /// The whole `Balancer` step with PD-backstepping (and the position PD): the
    /// configuration of the HCS12X load target.
    BalancerBackstepping, "balancer_backstepping", Backstepping
}
balancer_adapter! {
    /// The whole `Balancer` step with PD-sliding mode (and the position PD).
    BalancerSlidingMode, "balancer_sliding_mode", SlidingMode
}

/// The pitch law of the closed-loop replay (the runner records the stream with it).
pub const REPLAY_LAW: PitchLaw = PitchLaw::Backstepping;

/// The `Balancer` ([`REPLAY_LAW`], commanded to balance) fed the closed-loop sensor stream
/// that the runner recorded on the host: the whole torque trajectory is compared.
pub struct BalancerReplay(balancer::Balancer);

impl Controller for BalancerReplay {
    const NAME: &'static str = "balancer_replay";
    const INPUTS: &'static [Range] = &READINGS;
    const N_OUT: usize = 2;
    const ROLE: Role = Role::Generated;
    const IMAGES: u8 = image::BALANCERS;
    const SOURCE: Source = Source::Replay;
    fn new() -> Self {
        BalancerReplay(balancer::Balancer::new(REPLAY_LAW))
    }
    fn step(&mut self, x: &[i16; VEC_WORDS], u: &mut [i16; MAX_OUT]) {
        let torques = self.0.step(&readings(x));
        u[0] = torques.left;
        u[1] = torques.right;
    }
}
