//! A whole program: a root file and everything it imports, parsed in dependency order.
//!
//! This crate does no file I/O: reading goes through a [`SourceLoader`] the caller provides (the CLI reads
//! the file system; an embedding host may serve sources from memory or refuse imports).
//! `#import` resolves against the importing file's folder first, then each include folder in order; the
//! same file imported twice is parsed once; a cycle or a file that cannot be found is a diagnostic.
//! `#include` is the same directive. Imports are read while a file is preprocessed, at the directive,
//! so the imported file's macros (kept per file: the second importer of a file read once gets them
//! too) are in force in the importer from there on.

use crate::lexer::{self, Token, TokenKind};
use crate::preprocess::{self, Expansion, Macros};
use crate::{ast, parse_tokens};
use metasl_diagnostics::{Diagnostic, FileId, SourceMap, Span};
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

pub use metasl_limits::MAX_SOURCE_BYTES;

/// Where source text comes from.
pub trait SourceLoader {
    /// The bytes of the file at `path`, or a message saying why it cannot be read. `Ok(None)` means
    /// there is no such file (the next search folder is tried).
    fn read(&self, path: &Path) -> Result<Option<Vec<u8>>, String>;
}

/// A loader that has no files: every `#import` fails with "cannot find".
pub struct NoImports;

impl SourceLoader for NoImports {
    fn read(&self, _path: &Path) -> Result<Option<Vec<u8>>, String> {
        Ok(None)
    }
}

/// One parsed file of a program.
#[derive(Clone, Debug)]
pub struct ParsedFile {
    /// Its id in the source map.
    pub id: FileId,
    /// Its path (as resolved; for the root, as given).
    pub path: PathBuf,
    /// Its tree.
    pub ast: ast::File,
}

/// All files of a program, imports before the files that import them; the root file is last.
#[derive(Clone, Debug, Default)]
pub struct Program {
    /// The files in dependency order.
    pub files: Vec<ParsedFile>,
    /// Every macro use in every file (where, which macro), for diagnostics about expanded tokens.
    pub expansions: Vec<Expansion>,
}

impl Program {
    /// Adds "in the expansion of macro `NAME` defined at FILE:LINE" to each diagnostic that points
    /// inside a macro use (loading does this for its own diagnostics; analysis calls it for its own).
    pub fn note_expansions(&self, sources: &SourceMap, diags: &mut [Diagnostic]) {
        preprocess::note_expansions(diags, &self.expansions, &|s| location(sources, s));
    }
}

/// `FILE:LINE` of a span's start.
fn location(sources: &SourceMap, s: Span) -> String {
    let name = sources.get(s.file).map_or("<unknown>", |f| f.name.as_str());
    let (line, _) = sources.line_col(s.file, s.start as usize);
    format!("{name}:{line}")
}

/// Turns file bytes into text: rejects non-UTF-8 and oversized input with a diagnostic.
/// On failure the (lossy) text is still added to `sources` so the diagnostic can point into it.
pub fn decode_source(
    sources: &mut SourceMap,
    name: &str,
    bytes: &[u8],
) -> (FileId, Option<Diagnostic>) {
    if bytes.len() > MAX_SOURCE_BYTES {
        let id = sources.add(name, "");
        let msg = format!(
            "file is too large ({} bytes; the limit is {} MiB)",
            bytes.len(),
            MAX_SOURCE_BYTES / (1024 * 1024)
        );
        return (id, Some(Diagnostic::file_error(name, msg)));
    }
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    match std::str::from_utf8(bytes) {
        Ok(text) => (sources.add(name, text), None),
        Err(e) => {
            let at = e.valid_up_to();
            let id = sources.add(name, String::from_utf8_lossy(bytes).into_owned());
            let d = Diagnostic::error("file is not valid UTF-8", Span::new(id, at..at + 1))
                .with_span_label(format!("invalid byte 0x{:02X}", bytes[at]))
                .with_note("MetaSL source files must be UTF-8 encoded");
            (id, Some(d))
        }
    }
}

/// Parses the program rooted at `root` (a path the loader can read).
pub fn load_program(
    sources: &mut SourceMap,
    root: &Path,
    include_dirs: &[PathBuf],
    loader: &dyn SourceLoader,
) -> (Program, Vec<Diagnostic>) {
    let mut diags = Vec::new();
    let name = root.display().to_string();
    let bytes = match loader.read(root) {
        Ok(Some(b)) => b,
        Ok(None) => {
            diags.push(Diagnostic::file_error(
                &name,
                "cannot read file: no such file",
            ));
            return (Program::default(), diags);
        }
        Err(msg) => {
            diags.push(Diagnostic::file_error(
                &name,
                format!("cannot read file: {msg}"),
            ));
            return (Program::default(), diags);
        }
    };
    load_program_from_bytes(sources, root, &bytes, include_dirs, loader, &mut diags)
        .map(|p| (p, std::mem::take(&mut diags)))
        .unwrap_or_else(|| (Program::default(), diags))
}

/// Parses a program whose root text is given (e.g. an embedding host's source string); `root` names it and
/// its folder is where relative imports start.
pub fn load_program_from_source(
    sources: &mut SourceMap,
    root: &Path,
    text: &str,
    include_dirs: &[PathBuf],
    loader: &dyn SourceLoader,
) -> (Program, Vec<Diagnostic>) {
    let mut diags = Vec::new();
    let program = load_program_from_bytes(
        sources,
        root,
        text.as_bytes(),
        include_dirs,
        loader,
        &mut diags,
    )
    .unwrap_or_default();
    (program, diags)
}

fn load_program_from_bytes(
    sources: &mut SourceMap,
    root: &Path,
    bytes: &[u8],
    include_dirs: &[PathBuf],
    loader: &dyn SourceLoader,
    diags: &mut Vec<Diagnostic>,
) -> Option<Program> {
    let mut loader = Loading {
        sources,
        include_dirs,
        loader,
        diags,
        done: Vec::new(),
        stack: Vec::new(),
        exports: HashMap::new(),
        expansions: Vec::new(),
    };
    loader.file(normalize(root), bytes);
    let program = Program {
        files: loader.done,
        expansions: loader.expansions,
    };
    program.note_expansions(sources, diags);
    Some(program)
}

struct Loading<'a> {
    sources: &'a mut SourceMap,
    include_dirs: &'a [PathBuf],
    loader: &'a dyn SourceLoader,
    diags: &'a mut Vec<Diagnostic>,
    done: Vec<ParsedFile>,
    /// Files being parsed, outermost first: an import of one of them is a cycle.
    stack: Vec<PathBuf>,
    /// The macros each parsed file has at its end, given to every file that imports it.
    exports: HashMap<PathBuf, Macros>,
    /// The macro uses of every file parsed so far.
    expansions: Vec<Expansion>,
}

impl Loading<'_> {
    fn file(&mut self, path: PathBuf, bytes: &[u8]) {
        let name = path.display().to_string();
        let (id, problem) = decode_source(self.sources, &name, bytes);
        if let Some(d) = problem {
            self.diags.push(d);
            return;
        }
        let text = self.sources.file(id).text.clone();
        let mut file_diags = Vec::new();
        let tokens = lexer::lex(id, &text, &mut file_diags);
        // Imports are read at their directive: the imported files' diagnostics come first, the ones
        // about this file's directives join this file's own.
        let mark = self.diags.len();
        self.stack.push(path.clone());
        let mut import = |tok: &Token| match &tok.kind {
            TokenKind::Import { path: file, angle } => {
                let imp = ast::Import {
                    path: file.clone(),
                    angle: *angle,
                    span: tok.span,
                };
                self.import(&path, &imp)
            }
            _ => None,
        };
        let pre = preprocess::preprocess(tokens, &mut import, &mut file_diags);
        self.stack.pop();
        let (mut ours, theirs): (Vec<_>, Vec<_>) = self
            .diags
            .drain(mark..)
            .partition(|d| d.span.is_some_and(|s| s.file == id));
        self.diags.extend(theirs);
        file_diags.append(&mut ours);
        let (ast, mut file_diags) = parse_tokens(&text, pre.tokens, file_diags);
        self.diags.append(&mut file_diags);
        self.exports.insert(path.clone(), pre.exports);
        self.expansions.extend(pre.expansions);
        self.done.push(ParsedFile { id, path, ast });
    }

    /// Reads the file `imp` names (once) and gives its macros.
    fn import(&mut self, importer: &Path, imp: &ast::Import) -> Option<Macros> {
        let dir = importer.parent().map(Path::to_path_buf).unwrap_or_default();
        let candidates: Vec<PathBuf> = std::iter::once(dir)
            .chain(self.include_dirs.iter().cloned())
            .map(|d| normalize(&d.join(&imp.path)))
            .collect();
        for cand in &candidates {
            if let Some(pos) = self.stack.iter().position(|p| p == cand) {
                let chain: Vec<String> = self.stack[pos..]
                    .iter()
                    .chain(std::iter::once(cand))
                    .map(|p| p.display().to_string())
                    .collect();
                self.diags.push(
                    Diagnostic::error(format!("import cycle: {}", chain.join(" -> ")), imp.span)
                        .with_span_label("this import leads back to a file that is being imported"),
                );
                return None;
            }
            if self.done.iter().any(|f| &f.path == cand) {
                return self.exports.get(cand).cloned();
            }
            match self.loader.read(cand) {
                Ok(Some(bytes)) => {
                    self.file(cand.clone(), &bytes);
                    return self.exports.get(cand).cloned();
                }
                Ok(None) => continue,
                Err(msg) => {
                    self.diags.push(
                        Diagnostic::error(
                            format!("cannot read imported file `{}`: {msg}", cand.display()),
                            imp.span,
                        )
                        .with_span_label("imported here"),
                    );
                    return None;
                }
            }
        }
        let searched: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
        self.diags.push(
            Diagnostic::error(
                format!("cannot find imported file `{}`", imp.path),
                imp.span,
            )
            .with_span_label("not found")
            .with_note(format!("searched: {}", searched.join(", "))),
        );
        None
    }
}

/// Removes `.` and resolves `..` lexically, so the same file reached two ways compares equal.
fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}
