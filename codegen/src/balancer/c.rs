//! The `Balancer` as C99, printed from the [`Wiring`]: the `<robot>_` API (its types and
//! macros in the header, its functions in the source), the twin of the Rust
//! `balancer` module line for line.
//!
//! - `<robot>_init(balancer)` / `<robot>_init_law(balancer, law)`: reset (`Balancer::default`,
//!   `Balancer::new`);
//! - `<robot>_set_command(balancer, command)`: an operation (`Balancer::command`);
//! - `<robot>_step(balancer, readings, torques)`: one sample, from the timer ISR
//!   (`Balancer::step`).
//!
//! The caller owns the `<robot>_balancer` struct, which holds every module's state; nothing
//! is global. A law or an operation outside its enumeration (which C cannot rule out) is
//! handled without undefined behaviour: an unknown law gives zero pitch torque, an unknown
//! operation balances.

use std::fmt::Write as _;

use super::{Convert, CounterFrontEnd, LawWiring, Operation, Wiring};
use crate::emit::c::{c_type, comment, field, struct_typedef};
use crate::emit::upper;

impl Convert {
    /// `value` (a C expression in `from`) converted to `to`.
    pub fn c(self, value: &str) -> String {
        let source = if self.widens() {
            format!("(int32_t){value}")
        } else {
            value.to_string()
        };
        match self.operation() {
            Operation::Identity => source,
            Operation::Narrow(helper) => format!("fx_{helper}({source})"),
            Operation::Shift(helper, amount) => format!("fx_{helper}({source}, {amount}u)"),
        }
    }
}

impl CounterFrontEnd {
    /// The C type of an encoder register.
    fn c_register(self) -> &'static str {
        if self.register_bits() == 16 {
            "uint16_t"
        } else {
            "uint32_t"
        }
    }

    /// The body of `counter_value` (one `return`), sign-extending by the helpers of `fx.h`
    /// (no implementation-defined shift or narrowing).
    fn c_body(self) -> String {
        let spare = self.spare_bits();
        match (self.register_bits(), spare) {
            (16, 0) => "return (int32_t)fx_i16_of_bits(value);".to_string(),
            (16, _) => format!(
                "return fx_asr32((int32_t)fx_i16_of_bits((uint16_t)(((uint32_t)value << {spare}u) & 0xFFFFu)), {spare}u);"
            ),
            (_, 0) => "return fx_i32_of_bits(value);".to_string(),
            _ => format!("return fx_asr32(fx_i32_of_bits(value << {spare}u), {spare}u);"),
        }
    }

    /// The difference of two registers modulo the register's width.
    fn c_difference(self, now: &str, before: &str) -> String {
        if self.register_bits() == 16 {
            format!("(uint16_t)((uint32_t){now} - (uint32_t){before})")
        } else {
            format!("{now} - {before}")
        }
    }
}

/// The names of the C API of one robot's Balancer.
pub struct CNames {
    /// The functions' and types' prefix (`asac2011`).
    pub prefix: String,
    /// The macros' and enumerators' prefix (`ASAC2011`).
    pub upper: String,
}

impl CNames {
    /// The names for the file stem `stem`; a stem that is also a module's name (whose
    /// `<module>_state` and `<module>_init` it would collide with) gets `_robot`.
    pub fn new(stem: &str, wiring: &Wiring) -> CNames {
        let prefix = if wiring.states.iter().any(|s| s.name == stem) {
            format!("{stem}_robot")
        } else {
            stem.to_string()
        };
        CNames {
            upper: upper(&prefix),
            prefix,
        }
    }

    /// A type or function of the API: `<prefix>_<name>`.
    pub fn item(&self, name: &str) -> String {
        format!("{}_{name}", self.prefix)
    }

    /// A macro or enumerator of the API: `<PREFIX>_<NAME>`.
    pub fn constant(&self, name: &str) -> String {
        format!("{}_{name}", self.upper)
    }

    /// The enumerator of a law (`ASAC2011_LAW_POLE_PLACEMENT`).
    pub fn law(&self, law: &LawWiring) -> String {
        self.constant(&format!("LAW_{}", upper(&law.module)))
    }
}

/// The operations, in the order of the Rust `Command`: (enumerator suffix, doc).
const OPERATIONS: &[(&str, &str)] = &[
    (
        "BALANCE",
        "Stand up and hold the position and heading at the time of the command.",
    ),
    (
        "FORWARD",
        "Lean forward by `lean` (LEAN_FRAC, > 0) with the position loop off.",
    ),
    (
        "BACKWARD",
        "Lean backward by `lean` (LEAN_FRAC, > 0) with the position loop off.",
    ),
    (
        "TURN_LEFT",
        "Turn left (yaw rate > 0) at `rate` (RATE_FRAC).",
    ),
    (
        "TURN_RIGHT",
        "Turn right (yaw rate < 0) at `rate` (RATE_FRAC).",
    ),
    ("GO_TO", "Go to position `x` (POSITION_FRAC) and hold it."),
];

/// A `#define` with its doc.
fn define(lines: &[String], name: &str, value: i64) -> String {
    let mut text = comment(lines, "");
    let value = if value < 0 {
        format!("({value})")
    } else {
        value.to_string()
    };
    let _ = writeln!(text, "#define {name} {value}\n");
    text
}

fn line(text: &str) -> Vec<String> {
    vec![text.to_string()]
}

impl Wiring {
    /// The header part: the Balancer's macros, types and prototypes.
    pub fn c_header(&self, names: &CNames) -> String {
        let n = names;
        let mut text = String::from("/* ---- the balancer ---- */\n\n");
        let mut summary: Vec<String> = self.docs.summary.lines().map(str::to_string).collect();
        summary.extend([
            String::new(),
            format!(
                "API: `{0}_init` (or `{0}_init_law`) once, `{0}_set_command` for an operation, `{0}_step` every sample period from the timer ISR. The caller owns the `{0}_balancer`; nothing is global.",
                n.prefix
            ),
        ]);
        text += &comment(&summary, "");
        text += "\n";
        text += &define(
            &line(&self.docs.position),
            &n.constant("POSITION_FRAC"),
            i64::from(self.x.frac),
        );
        text += &define(
            &line(&self.docs.lean),
            &n.constant("LEAN_FRAC"),
            i64::from(self.lean.frac),
        );
        text += &define(
            &line(&self.docs.rate),
            &n.constant("RATE_FRAC"),
            i64::from(self.rate.frac),
        );
        text += &define(
            &line(&self.docs.torque),
            &n.constant("TORQUE_FRAC"),
            i64::from(self.wheel.frac),
        );
        text += &define(
            &line(&self.docs.wheel_limit),
            &n.constant("WHEEL_COUNT_LIMIT"),
            i64::from(self.wheel_count_limit),
        );
        text += &define(
            &line("The largest lean a command may ask, raw in the lean format."),
            &n.constant("LEAN_LIMIT"),
            i64::from(self.lean_limit),
        );
        text += &define(
            &line("The largest yaw rate a command may ask, raw in the yaw-rate format."),
            &n.constant("RATE_LIMIT"),
            i64::from(self.rate_limit),
        );
        text += &define(
            &line(
                "How many pitch laws the firmware holds (the enumerators of the pitch-law type).",
            ),
            &n.constant("LAW_COUNT"),
            self.laws.len() as i64,
        );

        text += &comment(&line("Which pitch law runs."), "");
        text += "typedef enum {\n";
        for (index, law) in self.laws.iter().enumerate() {
            text += &comment(&line(law.doc), "    ");
            let _ = writeln!(text, "    {} = {index},", n.law(law));
        }
        let _ = writeln!(text, "}} {};\n", n.item("pitch_law"));

        text += &comment(&line("The robot's operations."), "");
        text += "typedef enum {\n";
        for (index, (name, doc)) in OPERATIONS.iter().enumerate() {
            text += &comment(&line(doc), "    ");
            let _ = writeln!(text, "    {} = {index},", n.constant(name));
        }
        let _ = writeln!(text, "}} {};\n", n.item("operation"));

        let lean_type = c_type(self.lean);
        let rate_type = c_type(self.rate);
        let x_type = c_type(self.x);
        text += &struct_typedef(
            &n.item("command"),
            "An operation with its argument, in the formats above; the fields the operation does not use are ignored.".to_string(),
            vec![
                (line("The operation."), &n.item("operation"), "operation".into()),
                (
                    line("FORWARD, BACKWARD: the lean angle, raw (LEAN_FRAC)."),
                    lean_type,
                    "lean".into(),
                ),
                (
                    line("TURN_LEFT, TURN_RIGHT: the yaw rate, raw (RATE_FRAC)."),
                    rate_type,
                    "rate".into(),
                ),
                (
                    line("GO_TO: the target position, raw (POSITION_FRAC)."),
                    x_type,
                    "x".into(),
                ),
            ],
        );

        let counter = self.counters.c_register();
        text += &struct_typedef(
            &n.item("readings"),
            "One sample of raw sensor readings.".to_string(),
            vec![
                (
                    line("Gyro ADC code, offset binary (sensors.gyro)."),
                    "uint16_t",
                    "gyro".into(),
                ),
                (
                    line("Accelerometer forward-axis ADC code (sensors.accelerometer)."),
                    "uint16_t",
                    "accel_x".into(),
                ),
                (
                    line("Accelerometer up-axis ADC code (sensors.accelerometer)."),
                    "uint16_t",
                    "accel_z".into(),
                ),
                (
                    line(&self.counters.register_doc("Left")),
                    counter,
                    "encoder_left".into(),
                ),
                (
                    line(&self.counters.register_doc("Right")),
                    counter,
                    "encoder_right".into(),
                ),
            ],
        );
        let wheel = c_type(self.wheel);
        text += &struct_typedef(
            &n.item("torques"),
            "The torque commands of one sample, raw (TORQUE_FRAC).".to_string(),
            vec![
                (line("Left wheel torque CL, raw."), wheel, "left".into()),
                (line("Right wheel torque CR, raw."), wheel, "right".into()),
            ],
        );

        let module_types: Vec<String> = self
            .states
            .iter()
            .map(|s| format!("{}_state", s.name))
            .collect();
        let law_type = n.item("pitch_law");
        let command_type = n.item("command");
        let mut fields: Vec<(Vec<String>, &str, String)> = vec![
            (line("The selected pitch law."), &law_type, "law".into()),
            (
                line("The operation in force."),
                &command_type,
                "command".into(),
            ),
            (
                line("False until the first sample has set the encoder baselines."),
                "bool",
                "started".into(),
            ),
            (
                line("Previous left encoder counter."),
                counter,
                "last_left".into(),
            ),
            (
                line("Previous right encoder counter."),
                counter,
                "last_right".into(),
            ),
            (
                line(
                    "The total torque commanded at the previous sample (torque_split's input format), for the accelerometer compensation.",
                ),
                c_type(self.total),
                "torque_prev".into(),
            ),
            (
                line("Accumulated left-wheel counts."),
                "int16_t",
                "wheel_left".into(),
            ),
            (
                line("Accumulated right-wheel counts."),
                "int16_t",
                "wheel_right".into(),
            ),
            (
                line("The position to hold, POSITION_FRAC."),
                x_type,
                "x_ref".into(),
            ),
            (
                line("The heading to hold, in odometry's heading format."),
                c_type(self.delta),
                "delta_ref".into(),
            ),
            (
                line("The last position, for commands that hold it."),
                x_type,
                "x_last".into(),
            ),
            (
                line("The last heading, for commands that hold it."),
                c_type(self.delta),
                "delta_last".into(),
            ),
        ];
        for (state, ty) in self.states.iter().zip(&module_types) {
            fields.push((
                line(&format!(
                    "State of the `{}` module ({} bytes).",
                    state.name, state.ram_bytes
                )),
                ty,
                field(&state.name),
            ));
        }
        text += &struct_typedef(
            &n.item("balancer"),
            format!(
                "The controller with all its state: owned by the caller, set by `{}_init`.",
                n.prefix
            ),
            fields,
        );

        let balancer = n.item("balancer");
        text += &comment(
            &line(&format!(
                "A balancer at rest running `{}`, commanded to balance.",
                n.law(self.default_law())
            )),
            "",
        );
        let _ = writeln!(text, "void {}({balancer} *balancer);\n", n.item("init"));
        text += &comment(
            &line("A balancer at rest with the given pitch law, commanded to balance."),
            "",
        );
        let _ = writeln!(
            text,
            "void {}({balancer} *balancer, {law_type} law);\n",
            n.item("init_law")
        );
        text += &comment(
            &line("Gives an operation; it takes effect at the next step."),
            "",
        );
        let _ = writeln!(
            text,
            "void {}({balancer} *balancer, const {command_type} *command);\n",
            n.item("set_command")
        );
        text += &comment(
            &line("Runs one sample: sensors in, wheel torques out (call once per sample period)."),
            "",
        );
        let _ = writeln!(
            text,
            "void {}({balancer} *balancer, const {} *readings, {} *torques);\n",
            n.item("step"),
            n.item("readings"),
            n.item("torques")
        );
        text
    }

    /// The source part: the Balancer's functions.
    pub fn c_source(&self, names: &CNames) -> String {
        let n = names;
        let balancer = n.item("balancer");
        let mut text = String::from("/* ---- the balancer ---- */\n\n");
        let counter = self.counters.c_register();
        let counter_value = n.item("counter_value");
        text += &comment(&line(&self.counters.doc()), "");
        let _ = writeln!(
            text,
            "static int32_t {counter_value}({counter} value)\n{{\n    {}\n}}\n",
            self.counters.c_body()
        );
        let limit = n.constant("WHEEL_COUNT_LIMIT");
        let accumulate =
            |count: &str| -> String { format!("fx_clamp16(fx_sat16({count}), -{limit}, {limit})") };

        // One function per law: its inputs converted, its step, its torque converted.
        let x_dot_type = c_type(self.x_dot);
        for law in &self.laws {
            let module = &law.module;
            let position_parameters = if law.position.is_some() {
                format!(", int32_t x_error, {x_dot_type} x_dot")
            } else {
                String::new()
            };
            text += &comment(
                &line(&format!(
                    "The `{module}` law's pitch torque C_T, in the 32-bit sum of torques' format ({}).",
                    law.torque.to
                )),
                "",
            );
            let _ = writeln!(
                text,
                "static int32_t {}({module}_state *state, const kalman_outputs *estimate, {} theta_ref{position_parameters})\n{{",
                n.item(&format!("{module}_torque")),
                c_type(self.lean)
            );
            let _ = writeln!(
                text,
                "    {module}_inputs inputs;\n    {module}_outputs outputs;"
            );
            let _ = writeln!(
                text,
                "    inputs.theta = {};",
                law.theta.c("estimate->theta")
            );
            let _ = writeln!(
                text,
                "    inputs.theta_dot = {};",
                law.theta_dot.c("estimate->theta_dot")
            );
            let _ = writeln!(
                text,
                "    inputs.theta_ref = {};",
                law.theta_ref.c("theta_ref")
            );
            if let Some((x_error, x_dot)) = law.position {
                let _ = writeln!(text, "    inputs.x_error = {};", x_error.c("x_error"));
                let _ = writeln!(text, "    inputs.x_dot = {};", x_dot.c("x_dot"));
            }
            let _ = writeln!(text, "    {module}_step(state, &inputs, &outputs);");
            let _ = writeln!(text, "    return {};\n}}\n", law.torque.c("outputs.torque"));
        }

        // init_law and init.
        text += &comment(
            &line("A balancer at rest with the given pitch law, commanded to balance."),
            "",
        );
        let _ = writeln!(
            text,
            "void {}({balancer} *balancer, {} law)\n{{",
            n.item("init_law"),
            n.item("pitch_law")
        );
        for statement in [
            "balancer->law = law;".to_string(),
            format!("balancer->command.operation = {};", n.constant("BALANCE")),
            "balancer->command.lean = 0;".into(),
            "balancer->command.rate = 0;".into(),
            "balancer->command.x = 0;".into(),
            "balancer->started = false;".into(),
            "balancer->last_left = 0u;".into(),
            "balancer->last_right = 0u;".into(),
            "balancer->torque_prev = 0;".into(),
            "balancer->wheel_left = 0;".into(),
            "balancer->wheel_right = 0;".into(),
            "balancer->x_ref = 0;".into(),
            "balancer->delta_ref = 0;".into(),
            "balancer->x_last = 0;".into(),
            "balancer->delta_last = 0;".into(),
        ] {
            let _ = writeln!(text, "    {statement}");
        }
        for state in &self.states {
            let _ = writeln!(
                text,
                "    {}_init(&balancer->{});",
                state.name,
                field(&state.name)
            );
        }
        text += "}\n\n";
        text += &comment(
            &line(&format!(
                "A balancer at rest running `{}`, commanded to balance.",
                n.law(self.default_law())
            )),
            "",
        );
        let _ = writeln!(
            text,
            "void {}({balancer} *balancer)\n{{\n    {}(balancer, {});\n}}\n",
            n.item("init"),
            n.item("init_law"),
            n.law(self.default_law())
        );

        // set_command.
        text += &comment(
            &line("Gives an operation; it takes effect at the next step."),
            "",
        );
        let _ = writeln!(
            text,
            "void {}({balancer} *balancer, const {} *command)\n{{",
            n.item("set_command"),
            n.item("command")
        );
        let _ = writeln!(
            text,
            "    /* Forward and backward run with the position loop off: the position to hold\n       after them is where the robot is, not where it was. */\n    const bool free_motion = (balancer->command.operation == {}) || (balancer->command.operation == {});",
            n.constant("FORWARD"),
            n.constant("BACKWARD")
        );
        let _ = writeln!(text, "    balancer->command = *command;");
        let _ = writeln!(text, "    switch (command->operation) {{");
        let _ = writeln!(
            text,
            "    case {}:\n        balancer->x_ref = balancer->x_last;\n        balancer->delta_ref = balancer->delta_last;\n        break;",
            n.constant("BALANCE")
        );
        let _ = writeln!(
            text,
            "    case {}:\n        balancer->x_ref = command->x;\n        break;",
            n.constant("GO_TO")
        );
        let _ = writeln!(
            text,
            "    case {}:\n    case {}:\n        if (free_motion) {{\n            balancer->x_ref = balancer->x_last;\n        }}\n        break;",
            n.constant("TURN_LEFT"),
            n.constant("TURN_RIGHT")
        );
        text += "    default:\n        break;\n    }\n}\n\n";

        // step.
        text += &comment(
            &line("Runs one sample: sensors in, wheel torques out (call once per sample period)."),
            "",
        );
        let _ = writeln!(
            text,
            "void {}({balancer} *balancer, const {} *readings, {} *torques)\n{{",
            n.item("step"),
            n.item("readings"),
            n.item("torques")
        );
        let lean = c_type(self.lean);
        let rate = c_type(self.rate);
        let difference = c_type(self.difference);
        let total = c_type(self.total);
        let _ = writeln!(
            text,
            "    const bool first_sample = !balancer->started;\n    kalman_inputs estimate_inputs;\n    kalman_outputs estimate;\n    odometry_inputs motion_inputs;\n    odometry_outputs motion;\n    torque_split_inputs split_inputs;\n    torque_split_outputs wheels;\n    {lean} theta_ref;\n    bool position_loop;\n    {rate} rate_ref;\n    int32_t x_error;\n    {x_dot_type} x_dot;\n    int32_t pitch_torque;\n    bool uses_position_pd;\n    int32_t position_torque;\n    {total} total;\n    {difference} difference;\n    int32_t step_left;\n    int32_t step_right;"
        );
        let kalman_theta = field(&self.kalman_theta_field);
        let _ = writeln!(
            text,
            "    /* Encoder front end: wrapping counters to saturating accumulated counts. */
    if (first_sample) {{
        accel_angle_inputs angle_inputs;
        accel_angle_outputs raw;
        kalman_init_inputs init_inputs;
        kalman_init_outputs initial;
        /* The counters read zero upright at the origin: the first reading is the wheel
           angle itself (sign-extended), not a baseline. */
        balancer->last_left = readings->encoder_left;
        balancer->last_right = readings->encoder_right;
        balancer->wheel_left = {};
        balancer->wheel_right = {};
        /* The filter starts from the accelerometer angle at rest. */
        angle_inputs.accel_x_code = readings->accel_x;
        angle_inputs.accel_z_code = readings->accel_z;
        accel_angle_step(&balancer->accel_angle, &angle_inputs, &raw);
        init_inputs.theta_raw = {};
        kalman_init_step(&balancer->kalman_init, &init_inputs, &initial);
        balancer->kalman.{kalman_theta} = {};
        balancer->started = true;
    }}",
            accumulate(&format!("{counter_value}(readings->encoder_left)")),
            accumulate(&format!("{counter_value}(readings->encoder_right)")),
            self.theta_raw.c("raw.theta_raw"),
            self.initial_theta.c("initial.theta"),
        );
        let _ = writeln!(
            text,
            "    /* The change since the last reading, modulo the counter's width. */
    step_left = {counter_value}({});
    step_right = {counter_value}({});
    balancer->last_left = readings->encoder_left;
    balancer->last_right = readings->encoder_right;
    balancer->wheel_left = {};
    balancer->wheel_right = {};
",
            self.counters
                .c_difference("readings->encoder_left", "balancer->last_left"),
            self.counters
                .c_difference("readings->encoder_right", "balancer->last_right"),
            accumulate("fx_add32((int32_t)balancer->wheel_left, step_left)"),
            accumulate("fx_add32((int32_t)balancer->wheel_right, step_right)"),
        );
        let _ = writeln!(
            text,
            "    estimate_inputs.gyro_code = readings->gyro;
    estimate_inputs.accel_x_code = readings->accel_x;
    estimate_inputs.accel_z_code = readings->accel_z;
    estimate_inputs.torque_prev = {};
    kalman_step(&balancer->kalman, &estimate_inputs, &estimate);
    motion_inputs.wheel_left = balancer->wheel_left;
    motion_inputs.wheel_right = balancer->wheel_right;
    motion_inputs.theta = {};
    odometry_step(&balancer->odometry, &motion_inputs, &motion);
    if (first_sample) {{
        /* Odometry differentiates from its previous sample: run it again on the same
           sample, so that the rates start at zero rather than at the first position
           over Ts. */
        odometry_step(&balancer->odometry, &motion_inputs, &motion);
    }}",
            self.torque_prev.c("balancer->torque_prev"),
            self.theta_for_odometry.c("estimate.theta"),
        );
        if let Some(observer) = self.accel_bias {
            let _ = writeln!(
                text,
                "    /* The pitch offset of the accelerometer bias, removed before the law sees the
       pitch (odometry keeps the filter's, which it was given). */
    {{
        accel_bias_inputs offset_inputs;
        accel_bias_outputs corrected;
        offset_inputs.theta = {};
        offset_inputs.theta_dot = {};
        offset_inputs.x_dot = {};
        accel_bias_step(&balancer->accel_bias, &offset_inputs, &corrected);
        estimate.theta = {};
    }}",
                observer.theta.c("estimate.theta"),
                observer.theta_dot.c("estimate.theta_dot"),
                observer.x_dot.c("motion.x_dot"),
                observer.corrected.c("corrected.theta"),
            );
        }
        let _ = writeln!(
            text,
            "    balancer->x_last = motion.x;
    balancer->delta_last = motion.delta;
"
        );
        let lean_limit = n.constant("LEAN_LIMIT");
        let rate_limit = n.constant("RATE_LIMIT");
        let _ = writeln!(
            text,
            "    /* References from the operation in force (an unknown one balances). */
    switch (balancer->command.operation) {{
    case {forward}:
        theta_ref = fx_clamp16(balancer->command.lean, 0, {lean_limit});
        position_loop = false;
        rate_ref = 0;
        break;
    case {backward}:
        theta_ref = fx_neg16(fx_clamp16(balancer->command.lean, 0, {lean_limit}));
        position_loop = false;
        rate_ref = 0;
        break;
    case {left}:
        theta_ref = 0;
        position_loop = true;
        rate_ref = fx_clamp16(balancer->command.rate, 0, {rate_limit});
        break;
    case {right}:
        theta_ref = 0;
        position_loop = true;
        rate_ref = fx_neg16(fx_clamp16(balancer->command.rate, 0, {rate_limit}));
        break;
    default:
        theta_ref = 0;
        position_loop = true;
        rate_ref = 0;
        break;
    }}
    if (rate_ref != 0) {{
        /* While turning, the heading reference follows the heading. */
        balancer->delta_ref = motion.delta;
    }}
    /* Position error x - x_ref, zero while the position loop is off. */
    if (position_loop) {{
        x_error = fx_sub32((int32_t)motion.x, (int32_t)balancer->x_ref);
        x_dot = motion.x_dot;
    }} else {{
        x_error = 0;
        x_dot = 0;
    }}
",
            forward = n.constant("FORWARD"),
            backward = n.constant("BACKWARD"),
            left = n.constant("TURN_LEFT"),
            right = n.constant("TURN_RIGHT"),
        );
        text += "    /* The pitch law in use (an unknown one gives no torque). */\n    switch (balancer->law) {\n";
        for law in &self.laws {
            let position_arguments = if law.position.is_some() {
                ", x_error, x_dot"
            } else {
                ""
            };
            let _ = writeln!(
                text,
                "    case {}:\n        pitch_torque = {}(&balancer->{}, &estimate, theta_ref{position_arguments});\n        uses_position_pd = {};\n        break;",
                n.law(law),
                n.item(&format!("{}_torque", law.module)),
                field(&law.module),
                law.position.is_none()
            );
        }
        text += "    default:\n        pitch_torque = 0;\n        uses_position_pd = false;\n        break;\n    }\n";
        match self.position {
            Some(position) => {
                let _ = writeln!(
                    text,
                    "    if (uses_position_pd) {{
        position_inputs inputs;
        position_outputs outputs;
        inputs.x_error = {};
        inputs.x_dot = {};
        position_step(&balancer->position, &inputs, &outputs);
        position_torque = {};
    }} else {{
        position_torque = 0;
    }}",
                    position.x_error.c("x_error"),
                    position.x_dot.c("x_dot"),
                    position.torque.c("outputs.torque")
                );
            }
            None if self.additive => {
                text += "    /* Every law runs a position PD of its own (designed for it): no shared one adds here. */\n    (void)uses_position_pd;\n    position_torque = 0;\n";
            }
            None => {
                text += "    /* \"printed\": C_T = [...]/g1 - C_X, so C = C_X + C_T does not depend on C_X. */\n    (void)uses_position_pd;\n    position_torque = 0;\n";
            }
        }
        let _ = writeln!(
            text,
            "    total = {};\n    balancer->torque_prev = total;",
            self.total_in.c("fx_add32(pitch_torque, position_torque)")
        );
        match self.yaw {
            Some(yaw) => {
                let _ = writeln!(
                    text,
                    "    {{
        yaw_inputs inputs;
        yaw_outputs outputs;
        const int32_t delta_error = fx_sub32((int32_t)balancer->delta_ref, (int32_t)motion.delta);
        inputs.delta_error = {};
        inputs.rate_ref = {};
        inputs.delta_dot = {};
        yaw_step(&balancer->yaw, &inputs, &outputs);
        difference = {};
    }}",
                    yaw.delta_error.c("delta_error"),
                    yaw.rate_ref.c("rate_ref"),
                    yaw.delta_dot.c("motion.delta_dot"),
                    yaw.torque.c("outputs.torque")
                );
            }
            None => text += "    difference = 0;\n",
        }
        text += "    split_inputs.total = total;
    split_inputs.difference = difference;
    torque_split_step(&balancer->torque_split, &split_inputs, &wheels);
    torques->left = wheels.left;
    torques->right = wheels.right;
}

";
        text
    }
}
