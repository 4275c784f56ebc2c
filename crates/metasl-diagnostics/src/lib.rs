//! Where a problem is and how it is told to a shader author.
//!
//! This crate knows no language construct. It owns:
//! - [`SourceMap`]: every source text of one compilation (the root file and its imports), by [`FileId`];
//! - [`Span`]: a byte range in one file, carried by every syntax node and IR item that came from source;
//! - [`Diagnostic`]: severity, message, primary span, secondary labels and notes;
//! - [`render`]: the text form `FILE:LINE:COL: error: MESSAGE`, then the source line with a caret
//!   under the span (drawn by `codespan-reporting`), then the notes.
//!
//! Lines and columns are 1-based; columns count characters, not bytes.

use codespan_reporting::diagnostic as cs;
use codespan_reporting::files::{Files, SimpleFiles};
use codespan_reporting::term;
use std::fmt;
use std::ops::Range;

/// Index of a file in a [`SourceMap`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct FileId(pub u32);

/// A byte range `start..end` in one source file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Span {
    /// The file the range is in.
    pub file: FileId,
    /// First byte.
    pub start: u32,
    /// One past the last byte.
    pub end: u32,
}

impl Span {
    /// A span in `file` covering `range`.
    pub fn new(file: FileId, range: Range<usize>) -> Self {
        Span {
            file,
            start: range.start as u32,
            end: range.end as u32,
        }
    }

    /// The smallest span covering both (both must be in the same file; otherwise `self`).
    pub fn to(self, other: Span) -> Span {
        if self.file != other.file {
            return self;
        }
        Span {
            file: self.file,
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }

    /// The byte range.
    pub fn range(self) -> Range<usize> {
        self.start as usize..self.end as usize
    }

    /// An empty span at the end of this one.
    pub fn end_point(self) -> Span {
        Span {
            file: self.file,
            start: self.end,
            end: self.end,
        }
    }
}

/// One source text with its display name.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// The name shown in diagnostics (a path as the user gave it, or `<eval>` and the like).
    pub name: String,
    /// The text.
    pub text: String,
}

/// All source texts of a compilation.
#[derive(Clone, Debug, Default)]
pub struct SourceMap {
    files: Vec<SourceFile>,
    /// Per file, the byte offset of each line's start (the first is 0), so [`SourceMap::line_col`]
    /// is a binary search: a diagnostic's location costs no scan of the text before it, and a file
    /// with many diagnostics renders in time linear in their number.
    line_starts: Vec<Vec<usize>>,
}

impl SourceMap {
    /// An empty map.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a file and returns its id.
    pub fn add(&mut self, name: impl Into<String>, text: impl Into<String>) -> FileId {
        let text = text.into();
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        self.line_starts.push(starts);
        self.files.push(SourceFile {
            name: name.into(),
            text,
        });
        FileId(self.files.len() as u32 - 1)
    }

    /// The file with this id.
    ///
    /// # Panics
    /// When the id does not come from this map.
    pub fn file(&self, id: FileId) -> &SourceFile {
        &self.files[id.0 as usize]
    }

    /// The file with this id, if it exists.
    pub fn get(&self, id: FileId) -> Option<&SourceFile> {
        self.files.get(id.0 as usize)
    }

    /// Every file, in the order they were added.
    pub fn files(&self) -> impl Iterator<Item = (FileId, &SourceFile)> {
        self.files
            .iter()
            .enumerate()
            .map(|(i, f)| (FileId(i as u32), f))
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, file: FileId, offset: usize) -> (usize, usize) {
        let Some(f) = self.get(file) else {
            return (1, 1);
        };
        let mut offset = offset.min(f.text.len());
        while !f.text.is_char_boundary(offset) {
            offset -= 1;
        }
        let starts = &self.line_starts[file.0 as usize];
        // The number of line starts at or before `offset` (the first, 0, always is).
        let line = starts.partition_point(|&s| s <= offset);
        let line_start = starts[line - 1];
        let col = f.text[line_start..offset].chars().count() + 1;
        (line, col)
    }
}

/// How bad a diagnostic is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Severity {
    /// The program is rejected.
    Error,
    /// The program is accepted but probably not what was meant.
    Warning,
    /// Extra information.
    Note,
}

impl fmt::Display for Severity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
            Severity::Note => "note",
        })
    }
}

/// A secondary location with a message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Label {
    /// Where.
    pub span: Span,
    /// What is there.
    pub message: String,
}

/// One problem found in the source.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// Error, warning or note.
    pub severity: Severity,
    /// One line, lower case, no trailing period.
    pub message: String,
    /// The primary location; `None` for problems that belong to no place (a file that cannot be read).
    pub span: Option<Span>,
    /// Text under the primary caret (may be empty).
    pub span_label: String,
    /// Secondary locations.
    pub labels: Vec<Label>,
    /// Lines printed after the snippet as `= note: ...`.
    pub notes: Vec<String>,
    /// File name for a diagnostic without a span (e.g. an unreadable file).
    pub file_name: Option<String>,
}

impl Diagnostic {
    /// An error at `span`.
    pub fn error(message: impl Into<String>, span: Span) -> Self {
        Self::new(Severity::Error, message, Some(span))
    }

    /// A warning at `span`.
    pub fn warning(message: impl Into<String>, span: Span) -> Self {
        Self::new(Severity::Warning, message, Some(span))
    }

    /// An error about a whole file that has no text to point into.
    pub fn file_error(file_name: impl Into<String>, message: impl Into<String>) -> Self {
        let mut d = Self::new(Severity::Error, message, None);
        d.file_name = Some(file_name.into());
        d
    }

    fn new(severity: Severity, message: impl Into<String>, span: Option<Span>) -> Self {
        Diagnostic {
            severity,
            message: message.into(),
            span,
            span_label: String::new(),
            labels: Vec::new(),
            notes: Vec::new(),
            file_name: None,
        }
    }

    /// Sets the text under the primary caret.
    pub fn with_span_label(mut self, label: impl Into<String>) -> Self {
        self.span_label = label.into();
        self
    }

    /// Adds a secondary label.
    pub fn with_label(mut self, span: Span, message: impl Into<String>) -> Self {
        self.labels.push(Label {
            span,
            message: message.into(),
        });
        self
    }

    /// Adds a note.
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.notes.push(note.into());
        self
    }

    /// True for errors.
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// File name, 1-based line and column of the primary location (`(name, 0, 0)` without a span).
    pub fn location(&self, sources: &SourceMap) -> (String, usize, usize) {
        match self.span {
            Some(span) => {
                let name = sources
                    .get(span.file)
                    .map_or_else(String::new, |f| f.name.clone());
                let (line, col) = sources.line_col(span.file, span.start as usize);
                (name, line, col)
            }
            None => (self.file_name.clone().unwrap_or_default(), 0, 0),
        }
    }
}

/// True when any diagnostic is an error.
pub fn has_errors(diagnostics: &[Diagnostic]) -> bool {
    diagnostics.iter().any(Diagnostic::is_error)
}

/// Renders diagnostics as plain text (no colour), each starting with `FILE:LINE:COL: SEVERITY: MESSAGE`.
pub fn render(sources: &SourceMap, diagnostics: &[Diagnostic]) -> String {
    let mut files = SimpleFiles::new();
    for (_, f) in sources.files() {
        files.add(f.name.clone(), f.text.clone());
    }
    let config = term::Config {
        before_label_lines: 0,
        after_label_lines: 0,
        ..Default::default()
    };
    let mut out = String::new();
    for d in diagnostics {
        out.push_str(&render_one(&files, &config, sources, d));
    }
    out
}

fn render_one(
    files: &SimpleFiles<String, String>,
    config: &term::Config,
    sources: &SourceMap,
    d: &Diagnostic,
) -> String {
    let (name, line, col) = d.location(sources);
    let mut out = match d.span {
        Some(_) => format!("{name}:{line}:{col}: {}: {}\n", d.severity, d.message),
        None => format!("{name}: {}: {}\n", d.severity, d.message),
    };
    let Some(span) = d.span else {
        for n in &d.notes {
            out.push_str(&format!("  = note: {n}\n"));
        }
        return out;
    };
    let severity = match d.severity {
        Severity::Error => cs::Severity::Error,
        Severity::Warning => cs::Severity::Warning,
        Severity::Note => cs::Severity::Note,
    };
    let clamp = |s: Span| -> Range<usize> {
        let len = sources.get(s.file).map_or(0, |f| f.text.len());
        let start = (s.start as usize).min(len);
        let end = (s.end as usize).clamp(start, len);
        start..end
    };
    let mut labels = vec![
        cs::Label::primary(span.file.0 as usize, clamp(span)).with_message(d.span_label.clone()),
    ];
    for l in &d.labels {
        labels.push(
            cs::Label::secondary(l.span.file.0 as usize, clamp(l.span))
                .with_message(l.message.clone()),
        );
    }
    let diag = cs::Diagnostic::new(severity)
        .with_labels(labels)
        .with_notes(d.notes.clone());
    let mut body = String::new();
    if files.name(span.file.0 as usize).is_err()
        || term::emit_to_string(&mut body, config, files, &diag).is_err()
    {
        return out;
    }
    // codespan's own header line (`error: `) is replaced by the FILE:LINE:COL line above.
    let mut lines = body.lines();
    lines.next();
    for l in lines {
        out.push_str(l.trim_end());
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_count_characters() {
        let mut sm = SourceMap::new();
        let f = sm.add("a.msl", "é x\n  y");
        assert_eq!(sm.line_col(f, 3), (1, 3));
        assert_eq!(sm.line_col(f, 7), (2, 3));
        // The newline ends its line; the next byte starts the next; past the end is the end.
        assert_eq!(sm.line_col(f, 4), (1, 4));
        assert_eq!(sm.line_col(f, 5), (2, 1));
        assert_eq!(sm.line_col(f, 100), (2, 4));
        let g = sm.add("b.msl", "");
        assert_eq!(sm.line_col(g, 0), (1, 1));
    }

    #[test]
    fn renders_header_and_caret() {
        let mut sm = SourceMap::new();
        let f = sm.add("a.msl", "float x = 1\n");
        let d = Diagnostic::error("expected `;`", Span::new(f, 11..11)).with_span_label("here");
        let text = render(&sm, &[d]);
        assert!(
            text.starts_with("a.msl:1:12: error: expected `;`\n"),
            "{text}"
        );
        assert!(text.contains("1 │ float x = 1"), "{text}");
        assert!(text.contains("^ here"), "{text}");
    }
}
