//! Adapters that plug the generated firmware ([`crate::firmware`]) into the harness: one
//! per module, and the whole `Balancer` once per pitch law, plus the `Balancer` replaying
//! the recorded closed-loop sensor stream. Which modules and laws there are, and each
//! module's input and output words, `build.rs` derives from the firmware's text; the
//! macros that turn them into adapters are here.
//!
//! Each module adapter reads its inputs in the order of the module's `Inputs` struct, with
//! the ranges the module publishes (`*_MIN..=*_MAX`), and writes its outputs in the order
//! of `Outputs`. The module's `State` lives in the adapter, so every run is one sequence
//! from `State::INIT`.

use crate::firmware::balancer::{self, PitchLaw, SensorReadings};
#[allow(unused_imports)]
use crate::firmware::*;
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

/// An encoder counter register (`u16`, or `u32` for counters wider than 16 bits) to and
/// from the 16-bit word a vector carries.
pub trait CounterWord: Copy {
    /// The register's value of a word: the word itself for `u16`, sign-extended for `u32`
    /// (a count of −5 is `0xFFFF_FFFB`, which wraps like the counter for any width).
    fn from_word(word: u16) -> Self;
    /// The register's low 16 bits.
    fn to_word(self) -> u16;
}

impl CounterWord for u16 {
    fn from_word(word: u16) -> u16 {
        word
    }
    fn to_word(self) -> u16 {
        self
    }
}

impl CounterWord for u32 {
    fn from_word(word: u16) -> u32 {
        word as i16 as i32 as u32
    }
    fn to_word(self) -> u16 {
        self as u16
    }
}

/// The `Balancer`'s readings of five words: gyro, accelerometer x and z codes, the left
/// and right encoder counters.
pub fn readings_of(w: &[u16; 5]) -> SensorReadings {
    SensorReadings {
        gyro: w[0],
        accel_x: w[1],
        accel_z: w[2],
        encoder_left: CounterWord::from_word(w[3]),
        encoder_right: CounterWord::from_word(w[4]),
    }
}

/// The five words of readings (the inverse of [`readings_of`] on words it made).
pub fn words_of(r: &SensorReadings) -> [u16; 5] {
    [
        r.gyro,
        r.accel_x,
        r.accel_z,
        r.encoder_left.to_word(),
        r.encoder_right.to_word(),
    ]
}

/// The readings of vector words 0..5.
fn readings(x: &[i16; VEC_WORDS]) -> SensorReadings {
    readings_of(&[
        x[0] as u16,
        x[1] as u16,
        x[2] as u16,
        x[3] as u16,
        x[4] as u16,
    ])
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

// Every module's adapter, the `Balancer` adapters per pitch law, `REPLAY_LAW` and the
// `pil_controllers!` list, derived from the firmware's text by `build.rs`.
include!(concat!(env!("OUT_DIR"), "/adapters.rs"));
