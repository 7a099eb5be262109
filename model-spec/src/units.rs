//! SI dimensional analysis: dimensions as integer exponents of the base units
//! kg, m, s, A and K, and a parser for coherent SI unit strings.
//!
//! Angles (`rad`, `sr`) and counts (`count`, `LSB`) are dimensionless, as in
//! SI. Scaled or non-coherent units (`deg`, `mm`, `g`, `%`, `rpm`, ...) are
//! rejected with a suggestion, because the spec is written in coherent SI so
//! that no conversion factor can hide in a unit string.

use std::fmt;

/// A physical dimension: the exponents of the SI base units it is made of.
///
/// Exponent arithmetic saturates at the `i32` range in [`Dimension::mul`],
/// [`Dimension::div`] and [`Dimension::powi`]; the `checked_*` variants report
/// overflow instead.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Dimension {
    /// Exponent of the kilogram.
    pub kilogram: i32,
    /// Exponent of the metre.
    pub metre: i32,
    /// Exponent of the second.
    pub second: i32,
    /// Exponent of the ampere.
    pub ampere: i32,
    /// Exponent of the kelvin.
    pub kelvin: i32,
}

/// Base-unit symbols in display order, paired with field accessors.
const BASE_SYMBOLS: [&str; 5] = ["kg", "m", "s", "A", "K"];

impl Dimension {
    /// A pure number (also angles and counts).
    pub const DIMENSIONLESS: Dimension = Dimension::new(0, 0, 0, 0, 0);
    /// Mass, kg.
    pub const KILOGRAM: Dimension = Dimension::new(1, 0, 0, 0, 0);
    /// Length, m.
    pub const METRE: Dimension = Dimension::new(0, 1, 0, 0, 0);
    /// Time, s.
    pub const SECOND: Dimension = Dimension::new(0, 0, 1, 0, 0);
    /// Electric current, A.
    pub const AMPERE: Dimension = Dimension::new(0, 0, 0, 1, 0);
    /// Temperature, K.
    pub const KELVIN: Dimension = Dimension::new(0, 0, 0, 0, 1);
    /// Force, N = kg*m*s^-2.
    pub const NEWTON: Dimension = Dimension::new(1, 1, -2, 0, 0);
    /// Energy and torque, J = N*m = kg*m^2*s^-2.
    pub const JOULE: Dimension = Dimension::new(1, 2, -2, 0, 0);
    /// Power, W = kg*m^2*s^-3.
    pub const WATT: Dimension = Dimension::new(1, 2, -3, 0, 0);
    /// Voltage, V = kg*m^2*s^-3*A^-1.
    pub const VOLT: Dimension = Dimension::new(1, 2, -3, -1, 0);
    /// Frequency, Hz = s^-1.
    pub const HERTZ: Dimension = Dimension::new(0, 0, -1, 0, 0);

    /// A dimension from its exponents of kg, m, s, A, K (in that order).
    pub const fn new(kilogram: i32, metre: i32, second: i32, ampere: i32, kelvin: i32) -> Self {
        Dimension {
            kilogram,
            metre,
            second,
            ampere,
            kelvin,
        }
    }

    fn exponents(self) -> [i32; 5] {
        [
            self.kilogram,
            self.metre,
            self.second,
            self.ampere,
            self.kelvin,
        ]
    }

    fn from_exponents([kilogram, metre, second, ampere, kelvin]: [i32; 5]) -> Self {
        Dimension::new(kilogram, metre, second, ampere, kelvin)
    }

    fn try_zip(self, other: Dimension, op: impl Fn(i32, i32) -> Option<i32>) -> Option<Dimension> {
        let (a, b) = (self.exponents(), other.exponents());
        Some(Dimension::from_exponents([
            op(a[0], b[0])?,
            op(a[1], b[1])?,
            op(a[2], b[2])?,
            op(a[3], b[3])?,
            op(a[4], b[4])?,
        ]))
    }

    fn try_map(self, op: impl Fn(i32) -> Option<i32>) -> Option<Dimension> {
        let [a, b, c, d, e] = self.exponents();
        Some(Dimension::from_exponents([
            op(a)?,
            op(b)?,
            op(c)?,
            op(d)?,
            op(e)?,
        ]))
    }

    /// Whether all exponents are zero.
    pub fn is_dimensionless(self) -> bool {
        self == Dimension::DIMENSIONLESS
    }

    fn zip_saturating(self, other: Dimension, op: impl Fn(i32, i32) -> i32) -> Dimension {
        let (a, b) = (self.exponents(), other.exponents());
        Dimension::from_exponents(std::array::from_fn(|i| {
            op(
                a.get(i).copied().unwrap_or(0),
                b.get(i).copied().unwrap_or(0),
            )
        }))
    }

    /// Dimension of a product (exponents add, saturating).
    // Inherent so callers need no trait import; `*` works too.
    #[allow(clippy::should_implement_trait)]
    pub fn mul(self, other: Dimension) -> Dimension {
        self.zip_saturating(other, i32::saturating_add)
    }

    /// Dimension of a quotient (exponents subtract, saturating).
    #[allow(clippy::should_implement_trait)]
    pub fn div(self, other: Dimension) -> Dimension {
        self.zip_saturating(other, i32::saturating_sub)
    }

    /// Dimension of an integer power (exponents scale, saturating).
    pub fn powi(self, n: i32) -> Dimension {
        Dimension::from_exponents(self.exponents().map(|a| a.saturating_mul(n)))
    }

    /// Dimension of a product, or `None` if an exponent overflows `i32`.
    pub fn checked_mul(self, other: Dimension) -> Option<Dimension> {
        self.try_zip(other, i32::checked_add)
    }

    /// Dimension of a quotient, or `None` if an exponent overflows `i32`.
    pub fn checked_div(self, other: Dimension) -> Option<Dimension> {
        self.try_zip(other, i32::checked_sub)
    }

    /// Dimension of an integer power, or `None` if an exponent overflows.
    pub fn checked_powi(self, n: i32) -> Option<Dimension> {
        self.try_map(|a| a.checked_mul(n))
    }

    /// Dimension of a square root, or `None` if any exponent is odd.
    pub fn sqrt(self) -> Option<Dimension> {
        self.try_map(|a| (a % 2 == 0).then_some(a / 2))
    }
}

impl std::ops::Mul for Dimension {
    type Output = Dimension;

    /// Same as [`Dimension::mul`].
    fn mul(self, other: Dimension) -> Dimension {
        Dimension::mul(self, other)
    }
}

impl std::ops::Div for Dimension {
    type Output = Dimension;

    /// Same as [`Dimension::div`].
    fn div(self, other: Dimension) -> Dimension {
        Dimension::div(self, other)
    }
}

impl fmt::Display for Dimension {
    /// ASCII form `kg*m^2*s^-2` in the order kg, m, s, A, K; `1` when
    /// dimensionless. [`parse_unit`] reads it back.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for (symbol, exponent) in BASE_SYMBOLS.iter().zip(self.exponents()) {
            if exponent == 0 {
                continue;
            }
            if !first {
                f.write_str("*")?;
            }
            first = false;
            f.write_str(symbol)?;
            if exponent != 1 {
                write!(f, "^{exponent}")?;
            }
        }
        if first {
            f.write_str("1")?;
        }
        Ok(())
    }
}

/// Why a unit string was rejected.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum UnitError {
    /// The unit string is empty or blank.
    #[error("empty unit; write 1 for a dimensionless quantity")]
    Empty,
    /// A recognised but non-coherent or scaled unit.
    #[error("{symbol}: the spec uses coherent SI units; use {suggestion}")]
    NotSi {
        /// The rejected symbol as written.
        symbol: String,
        /// What to write instead.
        suggestion: String,
    },
    /// A symbol that is not a known unit.
    #[error(
        "unknown unit '{symbol}' (known: 1, kg, m, s, A, K, rad, sr, N, J, W, V, Hz, Nm, count, LSB)"
    )]
    UnknownSymbol {
        /// The unknown symbol as written.
        symbol: String,
    },
    /// Malformed unit expression.
    #[error("invalid unit at byte {position}: {message}")]
    Syntax {
        /// Byte offset into the unit string.
        position: usize,
        /// What was wrong.
        message: String,
    },
    /// An exponent does not fit (or the combined exponents overflow) `i32`.
    #[error("unit exponent out of range")]
    ExponentOverflow,
}

/// Coherent SI symbols accepted by [`parse_unit`].
fn coherent_symbol(symbol: &str) -> Option<Dimension> {
    let dimension = match symbol {
        "kg" => Dimension::KILOGRAM,
        "m" => Dimension::METRE,
        "s" => Dimension::SECOND,
        "A" => Dimension::AMPERE,
        "K" => Dimension::KELVIN,
        "rad" | "sr" | "count" | "LSB" => Dimension::DIMENSIONLESS,
        "N" => Dimension::NEWTON,
        "J" | "Nm" => Dimension::JOULE,
        "W" => Dimension::WATT,
        "V" => Dimension::VOLT,
        "Hz" => Dimension::HERTZ,
        "C" => Dimension::new(0, 0, 1, 1, 0),
        "Pa" => Dimension::new(1, -1, -2, 0, 0),
        "ohm" | "Ohm" | "Ω" => Dimension::new(1, 2, -3, -2, 0),
        _ => return None,
    };
    Some(dimension)
}

/// Suggestion for well-known non-coherent units.
fn non_si_suggestion(symbol: &str) -> Option<&'static str> {
    let suggestion = match symbol {
        "deg" | "degree" | "degrees" | "°" => "rad (1 deg = pi/180 rad)",
        "g" => "kg (1 g = 0.001 kg)",
        "%" | "percent" => "a dimensionless fraction, unit 1 (100% = 1)",
        "rpm" | "RPM" => "rad/s (1 rpm = pi/30 rad/s)",
        "rps" => "rad/s (1 rev/s = 2*pi rad/s)",
        "rev" | "turn" => "rad (1 rev = 2*pi rad)",
        "min" => "s (1 min = 60 s)",
        "h" | "hr" => "s (1 h = 3600 s)",
        "in" | "inch" | "ft" | "mi" => "m",
        "lb" | "lbs" | "oz" => "kg",
        "G" | "gee" => "m/s^2 (1 g0 = 9.80665 m/s^2)",
        "degC" | "°C" | "C°" => "K",
        "Wh" | "mAh" | "Ah" => "J or C (A*s)",
        _ => return None,
    };
    Some(suggestion)
}

/// Suggestion for a prefixed unit such as `mm`, `ms`, `mA`, `kNm`, `mrad`.
fn prefixed_suggestion(symbol: &str) -> Option<String> {
    const PREFIXES: [&str; 10] = ["da", "µ", "μ", "u", "n", "m", "c", "d", "k", "M"];
    PREFIXES.iter().find_map(|prefix| {
        let rest = symbol.strip_prefix(prefix)?;
        if rest.is_empty() || rest == "g" {
            // `kg` is coherent; `mg`, `ug` are grams scaled.
            return (rest == "g").then(|| "kg".to_owned());
        }
        coherent_symbol(rest).map(|_| {
            if rest == "Nm" {
                "N*m".to_owned()
            } else {
                rest.to_owned()
            }
        })
    })
}

/// Resolves one unit symbol, explaining rejections.
fn resolve_symbol(symbol: &str) -> Result<Dimension, UnitError> {
    if let Some(dimension) = coherent_symbol(symbol) {
        return Ok(dimension);
    }
    let suggestion = non_si_suggestion(symbol)
        .map(str::to_owned)
        .or_else(|| prefixed_suggestion(symbol));
    match suggestion {
        Some(suggestion) => Err(UnitError::NotSi {
            symbol: symbol.to_owned(),
            suggestion,
        }),
        None => Err(UnitError::UnknownSymbol {
            symbol: symbol.to_owned(),
        }),
    }
}

/// Characters that may form a unit symbol (beyond ASCII letters).
fn is_symbol_char(c: char) -> bool {
    c.is_alphabetic() || matches!(c, '%' | '°' | 'Ω' | 'µ')
}

/// Bound on parenthesis nesting, so hostile input cannot exhaust the stack.
const MAX_UNIT_NESTING: usize = 64;

/// Recursive-descent parser over the unit string.
struct UnitParser<'a> {
    src: &'a str,
    pos: usize,
    depth: usize,
}

impl<'a> UnitParser<'a> {
    fn peek(&self) -> Option<char> {
        self.src
            .get(self.pos..)
            .and_then(|rest| rest.chars().next())
    }

    fn skip_space(&mut self) {
        while let Some(c) = self.peek().filter(|c| c.is_whitespace()) {
            self.pos += c.len_utf8();
        }
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.peek()?;
        self.pos += c.len_utf8();
        Some(c)
    }

    fn syntax(&self, message: impl Into<String>) -> UnitError {
        UnitError::Syntax {
            position: self.pos,
            message: message.into(),
        }
    }

    /// product := power (('*' | '·' | '/') power)*
    fn product(&mut self) -> Result<Dimension, UnitError> {
        let mut dimension = self.power()?;
        loop {
            self.skip_space();
            let op = match self.peek() {
                Some(c @ ('*' | '·' | '/')) => c,
                _ => return Ok(dimension),
            };
            self.bump();
            let rhs = self.power()?;
            dimension = if op == '/' {
                dimension.checked_div(rhs)
            } else {
                dimension.checked_mul(rhs)
            }
            .ok_or(UnitError::ExponentOverflow)?;
        }
    }

    /// power := atom ('^' integer)?
    fn power(&mut self) -> Result<Dimension, UnitError> {
        let base = self.atom()?;
        self.skip_space();
        if self.peek() != Some('^') {
            return Ok(base);
        }
        self.bump();
        let exponent = self.exponent()?;
        base.checked_powi(exponent)
            .ok_or(UnitError::ExponentOverflow)
    }

    /// integer := ['-' | '+'] digits | '(' ['-' | '+'] digits ')'
    fn exponent(&mut self) -> Result<i32, UnitError> {
        self.skip_space();
        let parenthesised = self.peek() == Some('(');
        if parenthesised {
            self.bump();
            self.skip_space();
        }
        let negative = match self.peek() {
            Some('-') => {
                self.bump();
                true
            }
            Some('+') => {
                self.bump();
                false
            }
            _ => false,
        };
        let start = self.pos;
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.bump();
        }
        let digits = self.src.get(start..self.pos).unwrap_or("");
        if digits.is_empty() {
            return Err(self.syntax("expected an integer exponent after '^'"));
        }
        let magnitude: i64 = digits.parse().map_err(|_| UnitError::ExponentOverflow)?;
        let value = if negative { -magnitude } else { magnitude };
        let value = i32::try_from(value).map_err(|_| UnitError::ExponentOverflow)?;
        if parenthesised {
            self.skip_space();
            if self.bump() != Some(')') {
                return Err(self.syntax("expected ')' after exponent"));
            }
        }
        Ok(value)
    }

    /// atom := '1' | symbol | '(' product ')'
    fn atom(&mut self) -> Result<Dimension, UnitError> {
        self.skip_space();
        match self.peek() {
            Some('(') => {
                if self.depth >= MAX_UNIT_NESTING {
                    return Err(self.syntax("parentheses nested too deeply"));
                }
                self.bump();
                self.depth += 1;
                let inner = self.product()?;
                self.depth -= 1;
                self.skip_space();
                if self.bump() != Some(')') {
                    return Err(self.syntax("expected ')'"));
                }
                Ok(inner)
            }
            Some('1') => {
                self.bump();
                if self.peek().is_some_and(|c| c.is_ascii_digit() || c == '.') {
                    return Err(self.syntax(
                        "numeric factors are not allowed in units; only 1 (dimensionless)",
                    ));
                }
                Ok(Dimension::DIMENSIONLESS)
            }
            Some(c) if is_symbol_char(c) => {
                let start = self.pos;
                while self.peek().is_some_and(is_symbol_char) {
                    self.bump();
                }
                resolve_symbol(self.src.get(start..self.pos).unwrap_or(""))
            }
            Some(c) if c.is_ascii_digit() || c == '.' => {
                Err(self.syntax("numeric factors are not allowed in units; only 1 (dimensionless)"))
            }
            Some(c) => Err(self.syntax(format!("unexpected character '{c}'"))),
            None => Err(self.syntax("unexpected end of unit")),
        }
    }
}

/// Parses a coherent SI unit such as `m/s^2`, `N*m`, `rad/s`, `kg*m^2`,
/// `rad/s/s`, `m*s^-1` or `1`, into its dimension.
///
/// Grammar: products and quotients (`*`, `·`, `/`, left-associative) of
/// symbols, `1`, or parenthesised units, each optionally raised to an integer
/// power `^n`, `^-n` or `^(-n)`. Whitespace around tokens is ignored.
/// Scaled and non-SI units are rejected with a suggestion.
pub fn parse_unit(s: &str) -> Result<Dimension, UnitError> {
    if s.trim().is_empty() {
        return Err(UnitError::Empty);
    }
    let mut parser = UnitParser {
        src: s,
        pos: 0,
        depth: 0,
    };
    let dimension = parser.product()?;
    parser.skip_space();
    match parser.peek() {
        None => Ok(dimension),
        Some(')') => Err(parser.syntax("unmatched ')'")),
        Some(c) if is_symbol_char(c) || c.is_ascii_digit() || c == '(' => {
            Err(parser.syntax("expected '*' or '/' between units (write N*m, not N m)"))
        }
        Some(c) => Err(parser.syntax(format!("unexpected character '{c}'"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_coherent_units() {
        let cases: &[(&str, Dimension)] = &[
            ("1", Dimension::DIMENSIONLESS),
            ("rad", Dimension::DIMENSIONLESS),
            ("count", Dimension::DIMENSIONLESS),
            ("LSB", Dimension::DIMENSIONLESS),
            ("m/s^2", Dimension::new(0, 1, -2, 0, 0)),
            ("N*m", Dimension::JOULE),
            ("N·m", Dimension::JOULE),
            ("Nm", Dimension::JOULE),
            ("rad/s", Dimension::HERTZ),
            ("rad/s/s", Dimension::new(0, 0, -2, 0, 0)),
            ("kg*m^2", Dimension::new(1, 2, 0, 0, 0)),
            ("kg * m^2 / s^2", Dimension::JOULE),
            ("m*s^-1", Dimension::new(0, 1, -1, 0, 0)),
            ("s^(-2)", Dimension::new(0, 0, -2, 0, 0)),
            ("1/s", Dimension::HERTZ),
            ("Hz", Dimension::HERTZ),
            ("W", Dimension::WATT),
            ("V/A", Dimension::new(1, 2, -3, -2, 0)),
            ("N*m/(rad/s)", Dimension::new(1, 2, -1, 0, 0)),
            ("J/K", Dimension::new(1, 2, -2, 0, -1)),
            ("(m)^2", Dimension::new(0, 2, 0, 0, 0)),
        ];
        for (text, expected) in cases {
            assert_eq!(parse_unit(text), Ok(*expected), "{text}");
        }
    }

    #[test]
    fn display_round_trips() {
        let cases = [
            (Dimension::DIMENSIONLESS, "1"),
            (Dimension::JOULE, "kg*m^2*s^-2"),
            (Dimension::VOLT, "kg*m^2*s^-3*A^-1"),
            (Dimension::KELVIN, "K"),
        ];
        for (dimension, text) in cases {
            assert_eq!(dimension.to_string(), text);
            assert_eq!(parse_unit(text), Ok(dimension));
        }
    }

    #[test]
    fn rejects_non_si_with_suggestion() {
        let cases = [
            ("deg", "rad"),
            ("deg/s", "rad"),
            ("mm", "use m"),
            ("g", "kg"),
            ("mg", "kg"),
            ("%", "fraction"),
            ("rpm", "rad/s"),
            ("ms", "use s"),
            ("mA", "use A"),
            ("kNm", "N*m"),
            ("mrad", "use rad"),
        ];
        for (text, hint) in cases {
            let message = match parse_unit(text) {
                Err(error @ UnitError::NotSi { .. }) => error.to_string(),
                other => panic!("{text}: expected NotSi, got {other:?}"),
            };
            assert!(message.contains("SI"), "{message}");
            assert!(message.contains(hint), "{text}: {message}");
        }
        assert_eq!(
            parse_unit("deg").map_err(|e| e.to_string()),
            Err("deg: the spec uses coherent SI units; use rad (1 deg = pi/180 rad)".to_owned())
        );
    }

    #[test]
    fn rejects_malformed() {
        let cases = [
            ("", UnitError::Empty),
            ("   ", UnitError::Empty),
            (
                "furlong",
                UnitError::UnknownSymbol {
                    symbol: "furlong".into(),
                },
            ),
            ("m^99999999999", UnitError::ExponentOverflow),
            ("m^2147483647*m", UnitError::ExponentOverflow),
        ];
        for (text, expected) in cases {
            assert_eq!(parse_unit(text), Err(expected), "{text:?}");
        }
        for text in [
            "m/", "m^", "m^x", "(m", "m)", "N m", "2*m", "m^2.5", "*m", "m**2",
        ] {
            assert!(
                matches!(parse_unit(text), Err(UnitError::Syntax { .. })),
                "{text:?} gave {:?}",
                parse_unit(text)
            );
        }
        let deep = "(".repeat(100_000);
        assert!(parse_unit(&deep).is_err());
    }

    #[test]
    fn arithmetic() {
        let velocity = Dimension::METRE.div(Dimension::SECOND);
        assert_eq!(velocity.mul(Dimension::SECOND), Dimension::METRE);
        assert_eq!(velocity * Dimension::SECOND, Dimension::METRE);
        assert_eq!(Dimension::METRE / Dimension::SECOND, velocity);
        assert_eq!(velocity.powi(2), Dimension::new(0, 2, -2, 0, 0));
        assert_eq!(velocity.powi(2).sqrt(), Some(velocity));
        assert_eq!(velocity.sqrt(), None);
        assert!(velocity.div(velocity).is_dimensionless());
        assert_eq!(
            Dimension::METRE.checked_powi(i32::MAX),
            Some(Dimension::new(0, i32::MAX, 0, 0, 0))
        );
        assert_eq!(
            Dimension::METRE
                .powi(i32::MAX)
                .checked_mul(Dimension::METRE),
            None
        );
        assert_eq!(
            Dimension::METRE.powi(i32::MAX).mul(Dimension::METRE),
            Dimension::new(0, i32::MAX, 0, 0, 0)
        );
    }
}
