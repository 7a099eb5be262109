//! A static cost model for the paper's MCU, the HCS12X (CPU12 core): bus cycles per
//! `step` from the IR's operation counts ([`OpCounts`]), and the CPU load at a sample time.
//!
//! No compiler back end exists for the HCS12, so the firmware cannot be run there; this
//! estimate stands in for a measurement. Each counted operation is charged the CPU12
//! instruction that does it, with the cycle counts of the timing table in
//! `shared/notes/target-16bit.md` (Motorola CPU12 Reference Manual; binutils'
//! `m68hc11-opc.c`, HCS12 figures), plus the loads and stores that bring its operands in
//! and out of D/X/Y, which the table does not list: those are charged as extended-mode
//! `LDD`/`STD` at 3 cycles each, the cost the table gives for `ADDD` extended. Values are
//! 32-bit unless the op is 16-bit by nature (a multiply's operands), so an add or a compare
//! takes two 16-bit instructions.

use crate::fixed::{CompiledModule, OpCounts};

/// One 16-bit extended-mode load or store (`LDD`/`STD`/`LDY`/`STY`): the table's `ADDD`
/// extended, 3 cycles.
pub const MOVE: u64 = 3;
/// `EMULS`, 16×16→32: 3 cycles (table). With two operand loads and a 32-bit store (D:Y).
pub const MUL: u64 = 3 + 2 * MOVE + 2 * MOVE;
/// A 32-bit add, subtract or negate: `ADDD` extended (3, table) on the low word, the same
/// (`ADCB`/`ADCA` pair) on the high word, and a 32-bit store.
pub const ADD: u64 = 2 * 3 + 2 * MOVE;
/// A 32-bit shift by one bit: `ASLD`/`LSRD` (1 cycle, table) on each word, with the carry
/// through (`ROL`/`ROR` of the other word, counted the same).
pub const SHIFT_PER_BIT: u64 = 2;
/// Getting a value into registers and back for a shift (a 32-bit load and store).
pub const SHIFT_SETUP: u64 = 4 * MOVE;
/// `EDIVS`, 32/16: 12 cycles (table), with the dividend, divisor and quotient moves.
pub const DIV: u64 = 12 + 4 * MOVE;
/// `ETBL`, 16-bit table lookup and interpolate: 10 cycles (table), with the index shift
/// and offset (`SUBD`, `ASLD`×2, `LDX`: about 10) and the store.
pub const LOOKUP: u64 = 10 + 10 + MOVE;
/// A 32-bit compare and branch: `CPD` extended (3, like `ADDD`) on each word and a taken
/// or untaken `BGT`-class branch (1 to 3; 2 charged) after each.
pub const COMPARE: u64 = 2 * (3 + 2);

/// Estimated bus cycles of one step with operation counts `ops`.
pub fn hcs12x_cycles(ops: &OpCounts) -> u64 {
    let n = |v: usize| v as u64;
    n(ops.muls) * MUL
        + n(ops.adds) * ADD
        + n(ops.shift_bits) * SHIFT_PER_BIT
        + n(ops.shifts) * SHIFT_SETUP
        + n(ops.divs) * DIV
        + n(ops.lookups) * LOOKUP
        + n(ops.compares) * COMPARE
}

/// The fraction of the CPU (0..1) a step of `cycles` bus cycles takes every `sample_time`
/// seconds on a `bus_clock_hz` bus.
pub fn cpu_load(cycles: u64, sample_time: f64, bus_clock_hz: f64) -> f64 {
    cycles as f64 / (sample_time * bus_clock_hz)
}

/// The `Balancer`'s own work around the modules (`balancer/`): the encoder differences
/// and the saturated wheel-count sums (2 adds, 8 compares), the position error and its
/// halving (1 add, 1 shift of 1 bit, 2 compares), the position PD's rescaling (1 shift of
/// 3 bits), the total torque (1 add, 2 compares), the heading error and its scaling (1 add,
/// 1 shift of 2 bits, 2 compares), the yaw torque's halving (1 shift of 1 bit, 2 compares),
/// the saturations of the modules' inputs (about 10, 2 compares each) and the command
/// match (about 4 compares).
pub const BALANCER_GLUE: OpCounts = OpCounts {
    adds: 5,
    muls: 0,
    shifts: 4,
    shift_bits: 7,
    divs: 0,
    lookups: 0,
    compares: 40,
};

/// The sum of two operation counts.
pub fn add_counts(a: &OpCounts, b: &OpCounts) -> OpCounts {
    OpCounts {
        adds: a.adds + b.adds,
        muls: a.muls + b.muls,
        shifts: a.shifts + b.shifts,
        shift_bits: a.shift_bits + b.shift_bits,
        divs: a.divs + b.divs,
        lookups: a.lookups + b.lookups,
        compares: a.compares + b.compares,
    }
}

/// Whether a pitch law runs the position PD beside it (all but pole placement, whose
/// state feedback includes the position).
fn uses_position_pd(law: &str) -> bool {
    law != "pole_placement"
}

/// The modules one full `Balancer` step with pitch law `law` (a module name) runs: the
/// Kalman filter, odometry, the law, the position PD where the law uses it, the yaw PD and
/// the torque split. `accel_angle` and `kalman_init` run once at start-up and are not
/// counted.
pub fn balancer_modules(law: &str) -> Vec<&str> {
    let mut names = vec!["kalman", "odometry", law, "yaw", "torque_split"];
    if uses_position_pd(law) {
        names.push("position");
    }
    names
}

/// The operation counts of one full `Balancer` step with pitch law `law`: its
/// [`balancer_modules`] and [`BALANCER_GLUE`]. `None` if a module is missing.
pub fn balancer_counts(modules: &[CompiledModule], law: &str) -> Option<OpCounts> {
    balancer_modules(law)
        .iter()
        .try_fold(BALANCER_GLUE, |acc, name| {
            let module = modules.iter().find(|m| m.program().name == *name)?;
            Some(add_counts(&acc, &module.op_counts()))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_operation_costs_its_documented_cycles() {
        let one = |f: fn(&mut OpCounts)| {
            let mut ops = OpCounts::default();
            f(&mut ops);
            hcs12x_cycles(&ops)
        };
        assert_eq!(one(|o| o.muls = 1), 15);
        assert_eq!(one(|o| o.adds = 1), 12);
        assert_eq!(one(|o| o.divs = 1), 24);
        assert_eq!(one(|o| o.lookups = 1), 23);
        assert_eq!(one(|o| o.compares = 1), 10);
        assert_eq!(
            one(|o| {
                o.shifts = 1;
                o.shift_bits = 5
            }),
            12 + 10
        );
        assert_eq!(hcs12x_cycles(&OpCounts::default()), 0);
    }

    #[test]
    fn load_is_cycles_over_the_cycles_per_sample() {
        // 200 Hz on a 40 MHz bus: 200 000 cycles per sample.
        assert!((cpu_load(10_000, 0.005, 40e6) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn counts_add_field_by_field() {
        let s = add_counts(&BALANCER_GLUE, &BALANCER_GLUE);
        assert_eq!((s.adds, s.compares, s.shift_bits), (10, 80, 14));
        assert!(balancer_counts(&[], "backstepping").is_none());
    }
}
