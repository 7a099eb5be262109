//! Raw spec to checked [`Spec`]: names, values, expressions, units, dynamics, controllers.
//!
//! Every check runs on whatever decoded, and every failure is recorded, so one pass over
//! a spec reports all of its problems. A check that depends on an earlier one being clean
//! (the linearization needs resolved, acyclic, differentiable dynamics) runs only when
//! that earlier part produced no error, so one mistake is not reported three times.

use std::collections::{BTreeSet, HashMap};
use std::ops::Range;

use indexmap::IndexMap;
use nalgebra::{DMatrix, DVector};
use toml::Spanned;

use super::decode::{RawSpec, decode};
use super::raw::*;
use super::*;
use crate::diagnostic::{Collector, Diagnostics, SourceFile};
use crate::expr::{self, Expr, Func};
use crate::units::{self, Dimension};

/// The names a two-wheeled robot's controllers rely on; see README "Required names".
const BALANCE_STATES: [&str; 4] = ["theta", "theta_dot", "x", "x_dot"];
const YAW_STATES: [&str; 2] = ["delta", "delta_dot"];
const TORQUE_SUM_INPUT: &str = "C";
const TORQUE_DIFFERENCE_INPUT: &str = "Cd";
/// The heading state: declaring it makes [`TRACK_WIDTH`] a required parameter.
const HEADING_STATE: &str = "delta";
/// The pitch laws the firmware's `Balancer` can run (LQR is designed and analysed only).
const FIRMWARE_PITCH_LAWS: [&str; 4] = ["pole_placement", "pid", "backstepping", "sliding_mode"];

/// Names that scenario quantities may use.
const SCENARIO_CONSTANTS: [(&str, f64); 2] = [
    ("pi", std::f64::consts::PI),
    ("deg", std::f64::consts::PI / 180.0),
];

/// How far from zero the dynamics may be at the upright point and still count as an
/// equilibrium (absolute, in the state derivative's unit).
const EQUILIBRIUM_TOLERANCE: f64 = 1e-9;

pub(super) fn validate(source: SourceFile) -> Result<Spec, Diagnostics> {
    let mut collector = Collector::new(&source);
    let raw = decode(&source.text, &mut collector);
    let spec = Checker {
        c: &mut collector,
        raw: &raw,
    }
    .check();
    if spec.is_none() && collector.count() == 0 {
        // Every path that gives up records why; this guards that promise.
        collector.error(
            0..0,
            "(spec)",
            "internal error: validation failed without a diagnostic; please report this spec",
        );
    }
    let diagnostics = collector.finish();
    match spec {
        Some(spec) if diagnostics.is_empty() => Ok(spec),
        _ => Err(diagnostics),
    }
}

/// Everything a [`Spec`] holds but its source.
struct Checked {
    robot: Robot,
    parameters: IndexMap<String, Parameter>,
    definitions: IndexMap<String, Definition>,
    states: Vec<State>,
    inputs: Vec<Input>,
    sensors: Sensors,
    actuators: Actuators,
    controllers: Controllers,
    commands: CommandLimits,
    estimator: Estimator,
    target: Target,
    scenarios: Vec<Scenario>,
}

impl Checked {
    fn into_spec(self, source: SourceFile) -> Spec {
        Spec {
            source,
            robot: self.robot,
            parameters: self.parameters,
            definitions: self.definitions,
            states: self.states,
            inputs: self.inputs,
            sensors: self.sensors,
            actuators: self.actuators,
            controllers: self.controllers,
            commands: self.commands,
            estimator: self.estimator,
            target: self.target,
            scenarios: self.scenarios,
        }
    }
}

/// What a name in an expression refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum SymbolKind {
    Parameter,
    Definition,
    State,
    Input,
}

impl SymbolKind {
    fn section(self) -> &'static str {
        match self {
            SymbolKind::Parameter => "parameters",
            SymbolKind::Definition => "definitions",
            SymbolKind::State => "states",
            SymbolKind::Input => "inputs",
        }
    }
}

/// A law's gains as the spec gives them: the values, or the poles to design them from
/// (with the span of the list).
/// Poles of the PID designed with its position PD: four gains for the given ki.
const PID_POLES: usize = 4;

enum GainsOrPoles<'k> {
    Gains(Vec<&'k Spanned<f64>>),
    Poles(Vec<Pole>, Range<usize>),
}

struct Checker<'c, 's, 'r> {
    c: &'c mut Collector<'s>,
    raw: &'r RawSpec,
}

/// A parsed expression and where it was written.
struct SourcedExpr {
    expr: Expr,
    text: String,
    identifiers: Vec<(String, Range<usize>)>,
}

impl Checker<'_, '_, '_> {
    fn check(&mut self) -> Option<Spec> {
        let symbols = self.check_names();
        let robot = self.check_robot();
        let parameters = self.check_parameters();
        let states = self.check_signals(&self.raw.states, "states");
        let inputs = self.check_signals(&self.raw.inputs, "inputs");
        let definitions = self.check_definitions(&symbols, &states, &inputs);
        let dynamics = self.check_dynamics(&symbols, &definitions, &states, &inputs);
        self.check_required_names(&states, &inputs);
        self.check_required_parameters(&parameters, &states);
        let sensors = self.check_sensors(&states);
        let actuators = self.check_actuators();
        let controllers = self.check_controllers(&states, &inputs);
        let commands = self.check_commands(&states);
        let estimator = self.check_estimator(&parameters, sensors.as_ref());
        let target = self.check_target();
        let scenarios = self.check_scenarios(&states, &inputs, controllers.as_ref());

        let dynamics = dynamics?;
        let states = states
            .into_iter()
            .zip(dynamics)
            .map(|(signal, (derivative_text, derivative))| State {
                name: signal.name,
                unit: signal.unit,
                dimension: signal.dimension,
                range: signal.range,
                doc: signal.doc,
                derivative_text,
                derivative,
            })
            .collect::<Vec<_>>();
        let inputs = inputs
            .into_iter()
            .map(|signal| Input {
                name: signal.name,
                unit: signal.unit,
                dimension: signal.dimension,
                range: signal.range,
                doc: signal.doc,
            })
            .collect::<Vec<_>>();
        let checked = Checked {
            robot: robot?,
            parameters,
            definitions: definitions.unwrap_or_default(),
            states,
            inputs,
            sensors: sensors?,
            actuators: actuators?,
            controllers: controllers?,
            commands: commands?,
            estimator: estimator?,
            target: target?,
            scenarios,
        };
        let mut spec = checked.into_spec(self.c.source.clone());
        if self.c.count() == 0 {
            self.check_linearization(&spec);
        }
        if self.c.count() == 0 {
            self.fill_yaw_gains(&mut spec);
            self.fill_pid_gains(&mut spec);
            self.fill_position_gains(&mut spec);
            self.fill_accel_bias_weights(&mut spec);
            self.fill_backstepping_integral_limit(&mut spec);
            self.check_counter_width(&spec);
        }
        Some(spec)
    }

    // ---- names ------------------------------------------------------------------------

    /// Every name across parameters, definitions, states and inputs: valid, and unique.
    fn check_names(&mut self) -> HashMap<String, SymbolKind> {
        let mut symbols: HashMap<String, SymbolKind> = HashMap::new();
        let sections: [(SymbolKind, Vec<&Spanned<String>>); 4] = [
            (
                SymbolKind::Parameter,
                self.raw.parameters.iter().map(|(k, _)| k).collect(),
            ),
            (
                SymbolKind::Definition,
                self.raw.definitions.iter().map(|(k, _)| k).collect(),
            ),
            (
                SymbolKind::State,
                self.raw.states.iter().map(|(k, _)| k).collect(),
            ),
            (
                SymbolKind::Input,
                self.raw.inputs.iter().map(|(k, _)| k).collect(),
            ),
        ];
        for (kind, keys) in sections {
            for key in keys {
                let name = key.get_ref();
                let field = format!("{}.{name}", kind.section());
                if let Some(problem) = identifier_problem(name) {
                    self.c.error(key.span(), &field, problem);
                    continue;
                }
                if let Some(previous) = symbols.get(name) {
                    self.c.error(
                        key.span(),
                        &field,
                        format!("`{name}` is already declared in [{}]", previous.section()),
                    );
                    continue;
                }
                symbols.insert(name.clone(), kind);
            }
        }
        symbols
    }

    fn check_robot(&mut self) -> Option<Robot> {
        let robot = self.raw.robot.as_ref()?.get_ref();
        self.require_text(&robot.name, "robot.name");
        Some(Robot {
            name: robot.name.get_ref().clone(),
            doc: robot
                .doc
                .as_ref()
                .map(|doc| doc.get_ref().clone())
                .unwrap_or_default(),
        })
    }

    // ---- parameters, states, inputs ---------------------------------------------------

    fn check_parameters(&mut self) -> IndexMap<String, Parameter> {
        let mut parameters = IndexMap::new();
        for (key, entry) in &self.raw.parameters {
            let name = key.get_ref();
            let path = format!("parameters.{name}");
            let raw = entry.get_ref();
            let dimension = self.check_unit(&raw.unit, &format!("{path}.unit"));
            self.require_text(&raw.doc, &format!("{path}.doc"));
            let value = *raw.value.get_ref();
            let mut ok = self.require_finite(&raw.value, &format!("{path}.value"));
            if ok
                && let Some(dimension) = dimension
                && let Some(quantity) = positive_quantity(dimension)
                && value <= 0.0
            {
                self.c.error(
                    raw.value.span(),
                    format!("{path}.value"),
                    format!("a {quantity} must be > 0, got {value}"),
                );
                ok = false;
            }
            let uncertainty = match (&raw.uncertainty, &raw.uncertainty_pct) {
                (Some(_), Some(pct)) => {
                    self.c.error(
                        pct.span(),
                        format!("{path}.uncertainty_pct"),
                        "give either `uncertainty` (absolute) or `uncertainty_pct`, not both",
                    );
                    None
                }
                (Some(absolute), None) => {
                    self.check_uncertainty(absolute, 1.0, value, &format!("{path}.uncertainty"))
                }
                (None, Some(pct)) => {
                    let pct_path = format!("{path}.uncertainty_pct");
                    if self.require_at_most(pct, 100.0, " %", &pct_path) {
                        self.check_uncertainty(pct, value.abs() / 100.0, value, &pct_path)
                    } else {
                        None
                    }
                }
                (None, None) => None,
            };
            if let (true, Some(dimension)) = (ok, dimension) {
                parameters.insert(
                    name.clone(),
                    Parameter {
                        value,
                        unit: raw.unit.get_ref().clone(),
                        dimension,
                        doc: raw.doc.get_ref().clone(),
                        uncertainty,
                    },
                );
            }
        }
        parameters
    }

    /// An uncertainty as an absolute spread, which must keep a positive quantity positive.
    fn check_uncertainty(
        &mut self,
        raw: &Spanned<f64>,
        scale: f64,
        value: f64,
        path: &str,
    ) -> Option<f64> {
        if !self.require_finite(raw, path) {
            return None;
        }
        let spread = raw.get_ref() * scale;
        if *raw.get_ref() < 0.0 {
            self.c.error(
                raw.span(),
                path,
                format!("must be >= 0, got {}", raw.get_ref()),
            );
            return None;
        }
        if value > 0.0 && spread >= value {
            self.c.error(
                raw.span(),
                path,
                format!("a spread of +-{spread} would let the value {value} reach zero or below"),
            );
            return None;
        }
        Some(spread)
    }

    fn check_signals(
        &mut self,
        entries: &[(Spanned<String>, Spanned<RawSignal>)],
        section: &str,
    ) -> Vec<Signal> {
        let mut signals = Vec::new();
        for (key, entry) in entries {
            let name = key.get_ref();
            let path = format!("{section}.{name}");
            let raw = entry.get_ref();
            let dimension = self.check_unit(&raw.unit, &format!("{path}.unit"));
            self.require_text(&raw.doc, &format!("{path}.doc"));
            let range = self.check_range(&raw.range, &format!("{path}.range"));
            signals.push(Signal {
                name: name.clone(),
                unit: raw.unit.get_ref().clone(),
                dimension: dimension.unwrap_or(Dimension::DIMENSIONLESS),
                unit_ok: dimension.is_some(),
                // An invalid range (reported) constrains nothing, so that scenario values
                // are not also reported as outside it.
                range: range.unwrap_or([f64::NEG_INFINITY, f64::INFINITY]),
                doc: raw.doc.get_ref().clone(),
            });
        }
        signals
    }

    fn check_range(&mut self, range: &Spanned<Pair>, path: &str) -> Option<[f64; 2]> {
        let [min, max] = range.get_ref().0;
        if !min.is_finite() || !max.is_finite() {
            self.c.error(
                range.span(),
                path,
                format!("must be finite, got [{min}, {max}]"),
            );
            return None;
        }
        if min >= max {
            self.c.error(
                range.span(),
                path,
                format!("min must be < max, got [{min}, {max}]"),
            );
            return None;
        }
        Some([min, max])
    }

    fn check_required_names(&mut self, states: &[Signal], inputs: &[Signal]) {
        if self.raw.damaged.contains(&"states") || self.raw.damaged.contains(&"inputs") {
            return;
        }
        let states_span = self.raw.states.first().map_or(0..0, |(k, _)| k.span());
        let inputs_span = self.raw.inputs.first().map_or(0..0, |(k, _)| k.span());
        for name in BALANCE_STATES {
            if !states.iter().any(|s| s.name == name) {
                self.c.error(
                    states_span.clone(),
                    "states",
                    format!(
                        "a two-wheeled robot needs the state `{name}` (see README, required names)"
                    ),
                );
            }
        }
        if !inputs.iter().any(|s| s.name == TORQUE_SUM_INPUT) {
            self.c.error(
                inputs_span,
                "inputs",
                format!("a two-wheeled robot needs the input `{TORQUE_SUM_INPUT}` (sum of the wheel torques)"),
            );
        }
    }

    /// The parameters the firmware and the verifier read by role: gravity and the wheel
    /// radius always, the track width when the spec models the heading. Each must be
    /// declared with its unit and be positive. A parameter that failed its own checks has
    /// been reported already and is not reported again.
    fn check_required_parameters(
        &mut self,
        parameters: &IndexMap<String, Parameter>,
        states: &[Signal],
    ) {
        if self.raw.damaged.contains(&"parameters") {
            return;
        }
        let mut required = vec![
            (
                GRAVITY,
                Dimension::METRE.div(SECOND.powi(2)),
                "m/s^2",
                "gravity",
            ),
            (WHEEL_RADIUS, Dimension::METRE, "m", "the wheel radius"),
        ];
        if states.iter().any(|s| s.name == HEADING_STATE) {
            required.push((
                TRACK_WIDTH,
                Dimension::METRE,
                "m",
                "the distance between the wheels (the heading is modelled)",
            ));
        }
        let section_span = self.raw.parameters.first().map_or(0..0, |(k, _)| k.span());
        for (name, dimension, unit, meaning) in required {
            let Some((_, entry)) = self
                .raw
                .parameters
                .iter()
                .find(|(k, _)| k.get_ref() == name)
            else {
                if !self.undecoded(name) {
                    self.c.error(
                        section_span.clone(),
                        "parameters",
                        format!(
                            "a two-wheeled robot needs the parameter `{name}`, {meaning}, in {unit} (see README, required names)"
                        ),
                    );
                }
                continue;
            };
            // Absent from the checked map: its own problem was reported.
            let Some(parameter) = parameters.get(name) else {
                continue;
            };
            if parameter.dimension != dimension {
                self.c.error(
                    entry.get_ref().unit.span(),
                    format!("parameters.{name}.unit"),
                    format!(
                        "`{name}` is {meaning} and must be in {unit}, got `{}`",
                        parameter.unit
                    ),
                );
            } else if parameter.value <= 0.0 {
                self.c.error(
                    entry.get_ref().value.span(),
                    format!("parameters.{name}.value"),
                    format!(
                        "`{name}` is {meaning} and must be > 0, got {}",
                        parameter.value
                    ),
                );
            }
        }
    }

    // ---- expressions ------------------------------------------------------------------

    /// Parses an expression field, reporting parse errors and unknown names at their column.
    fn parse_expression(
        &mut self,
        field: &Spanned<String>,
        path: &str,
        known: &dyn Fn(&str) -> bool,
    ) -> Option<SourcedExpr> {
        let text = field.get_ref();
        let base = verbatim_content_start(&self.c.source.text, field.span().start, text);
        // A span of the expression as a span of the source; the whole string when the
        // string is not written verbatim (escapes), so that no column is wrong.
        let in_source = |span: expr::Span| match base {
            Some(base) => base + span.start..base + span.end,
            None => field.span(),
        };
        match expr::parse(text) {
            Err(error) => {
                self.c
                    .error(in_source(error.span), path, error.message.clone());
                None
            }
            Ok(parsed) => {
                let mut ok = true;
                let identifiers = parsed
                    .identifiers
                    .iter()
                    .map(|(name, span)| (name.clone(), in_source(*span)))
                    .collect::<Vec<_>>();
                for (name, span) in &identifiers {
                    if !known(name) {
                        self.c
                            .error(span.clone(), path, format!("unknown name `{name}`"));
                        ok = false;
                    }
                }
                ok.then(|| SourcedExpr {
                    expr: parsed.expr,
                    text: text.clone(),
                    identifiers,
                })
            }
        }
    }

    fn check_definitions(
        &mut self,
        symbols: &HashMap<String, SymbolKind>,
        states: &[Signal],
        inputs: &[Signal],
    ) -> Option<IndexMap<String, Definition>> {
        let undecoded = &self.raw.undecoded_names;
        let known = |name: &str| symbols.contains_key(name) || undecoded.iter().any(|n| n == name);
        let mut parsed: IndexMap<String, (Spanned<String>, SourcedExpr)> = IndexMap::new();
        let mut failed = false;
        for (key, text) in &self.raw.definitions {
            let path = format!("definitions.{}", key.get_ref());
            match self.parse_expression(text, &path, &known) {
                Some(sourced) => {
                    parsed.insert(key.get_ref().clone(), (key.clone(), sourced));
                }
                None => failed = true,
            }
        }
        let order = self.definition_order(&parsed)?;
        let damaged = ["parameters", "states", "inputs", "definitions"]
            .iter()
            .any(|s| self.raw.damaged.contains(s));
        if failed || damaged {
            return None;
        }
        // Infer each definition's dimension in dependency order.
        let mut dimensions = self.declared_dimensions(states, inputs);
        let mut definitions = IndexMap::new();
        let mut dimension_failed = false;
        for name in order {
            let Some((key, sourced)) = parsed.get(&name) else {
                continue;
            };
            if !all_have_dimensions(sourced, &dimensions) {
                dimension_failed = true;
                continue;
            }
            let path = format!("definitions.{name}");
            match sourced
                .expr
                .dimension(&|variable: &str| dimensions.get(variable).copied())
            {
                Ok(dimension) => {
                    dimensions.insert(name.clone(), dimension);
                    definitions.insert(
                        name.clone(),
                        Definition {
                            text: sourced.text.clone(),
                            expr: sourced.expr.clone(),
                            dimension,
                        },
                    );
                }
                Err(error) => {
                    let span = self
                        .raw
                        .definitions
                        .iter()
                        .find(|(k, _)| k == key)
                        .map_or(key.span(), |(_, v)| v.span());
                    self.c
                        .error(span, &path, format!("inconsistent units: {error}"));
                    dimension_failed = true;
                }
            }
        }
        (!dimension_failed).then_some(definitions)
    }

    /// The dimension of every parameter, state and input whose unit is valid, whether or
    /// not its value was accepted. A declared name missing here has had its problem
    /// reported (a bad unit, an entry that did not decode).
    fn declared_dimensions(
        &self,
        states: &[Signal],
        inputs: &[Signal],
    ) -> HashMap<String, Dimension> {
        let parameters = self.raw.parameters.iter().filter_map(|(key, entry)| {
            let dimension = units::parse_unit(entry.get_ref().unit.get_ref()).ok()?;
            Some((key.get_ref().clone(), dimension))
        });
        let signals = states
            .iter()
            .chain(inputs)
            .filter(|signal| signal.unit_ok)
            .map(|signal| (signal.name.clone(), signal.dimension));
        parameters.chain(signals).collect()
    }

    /// A dependency order of the definitions, or a reported cycle.
    fn definition_order(
        &mut self,
        parsed: &IndexMap<String, (Spanned<String>, SourcedExpr)>,
    ) -> Option<Vec<String>> {
        #[derive(Clone, Copy, PartialEq)]
        enum Mark {
            Unvisited,
            InProgress,
            Done,
        }
        let mut marks: HashMap<&str, Mark> = parsed
            .keys()
            .map(|k| (k.as_str(), Mark::Unvisited))
            .collect();
        let mut order = Vec::new();
        let mut reported: BTreeSet<String> = BTreeSet::new();
        // Iterative depth-first search, so a long chain of definitions cannot overflow the stack.
        for root in parsed.keys() {
            if marks.get(root.as_str()) != Some(&Mark::Unvisited) {
                continue;
            }
            let mut stack: Vec<(&str, usize)> = vec![(root.as_str(), 0)];
            marks.insert(root.as_str(), Mark::InProgress);
            while let Some((name, next_child)) = stack.last().copied() {
                let dependencies: Vec<&str> = parsed
                    .get(name)
                    .map(|(_, sourced)| {
                        sourced
                            .identifiers
                            .iter()
                            .map(|(n, _)| n.as_str())
                            .filter(|n| parsed.contains_key(*n))
                            .collect()
                    })
                    .unwrap_or_default();
                if let Some(child) = dependencies.get(next_child).copied() {
                    if let Some(top) = stack.last_mut() {
                        top.1 += 1;
                    }
                    match marks.get(child).copied() {
                        Some(Mark::Unvisited) => {
                            marks.insert(child, Mark::InProgress);
                            stack.push((child, 0));
                        }
                        Some(Mark::InProgress) => {
                            let start = stack.iter().position(|(n, _)| *n == child).unwrap_or(0);
                            let mut cycle: Vec<&str> =
                                stack[start..].iter().map(|(n, _)| *n).collect();
                            cycle.push(child);
                            let key = {
                                let mut members: Vec<&str> = cycle.clone();
                                members.sort_unstable();
                                members.join(",")
                            };
                            if reported.insert(key)
                                && let Some((key, _)) = parsed.get(child)
                            {
                                self.c.error(
                                    key.span(),
                                    format!("definitions.{child}"),
                                    format!("circular definition: {}", cycle.join(" -> ")),
                                );
                            }
                        }
                        _ => {}
                    }
                } else {
                    marks.insert(name, Mark::Done);
                    order.push(name.to_string());
                    stack.pop();
                }
            }
        }
        reported.is_empty().then_some(order)
    }

    /// Each state's derivative from `[dynamics]`, in state order.
    fn check_dynamics(
        &mut self,
        symbols: &HashMap<String, SymbolKind>,
        definitions: &Option<IndexMap<String, Definition>>,
        states: &[Signal],
        inputs: &[Signal],
    ) -> Option<Vec<(String, Expr)>> {
        let undecoded = &self.raw.undecoded_names;
        let known = |name: &str| symbols.contains_key(name) || undecoded.iter().any(|n| n == name);
        // Units are checked only once the definitions' dimensions are known.
        let dimensions = definitions.as_ref().map(|definitions| {
            let mut dimensions = self.declared_dimensions(states, inputs);
            dimensions.extend(
                definitions
                    .iter()
                    .map(|(name, d)| (name.clone(), d.dimension)),
            );
            dimensions
        });
        let mut by_state: HashMap<String, (String, Expr)> = HashMap::new();
        let mut failed = false;
        for (key, text) in &self.raw.dynamics {
            let name = key.get_ref();
            let path = format!("dynamics.{name}");
            let Some(state) = states.iter().find(|s| &s.name == name) else {
                if !self.raw.damaged.contains(&"states") {
                    self.c.error(
                        key.span(),
                        &path,
                        format!("no state named `{name}` in [states]"),
                    );
                }
                failed = true;
                continue;
            };
            let Some(sourced) = self.parse_expression(text, &path, &known) else {
                failed = true;
                continue;
            };
            if let Some(dimensions) = &dimensions {
                if !state.unit_ok || !all_have_dimensions(&sourced, dimensions) {
                    failed = true;
                    continue;
                }
                match sourced
                    .expr
                    .dimension(&|variable: &str| dimensions.get(variable).copied())
                {
                    Ok(dimension) => {
                        let expected = state.dimension.div(SECOND);
                        if dimension != expected {
                            self.c.error(
                                text.span(),
                                &path,
                                format!(
                                    "d({name})/dt must be in {expected} ({} per second), but the expression is in {dimension}",
                                    state.unit
                                ),
                            );
                            failed = true;
                        }
                    }
                    Err(error) => {
                        self.c
                            .error(text.span(), &path, format!("inconsistent units: {error}"));
                        failed = true;
                    }
                }
            }
            by_state.insert(name.clone(), (sourced.text, sourced.expr));
        }
        if !self.raw.damaged.contains(&"dynamics") {
            for (key, _) in &self.raw.states {
                if !self
                    .raw
                    .dynamics
                    .iter()
                    .any(|(k, _)| k.get_ref() == key.get_ref())
                {
                    self.c.error(
                        key.span(),
                        format!("states.{}", key.get_ref()),
                        format!("state `{}` has no entry in [dynamics]", key.get_ref()),
                    );
                }
            }
        }
        let dynamics: Option<Vec<(String, Expr)>> =
            states.iter().map(|s| by_state.remove(&s.name)).collect();
        if failed || self.raw.damaged.contains(&"dynamics") {
            None
        } else {
            dynamics
        }
    }

    /// Differentiability and equilibrium at the upright point; runs only on a clean spec.
    fn check_linearization(&mut self, spec_like: &Spec) {
        let dynamics_span = |name: &str| {
            self.raw
                .dynamics
                .iter()
                .find(|(k, _)| k.get_ref() == name)
                .map_or(0..0, |(_, v)| v.span())
        };
        let env = |name: &str| -> Option<f64> {
            if spec_like.state_index(name).is_some() || spec_like.input_index(name).is_some() {
                return Some(0.0);
            }
            spec_like.parameter(name)
        };
        for (state, expanded) in spec_like.states.iter().zip(spec_like.expanded_dynamics()) {
            let span = dynamics_span(&state.name);
            let path = format!("dynamics.{}", state.name);
            match expanded.eval(&env) {
                Ok(value) if value.abs() > EQUILIBRIUM_TOLERANCE => self.c.error(
                    span.clone(),
                    &path,
                    format!(
                        "the upright point (all states and inputs 0) is not an equilibrium: d({})/dt = {value:e} there",
                        state.name
                    ),
                ),
                Ok(_) => {}
                Err(error) => self.c.error(
                    span.clone(),
                    &path,
                    format!("cannot be evaluated at the upright point: {error}"),
                ),
            }
            let names = spec_like
                .states
                .iter()
                .map(|s| &s.name)
                .chain(spec_like.inputs.iter().map(|u| &u.name));
            for variable in names {
                match expanded.derivative(variable) {
                    Ok(partial) => {
                        if let Err(error) = partial.eval(&env) {
                            self.c.error(
                                span.clone(),
                                &path,
                                format!("d/d{variable} cannot be evaluated at the upright point: {error}"),
                            );
                        }
                    }
                    Err(error) => self.c.error(
                        span.clone(),
                        &path,
                        format!("cannot be linearized in `{variable}`: {error}"),
                    ),
                }
            }
        }
    }

    // ---- hardware ---------------------------------------------------------------------

    fn check_sensors(&mut self, states: &[Signal]) -> Option<Sensors> {
        let sensors = self.raw.sensors.as_ref()?.get_ref();
        let gyro = sensors.gyro.get_ref();
        if !self.raw.damaged.contains(&"states")
            && !states.iter().any(|s| &s.name == gyro.measures.get_ref())
        {
            self.c.error(
                gyro.measures.span(),
                "sensors.gyro.measures",
                format!("no state named `{}` in [states]", gyro.measures.get_ref()),
            );
        }
        let gyro_ok = [
            self.require_positive(&gyro.full_scale, "sensors.gyro.full_scale"),
            self.require_non_negative(&gyro.noise_std, "sensors.gyro.noise_std"),
            self.require_non_negative(&gyro.bias, "sensors.gyro.bias"),
        ];
        let gyro_bits = self.require_integer_in(&gyro.adc_bits, 1, 16, "sensors.gyro.adc_bits");
        let accelerometer = sensors.accelerometer.get_ref();
        let accelerometer_ok = [
            self.require_positive(
                &accelerometer.full_scale,
                "sensors.accelerometer.full_scale",
            ),
            self.require_non_negative(&accelerometer.noise_std, "sensors.accelerometer.noise_std"),
            self.require_non_negative(&accelerometer.bias, "sensors.accelerometer.bias"),
        ];
        let accelerometer_bits = self.require_integer_in(
            &accelerometer.adc_bits,
            1,
            16,
            "sensors.accelerometer.adc_bits",
        );
        let encoders = sensors.encoders.get_ref();
        let counts = self.require_integer_in(
            &encoders.counts_per_rev,
            1,
            1 << 20,
            "sensors.encoders.counts_per_rev",
        );
        let counter_bits = self.require_integer_in(
            &encoders.counter_bits,
            8,
            32,
            "sensors.encoders.counter_bits",
        );
        if gyro_ok.contains(&false) || accelerometer_ok.contains(&false) {
            return None;
        }
        Some(Sensors {
            gyro: Gyro {
                measures: gyro.measures.get_ref().clone(),
                full_scale: *gyro.full_scale.get_ref(),
                adc_bits: gyro_bits?,
                noise_std: *gyro.noise_std.get_ref(),
                bias: *gyro.bias.get_ref(),
            },
            accelerometer: Accelerometer {
                full_scale: *accelerometer.full_scale.get_ref(),
                adc_bits: accelerometer_bits?,
                noise_std: *accelerometer.noise_std.get_ref(),
                bias: *accelerometer.bias.get_ref(),
            },
            encoders: Encoders {
                counts_per_rev: counts?,
                counter_bits: counter_bits?,
            },
        })
    }

    fn check_actuators(&mut self) -> Option<Actuators> {
        let wheel = self.raw.actuators.as_ref()?.get_ref().wheel.get_ref();
        let limit_ok = self.require_positive(&wheel.torque_limit, "actuators.wheel.torque_limit");
        let rated_ok = self.require_positive(&wheel.rated_torque, "actuators.wheel.rated_torque");
        if !(limit_ok && rated_ok) {
            return None;
        }
        if wheel.rated_torque.get_ref() > wheel.torque_limit.get_ref() {
            self.c.error(
                wheel.rated_torque.span(),
                "actuators.wheel.rated_torque",
                format!(
                    "the rated torque {} exceeds the torque limit {}",
                    wheel.rated_torque.get_ref(),
                    wheel.torque_limit.get_ref()
                ),
            );
            return None;
        }
        Some(Actuators {
            wheel: Wheel {
                torque_limit: *wheel.torque_limit.get_ref(),
                rated_torque: *wheel.rated_torque.get_ref(),
            },
        })
    }

    // ---- controllers ------------------------------------------------------------------

    fn check_subsystem(
        &mut self,
        states: &Spanned<Vec<Spanned<String>>>,
        input: &Spanned<String>,
        path: &str,
        all_states: &[Signal],
        all_inputs: &[Signal],
    ) -> Option<Subsystem> {
        let mut state_indices = Vec::new();
        let mut ok = true;
        let mut seen = BTreeSet::new();
        if states.get_ref().is_empty() {
            self.c.error(
                states.span(),
                format!("{path}.states"),
                "must name at least one state",
            );
            ok = false;
        }
        for (index, name) in states.get_ref().iter().enumerate() {
            match all_states.iter().position(|s| &s.name == name.get_ref()) {
                Some(position) if seen.insert(position) => state_indices.push(position),
                Some(_) => {
                    self.c.error(
                        name.span(),
                        format!("{path}.states[{index}]"),
                        format!("`{}` is listed twice", name.get_ref()),
                    );
                    ok = false;
                }
                None if self.undecoded(name.get_ref()) => ok = false,
                None => {
                    self.c.error(
                        name.span(),
                        format!("{path}.states[{index}]"),
                        format!("no state named `{}`", name.get_ref()),
                    );
                    ok = false;
                }
            }
        }
        let input_index = all_inputs.iter().position(|u| &u.name == input.get_ref());
        if input_index.is_none() && !self.undecoded(input.get_ref()) {
            self.c.error(
                input.span(),
                format!("{path}.input"),
                format!("no input named `{}`", input.get_ref()),
            );
        }
        if !ok {
            return None;
        }
        Some(Subsystem {
            states: states
                .get_ref()
                .iter()
                .map(|s| s.get_ref().clone())
                .collect(),
            state_indices,
            input: input.get_ref().clone(),
            input_index: input_index?,
        })
    }

    fn check_controllers(&mut self, states: &[Signal], inputs: &[Signal]) -> Option<Controllers> {
        if self.raw.damaged.contains(&"controllers") && self.raw.controllers.span.is_none() {
            return None;
        }
        let raw = &self.raw.controllers;
        let mut ok = true;
        let mut controllers = Controllers::default();

        if let Some(entry) = &raw.pole_placement {
            let pp = entry.get_ref();
            let path = "controllers.pole_placement";
            let subsystem = self.check_subsystem(&pp.states, &pp.input, path, states, inputs);
            let poles = self.check_poles(&pp.poles, &format!("{path}.poles"));
            if let (Some(subsystem), Some(poles)) = (&subsystem, &poles)
                && poles.len() != subsystem.states.len()
            {
                self.c.error(
                    pp.poles.span(),
                    format!("{path}.poles"),
                    format!(
                        "{} poles for {} states; give exactly one pole per state",
                        poles.len(),
                        subsystem.states.len()
                    ),
                );
                ok = false;
            }
            if let (Some(subsystem), Some(published)) = (&subsystem, &pp.published_gain)
                && (published.get_ref().len() != subsystem.states.len()
                    || published.get_ref().iter().any(|k| !k.is_finite()))
            {
                self.c.error(
                    published.span(),
                    format!("{path}.published_gain"),
                    format!(
                        "must be {} finite gains, one per state",
                        subsystem.states.len()
                    ),
                );
                ok = false;
            }
            if let Some(subsystem) = &subsystem
                && (subsystem.states != BALANCE_STATES || subsystem.input != TORQUE_SUM_INPUT)
            {
                self.c.error(
                    pp.states.span(),
                    format!("{path}.states"),
                    format!(
                        "the firmware's pole-placement law acts on the states [{}] and the input `{TORQUE_SUM_INPUT}`, in that order; got [{}] and `{}`",
                        BALANCE_STATES.join(", "),
                        subsystem.states.join(", "),
                        subsystem.input
                    ),
                );
                ok = false;
            }
            match (subsystem, poles) {
                (Some(subsystem), Some(poles)) => {
                    controllers.pole_placement = Some(PolePlacement {
                        subsystem,
                        poles,
                        published_gain: pp.published_gain.as_ref().map(|g| g.get_ref().clone()),
                    })
                }
                _ => ok = false,
            }
        }

        if let Some(entry) = &raw.lqr {
            let lqr = entry.get_ref();
            let path = "controllers.lqr";
            let subsystem = self.check_subsystem(&lqr.states, &lqr.input, path, states, inputs);
            let mut weights_ok = true;
            for (index, weight) in lqr.q.get_ref().iter().enumerate() {
                weights_ok &= self.require_non_negative(weight, &format!("{path}.q[{index}]"));
            }
            weights_ok &= self.require_positive(&lqr.r, &format!("{path}.r"));
            if let Some(subsystem) = &subsystem
                && lqr.q.get_ref().len() != subsystem.states.len()
            {
                self.c.error(
                    lqr.q.span(),
                    format!("{path}.q"),
                    format!(
                        "{} weights for {} states",
                        lqr.q.get_ref().len(),
                        subsystem.states.len()
                    ),
                );
                weights_ok = false;
            }
            match subsystem {
                Some(subsystem) if weights_ok => {
                    controllers.lqr = Some(Lqr {
                        subsystem,
                        q: lqr.q.get_ref().iter().map(|w| *w.get_ref()).collect(),
                        r: *lqr.r.get_ref(),
                    })
                }
                _ => ok = false,
            }
        }

        if let Some(entry) = &raw.pid {
            let pid = entry.get_ref();
            let path = "controllers.pid";
            let keys = [("kp", &pid.kp), ("kd", &pid.kd)];
            // Poles are designed on the linearized balance loop, for the given ki, once the
            // dynamics are known to linearize (`fill_pid_gains`); 0 until then.
            let ki = match &pid.ki {
                Some(ki) => self
                    .require_non_negative(ki, &format!("{path}.ki"))
                    .then(|| *ki.get_ref()),
                None => {
                    self.c.error(
                        entry.span(),
                        format!("{path}.ki"),
                        "missing: give ki (with kp and kd, or with poles: the integral's mode is not placed by them)",
                    );
                    None
                }
            };
            let gains = match self.gains_or_poles(entry.span(), path, &keys, &pid.poles) {
                Some(GainsOrPoles::Gains(given)) => {
                    let fine = [
                        self.require_non_negative(given[0], &format!("{path}.kp")),
                        self.require_non_negative(given[1], &format!("{path}.kd")),
                    ];
                    (!fine.contains(&false)).then(|| [*given[0].get_ref(), *given[1].get_ref()])
                }
                Some(GainsOrPoles::Poles(poles, span)) => self
                    .pending_design(
                        span,
                        path,
                        poles,
                        PID_POLES,
                        "kp, kd and the position PD's kp, kd place four; the mode of the integral stays where the structure puts it",
                    )
                    .map(|poles| {
                        controllers
                            .synthesized
                            .push(GainSynthesis::pending("pid", poles));
                        [0.0; 2]
                    }),
                None => None,
            };
            let gains = gains.zip(ki).map(|([kp, kd], ki)| [kp, ki, kd]);
            let limit =
                self.optional_positive(&pid.integral_limit, &format!("{path}.integral_limit"));
            match (limit, gains) {
                (Some(limit), Some([kp, ki, kd])) => {
                    controllers.pid = Some(Pid {
                        kp,
                        ki,
                        kd,
                        integral_limit: limit.unwrap_or_else(|| {
                            defaults::pid_integral_limit(
                                torque_max(inputs),
                                ki,
                                signal_range(states, "theta"),
                            )
                        }),
                    });
                }
                _ => ok = false,
            }
        }

        if let Some(entry) = &raw.backstepping {
            let bs = entry.get_ref();
            let path = "controllers.backstepping";
            let keys = [("k1", &bs.k1), ("k2", &bs.k2), ("c1", &bs.c1)];
            let gains = match self.gains_or_poles(entry.span(), path, &keys, &bs.poles) {
                Some(GainsOrPoles::Gains(given)) => {
                    let fine = [
                        self.require_positive(given[0], &format!("{path}.k1")),
                        self.require_positive(given[1], &format!("{path}.k2")),
                        self.require_non_negative(given[2], &format!("{path}.c1")),
                    ];
                    (!fine.contains(&false)).then(|| [0, 1, 2].map(|i| *given[i].get_ref()))
                }
                Some(GainsOrPoles::Poles(poles, span)) => {
                    let designed =
                        synthesis::backstepping_from_poles(&poles).map(|(k1, k2, c1)| [k1, k2, c1]);
                    self.designed(span, path, designed).inspect(|&gains| {
                        controllers.synthesized.push(GainSynthesis::new(
                            "backstepping",
                            poles,
                            ["k1", "k2", "c1"],
                            gains,
                            "the error polynomial s^3 + (k1 + k2)s^2 + (k1*k2 + 1 + c1)s + c1*k2 of the poles; of its solutions, the one with the largest min(k1, k2) (the fastest decay of V2)",
                        ));
                    })
                }
                None => None,
            };
            let limit =
                self.optional_positive(&bs.integral_limit, &format!("{path}.integral_limit"));
            match (limit, gains) {
                (Some(limit), Some([k1, k2, c1])) => {
                    controllers.backstepping = Some(Backstepping {
                        k1,
                        k2,
                        c1,
                        // Without an explicit limit, the default needs g1 at upright, which
                        // `fill_backstepping_integral_limit` computes once the dynamics are
                        // known to linearize; 0 until then.
                        integral_limit: limit.unwrap_or(0.0),
                    });
                }
                _ => ok = false,
            }
        }

        if let Some(entry) = &raw.sliding_mode {
            let sm = entry.get_ref();
            let path = "controllers.sliding_mode";
            let keys = [("tau", &sm.tau), ("k", &sm.k)];
            let gains = match self.gains_or_poles(entry.span(), path, &keys, &sm.poles) {
                Some(GainsOrPoles::Gains(given)) => {
                    let fine = [
                        self.require_positive(given[0], &format!("{path}.tau")),
                        self.require_positive(given[1], &format!("{path}.k")),
                    ];
                    (!fine.contains(&false)).then(|| [*given[0].get_ref(), *given[1].get_ref()])
                }
                Some(GainsOrPoles::Poles(poles, span)) => {
                    let designed =
                        synthesis::sliding_mode_from_poles(&poles).map(|(tau, k)| [tau, k]);
                    self.designed(span, path, designed).inspect(|&gains| {
                        controllers.synthesized.push(GainSynthesis::new(
                            "sliding_mode",
                            poles,
                            ["tau", "k"],
                            gains,
                            "the error obeys (tau*s + 1)(s + k) = 0 inside the boundary layer: k from the faster pole, 1/tau from the slower",
                        ));
                    })
                }
                None => None,
            };
            let layer = self.require_positive(&sm.sat_limit, &format!("{path}.sat_limit"));
            match gains {
                Some([tau, k]) if layer => {
                    controllers.sliding_mode = Some(SlidingMode {
                        tau,
                        k,
                        sat_limit: *sm.sat_limit.get_ref(),
                    });
                }
                _ => ok = false,
            }
        }

        if let Some(entry) = &raw.position {
            let position = entry.get_ref();
            let path = "controllers.position";
            let keys = [("kp", &position.kp), ("kd", &position.kd)];
            // Poles are designed on each law's linearized loop once the dynamics are known
            // to linearize (`fill_position_gains`).
            let shared = match self.gains_or_poles(entry.span(), path, &keys, &position.poles) {
                Some(GainsOrPoles::Gains(given)) => {
                    let fine = [
                        self.require_non_negative(given[0], &format!("{path}.kp")),
                        self.require_non_negative(given[1], &format!("{path}.kd")),
                    ];
                    (!fine.contains(&false)).then(|| {
                        Some(PositionGains {
                            kp: *given[0].get_ref(),
                            kd: *given[1].get_ref(),
                        })
                    })
                }
                Some(GainsOrPoles::Poles(poles, span)) => self
                    .pending_design(
                        span,
                        path,
                        poles,
                        2,
                        "the position PD has two gains, kp and kd",
                    )
                    .map(|poles| {
                        controllers
                            .synthesized
                            .push(GainSynthesis::pending("position", poles));
                        None
                    }),
                None => None,
            };
            let mut fine = self.require_positive(&position.clamp_pct, &format!("{path}.clamp_pct"));
            fine &= self.require_at_most(
                &position.clamp_pct,
                100.0,
                " (% of the rated torque)",
                &format!("{path}.clamp_pct"),
            );
            let combine = match position.combine.get_ref().as_str() {
                "additive" => Some(PositionCombine::Additive),
                "printed" => Some(PositionCombine::Printed),
                other => {
                    self.c.error(
                        position.combine.span(),
                        format!("{path}.combine"),
                        format!("unknown value `{other}`, expected `additive` or `printed`"),
                    );
                    None
                }
            };
            // Erratum 1's printed combination cancels the shared position torque in the
            // Balancer; gains of a law's own run inside that law, where nothing cancels them.
            let own_gains = position.poles.is_some()
                || raw
                    .pid
                    .as_ref()
                    .is_some_and(|pid| pid.get_ref().poles.is_some());
            if combine == Some(PositionCombine::Printed) && own_gains {
                self.c.error(
                    position.combine.span(),
                    format!("{path}.combine"),
                    "`printed` (erratum 1) takes the shared kp and kd: designed position gains (from controllers.position.poles or controllers.pid.poles) run inside their law and cannot cancel; use `additive`",
                );
                fine = false;
            }
            match (combine, shared) {
                (Some(combine), Some(shared)) if fine => {
                    controllers.position = Some(PositionLoop {
                        shared,
                        own: Vec::new(),
                        clamp_pct: *position.clamp_pct.get_ref(),
                        combine,
                    })
                }
                _ => ok = false,
            }
        } else {
            let needs_position = [
                raw.pid.as_ref().map(|e| ("pid", e.span())),
                raw.backstepping
                    .as_ref()
                    .map(|e| ("backstepping", e.span())),
                raw.sliding_mode
                    .as_ref()
                    .map(|e| ("sliding_mode", e.span())),
            ];
            for (name, span) in needs_position.into_iter().flatten() {
                self.c.error(
                    span,
                    format!("controllers.{name}"),
                    "this pitch law runs inside the position loop: add [controllers.position]",
                );
                ok = false;
            }
        }

        if let Some(entry) = &raw.yaw {
            let yaw = entry.get_ref();
            let path = "controllers.yaw";
            let keys = [("kp", &yaw.kp), ("kd", &yaw.kd)];
            // Poles are designed on the linearized yaw block once the dynamics are known
            // to linearize (`fill_yaw_gains`); 0 until then.
            let gains = match self.gains_or_poles(entry.span(), path, &keys, &yaw.poles) {
                Some(GainsOrPoles::Gains(given)) => {
                    let fine = [
                        self.require_non_negative(given[0], &format!("{path}.kp")),
                        self.require_non_negative(given[1], &format!("{path}.kd")),
                    ];
                    (!fine.contains(&false)).then(|| [*given[0].get_ref(), *given[1].get_ref()])
                }
                Some(GainsOrPoles::Poles(poles, span)) => self
                    .pending_design(
                        span,
                        path,
                        poles,
                        2,
                        "the yaw block is second order, and the PD has two gains, kp and kd",
                    )
                    .map(|poles| {
                        controllers
                            .synthesized
                            .push(GainSynthesis::pending("yaw", poles));
                        [0.0, 0.0]
                    }),
                None => None,
            };
            let missing: Vec<&str> = YAW_STATES
                .iter()
                .copied()
                .filter(|name| !states.iter().any(|s| s.name == *name))
                .chain(
                    (!inputs.iter().any(|u| u.name == TORQUE_DIFFERENCE_INPUT))
                        .then_some(TORQUE_DIFFERENCE_INPUT),
                )
                .collect();
            if !missing.is_empty() && !self.raw.damaged.contains(&"states") {
                self.c.error(
                    entry.span(),
                    path,
                    format!("the yaw loop needs the states `delta`, `delta_dot` and the input `Cd`; missing: {}", missing.join(", ")),
                );
                ok = false;
            } else if let Some([kp, kd]) = gains {
                controllers.yaw = Some(YawLoop { kp, kd });
            } else {
                ok = false;
            }
        }
        self.check_pitch_law_declared();
        ok.then_some(controllers)
    }

    /// The firmware's `Balancer` runs one of the pitch laws: a spec with none (LQR alone
    /// included) validates as a model but cannot be wired into firmware.
    fn check_pitch_law_declared(&mut self) {
        let raw = &self.raw.controllers;
        let declared = [
            raw.pole_placement.is_some(),
            raw.pid.is_some(),
            raw.backstepping.is_some(),
            raw.sliding_mode.is_some(),
        ];
        if declared.contains(&true) || self.raw.damaged.contains(&"controllers") {
            return;
        }
        let span = raw.span.clone().unwrap_or(0..0);
        let laws: Vec<String> = FIRMWARE_PITCH_LAWS
            .iter()
            .map(|law| format!("[controllers.{law}]"))
            .collect();
        self.c.error(
            span,
            "controllers",
            format!(
                "no pitch law: the firmware balances with one of {} (lqr is designed and analysed, but not in the firmware)",
                laws.join(", ")
            ),
        );
    }

    /// A law's gains as written, or its `poles` instead: exactly one of the two, each gain
    /// of `keys` present when there are no poles.
    fn gains_or_poles<'k>(
        &mut self,
        table: Range<usize>,
        path: &str,
        keys: &[(&str, &'k Option<Spanned<f64>>)],
        poles: &Option<Spanned<Vec<Spanned<Pair>>>>,
    ) -> Option<GainsOrPoles<'k>> {
        let names: Vec<&str> = keys.iter().map(|(key, _)| *key).collect();
        let given: Vec<&str> = keys
            .iter()
            .filter(|(_, value)| value.is_some())
            .map(|(key, _)| *key)
            .collect();
        if let Some(poles) = poles {
            if !given.is_empty() {
                self.c.error(
                    poles.span(),
                    format!("{path}.poles"),
                    format!(
                        "give either the gains ({}) or poles, not both (the table also sets {})",
                        names.join(", "),
                        given.join(", ")
                    ),
                );
                return None;
            }
            let span = poles.span();
            return self
                .check_poles(poles, &format!("{path}.poles"))
                .map(|list| GainsOrPoles::Poles(list, span));
        }
        let mut values = Vec::new();
        for (key, value) in keys {
            match value {
                Some(value) => values.push(value),
                None => {
                    self.c.error(
                        table.clone(),
                        format!("{path}.{key}"),
                        format!(
                            "missing: give the gains ({}), or poles to design them from",
                            names.join(", ")
                        ),
                    );
                    return None;
                }
            }
        }
        Some(GainsOrPoles::Gains(values))
    }

    /// Poles whose gains the validation designs once the dynamics are known to linearize:
    /// exactly `count` of them (`why` says what sets the count), or an error at the
    /// `poles` entry.
    fn pending_design(
        &mut self,
        span: Range<usize>,
        path: &str,
        poles: Vec<Pole>,
        count: usize,
        why: &str,
    ) -> Option<Vec<Pole>> {
        if poles.len() == count {
            return Some(poles);
        }
        self.c.error(
            span,
            format!("{path}.poles"),
            format!("takes {count} poles ({why}), got {}", poles.len()),
        );
        None
    }

    /// Gains designed from a law's poles, or the reason they cannot be, reported at the
    /// `poles` entry.
    fn designed<const N: usize>(
        &mut self,
        span: Range<usize>,
        path: &str,
        designed: Result<[f64; N], String>,
    ) -> Option<[f64; N]> {
        designed
            .map_err(|reason| self.c.error(span, format!("{path}.poles"), reason))
            .ok()
    }

    /// Poles: finite, strictly in the left half plane, and closed under conjugation.
    fn check_poles(
        &mut self,
        poles: &Spanned<Vec<Spanned<Pair>>>,
        path: &str,
    ) -> Option<Vec<Pole>> {
        let mut ok = true;
        let list: Vec<Pole> = poles
            .get_ref()
            .iter()
            .map(|p| Pole {
                re: p.get_ref().0[0],
                im: p.get_ref().0[1],
            })
            .collect();
        if list.is_empty() {
            self.c
                .error(poles.span(), path, "must list at least one pole");
            return None;
        }
        for (index, (pole, raw)) in list.iter().zip(poles.get_ref()).enumerate() {
            let field = format!("{path}[{index}]");
            if !pole.re.is_finite() || !pole.im.is_finite() {
                self.c.error(raw.span(), field, "must be finite");
                ok = false;
                continue;
            }
            if pole.re >= 0.0 {
                self.c.error(
                    raw.span(),
                    &field,
                    format!(
                        "pole {} is not in the open left half plane (real part must be < 0)",
                        format_pole(pole)
                    ),
                );
                ok = false;
            }
            if pole.im != 0.0 {
                let own = list
                    .iter()
                    .filter(|p| p.re == pole.re && p.im == pole.im)
                    .count();
                let conjugates = list
                    .iter()
                    .filter(|p| p.re == pole.re && p.im == -pole.im)
                    .count();
                if own != conjugates {
                    self.c.error(
                        raw.span(),
                        &field,
                        format!(
                            "complex pole {} has no conjugate {} in the list",
                            format_pole(pole),
                            format_pole(&Pole {
                                re: pole.re,
                                im: -pole.im
                            })
                        ),
                    );
                    ok = false;
                }
            }
        }
        ok.then_some(list)
    }

    /// `[commands]`: each limit positive and inside the range it commands; absent ones
    /// derived from the ranges ([`defaults`]).
    fn check_commands(&mut self, states: &[Signal]) -> Option<CommandLimits> {
        let raw = self.raw.commands.as_ref().map(|c| c.get_ref());
        let empty = RawCommandLimits::default();
        let raw = raw.unwrap_or(&empty);
        let theta = signal_range(states, "theta");
        let rate_range = states
            .iter()
            .find(|s| s.name == "delta_dot")
            .map(|s| s.range);
        let has_heading = states.iter().any(|s| s.name == HEADING_STATE);
        let max_lean = self.optional_positive(&raw.max_lean, "commands.max_lean")?;
        let max_yaw_rate = self.optional_positive(&raw.max_yaw_rate, "commands.max_yaw_rate")?;
        let max_heading_error =
            self.optional_positive(&raw.max_heading_error, "commands.max_heading_error")?;
        let mut ok = true;
        if let (Some(lean), Some(field)) = (max_lean, &raw.max_lean)
            && lean > defaults::inner_magnitude(theta)
        {
            self.c.error(
                field.span(),
                "commands.max_lean",
                format!(
                    "a lean of {lean} rad leaves the theta range [{}, {}]",
                    theta[0], theta[1]
                ),
            );
            ok = false;
        }
        if let (Some(rate), Some(field)) = (max_yaw_rate, &raw.max_yaw_rate) {
            match rate_range {
                None => {
                    self.c.error(
                        field.span(),
                        "commands.max_yaw_rate",
                        "the spec has no `delta_dot` state, so the robot takes no turn commands",
                    );
                    ok = false;
                }
                Some(range) if rate > defaults::inner_magnitude(range) => {
                    self.c.error(
                        field.span(),
                        "commands.max_yaw_rate",
                        format!(
                            "a yaw rate of {rate} rad/s leaves the delta_dot range [{}, {}]",
                            range[0], range[1]
                        ),
                    );
                    ok = false;
                }
                Some(_) => {}
            }
        }
        if let (Some(_), Some(field), false) =
            (max_heading_error, &raw.max_heading_error, has_heading)
        {
            self.c.error(
                field.span(),
                "commands.max_heading_error",
                "the spec has no `delta` state, so there is no heading to hold",
            );
            ok = false;
        }
        if !ok {
            return None;
        }
        let max_yaw_rate =
            max_yaw_rate.unwrap_or_else(|| rate_range.map_or(0.0, defaults::max_yaw_rate));
        Some(CommandLimits {
            max_lean: max_lean.unwrap_or_else(|| defaults::max_lean(theta)),
            max_yaw_rate,
            max_heading_error: max_heading_error.unwrap_or_else(|| {
                if has_heading {
                    defaults::max_heading_error(max_yaw_rate)
                } else {
                    0.0
                }
            }),
        })
    }

    fn check_estimator(
        &mut self,
        parameters: &IndexMap<String, Parameter>,
        sensors: Option<&Sensors>,
    ) -> Option<Estimator> {
        let estimator = self.raw.estimator.as_ref()?.get_ref();
        let fine = [
            self.require_positive(&estimator.q_angle, "estimator.q_angle"),
            self.require_positive(&estimator.q_bias, "estimator.q_bias"),
            self.require_positive(&estimator.r_angle, "estimator.r_angle"),
        ];
        let floor = self.optional_positive(&estimator.accel_z_floor, "estimator.accel_z_floor");
        let bias_limit = self.optional_positive(&estimator.bias_limit, "estimator.bias_limit");
        // A missing or invalid `g` has been reported by the required-parameter check.
        let gravity = parameters.get(GRAVITY).map(|g| g.value);
        if let (Some(Some(floor)), Some(field), Some(gravity)) =
            (floor, &estimator.accel_z_floor, gravity)
            && floor >= gravity
        {
            self.c.error(
                field.span(),
                "estimator.accel_z_floor",
                format!(
                    "must be below gravity ({gravity} m/s^2): upright, the up axis reads about g, and the floor must not bind there; got {floor}"
                ),
            );
            return None;
        }
        let accel_bias = self.check_accel_bias_observer(estimator, sensors, gravity);
        if fine.contains(&false) {
            return None;
        }
        let gyro = sensors.map(|s| &s.gyro);
        Some(Estimator {
            q_angle: *estimator.q_angle.get_ref(),
            q_bias: *estimator.q_bias.get_ref(),
            r_angle: *estimator.r_angle.get_ref(),
            accel_z_floor: floor?.unwrap_or_else(|| gravity.map_or(0.0, defaults::accel_z_floor)),
            bias_limit: bias_limit?.unwrap_or_else(|| {
                gyro.map_or(0.0, |gyro| {
                    defaults::bias_limit(gyro.bias, adc_lsb(gyro.full_scale, gyro.adc_bits))
                })
            }),
            accel_bias: accel_bias?,
        })
    }

    /// `estimator.accel_bias_poles` and its limits: `Some(None)` without an observer,
    /// `None` after an error. The weights c_v, c_w wait for the linearization
    /// ([`Self::fill_accel_bias_weights`]).
    fn check_accel_bias_observer(
        &mut self,
        estimator: &RawEstimator,
        sensors: Option<&Sensors>,
        gravity: Option<f64>,
    ) -> Option<Option<AccelBiasObserver>> {
        let limit =
            self.optional_positive(&estimator.accel_bias_limit, "estimator.accel_bias_limit");
        let window =
            self.optional_positive(&estimator.accel_bias_window, "estimator.accel_bias_window");
        let Some(raw_poles) = &estimator.accel_bias_poles else {
            for (field, path) in [
                (&estimator.accel_bias_limit, "estimator.accel_bias_limit"),
                (&estimator.accel_bias_window, "estimator.accel_bias_window"),
            ] {
                if let Some(field) = field {
                    self.c.error(
                        field.span(),
                        path,
                        "only applies to the accelerometer-bias observer: give estimator.accel_bias_poles too",
                    );
                }
            }
            return Some(None);
        };
        let path = "estimator.accel_bias_poles";
        let poles = self.check_poles(raw_poles, path)?;
        if poles.len() != 2 {
            self.c.error(
                raw_poles.span(),
                path,
                format!(
                    "takes 2 poles (the observer's error dynamics are of second order), got {}",
                    poles.len()
                ),
            );
            return None;
        }
        // Closed under conjugation (checked), so the sum and the product are real.
        let discrepancy_gain = -(poles[0].re + poles[1].re);
        let offset_gain = poles[0].re * poles[1].re - poles[0].im * poles[1].im;
        let (limit, window) = (limit?, window?);
        let gravity = gravity?;
        let offset_limit = limit.unwrap_or_else(|| {
            sensors.map_or(0.0, |s| {
                let accelerometer = &s.accelerometer;
                let lsb = adc_lsb(accelerometer.full_scale, accelerometer.adc_bits);
                defaults::accel_bias_limit(accelerometer.bias, lsb, gravity)
            })
        });
        Some(Some(AccelBiasObserver {
            poles,
            discrepancy_gain,
            offset_gain,
            velocity_weight: 0.0,
            rate_weight: 0.0,
            offset_limit,
            discrepancy_limit: defaults::ACCEL_BIAS_DISCREPANCY_ROOM * offset_limit
                / discrepancy_gain,
            window: window.unwrap_or(defaults::ACCEL_BIAS_WINDOW),
        }))
    }

    /// The accelerometer-bias observer's weights `c_v = b₂/Δ`, `c_w = −b₄/Δ`,
    /// `Δ = b₂·a₄₁ − b₄·a₂₁`, from the balance plant linearized at upright: then
    /// `q̇ = c_v·ẍ + c_w·θ̈` has no torque term and equals θ where θ̈ and ẍ depend on θ and
    /// C alone (a velocity term only makes it approximate in transients: at rest the
    /// estimate stays exact). Runs on a spec whose dynamics linearize.
    fn fill_accel_bias_weights(&mut self, spec: &mut Spec) {
        if spec.estimator.accel_bias.is_none() {
            return;
        }
        let span = self
            .raw
            .estimator
            .as_ref()
            .and_then(|e| e.get_ref().accel_bias_poles.as_ref())
            .map_or(0..0, Spanned::span);
        let weights = Self::balance_plant(spec).and_then(|plant| {
            let (a21, a41, b2, b4) = (plant.a[1][0], plant.a[3][0], plant.b[1], plant.b[3]);
            let delta = b2 * a41 - b4 * a21;
            let weights = (b2 / delta, -b4 / delta);
            (delta != 0.0 && weights.0.is_finite() && weights.1.is_finite()).then_some(weights)
        });
        let Some((velocity_weight, rate_weight)) = weights else {
            self.c.error(
                span,
                "estimator.accel_bias_poles",
                "the observer needs a combination of x_dot and theta_dot whose rate is theta whatever the torque, and the balance plant linearized at upright has none (b2*a41 - b4*a21 = 0, or it does not linearize)",
            );
            return;
        };
        if let Some(observer) = &mut spec.estimator.accel_bias {
            observer.velocity_weight = velocity_weight;
            observer.rate_weight = rate_weight;
        }
    }

    /// The `poles` span of `controllers.<controller>` (for diagnostics of designed gains).
    fn poles_span(&self, controller: &str) -> Range<usize> {
        let c = &self.raw.controllers;
        let poles = match controller {
            "yaw" => c.yaw.as_ref().and_then(|t| t.get_ref().poles.as_ref()),
            "pid" => c.pid.as_ref().and_then(|t| t.get_ref().poles.as_ref()),
            "position" => c.position.as_ref().and_then(|t| t.get_ref().poles.as_ref()),
            _ => None,
        };
        poles.map_or(0..0, Spanned::span)
    }

    /// The yaw PD from the spec's `controllers.yaw.poles`, on the linearized block of
    /// `delta`, `delta_dot` and `Cd` at upright ([`synthesis::place_poles`]). Runs on a
    /// spec whose dynamics linearize.
    fn fill_yaw_gains(&mut self, spec: &mut Spec) {
        let Some(index) = spec.controllers.synthesis_index("yaw") else {
            return;
        };
        let span = self.poles_span("yaw");
        let rows = YAW_STATES.map(|name| spec.state_index(name));
        let column = spec.input_index(TORQUE_DIFFERENCE_INPUT);
        let block = match (spec.linearize_upright(), rows, column) {
            (Ok(l), [Some(r0), Some(r1)], Some(c)) => Some((
                DMatrix::from_row_slice(
                    2,
                    2,
                    &[l.a[r0][r0], l.a[r0][r1], l.a[r1][r0], l.a[r1][r1]],
                ),
                DVector::from_column_slice(&[l.b[r0][c], l.b[r1][c]]),
            )),
            _ => None,
        };
        let Some((a, b)) = block else {
            self.c.error(
                span,
                "controllers.yaw.poles",
                "cannot linearize the yaw block (delta, delta_dot, Cd) at upright; give kp and kd",
            );
            return;
        };
        let synthesis = &mut spec.controllers.synthesized[index];
        // Cd = −kp·δ − kd·δ̇ is the feedback g·[δ, δ̇] with g = [−kp, −kd].
        match synthesis::place_poles(&a, &b, &DMatrix::identity(2, 2), &synthesis.poles)
            .map(|g| (-g[0], -g[1]))
        {
            Ok((kp, kd)) if kp >= 0.0 && kd >= 0.0 => {
                synthesis.gains = vec![("kp".into(), kp), ("kd".into(), kd)];
                synthesis.method = format!(
                    "Cd = -kp*delta - kd*delta_dot places the poles of the yaw block linearized at upright (A = [[{}, {}], [{}, {}]], b = [{}, {}])",
                    a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)], b[0], b[1]
                );
                if let Some(yaw) = &mut spec.controllers.yaw {
                    yaw.kp = kp;
                    yaw.kd = kd;
                }
            }
            Ok((kp, kd)) => self.c.error(
                span,
                "controllers.yaw.poles",
                format!(
                    "these poles need kp = {kp:.6}, kd = {kd:.6}, and the yaw PD takes gains >= 0: move them left of the open-loop yaw poles"
                ),
            ),
            Err(reason) => self.c.error(span, "controllers.yaw.poles", reason),
        }
    }

    /// The balance plant linearized at upright, on `[θ, θ̇, x, ẋ]` and `C`.
    fn balance_plant(spec: &Spec) -> Option<synthesis::BalancePlant> {
        let l = spec.linearize_upright().ok()?;
        let rows = BALANCE_STATES.map(|name| spec.state_index(name));
        let column = spec.input_index(TORQUE_SUM_INPUT)?;
        let mut plant = synthesis::BalancePlant {
            a: [[0.0; 4]; 4],
            b: [0.0; 4],
        };
        for (i, row) in rows.iter().enumerate() {
            let row = (*row)?;
            for (j, column) in rows.iter().enumerate() {
                plant.a[i][j] = l.a[row][(*column)?];
            }
            plant.b[i] = l.b[row][column];
        }
        Some(plant)
    }

    /// `controller`'s pending design on the balance plant: its record's index, the span of
    /// its `poles` and the plant linearized at upright; `None` when its gains are given, or
    /// (reported) when the plant does not linearize.
    fn balance_design(
        &mut self,
        spec: &Spec,
        controller: &str,
    ) -> Option<(usize, Range<usize>, synthesis::BalancePlant)> {
        let index = spec.controllers.synthesis_index(controller)?;
        let span = self.poles_span(controller);
        let Some(plant) = Self::balance_plant(spec) else {
            self.c.error(
                span,
                format!("controllers.{controller}.poles"),
                "cannot linearize the balance plant (theta, theta_dot, x, x_dot, C) at upright; give kp and kd",
            );
            return None;
        };
        Some((index, span, plant))
    }

    /// The PID and its own position PD from `controllers.pid.poles` and the given ki:
    /// fixed-structure assignment on the balance plant linearized at upright with the
    /// integral of the pitch error ([`synthesis::pid_from_poles`]). Runs on a spec whose
    /// dynamics linearize.
    fn fill_pid_gains(&mut self, spec: &mut Spec) {
        let Some((index, span, plant)) = self.balance_design(spec, "pid") else {
            return;
        };
        let ki = spec.controllers.pid.as_ref().map_or(0.0, |pid| pid.ki);
        let synthesis = &mut spec.controllers.synthesized[index];
        let gains = match synthesis::pid_from_poles(&plant, ki, &synthesis.poles) {
            Ok(gains) => gains,
            Err(reason) => {
                self.c.error(span, "controllers.pid.poles", reason);
                return;
            }
        };
        let keys = ["kp", "kd", "position.kp", "position.kd"];
        if gains.iter().any(|g| *g < 0.0) {
            let listed: Vec<String> = keys
                .iter()
                .zip(gains)
                .map(|(key, value)| format!("{key} = {value:.6}"))
                .collect();
            self.c.error(
                span,
                "controllers.pid.poles",
                format!(
                    "these poles need {}, and the PID and position PD take gains >= 0: choose other poles",
                    listed.join(", ")
                ),
            );
            return;
        }
        let [kp, kd, position_kp, position_kd] = gains;
        synthesis.gains = keys.iter().map(|k| k.to_string()).zip(gains).collect();
        synthesis.method = format!(
            "C = kp*theta + kd*theta_dot - ki*z + position.kp*x + position.kd*x_dot (z the integral of theta_ref - theta, ki = {ki} as given) places the four poles among those of the balance plant linearized at upright with the integral, by fixed-structure assignment"
        );
        if let Some(pid) = &mut spec.controllers.pid {
            (pid.kp, pid.kd) = (kp, kd);
        }
        if let Some(position) = &mut spec.controllers.position {
            position.own.push((
                "pid".into(),
                PositionGains {
                    kp: position_kp,
                    kd: position_kd,
                },
            ));
        }
    }

    /// Each pitch law's position PD from `controllers.position.poles`, placed among the
    /// poles of that law's loop linearized at upright ([`synthesis::PitchLoop`]); the PID
    /// designed from its own poles already has one. Runs after the laws' gains are known.
    fn fill_position_gains(&mut self, spec: &mut Spec) {
        let Some((index, span, plant)) = self.balance_design(spec, "position") else {
            return;
        };
        let c = &spec.controllers;
        let own_pid = c
            .position
            .as_ref()
            .is_some_and(|p| p.own_gains("pid").is_some());
        let mut laws: Vec<(&str, synthesis::LinearLaw)> = Vec::new();
        if let Some(pid) = c.pid.as_ref().filter(|_| !own_pid) {
            laws.push((
                "pid",
                synthesis::LinearLaw::Torque {
                    gain: [pid.kp, pid.kd, 0.0, 0.0, -pid.ki],
                },
            ));
        }
        if let Some(bs) = &c.backstepping {
            laws.push((
                "backstepping",
                synthesis::LinearLaw::Inverting {
                    error_polynomial: vec![
                        bs.k1 + bs.k2,
                        bs.k1 * bs.k2 + 1.0 + bs.c1,
                        bs.c1 * bs.k2,
                    ],
                },
            ));
        }
        if let Some(sm) = &c.sliding_mode {
            laws.push((
                "sliding_mode",
                synthesis::LinearLaw::Inverting {
                    error_polynomial: vec![sm.k + 1.0 / sm.tau, sm.k / sm.tau],
                },
            ));
        }
        let poles = spec.controllers.synthesized[index].poles.clone();
        let mut designed = Vec::new();
        for (law, linear) in &laws {
            let gains = synthesis::PitchLoop::new(&plant, linear)
                .and_then(|pitch| pitch.position_gains(&poles));
            match gains {
                Ok((kp, kd)) if kp >= 0.0 && kd >= 0.0 => {
                    designed.push((law.to_string(), PositionGains { kp, kd }));
                }
                Ok((kp, kd)) => self.c.error(
                    span.clone(),
                    "controllers.position.poles",
                    format!(
                        "on the {law} loop these poles need kp = {kp:.6}, kd = {kd:.6}, and the position PD takes gains >= 0: choose other poles"
                    ),
                ),
                Err(reason) => self.c.error(
                    span.clone(),
                    "controllers.position.poles",
                    format!("on the {law} loop: {reason}"),
                ),
            }
        }
        let synthesis = &mut spec.controllers.synthesized[index];
        synthesis.gains = designed
            .iter()
            .flat_map(|(law, g)| [(format!("{law}.kp"), g.kp), (format!("{law}.kd"), g.kd)])
            .collect();
        synthesis.method = "C_X = kp*x + kd*x_dot places the two poles among those of each law's loop linearized at upright (the law closed with ideal state feedback; a model-inverting law imposes its error polynomial on theta_ddot, and C_X enters after the inversion)".into();
        if let Some(position) = &mut spec.controllers.position {
            position.own.extend(designed);
        }
    }

    /// The backstepping integral limit when the spec leaves it out:
    /// `C_max·|g1(0)|/(k1·c1)` ([`defaults::backstepping_integral_limit`]), with
    /// `g1(0) = ∂θ̈/∂C` at upright. Runs on a spec whose dynamics linearize.
    fn fill_backstepping_integral_limit(&mut self, spec: &mut Spec) {
        let explicit = self
            .raw
            .controllers
            .backstepping
            .as_ref()
            .is_some_and(|b| b.get_ref().integral_limit.is_some());
        if explicit || spec.controllers.backstepping.is_none() {
            return;
        }
        let g1 = match spec.linearize_upright() {
            Ok(linearization) => spec
                .state_index("theta_dot")
                .zip(spec.input_index(TORQUE_SUM_INPUT))
                .and_then(|(row, column)| linearization.b.get(row)?.get(column).copied()),
            Err(_) => None,
        };
        let span = self
            .raw
            .controllers
            .backstepping
            .as_ref()
            .map_or(0..0, |b| b.span());
        let Some(g1) = g1 else {
            self.c.error(
                span,
                "controllers.backstepping.integral_limit",
                "cannot derive the default from d(theta_ddot)/dC at upright; give it explicitly",
            );
            return;
        };
        let torque = spec
            .input_index(TORQUE_SUM_INPUT)
            .map_or(0.0, |i| defaults::outer_magnitude(spec.inputs[i].range));
        let theta = spec
            .state_index("theta")
            .map_or([0.0, 0.0], |i| spec.states[i].range);
        if let Some(gains) = &mut spec.controllers.backstepping {
            gains.integral_limit =
                defaults::backstepping_integral_limit(torque, g1, gains.k1, gains.c1, theta);
        }
    }

    /// The encoder counters must be wide enough that one sample's change, at the fastest
    /// wheel motion the declared rate ranges allow, is less than half the counter's range:
    /// the firmware takes wrapping differences and could not tell a large step from a wrap.
    fn check_counter_width(&mut self, spec: &Spec) {
        let range_of = |name: &str| {
            spec.state_index(name)
                .map_or(0.0, |i| defaults::outer_magnitude(spec.states[i].range))
        };
        let (Some(radius), Some(sensors)) = (
            spec.parameter(WHEEL_RADIUS),
            self.raw.sensors.as_ref().map(|s| s.get_ref()),
        ) else {
            return;
        };
        let track = spec.parameter(TRACK_WIDTH).unwrap_or(0.0);
        let wheel_rate = range_of("x_dot") / radius
            + range_of("theta_dot")
            + range_of("delta_dot") * track / (2.0 * radius);
        let encoders = &spec.sensors.encoders;
        let counts_per_sample = wheel_rate * f64::from(encoders.counts_per_rev)
            / std::f64::consts::TAU
            * spec.target.sample_time;
        let half = 2f64.powi(encoders.counter_bits as i32 - 1);
        // One count more for the floor of the count on either side.
        if counts_per_sample + 1.0 >= half {
            self.c.error(
                sensors.encoders.get_ref().counter_bits.span(),
                "sensors.encoders.counter_bits",
                format!(
                    "a {}-bit counter wraps at +-{half} counts, but one sample can move a wheel {counts_per_sample:.1} counts at the declared x_dot, theta_dot and delta_dot ranges; the firmware could not tell a step from a wrap",
                    encoders.counter_bits
                ),
            );
        }
    }

    fn check_target(&mut self) -> Option<Target> {
        let target = self.raw.target.as_ref()?.get_ref();
        self.require_text(&target.mcu, "target.mcu");
        let clock_ok = self.require_positive(&target.bus_clock_hz, "target.bus_clock_hz");
        let sample_ok = self.require_positive(&target.sample_time, "target.sample_time");
        let word_bits = *target.word_bits.get_ref();
        if word_bits != 16 {
            self.c.error(
                target.word_bits.span(),
                "target.word_bits",
                format!("only 16-bit targets are supported, got {word_bits}"),
            );
            return None;
        }
        let budget = match &target.cpu_load_budget {
            None => Some(Target::DEFAULT_CPU_LOAD_BUDGET),
            Some(b) if self.require_positive(b, "target.cpu_load_budget") => self
                .require_at_most(b, 1.0, " (a fraction of the CPU)", "target.cpu_load_budget")
                .then_some(*b.get_ref()),
            Some(_) => None,
        };
        let wobble_budget = match &target.wobble_budget {
            None => Some(None),
            Some(budget) => match self.quantity(budget, "target.wobble_budget") {
                Some(value) if value > 0.0 && value < std::f64::consts::FRAC_PI_2 => {
                    Some(Some(value))
                }
                Some(value) => {
                    self.c.error(
                        budget.span(),
                        "target.wobble_budget",
                        format!(
                            "must be a pitch angle in (0, pi/2) rad, got {value} (write degrees as \"2*deg\")"
                        ),
                    );
                    None
                }
                None => None,
            },
        };
        if !(clock_ok && sample_ok) {
            return None;
        }
        Some(Target {
            mcu: target.mcu.get_ref().clone(),
            word_bits: 16,
            bus_clock_hz: *target.bus_clock_hz.get_ref(),
            sample_time: *target.sample_time.get_ref(),
            cpu_load_budget: budget?,
            wobble_budget: wobble_budget?,
        })
    }

    // ---- scenarios --------------------------------------------------------------------

    fn check_scenarios(
        &mut self,
        states: &[Signal],
        inputs: &[Signal],
        controllers: Option<&Controllers>,
    ) -> Vec<Scenario> {
        let mut scenarios = Vec::new();
        let mut names = BTreeSet::new();
        for (index, entry) in self.raw.scenarios.iter().enumerate() {
            let raw = entry.get_ref();
            let path = format!("scenarios[{index}]");
            let before = self.c.count();
            let name = raw.name.get_ref();
            if let Some(problem) = identifier_problem(name) {
                self.c
                    .error(raw.name.span(), format!("{path}.name"), problem);
            } else if !names.insert(name.clone()) {
                self.c.error(
                    raw.name.span(),
                    format!("{path}.name"),
                    format!("a scenario named `{name}` already exists"),
                );
            }
            let duration = *raw.duration.get_ref();
            self.require_positive(&raw.duration, &format!("{path}.duration"));

            let mut initial_state = vec![0.0; states.len()];
            if let Some(initial) = &raw.initial {
                for (key, quantity) in initial.get_ref() {
                    let field = format!("{path}.initial.{}", key.get_ref());
                    let Some(value) = self.quantity(quantity, &field) else {
                        continue;
                    };
                    match states.iter().position(|s| &s.name == key.get_ref()) {
                        None if self.undecoded(key.get_ref()) => {}
                        None => self.c.error(
                            key.span(),
                            &field,
                            format!("no state named `{}`", key.get_ref()),
                        ),
                        Some(state_index) => {
                            let [min, max] = states[state_index].range;
                            if value < min || value > max {
                                self.c.error(
                                    quantity.span(),
                                    &field,
                                    format!("{value} is outside the state's range [{min}, {max}]"),
                                );
                            }
                            initial_state[state_index] = value;
                        }
                    }
                }
            }

            let mut commands = Vec::new();
            let mut last_time = f64::NEG_INFINITY;
            if raw.commands.get_ref().is_empty() {
                self.c.error(
                    raw.commands.span(),
                    format!("{path}.commands"),
                    "must list at least one command",
                );
            }
            for (command_index, command) in raw.commands.get_ref().iter().enumerate() {
                let field = format!("{path}.commands[{command_index}]");
                if let Some(command) = self.check_command(
                    command,
                    &field,
                    duration,
                    &mut last_time,
                    states,
                    controllers,
                ) {
                    commands.push(command);
                }
            }

            let mut disturbances = Vec::new();
            if let Some(list) = &raw.disturbances {
                for (disturbance_index, disturbance) in list.get_ref().iter().enumerate() {
                    let field = format!("{path}.disturbances[{disturbance_index}]");
                    if let Some(disturbance) =
                        self.check_disturbance(disturbance, &field, duration, states, inputs)
                    {
                        disturbances.push(disturbance);
                    }
                }
            }
            disturbances.sort_by(|a, b| a.at.total_cmp(&b.at));

            let pass = self.check_pass(raw.pass.as_ref(), &path, duration);
            if self.c.count() == before {
                scenarios.push(Scenario {
                    name: name.clone(),
                    doc: raw
                        .doc
                        .as_ref()
                        .map(|d| d.get_ref().clone())
                        .unwrap_or_default(),
                    duration,
                    initial_state,
                    commands,
                    disturbances,
                    pass,
                });
            }
        }
        scenarios
    }

    fn check_command(
        &mut self,
        command: &Spanned<RawCommand>,
        field: &str,
        duration: f64,
        last_time: &mut f64,
        states: &[Signal],
        controllers: Option<&Controllers>,
    ) -> Option<Command> {
        let raw = command.get_ref();
        let at = *raw.at.get_ref();
        if !at.is_finite() || at < 0.0 || at > duration {
            self.c.error(
                raw.at.span(),
                format!("{field}.at"),
                format!("must be within [0, duration = {duration}], got {at}"),
            );
            return None;
        }
        if at < *last_time {
            self.c.error(
                raw.at.span(),
                format!("{field}.at"),
                format!("commands must be in time order ({at} < {last_time})"),
            );
            return None;
        }
        *last_time = at;
        let op = raw.op.get_ref().as_str();
        let arguments = [
            ("x", &raw.x),
            ("theta", &raw.theta),
            ("yaw_rate", &raw.yaw_rate),
        ];
        let wanted: &[&str] = match op {
            "balance" => &[],
            "forward" | "backward" => &["theta"],
            "turn_left" | "turn_right" => &["yaw_rate"],
            "goto" => &["x"],
            other => {
                self.c.error(
                    raw.op.span(),
                    format!("{field}.op"),
                    format!("unknown operation `{other}`, expected one of `balance`, `forward`, `backward`, `turn_left`, `turn_right`, `goto`"),
                );
                return None;
            }
        };
        let mut value = None;
        for (name, argument) in arguments {
            match (wanted.contains(&name), argument) {
                (true, Some(quantity)) => {
                    value = self.quantity(quantity, &format!("{field}.{name}"))
                }
                (true, None) => {
                    self.c
                        .error(command.span(), field, format!("`{op}` needs `{name}`"));
                    return None;
                }
                (false, Some(quantity)) => {
                    self.c.error(
                        quantity.span(),
                        format!("{field}.{name}"),
                        format!("`{op}` takes no `{name}`"),
                    );
                    return None;
                }
                (false, None) => {}
            }
        }
        let positive = |checker: &mut Self, name: &str, value: f64| -> Option<f64> {
            if value > 0.0 {
                Some(value)
            } else {
                checker.c.error(
                    command.span(),
                    format!("{field}.{name}"),
                    format!("must be > 0 (the operation gives the direction), got {value}"),
                );
                None
            }
        };
        let operation = match op {
            "balance" => Operation::Balance,
            "forward" => Operation::Forward {
                theta: positive(self, "theta", value?)?,
            },
            "backward" => Operation::Backward {
                theta: positive(self, "theta", value?)?,
            },
            "turn_left" | "turn_right" => {
                if controllers.is_some_and(|c| c.yaw.is_none()) {
                    self.c.error(
                        raw.op.span(),
                        format!("{field}.op"),
                        "turning needs [controllers.yaw]",
                    );
                    return None;
                }
                let yaw_rate = positive(self, "yaw_rate", value?)?;
                if op == "turn_left" {
                    Operation::TurnLeft { yaw_rate }
                } else {
                    Operation::TurnRight { yaw_rate }
                }
            }
            _ => {
                let x = value?;
                if let Some(state) = states.iter().find(|s| s.name == "x") {
                    let [min, max] = state.range;
                    if x < min || x > max {
                        self.c.error(
                            command.span(),
                            format!("{field}.x"),
                            format!("{x} is outside the range of `x`, [{min}, {max}]"),
                        );
                        return None;
                    }
                }
                Operation::Goto { x }
            }
        };
        Some(Command { at, operation })
    }

    fn check_disturbance(
        &mut self,
        disturbance: &Spanned<RawDisturbance>,
        field: &str,
        duration: f64,
        states: &[Signal],
        inputs: &[Signal],
    ) -> Option<Disturbance> {
        let raw = disturbance.get_ref();
        let at = *raw.at.get_ref();
        if !at.is_finite() || at < 0.0 || at > duration {
            self.c.error(
                raw.at.span(),
                format!("{field}.at"),
                format!("must be within [0, duration = {duration}], got {at}"),
            );
            return None;
        }
        let resolve = |checker: &mut Self,
                       map: &Spanned<IndexMap<Spanned<String>, Spanned<RawQuantity>>>,
                       kind: &str,
                       names: &[Signal]|
         -> Option<Vec<(usize, f64)>> {
            let mut resolved = Vec::new();
            let mut ok = true;
            if map.get_ref().is_empty() {
                checker.c.error(
                    map.span(),
                    format!("{field}.{kind}"),
                    "must name at least one variable",
                );
                return None;
            }
            for (key, quantity) in map.get_ref() {
                let path = format!("{field}.{kind}.{}", key.get_ref());
                let value = checker.quantity(quantity, &path);
                match (names.iter().position(|s| &s.name == key.get_ref()), value) {
                    (Some(index), Some(value)) => resolved.push((index, value)),
                    (None, _) if checker.undecoded(key.get_ref()) => ok = false,
                    (None, _) => {
                        checker.c.error(
                            key.span(),
                            &path,
                            format!("no such variable `{}`", key.get_ref()),
                        );
                        ok = false;
                    }
                    _ => ok = false,
                }
            }
            ok.then_some(resolved)
        };
        match (&raw.kick, &raw.input) {
            (Some(kick), None) => {
                if let Some(duration) = &raw.duration {
                    self.c.error(
                        duration.span(),
                        format!("{field}.duration"),
                        "a kick is instantaneous; remove `duration`",
                    );
                    return None;
                }
                Some(Disturbance {
                    at,
                    kind: DisturbanceKind::Kick(resolve(self, kick, "kick", states)?),
                })
            }
            (None, Some(input)) => {
                let Some(length) = &raw.duration else {
                    self.c.error(
                        disturbance.span(),
                        field,
                        "an input disturbance needs `duration`",
                    );
                    return None;
                };
                if !self.require_positive(length, &format!("{field}.duration")) {
                    return None;
                }
                Some(Disturbance {
                    at,
                    kind: DisturbanceKind::Input {
                        offsets: resolve(self, input, "input", inputs)?,
                        duration: *length.get_ref(),
                    },
                })
            }
            _ => {
                self.c.error(
                    disturbance.span(),
                    field,
                    "give exactly one of `kick` (state jump) or `input` (input offset)",
                );
                None
            }
        }
    }

    fn check_pass(
        &mut self,
        pass: Option<&Spanned<RawPass>>,
        path: &str,
        duration: f64,
    ) -> PassCriteria {
        let degree = std::f64::consts::PI / 180.0;
        let mut criteria = PassCriteria {
            max_theta: 45.0 * degree,
            settle_time: duration,
            settle_band: degree,
            final_position_error: None,
            max_theta_deviation: 0.1 * degree,
        };
        let Some(pass) = pass else { return criteria };
        let raw = pass.get_ref();
        if let Some(settle_time) = &raw.settle_time {
            let value = *settle_time.get_ref();
            if !(value > 0.0 && value <= duration) {
                self.c.error(
                    settle_time.span(),
                    format!("{path}.pass.settle_time"),
                    format!("must be within (0, duration = {duration}], got {value}"),
                );
            } else {
                criteria.settle_time = value;
            }
        }
        let quantities = [
            (&raw.settle_band, "settle_band", &mut criteria.settle_band),
            (&raw.max_theta, "max_theta", &mut criteria.max_theta),
            (
                &raw.max_theta_deviation,
                "max_theta_deviation",
                &mut criteria.max_theta_deviation,
            ),
        ];
        for (quantity, name, slot) in quantities {
            if let Some(quantity) = quantity {
                let field = format!("{path}.pass.{name}");
                if let Some(value) = self.quantity(quantity, &field) {
                    if value > 0.0 {
                        *slot = value;
                    } else {
                        self.c
                            .error(quantity.span(), field, format!("must be > 0, got {value}"));
                    }
                }
            }
        }
        if let Some(error) = &raw.final_position_error
            && self.require_positive(error, &format!("{path}.pass.final_position_error"))
        {
            criteria.final_position_error = Some(*error.get_ref());
        }
        criteria
    }

    /// A number, or an expression over `pi` and `deg`, as a finite value.
    fn quantity(&mut self, quantity: &Spanned<RawQuantity>, path: &str) -> Option<f64> {
        let value = match quantity.get_ref() {
            RawQuantity::Number(value) => *value,
            RawQuantity::Expression(text) => {
                let spanned = Spanned::new(quantity.span(), text.clone());
                let known = |name: &str| {
                    SCENARIO_CONSTANTS
                        .iter()
                        .any(|(constant, _)| *constant == name)
                };
                let sourced = self.parse_expression(&spanned, path, &known)?;
                let env = |name: &str| {
                    SCENARIO_CONSTANTS
                        .iter()
                        .find(|(c, _)| *c == name)
                        .map(|(_, v)| *v)
                };
                match sourced.expr.eval(&env) {
                    Ok(value) => value,
                    Err(error) => {
                        self.c.error(
                            quantity.span(),
                            path,
                            format!("cannot be evaluated: {error}"),
                        );
                        return None;
                    }
                }
            }
        };
        if value.is_finite() {
            Some(value)
        } else {
            self.c.error(
                quantity.span(),
                path,
                format!("must be finite, got {value}"),
            );
            None
        }
    }

    // ---- small checks -----------------------------------------------------------------

    /// Whether `name` was declared by an entry that failed to decode (and was reported), so
    /// that a reference to it is not reported again as undeclared.
    fn undecoded(&self, name: &str) -> bool {
        self.raw.undecoded_names.iter().any(|n| n == name)
    }

    fn check_unit(&mut self, unit: &Spanned<String>, path: &str) -> Option<Dimension> {
        match units::parse_unit(unit.get_ref()) {
            Ok(dimension) => Some(dimension),
            Err(error) => {
                self.c.error(
                    unit.span(),
                    path,
                    format!("bad unit `{}`: {error}", unit.get_ref()),
                );
                None
            }
        }
    }

    fn require_text(&mut self, text: &Spanned<String>, path: &str) {
        if text.get_ref().trim().is_empty() {
            self.c.error(text.span(), path, "must not be empty");
        }
    }

    fn require_finite(&mut self, value: &Spanned<f64>, path: &str) -> bool {
        let ok = value.get_ref().is_finite();
        if !ok {
            self.c.error(
                value.span(),
                path,
                format!("must be finite, got {}", value.get_ref()),
            );
        }
        ok
    }

    fn require_positive(&mut self, value: &Spanned<f64>, path: &str) -> bool {
        if !self.require_finite(value, path) {
            return false;
        }
        let ok = *value.get_ref() > 0.0;
        if !ok {
            self.c.error(
                value.span(),
                path,
                format!("must be > 0, got {}", value.get_ref()),
            );
        }
        ok
    }

    fn require_non_negative(&mut self, value: &Spanned<f64>, path: &str) -> bool {
        if !self.require_finite(value, path) {
            return false;
        }
        let ok = *value.get_ref() >= 0.0;
        if !ok {
            self.c.error(
                value.span(),
                path,
                format!("must be >= 0, got {}", value.get_ref()),
            );
        }
        ok
    }

    /// A value with an upper bound (`unit` follows the bound in the message). NaN passes
    /// here: the finiteness checks beside every call report it once.
    fn require_at_most(&mut self, value: &Spanned<f64>, max: f64, unit: &str, path: &str) -> bool {
        let ok = value.get_ref().is_nan() || *value.get_ref() <= max;
        if !ok {
            self.c.error(
                value.span(),
                path,
                format!("must be at most {max}{unit}, got {}", value.get_ref()),
            );
        }
        ok
    }

    /// An optional value that must be finite and > 0 when given: `Some(None)` when absent,
    /// `Some(Some(v))` when valid, `None` when invalid (reported).
    fn optional_positive(
        &mut self,
        value: &Option<Spanned<f64>>,
        path: &str,
    ) -> Option<Option<f64>> {
        match value {
            None => Some(None),
            Some(value) => self
                .require_positive(value, path)
                .then_some(Some(*value.get_ref())),
        }
    }

    fn require_integer_in(
        &mut self,
        value: &Spanned<i64>,
        min: i64,
        max: i64,
        path: &str,
    ) -> Option<u32> {
        let v = *value.get_ref();
        if v < min || v > max {
            self.c.error(
                value.span(),
                path,
                format!("must be an integer in [{min}, {max}], got {v}"),
            );
            return None;
        }
        u32::try_from(v).ok()
    }
}

/// A state or input as checked, before its dynamics are attached.
struct Signal {
    name: String,
    unit: String,
    dimension: Dimension,
    /// Whether `unit` parsed; when not, `dimension` is a placeholder.
    unit_ok: bool,
    range: [f64; 2],
    doc: String,
}

/// Whether every name in an expression has a known dimension. When one does not, its own
/// problem has been reported, and checking the expression's units would only repeat it as
/// "unknown variable".
fn all_have_dimensions(sourced: &SourcedExpr, dimensions: &HashMap<String, Dimension>) -> bool {
    sourced
        .identifiers
        .iter()
        .all(|(name, _)| dimensions.contains_key(name))
}

/// The range of a state or input by name, `[0, 0]` when it is not declared (which the
/// required-name checks report).
fn signal_range(signals: &[Signal], name: &str) -> [f64; 2] {
    signals
        .iter()
        .find(|s| s.name == name)
        .map_or([0.0, 0.0], |s| s.range)
}

/// The largest magnitude of the total torque `C`.
fn torque_max(inputs: &[Signal]) -> f64 {
    defaults::outer_magnitude(signal_range(inputs, TORQUE_SUM_INPUT))
}

/// One second, for the dimension of a time derivative.
const SECOND: Dimension = Dimension::SECOND;

/// Why a name cannot be used in expressions, if it cannot.
fn identifier_problem(name: &str) -> Option<String> {
    let mut chars = name.chars();
    let valid = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid {
        return Some(format!(
            "`{name}` is not a valid name (letters, digits and `_`, not starting with a digit)"
        ));
    }
    if Func::from_name(name).is_some() {
        return Some(format!(
            "`{name}` is a function name and cannot be declared"
        ));
    }
    None
}

/// Which physical quantity must be positive, for dimensions where that is always so.
fn positive_quantity(dimension: Dimension) -> Option<&'static str> {
    if dimension == Dimension::KILOGRAM {
        Some("mass")
    } else if dimension == Dimension::METRE {
        Some("length")
    } else {
        None
    }
}

/// Where the content of the TOML string token at `start` begins, if `content` (its decoded
/// value) is written there verbatim, so that offsets into the value are offsets into the
/// source; `None` when escapes or line-ending backslashes make them differ.
fn verbatim_content_start(text: &str, start: usize, content: &str) -> Option<usize> {
    let rest = text.get(start..)?;
    let mut offset = start;
    if rest.starts_with("\"\"\"") || rest.starts_with("'''") {
        offset += 3;
        // A newline right after the opening delimiter is not part of the string.
        let after = &rest[3..];
        offset += if after.starts_with("\r\n") {
            2
        } else {
            usize::from(after.starts_with('\n'))
        };
    } else if rest.starts_with('"') || rest.starts_with('\'') {
        offset += 1;
    }
    text.get(offset..)?.starts_with(content).then_some(offset)
}

fn format_pole(pole: &Pole) -> String {
    if pole.im >= 0.0 {
        format!("{}+{}i", pole.re, pole.im)
    } else {
        format!("{}{}i", pole.re, pole.im)
    }
}
