//! Diagnostics: an error message tied to a span of one source file, and its rendering as plain text
//! in the style of rustc.
//!
//! This module owns the [`Diagnostic`] type that every stage of the crate (the parser, the loader,
//! the name and unit checks) and the compiler report, and the text layout of a rendered
//! diagnostic. It knows nothing of the grammar; the translation of pest errors is in
//! [`crate::grammar`].
//!
//! A rendered diagnostic looks like this (columns are 1-based and counted in characters):
//!
//! ```text
//! error: undefined name `w_2`
//!  --> models/bad.model:3:13
//!   |
//! 3 |     let x = w_2 + 1
//!   |             ^^^ not declared in this model
//!   = note: ...
//! ```

use std::fmt;

use crate::ast::Span;
use crate::files::{FileId, SourceMap};

/// The width a tab is shown with in a rendered source line.
const TAB_WIDTH: usize = 4;

/// An error at a span of a source file, with a short label for the caret and optional notes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub file: FileId,
    pub span: Span,
    /// The headline, after `error: `.
    pub message: String,
    /// The text after the carets; may be empty.
    pub label: String,
    /// Further explanation, each shown as `= note: ...`.
    pub notes: Vec<String>,
}

impl Diagnostic {
    /// An error with a message and no label or notes.
    pub fn error(file: FileId, span: Span, message: impl Into<String>) -> Self {
        Diagnostic { file, span, message: message.into(), label: String::new(), notes: Vec::new() }
    }

    /// Sets the label shown after the carets.
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// Adds a note shown below the source line.
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.notes.push(note.into());
        self
    }

    /// Renders the diagnostic as plain text with the file name, line and column, the source line
    /// and a run of carets under the span. A span over several lines is underlined to the end of
    /// its first line. The text ends with a newline.
    pub fn render(&self, sources: &SourceMap) -> String {
        let mut out = format!("error: {}\n", self.message);
        let Some(text) = sources.try_text(self.file) else {
            out.push_str(&format!(" --> <unknown file {}>\n", self.file.0));
            for note in &self.notes {
                out.push_str(&format!(" = note: {note}\n"));
            }
            return out;
        };
        let path = sources.path(self.file).display().to_string();
        let start = floor_boundary(text, self.span.start);
        let end = floor_boundary(text, self.span.end.max(self.span.start));
        let (line, col) = sources.line_col(self.file, start);
        let line_text = sources.line_text(self.file, line);
        let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);

        // The underlined part is the span, cut at the end of its first line.
        let in_line_end = (line_start + line_text.len()).max(start);
        let under_end = end.min(in_line_end);
        let before = text.get(line_start..start).unwrap_or("");
        let under = text.get(start..under_end).unwrap_or("");
        let pad = display_width(before, 0);
        let carets = display_width(under, pad).max(1);

        let gutter = line.to_string().len();
        let blank = " ".repeat(gutter);
        out.push_str(&format!("{blank}--> {path}:{line}:{col}\n"));
        out.push_str(&format!("{blank} |\n"));
        let shown = expand_tabs(line_text);
        out.push_str(trim_end_line(&format!("{line} | {shown}")));
        out.push('\n');
        let marker = format!("{blank} | {}{} {}", " ".repeat(pad), "^".repeat(carets), self.label);
        out.push_str(trim_end_line(&marker));
        out.push('\n');
        for note in &self.notes {
            out.push_str(&format!("{blank} = note: {note}\n"));
        }
        out
    }
}

/// Renders several diagnostics, separated by blank lines.
pub fn render_all(diags: &[Diagnostic], sources: &SourceMap) -> String {
    diags.iter().map(|d| d.render(sources)).collect::<Vec<_>>().join("\n")
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Diagnostic {}

/// The largest char boundary of `text` at or before `pos`, clamped to the text.
fn floor_boundary(text: &str, pos: usize) -> usize {
    let mut pos = pos.min(text.len());
    while !text.is_char_boundary(pos) {
        pos -= 1;
    }
    pos
}

/// The displayed width of `s` starting at display column `from`, with tabs to the next stop.
fn display_width(s: &str, from: usize) -> usize {
    let mut col = from;
    for c in s.chars() {
        col += if c == '\t' { TAB_WIDTH - col % TAB_WIDTH } else { 1 };
    }
    col - from
}

fn expand_tabs(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut col = 0;
    for c in s.chars() {
        if c == '\t' {
            let n = TAB_WIDTH - col % TAB_WIDTH;
            out.push_str(&" ".repeat(n));
            col += n;
        } else {
            out.push(c);
            col += 1;
        }
    }
    out
}

fn trim_end_line(s: &str) -> &str {
    s.trim_end()
}
