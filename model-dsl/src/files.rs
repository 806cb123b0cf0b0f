//! The source files of a program: each file's display path and text, and the mapping of byte offsets
//! to lines and columns that diagnostics need.
//!
//! This module sits below every other one of the crate (the parser, the diagnostics and the loader
//! all name files by [`FileId`]) and depends on none of them.

use std::path::{Path, PathBuf};

/// The identity of a file in a [`SourceMap`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FileId(pub u32);

/// One file: its path as given and its text, with the byte offset of each line start.
#[derive(Clone, Debug)]
struct SourceFile {
    path: PathBuf,
    text: String,
    line_starts: Vec<usize>,
}

/// All source files of a program, addressed by [`FileId`].
#[derive(Clone, Debug, Default)]
pub struct SourceMap {
    files: Vec<SourceFile>,
}

impl SourceMap {
    pub fn new() -> Self {
        SourceMap::default()
    }

    /// Adds a file and returns its id. The path is kept as given, for display.
    pub fn add(&mut self, path: impl Into<PathBuf>, text: String) -> FileId {
        let line_starts = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
        let id = FileId(u32::try_from(self.files.len()).unwrap_or(u32::MAX));
        self.files.push(SourceFile { path: path.into(), text, line_starts });
        id
    }

    fn get(&self, file: FileId) -> Option<&SourceFile> {
        self.files.get(file.0 as usize)
    }

    /// The display path of a file; `<unknown>` for an id not in this map.
    pub fn path(&self, file: FileId) -> &Path {
        self.get(file).map_or(Path::new("<unknown>"), |f| f.path.as_path())
    }

    /// The text of a file; empty for an id not in this map.
    pub fn text(&self, file: FileId) -> &str {
        self.try_text(file).unwrap_or("")
    }

    /// The text of a file, or `None` for an id not in this map.
    pub fn try_text(&self, file: FileId) -> Option<&str> {
        self.get(file).map(|f| f.text.as_str())
    }

    /// The number of files.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    /// The 1-based line and 1-based column, counted in characters, of a byte offset. An offset past
    /// the end is taken as the end; an offset inside a character as that character's start.
    pub fn line_col(&self, file: FileId, byte: usize) -> (usize, usize) {
        let Some(f) = self.get(file) else {
            return (1, 1);
        };
        let mut byte = byte.min(f.text.len());
        while !f.text.is_char_boundary(byte) {
            byte -= 1;
        }
        // The line is the last one that starts at or before the offset.
        let line_index = match f.line_starts.binary_search(&byte) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        let start = f.line_starts.get(line_index).copied().unwrap_or(0);
        let col = f.text[start..byte].chars().count() + 1;
        (line_index + 1, col)
    }

    /// The text of a 1-based line without its line break; empty for a line that does not exist.
    pub fn line_text(&self, file: FileId, line: usize) -> &str {
        let Some(f) = self.get(file) else {
            return "";
        };
        let Some(&start) = line.checked_sub(1).and_then(|i| f.line_starts.get(i)) else {
            return "";
        };
        let end = f.line_starts.get(line).map_or(f.text.len(), |&next| next - 1);
        let text = f.text.get(start..end).unwrap_or("");
        text.strip_suffix('\r').unwrap_or(text)
    }
}
