//! Diagnostics: every problem found in a spec, each with its file, line, column and field.
//!
//! Validation never stops at the first problem. A [`Diagnostics`] collector gathers all of
//! them, in the manner of serde_derive's `Ctxt`, so that a user fixes a spec in one pass.

use std::fmt;
use std::ops::Range;

/// A spec's source text, kept so that byte offsets can be turned into lines and columns.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// The path as the user gave it; it is printed in every diagnostic.
    pub path: String,
    /// The whole text of the file.
    pub text: String,
    line_starts: Vec<usize>,
}

impl SourceFile {
    /// Wraps a file's text, indexing where each line starts.
    pub fn new(path: impl Into<String>, text: impl Into<String>) -> SourceFile {
        let text = text.into();
        let line_starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(offset, _)| offset + 1))
            .collect();
        SourceFile {
            path: path.into(),
            text,
            line_starts,
        }
    }

    /// The 1-based line and column (in characters) of a byte offset, clamped to the text.
    pub fn line_column(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line_index = match self.line_starts.binary_search(&offset) {
            Ok(index) => index,
            Err(index) => index.saturating_sub(1),
        };
        let line_start = self.line_starts.get(line_index).copied().unwrap_or(0);
        let column = self
            .text
            .get(line_start..offset)
            .map_or(offset - line_start, |prefix| prefix.chars().count());
        (line_index + 1, column + 1)
    }
}

/// One problem in a spec.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// The file the problem is in.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// The dotted path of the field, e.g. `parameters.Mb.value`.
    pub field: String,
    /// What is wrong, in words.
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: error: {}: {}",
            self.file, self.line, self.column, self.field, self.message
        )
    }
}

/// All the problems found in one spec, in the order of their position in the file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Diagnostics {
    /// The problems, sorted by line and column.
    pub items: Vec<Diagnostic>,
}

impl Diagnostics {
    /// True when no problem was found.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// How many problems were found.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// An iterator over the problems.
    pub fn iter(&self) -> std::slice::Iter<'_, Diagnostic> {
        self.items.iter()
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for diagnostic in &self.items {
            writeln!(f, "{diagnostic}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}

/// Collects diagnostics while a spec is decoded and validated.
pub(crate) struct Collector<'s> {
    pub(crate) source: &'s SourceFile,
    items: Vec<Diagnostic>,
}

impl<'s> Collector<'s> {
    pub(crate) fn new(source: &'s SourceFile) -> Self {
        Collector {
            source,
            items: Vec::new(),
        }
    }

    /// Records a problem at a byte span of the source.
    pub(crate) fn error(
        &mut self,
        span: Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) {
        let (line, column) = self.source.line_column(span.start);
        self.items.push(Diagnostic {
            file: self.source.path.clone(),
            line,
            column,
            field: field.into(),
            message: message.into(),
        });
    }

    /// How many problems have been recorded so far.
    pub(crate) fn count(&self) -> usize {
        self.items.len()
    }

    pub(crate) fn finish(mut self) -> Diagnostics {
        self.items.sort_by_key(|a| (a.line, a.column));
        self.items.dedup();
        Diagnostics { items: self.items }
    }
}
