//! Lexer and recursive-descent parser for the expression language.
//!
//! Grammar (lowest precedence first):
//!
//! ```text
//! sum      := product (('+' | '-') product)*          left-associative
//! product  := unary (('*' | '/') unary)*              left-associative
//! unary    := '-' unary | power
//! power    := atom ('^' exponent)?                    so -x^2 = -(x^2)
//! exponent := int ('^' exponent)?                     right-associative, folded
//! int      := ['-'] INTEGER | '(' ['-'] INTEGER ')'
//! atom     := NUMBER | IDENT | IDENT '(' args ')' | '(' sum ')'
//! ```
//!
//! Nesting (parentheses, calls, unary minus) and tree height are bounded, so
//! hostile input yields an error instead of exhausting the stack.

use std::fmt;

use super::{Expr, Func, Span};

/// Maximum nesting of parentheses, calls and unary minus signs.
pub const MAX_DEPTH: usize = 256;

/// Maximum height of a parsed tree (long flat sums also make tall trees, and
/// every later pass recurses over the height).
const MAX_TREE_HEIGHT: usize = 2 * MAX_DEPTH;

/// A successfully parsed expression.
#[derive(Clone, Debug, PartialEq)]
pub struct Parsed {
    /// The expression tree.
    pub expr: Expr,
    /// Every variable occurrence (not function names) in source order, with
    /// its span, so callers can report unknown names at the exact column.
    pub identifiers: Vec<(String, Span)>,
}

/// A syntax error with the byte span it concerns.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// Where in the source the error is.
    pub span: Span,
    /// What is wrong, for humans.
    pub message: String,
}

impl ParseError {
    fn new(span: Span, message: impl Into<String>) -> ParseError {
        ParseError {
            span,
            message: message.into(),
        }
    }

    /// The 1-based column (counted in chars) of the error's start in `src`.
    pub fn column(&self, src: &str) -> usize {
        1 + src
            .char_indices()
            .take_while(|(offset, _)| *offset < self.span.start)
            .count()
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ParseError {}

#[derive(Clone, Copy, Debug, PartialEq)]
enum TokenKind {
    Number(f64),
    Ident,
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    LParen,
    RParen,
    Comma,
    End,
}

#[derive(Clone, Copy, Debug)]
struct Token {
    kind: TokenKind,
    span: Span,
}

fn describe(kind: TokenKind) -> &'static str {
    match kind {
        TokenKind::Number(_) => "a number",
        TokenKind::Ident => "an identifier",
        TokenKind::Plus => "'+'",
        TokenKind::Minus => "'-'",
        TokenKind::Star => "'*'",
        TokenKind::Slash => "'/'",
        TokenKind::Caret => "'^'",
        TokenKind::LParen => "'('",
        TokenKind::RParen => "')'",
        TokenKind::Comma => "','",
        TokenKind::End => "end of input",
    }
}

fn lex(src: &str) -> Result<Vec<Token>, ParseError> {
    let bytes = src.as_bytes();
    let byte_at = |i: usize| bytes.get(i).copied();
    let mut tokens = Vec::new();
    let mut pos = 0;
    while let Some(byte) = byte_at(pos) {
        let start = pos;
        let single = match byte {
            b'+' => Some(TokenKind::Plus),
            b'-' => Some(TokenKind::Minus),
            b'*' => Some(TokenKind::Star),
            b'/' => Some(TokenKind::Slash),
            b'^' => Some(TokenKind::Caret),
            b'(' => Some(TokenKind::LParen),
            b')' => Some(TokenKind::RParen),
            b',' => Some(TokenKind::Comma),
            _ => None,
        };
        if let Some(kind) = single {
            pos += 1;
            tokens.push(Token {
                kind,
                span: Span::new(start, pos),
            });
            continue;
        }
        if byte.is_ascii_whitespace() {
            pos += 1;
            continue;
        }
        if byte.is_ascii_alphabetic() || byte == b'_' {
            while byte_at(pos).is_some_and(|b| b.is_ascii_alphanumeric() || b == b'_') {
                pos += 1;
            }
            tokens.push(Token {
                kind: TokenKind::Ident,
                span: Span::new(start, pos),
            });
            continue;
        }
        if byte.is_ascii_digit() || byte == b'.' {
            let (value, end) = lex_number(src, start)?;
            pos = end;
            tokens.push(Token {
                kind: TokenKind::Number(value),
                span: Span::new(start, end),
            });
            continue;
        }
        // Anything else, possibly a multi-byte char: report the whole char.
        let c = src.get(start..).and_then(|rest| rest.chars().next());
        let (message, width) = match c {
            // Non-ASCII whitespace (a pasted no-break space) is still space.
            Some(c) if c.is_whitespace() => {
                pos += c.len_utf8();
                continue;
            }
            Some(c) => (format!("unexpected character '{c}'"), c.len_utf8()),
            None => ("unexpected byte".to_owned(), 1),
        };
        return Err(ParseError::new(Span::new(start, start + width), message));
    }
    tokens.push(Token {
        kind: TokenKind::End,
        span: Span::new(src.len(), src.len()),
    });
    Ok(tokens)
}

/// Lexes a decimal literal `digits [. digits] [e [+-] digits]` (either digit
/// run may be empty, not both) starting at `start`.
fn lex_number(src: &str, start: usize) -> Result<(f64, usize), ParseError> {
    let bytes = src.as_bytes();
    let byte_at = |i: usize| bytes.get(i).copied();
    let digits_from = |mut i: usize| {
        while byte_at(i).is_some_and(|b| b.is_ascii_digit()) {
            i += 1;
        }
        i
    };
    let int_end = digits_from(start);
    let mut end = int_end;
    let mut mantissa_digits = int_end - start;
    if byte_at(end) == Some(b'.') {
        let frac_end = digits_from(end + 1);
        mantissa_digits += frac_end - (end + 1);
        end = frac_end;
    }
    let malformed = |end: usize| {
        // Swallow the rest of the word so the message shows what was meant.
        let mut stop = end;
        while byte_at(stop).is_some_and(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'.') {
            stop += 1;
        }
        let text = src.get(start..stop).unwrap_or("");
        ParseError::new(Span::new(start, stop), format!("invalid number '{text}'"))
    };
    if mantissa_digits == 0 {
        return Err(malformed(end));
    }
    if matches!(byte_at(end), Some(b'e' | b'E')) {
        let mut exp_start = end + 1;
        if matches!(byte_at(exp_start), Some(b'+' | b'-')) {
            exp_start += 1;
        }
        let exp_end = digits_from(exp_start);
        if exp_end == exp_start {
            return Err(malformed(end));
        }
        end = exp_end;
    }
    if byte_at(end).is_some_and(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'.') {
        return Err(malformed(end));
    }
    let text = src.get(start..end).unwrap_or("");
    let span = Span::new(start, end);
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() => Ok((value, end)),
        Ok(_) => Err(ParseError::new(
            span,
            format!("number '{text}' is too large for f64"),
        )),
        Err(_) => Err(ParseError::new(span, format!("invalid number '{text}'"))),
    }
}

/// Largest exponent literal worth folding (`2^31`, so `-2147483648` works).
const EXPONENT_LITERAL_LIMIT: f64 = 2_147_483_648.0;

/// An integer from an exponent, wide enough to fold chains before the final
/// range check.
struct SpannedInt {
    value: i64,
    span: Span,
}

/// `base^exponent` for a right-associative exponent chain; it must stay an
/// integer and in range.
fn fold_integer_power(base: i64, exponent: i64) -> Result<i64, String> {
    match (base, exponent) {
        (1, _) => Ok(1),
        (-1, e) => Ok(if e % 2 == 0 { 1 } else { -1 }),
        (b, e) if e < 0 => Err(format!("exponent {b}^{e} is not an integer")),
        (b, e) => u32::try_from(e)
            .ok()
            .and_then(|e| b.checked_pow(e))
            .filter(|v| v.abs() <= 1 << 31)
            .ok_or_else(|| "exponent out of range".to_owned()),
    }
}

/// A parsed subtree with its height.
struct Node {
    expr: Expr,
    height: usize,
}

struct Parser<'a> {
    src: &'a str,
    tokens: Vec<Token>,
    pos: usize,
    nesting: usize,
    identifiers: Vec<(String, Span)>,
}

impl Parser<'_> {
    fn peek(&self) -> Token {
        self.tokens.get(self.pos).copied().unwrap_or(Token {
            kind: TokenKind::End,
            span: Span::new(self.src.len(), self.src.len()),
        })
    }

    fn bump(&mut self) -> Token {
        let token = self.peek();
        if self.pos < self.tokens.len() {
            self.pos += 1;
        }
        token
    }

    fn text(&self, span: Span) -> &str {
        self.src.get(span.start..span.end).unwrap_or("")
    }

    fn enter(&mut self, span: Span) -> Result<(), ParseError> {
        self.nesting += 1;
        if self.nesting > MAX_DEPTH {
            return Err(ParseError::new(
                span,
                format!("expression nested too deeply (limit {MAX_DEPTH})"),
            ));
        }
        Ok(())
    }

    fn leave(&mut self) {
        self.nesting = self.nesting.saturating_sub(1);
    }

    fn node(&self, expr: Expr, height: usize, span: Span) -> Result<Node, ParseError> {
        if height > MAX_TREE_HEIGHT {
            return Err(ParseError::new(
                span,
                format!("expression too deep (more than {MAX_TREE_HEIGHT} levels of operations)"),
            ));
        }
        Ok(Node { expr, height })
    }

    fn unexpected(&self, token: Token, expected: &str) -> ParseError {
        let found = match token.kind {
            TokenKind::Ident | TokenKind::Number(_) => {
                format!("{} '{}'", describe(token.kind), self.text(token.span))
            }
            kind => describe(kind).to_owned(),
        };
        ParseError::new(token.span, format!("expected {expected}, found {found}"))
    }

    fn sum(&mut self) -> Result<Node, ParseError> {
        let mut lhs = self.product()?;
        loop {
            let op = self.peek();
            let build = match op.kind {
                TokenKind::Plus => Expr::add,
                TokenKind::Minus => Expr::sub,
                _ => return Ok(lhs),
            };
            self.bump();
            let rhs = self.product()?;
            let height = 1 + lhs.height.max(rhs.height);
            lhs = self.node(build(lhs.expr, rhs.expr), height, op.span)?;
        }
    }

    fn product(&mut self) -> Result<Node, ParseError> {
        let mut lhs = self.unary()?;
        loop {
            let op = self.peek();
            let build = match op.kind {
                TokenKind::Star => Expr::mul,
                TokenKind::Slash => Expr::div,
                _ => return Ok(lhs),
            };
            self.bump();
            let rhs = self.unary()?;
            let height = 1 + lhs.height.max(rhs.height);
            lhs = self.node(build(lhs.expr, rhs.expr), height, op.span)?;
        }
    }

    fn unary(&mut self) -> Result<Node, ParseError> {
        let token = self.peek();
        match token.kind {
            TokenKind::Minus => {
                self.enter(token.span)?;
                self.bump();
                let operand = self.unary()?;
                self.leave();
                self.node(Expr::neg(operand.expr), operand.height + 1, token.span)
            }
            TokenKind::Plus => Err(ParseError::new(
                token.span,
                "unary '+' is not supported; remove it",
            )),
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Node, ParseError> {
        let base = self.atom()?;
        let caret = self.peek();
        if caret.kind != TokenKind::Caret {
            return Ok(base);
        }
        self.bump();
        let exponent = self.exponent()?;
        self.node(Expr::pow(base.expr, exponent), base.height + 1, caret.span)
    }

    /// `['-'] int ('^' exponent)?` as one integer: the chain is
    /// right-associative and a bare sign applies after it, as for `-2^2`.
    fn exponent(&mut self) -> Result<i32, ParseError> {
        let value = self.exponent_value()?;
        i32::try_from(value.value).map_err(|_| ParseError::new(value.span, "exponent out of range"))
    }

    fn exponent_value(&mut self) -> Result<SpannedInt, ParseError> {
        let sign = self.peek();
        let negate = sign.kind == TokenKind::Minus;
        if negate {
            self.bump();
        }
        let base = self.integer_literal()?;
        let caret = self.peek();
        let mut value = base.value;
        let mut span = base.span;
        if caret.kind == TokenKind::Caret {
            self.enter(caret.span)?;
            self.bump();
            let exponent = self.exponent_value()?;
            self.leave();
            span = span.join(exponent.span);
            value = fold_integer_power(base.value, exponent.value)
                .map_err(|message| ParseError::new(span, message))?;
        }
        if negate {
            span = sign.span.join(span);
            value = -value;
        }
        Ok(SpannedInt { value, span })
    }

    /// `INTEGER | '(' ['-'] INTEGER ')'`.
    fn integer_literal(&mut self) -> Result<SpannedInt, ParseError> {
        let open = self.peek();
        let parenthesised = open.kind == TokenKind::LParen;
        if parenthesised {
            self.bump();
        }
        let negative = parenthesised && self.peek().kind == TokenKind::Minus;
        if negative {
            self.bump();
        }
        let token = self.bump();
        let value = match token.kind {
            TokenKind::Number(value) => value,
            _ => return Err(self.unexpected(token, "an integer exponent")),
        };
        let mut span = token.span;
        if value.fract() != 0.0 {
            return Err(ParseError::new(
                span,
                format!("exponent must be an integer, got {}", self.text(token.span)),
            ));
        }
        // Anything beyond 2^31 is out of range whatever follows; checking in
        // f64 first makes the cast exact.
        if value > EXPONENT_LITERAL_LIMIT {
            return Err(ParseError::new(span, "exponent out of range"));
        }
        let magnitude = value as i64;
        if parenthesised {
            let close = self.bump();
            if close.kind != TokenKind::RParen {
                return Err(self.unexpected(close, "')' after the exponent"));
            }
            span = open.span.join(close.span);
        }
        Ok(SpannedInt {
            value: if negative { -magnitude } else { magnitude },
            span,
        })
    }

    fn atom(&mut self) -> Result<Node, ParseError> {
        let token = self.bump();
        match token.kind {
            TokenKind::Number(value) => Ok(Node {
                expr: Expr::Num(value),
                height: 1,
            }),
            TokenKind::Ident => {
                let name = self.text(token.span).to_owned();
                if self.peek().kind == TokenKind::LParen {
                    return self.call(name, token.span);
                }
                if Func::from_name(&name).is_some() {
                    return Err(ParseError::new(
                        token.span,
                        format!("'{name}' is a function; call it as {name}(...)"),
                    ));
                }
                self.identifiers.push((name.clone(), token.span));
                Ok(Node {
                    expr: Expr::Var(name),
                    height: 1,
                })
            }
            TokenKind::LParen => {
                self.enter(token.span)?;
                let inner = self.sum()?;
                self.leave();
                let close = self.bump();
                match close.kind {
                    TokenKind::RParen => Ok(inner),
                    TokenKind::End => Err(ParseError::new(token.span, "unclosed '('")),
                    _ => Err(self.unexpected(close, "')' or an operator")),
                }
            }
            TokenKind::End if self.tokens.len() <= 1 => {
                Err(ParseError::new(token.span, "empty expression"))
            }
            TokenKind::End => Err(ParseError::new(
                token.span,
                "unexpected end of input, expected an expression",
            )),
            _ => Err(self.unexpected(token, "an expression")),
        }
    }

    fn call(&mut self, name: String, name_span: Span) -> Result<Node, ParseError> {
        let Some(func) = Func::from_name(&name) else {
            let known: Vec<&str> = Func::ALL.iter().map(|f| f.name()).collect();
            return Err(ParseError::new(
                name_span,
                format!("unknown function '{name}' (known: {})", known.join(", ")),
            ));
        };
        let open = self.bump();
        self.enter(open.span)?;
        let mut args = Vec::new();
        let mut height = 1;
        let close = if self.peek().kind == TokenKind::RParen {
            self.bump()
        } else {
            loop {
                let arg = self.sum()?;
                height = height.max(arg.height + 1);
                args.push(arg.expr);
                let separator = self.bump();
                match separator.kind {
                    TokenKind::Comma => continue,
                    TokenKind::RParen => break separator,
                    TokenKind::End => {
                        return Err(ParseError::new(
                            open.span,
                            format!("unclosed '(' of {name}(...)"),
                        ));
                    }
                    _ => return Err(self.unexpected(separator, "',' or ')'")),
                }
            }
        };
        self.leave();
        let call_span = name_span.join(close.span);
        if args.len() != func.arity() {
            let plural = if func.arity() == 1 { "" } else { "s" };
            return Err(ParseError::new(
                call_span,
                format!(
                    "{name} takes {} argument{plural}, got {}",
                    func.arity(),
                    args.len()
                ),
            ));
        }
        self.node(Expr::Call(func, args), height, call_span)
    }
}

/// Parses one expression, listing every identifier occurrence with its span.
pub fn parse(src: &str) -> Result<Parsed, ParseError> {
    let tokens = lex(src)?;
    let mut parser = Parser {
        src,
        tokens,
        pos: 0,
        nesting: 0,
        identifiers: Vec::new(),
    };
    let root = parser.sum()?;
    let trailing = parser.peek();
    match trailing.kind {
        TokenKind::End => Ok(Parsed {
            expr: root.expr,
            identifiers: parser.identifiers,
        }),
        TokenKind::RParen => Err(ParseError::new(trailing.span, "unmatched ')'")),
        _ => Err(parser.unexpected(trailing, "an operator or end of input")),
    }
}
