//! The C side of the processor-in-the-loop harness (`verify/pil`): one entry point per
//! module and one for the `Balancer`, each the C twin of the PIL's Rust adapter of the
//! same controller, on the same `int16_t` vector words. `twsbr pil --lang c` writes this
//! file (`pil_c.c`) beside the firmware's C; it is test-bench code, never part of the
//! firmware `twsbr generate` writes.
//!
//! Each entry point owns its controller's state as a block-scope `static` (the harness
//! runs one controller at a time, from reset) and is called as `f(reset, x, u)`: with
//! `reset` it resets the state and returns; otherwise it reads its input words from `x`
//! (each word's bit pattern as the field's type: a `uint16_t` field takes the word modulo
//! 2^16, an `int32_t` one sign-extends it, as Rust's `as` does), steps, and writes its
//! output words to `u` (each output's low 16 bits).

use std::fmt::Write as _;

use super::c::{c_type, field, file_stem};
use crate::balancer::Wiring;
use crate::balancer::c::CNames;
use crate::fixed::{CompiledModule, Format};

/// A vector word as a field of `format`'s type.
fn from_word(format: Format, word: &str) -> String {
    match (format.signed, format.bits) {
        (true, 16) => word.to_string(),
        (false, 16) => format!("(uint16_t){word}"),
        (true, _) => format!("(int32_t){word}"),
        (false, _) => format!("(uint32_t)(int32_t){word}"),
    }
}

/// A field's low 16 bits as a word (two's complement wrap, as every compiler the harness
/// uses does it).
fn to_word(format: Format, value: &str) -> String {
    if format.signed && format.bits == 16 {
        value.to_string()
    } else {
        format!("(int16_t){value}")
    }
}

/// The name of a module's entry point.
pub fn module_entry(module: &str) -> String {
    format!("pil_c_{module}")
}

/// The name of the Balancer's entry point.
pub const BALANCER_ENTRY: &str = "pil_c_balancer";

/// `pil_c.c` for the firmware of `robot`.
pub fn pil_harness(robot: &str, modules: &[CompiledModule], wiring: &Wiring) -> String {
    let stem = file_stem(robot);
    let names = CNames::new(&stem, wiring);
    let mut text = format!(
        "/*\n * PIL entry points for `{robot}` (written by `twsbr pil --lang c`; test-bench code, not firmware).\n * See codegen/src/emit/c_pil.rs.\n */\n#include <stdbool.h>\n#include <stdint.h>\n/* One translation unit with the firmware, so that the compiler may inline each step into\n   its entry point as the Rust build's LTO inlines it into its adapter. */\n#include \"{stem}.c\"\n\n"
    );
    for module in modules {
        let name = &module.program().name;
        let _ = writeln!(
            text,
            "/* `{name}` on vector words (the PIL's Rust adapter of it, in C). */\nvoid {entry}(bool reset, const int16_t x[], int16_t u[]);\nvoid {entry}(bool reset, const int16_t x[], int16_t u[])\n{{\n    static {name}_state state;\n    {name}_inputs inputs;\n    {name}_outputs outputs;\n    if (reset) {{\n        {name}_init(&state);\n        return;\n    }}",
            entry = module_entry(name)
        );
        if module.inputs().is_empty() {
            text += "    (void)x;\n    inputs.reserved = 0u;\n";
        }
        for (k, info) in module.inputs().iter().enumerate() {
            let _ = writeln!(
                text,
                "    inputs.{} = {};",
                field(&info.field),
                from_word(info.format, &format!("x[{k}]"))
            );
        }
        let _ = writeln!(text, "    {name}_step(&state, &inputs, &outputs);");
        for (k, info) in module.outputs().iter().enumerate() {
            let _ = writeln!(
                text,
                "    u[{k}] = {};",
                to_word(info.format, &format!("outputs.{}", field(&info.field)))
            );
        }
        text += "}\n\n";
    }

    // The Balancer: readings in words 0..5, a command word and its argument in 5 and 6
    // (one vector in 64 gives one: the PIL's `command_of`), torques out.
    let counter = if wiring.counters.register_bits() == 16 {
        "(uint16_t)"
    } else {
        "(uint32_t)(int32_t)"
    };
    let x_cast = c_type(wiring.x);
    let op = |name: &str| names.constant(name);
    let _ = writeln!(
        text,
        "/* The `Balancer` on vector words: `law` its pitch law (the enumerator's value), with
   `commands` a command from words 5 and 6 as the PIL's `command_of` decodes them. */
void {BALANCER_ENTRY}(uint16_t law, bool commands, bool reset, const int16_t x[], int16_t u[]);
void {BALANCER_ENTRY}(uint16_t law, bool commands, bool reset, const int16_t x[], int16_t u[])
{{
    static {balancer} balancer;
    {readings} readings;
    {torques} torques;
    if (reset) {{
        {init_law}(&balancer, ({law_type})law);
        return;
    }}
    if (commands && ((((uint16_t)x[5]) & 0x3Fu) == 0u)) {{
        {command} command;
        const uint16_t kind = (uint16_t)(((uint16_t)x[5] >> 6) % 6u);
        command.lean = 0;
        command.rate = 0;
        command.x = 0;
        switch (kind) {{
        case 0u: command.operation = {balance}; break;
        case 1u: command.operation = {forward}; command.lean = x[6]; break;
        case 2u: command.operation = {backward}; command.lean = x[6]; break;
        case 3u: command.operation = {left}; command.rate = x[6]; break;
        case 4u: command.operation = {right}; command.rate = x[6]; break;
        default: command.operation = {go_to}; command.x = ({x_cast})x[6]; break;
        }}
        {set_command}(&balancer, &command);
    }}
    readings.gyro = (uint16_t)x[0];
    readings.accel_x = (uint16_t)x[1];
    readings.accel_z = (uint16_t)x[2];
    readings.encoder_left = {counter}x[3];
    readings.encoder_right = {counter}x[4];
    {step}(&balancer, &readings, &torques);
    u[0] = {left_word};
    u[1] = {right_word};
}}",
        balancer = names.item("balancer"),
        readings = names.item("readings"),
        torques = names.item("torques"),
        init_law = names.item("init_law"),
        law_type = names.item("pitch_law"),
        command = names.item("command"),
        set_command = names.item("set_command"),
        step = names.item("step"),
        balance = op("BALANCE"),
        forward = op("FORWARD"),
        backward = op("BACKWARD"),
        left = op("TURN_LEFT"),
        right = op("TURN_RIGHT"),
        go_to = op("GO_TO"),
        left_word = to_word(wiring.wheel, "torques.left"),
        right_word = to_word(wiring.wheel, "torques.right"),
    );
    text
}
