//! TOML text to the raw spec, collecting every syntax, key and type error.
//!
//! The document is parsed once into toml's spanned tree ([`DeTable`]), with recovery so
//! that several syntax errors are reported together. Each top-level section, and each entry
//! of a map section, is then handed to serde on its own: serde stops at the first error of
//! what it decodes, so decoding small pieces is what lets one bad entry not hide the next.

use std::ops::Range;

use serde::de::DeserializeOwned;
use toml::Spanned;
use toml::de::{DeTable, DeValue, ValueDeserializer};

use super::raw::*;
use crate::diagnostic::Collector;

/// The spec's sections as decoded. A section that failed to decode has been reported and
/// is `None` (or missing from its list); absent required sections are reported here too.
#[derive(Default)]
pub(crate) struct RawSpec {
    pub robot: Option<Spanned<RawRobot>>,
    pub parameters: Vec<(Spanned<String>, Spanned<RawParameter>)>,
    pub definitions: Vec<(Spanned<String>, Spanned<String>)>,
    pub states: Vec<(Spanned<String>, Spanned<RawSignal>)>,
    pub inputs: Vec<(Spanned<String>, Spanned<RawSignal>)>,
    pub dynamics: Vec<(Spanned<String>, Spanned<String>)>,
    pub sensors: Option<Spanned<RawSensors>>,
    pub actuators: Option<Spanned<RawActuators>>,
    pub controllers: RawControllers,
    pub commands: Option<Spanned<RawCommandLimits>>,
    pub estimator: Option<Spanned<RawEstimator>>,
    pub target: Option<Spanned<RawTarget>>,
    pub scenarios: Vec<Spanned<RawScenario>>,
    /// Sections whose decoding failed somewhere inside, so that later checks do not
    /// pile "missing" errors on top of the real one.
    pub damaged: Vec<&'static str>,
    /// Names declared by map entries that failed to decode: still declared, so that
    /// expressions using them do not get a second, misleading "unknown name" error.
    pub undecoded_names: Vec<String>,
}

/// `[controllers]`, each decoded on its own.
#[derive(Default)]
pub(crate) struct RawControllers {
    pub span: Option<Range<usize>>,
    pub pole_placement: Option<Spanned<RawPolePlacement>>,
    pub lqr: Option<Spanned<RawLqr>>,
    pub pid: Option<Spanned<RawPid>>,
    pub backstepping: Option<Spanned<RawBackstepping>>,
    pub sliding_mode: Option<Spanned<RawSlidingMode>>,
    pub position: Option<Spanned<RawPosition>>,
    pub yaw: Option<Spanned<RawYaw>>,
}

const TOP_LEVEL_SECTIONS: &[&str] = &[
    "robot",
    "parameters",
    "definitions",
    "states",
    "inputs",
    "dynamics",
    "sensors",
    "actuators",
    "controllers",
    "commands",
    "estimator",
    "target",
    "scenarios",
];

const CONTROLLERS: &[&str] = &[
    "pole_placement",
    "lqr",
    "pid",
    "backstepping",
    "sliding_mode",
    "position",
    "yaw",
];

/// Decodes the whole document, reporting every problem it can find.
pub(crate) fn decode(text: &str, collector: &mut Collector<'_>) -> RawSpec {
    let (document, syntax_errors) = DeTable::parse_recoverable(text);
    let syntax_failed = !syntax_errors.is_empty();
    for error in syntax_errors {
        let span = error.span().unwrap_or(0..0);
        collector.error(span, "(toml)", first_line(error.message()));
    }
    let mut raw = RawSpec::default();
    if syntax_failed {
        // The recovered tree is partial (an entry may have lost keys that are in the
        // text), so decoding it would report problems that are not there.
        raw.damaged.extend(TOP_LEVEL_SECTIONS);
        return raw;
    }
    for (key, value) in document.get_ref().iter() {
        let name = key.get_ref().as_ref();
        let before = collector.count();
        match name {
            "robot" => raw.robot = decode_value(value, name, collector),
            "parameters" => {
                raw.parameters = decode_map(value, name, collector, &mut raw.undecoded_names)
            }
            "definitions" => {
                raw.definitions = decode_map(value, name, collector, &mut raw.undecoded_names)
            }
            "states" => raw.states = decode_map(value, name, collector, &mut raw.undecoded_names),
            "inputs" => raw.inputs = decode_map(value, name, collector, &mut raw.undecoded_names),
            "dynamics" => raw.dynamics = decode_map(value, name, collector, &mut Vec::new()),
            "sensors" => raw.sensors = decode_value(value, name, collector),
            "actuators" => raw.actuators = decode_value(value, name, collector),
            "controllers" => raw.controllers = decode_controllers(value, collector),
            "commands" => raw.commands = decode_value(value, name, collector),
            "estimator" => raw.estimator = decode_value(value, name, collector),
            "target" => raw.target = decode_value(value, name, collector),
            "scenarios" => raw.scenarios = decode_array(value, name, collector),
            _ => collector.error(
                key.span(),
                name,
                format!(
                    "unknown section `{name}`, expected one of {}",
                    quoted_list(TOP_LEVEL_SECTIONS)
                ),
            ),
        }
        if collector.count() > before
            && let Some(section) = TOP_LEVEL_SECTIONS.iter().find(|section| **section == name)
        {
            raw.damaged.push(section);
        }
    }
    for required in [
        "robot",
        "parameters",
        "states",
        "inputs",
        "dynamics",
        "sensors",
        "actuators",
        "controllers",
        "estimator",
        "target",
    ] {
        if !document.get_ref().contains_key(required) {
            collector.error(0..0, required, format!("missing section `[{required}]`"));
            raw.damaged.push(required);
        }
    }
    raw
}

fn decode_controllers(
    value: &Spanned<DeValue<'_>>,
    collector: &mut Collector<'_>,
) -> RawControllers {
    let mut controllers = RawControllers {
        span: Some(value.span()),
        ..RawControllers::default()
    };
    let Some(table) = value.get_ref().as_table() else {
        collector.error(
            value.span(),
            "controllers",
            "expected a table of controllers",
        );
        return controllers;
    };
    for (key, entry) in table.iter() {
        let name = key.get_ref().as_ref();
        let path = format!("controllers.{name}");
        match name {
            "pole_placement" => controllers.pole_placement = decode_value(entry, &path, collector),
            "lqr" => controllers.lqr = decode_value(entry, &path, collector),
            "pid" => controllers.pid = decode_value(entry, &path, collector),
            "backstepping" => controllers.backstepping = decode_value(entry, &path, collector),
            "sliding_mode" => controllers.sliding_mode = decode_value(entry, &path, collector),
            "position" => controllers.position = decode_value(entry, &path, collector),
            "yaw" => controllers.yaw = decode_value(entry, &path, collector),
            _ => collector.error(
                key.span(),
                path,
                format!(
                    "unknown controller `{name}`, expected one of {}",
                    quoted_list(CONTROLLERS)
                ),
            ),
        }
    }
    controllers
}

/// Decodes a table section entry by entry, keeping file order; the names of entries that
/// fail to decode go to `undecoded`.
fn decode_map<T: DeserializeOwned>(
    value: &Spanned<DeValue<'_>>,
    section: &str,
    collector: &mut Collector<'_>,
    undecoded: &mut Vec<String>,
) -> Vec<(Spanned<String>, Spanned<T>)> {
    let Some(table) = value.get_ref().as_table() else {
        collector.error(
            value.span(),
            section,
            format!("expected a table, found {}", value.get_ref().type_str()),
        );
        return Vec::new();
    };
    table
        .iter()
        .filter_map(|(key, entry)| {
            let name = key.get_ref().to_string();
            let Some(decoded) = decode_value(entry, &format!("{section}.{name}"), collector) else {
                undecoded.push(name);
                return None;
            };
            Some((Spanned::new(key.span(), name), decoded))
        })
        .collect()
}

/// Decodes an array-of-tables section element by element.
fn decode_array<T: DeserializeOwned>(
    value: &Spanned<DeValue<'_>>,
    section: &str,
    collector: &mut Collector<'_>,
) -> Vec<Spanned<T>> {
    let Some(array) = value.get_ref().as_array() else {
        collector.error(
            value.span(),
            section,
            format!(
                "expected an array of tables (`[[{section}]]`), found {}",
                value.get_ref().type_str()
            ),
        );
        return Vec::new();
    };
    array
        .iter()
        .enumerate()
        .filter_map(|(index, element)| {
            decode_value(element, &format!("{section}[{index}]"), collector)
        })
        .collect()
}

/// Decodes one value with serde, reporting its error at the innermost field it names.
fn decode_value<T: DeserializeOwned>(
    value: &Spanned<DeValue<'_>>,
    path: &str,
    collector: &mut Collector<'_>,
) -> Option<T> {
    match T::deserialize(ValueDeserializer::from(value.clone())) {
        Ok(decoded) => Some(decoded),
        Err(error) => {
            let span = error.span().unwrap_or_else(|| value.span());
            let field = field_at(value, path, &span);
            collector.error(span, field, first_line(error.message()));
            None
        }
    }
}

/// The dotted path of the deepest key or element whose span holds `span`.
fn field_at(value: &Spanned<DeValue<'_>>, path: &str, span: &Range<usize>) -> String {
    find_field(value, path, span).unwrap_or_else(|| path.to_string())
}

/// Like [`field_at`], but `None` when nothing inside `value` holds `span`. A `[header]`
/// table's span covers only its header, not its keys, so every child table is searched.
fn find_field(value: &Spanned<DeValue<'_>>, path: &str, span: &Range<usize>) -> Option<String> {
    let holds = |outer: Range<usize>| {
        outer.start <= span.start && span.end <= outer.end.max(outer.start + 1)
    };
    let search = |child: String, key_span: Option<Range<usize>>, entry: &Spanned<DeValue<'_>>| {
        if key_span.is_some_and(holds) {
            return Some(child);
        }
        if let Some(deeper) = find_field(entry, &child, span) {
            return Some(deeper);
        }
        (holds(entry.span()) && entry.span() != value.span()).then_some(child)
    };
    match value.get_ref() {
        DeValue::Table(table) => table.iter().find_map(|(key, entry)| {
            search(format!("{path}.{}", key.get_ref()), Some(key.span()), entry)
        }),
        DeValue::Array(array) => array
            .iter()
            .enumerate()
            .find_map(|(index, element)| search(format!("{path}[{index}]"), None, element)),
        _ => None,
    }
}

fn first_line(message: &str) -> String {
    message.lines().next().unwrap_or(message).trim().to_string()
}

fn quoted_list(names: &[&str]) -> String {
    names
        .iter()
        .map(|name| format!("`{name}`"))
        .collect::<Vec<_>>()
        .join(", ")
}
