//! Object-like macros: applies the `#define`/`#undef` tokens the lexer made, and takes in the macros of
//! imported files, between the lexer and the parser.
//!
//! Each file is processed in its own macro environment: the macros it defines, plus the macros each
//! file it imports had at its end (imports are transitive, as `#include` is), from the import on. An
//! importer's macros never reach the files it imports. A use of a macro's name is replaced by its
//! tokens, which are rescanned as in C: a macro named in them expands too, except one that is already
//! being expanded (so `#define X X + 1` gives `X + 1`). Expanded tokens carry the span of the use, so a
//! diagnostic about them points where the author wrote the macro's name; [`note_expansions`] adds a
//! note naming the macro and where it was defined. Expansion is bounded by [`MAX_MACRO_DEPTH`] and
//! [`MAX_MACRO_STEPS`].
//!
//! A redefinition with different tokens, here or by an import, is a warning (as C compilers warn); the
//! later definition applies from there on. The same tokens again (one header reached twice) say nothing.

use crate::lexer::{Token, TokenKind};
use metasl_diagnostics::{Diagnostic, Span};
use std::collections::BTreeMap;
use std::rc::Rc;

pub use metasl_limits::{MAX_MACRO_DEPTH, MAX_MACRO_STEPS};

/// One object-like macro.
#[derive(Debug, PartialEq)]
pub struct Macro {
    /// Its name.
    pub name: String,
    /// Its replacement tokens.
    pub body: Vec<Token>,
    /// Where its name is written in the `#define`.
    pub defined_at: Span,
}

impl Macro {
    /// Whether `other` has the same tokens (spans aside).
    fn same_tokens(&self, other: &Macro) -> bool {
        self.body.len() == other.body.len()
            && self
                .body
                .iter()
                .zip(&other.body)
                .all(|(a, b)| a.kind == b.kind)
    }
}

/// The macros in force at one point of a file, by name (ordered, so diagnostics come in a fixed order).
#[derive(Clone, Debug, Default)]
pub struct Macros {
    map: BTreeMap<String, Rc<Macro>>,
}

impl Macros {
    /// The macro called `name`, if one is defined.
    pub fn get(&self, name: &str) -> Option<&Rc<Macro>> {
        self.map.get(name)
    }

    /// Whether no macro is defined.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }
}

/// One use of a macro in the source: where, and which macro.
#[derive(Clone, Debug, PartialEq)]
pub struct Expansion {
    /// The macro's name where it was used (every token of the expansion has this span).
    pub use_span: Span,
    /// The macro.
    pub name: String,
    /// Where the macro was defined.
    pub defined_at: Span,
}

/// A file's tokens after preprocessing.
#[derive(Debug, Default)]
pub struct Preprocessed {
    /// The tokens for the parser: no `#define`/`#undef` left, macros replaced; ends with `Eof`.
    pub tokens: Vec<Token>,
    /// The macros in force at the end of the file (what a file importing it gets).
    pub exports: Macros,
    /// Every macro use, in source order.
    pub expansions: Vec<Expansion>,
}

/// Applies the directives in `tokens`. `import` is called at each `#import`/`#include` token (in
/// order) and gives the imported file's macros, or `None` when it has none to give (not found, a
/// cycle: already reported by the caller).
pub fn preprocess(
    tokens: Vec<Token>,
    import: &mut dyn FnMut(&Token) -> Option<Macros>,
    diags: &mut Vec<Diagnostic>,
) -> Preprocessed {
    let mut pp = Preprocessor {
        env: Macros::default(),
        out: Vec::with_capacity(tokens.len()),
        expansions: Vec::new(),
        steps: 0,
        gave_up: false,
        diags,
    };
    for tok in tokens {
        match tok.kind {
            TokenKind::Define {
                name,
                name_span,
                body,
            } => {
                let mac = Macro {
                    name: name.clone(),
                    body,
                    defined_at: name_span,
                };
                pp.define(Rc::new(mac), name_span);
            }
            TokenKind::Undef { name } => {
                pp.env.map.remove(&name);
            }
            TokenKind::Import { .. } => {
                if let Some(imported) = import(&tok) {
                    for mac in imported.map.into_values() {
                        pp.define(mac, tok.span);
                    }
                }
                pp.out.push(tok);
            }
            TokenKind::Ident(ref name) if !pp.gave_up => match pp.env.get(name) {
                Some(mac) => {
                    let mac = Rc::clone(mac);
                    pp.expand(mac, tok.span);
                }
                None => pp.out.push(tok),
            },
            _ => pp.out.push(tok),
        }
    }
    Preprocessed {
        tokens: pp.out,
        exports: pp.env,
        expansions: pp.expansions,
    }
}

struct Preprocessor<'d> {
    env: Macros,
    out: Vec<Token>,
    expansions: Vec<Expansion>,
    /// Expansion steps taken so far in this file (bounded by `MAX_MACRO_STEPS`).
    steps: usize,
    /// Set when a bound was exceeded: no more expansion in this file.
    gave_up: bool,
    diags: &'d mut Vec<Diagnostic>,
}

impl Preprocessor<'_> {
    /// Puts `mac` in force; `at` is the `#define`'s name or the import that brings it.
    fn define(&mut self, mac: Rc<Macro>, at: Span) {
        if let Some(old) = self.env.map.get(&mac.name)
            && !Rc::ptr_eq(old, &mac)
            && !old.same_tokens(&mac)
        {
            let mut d = Diagnostic::warning(
                format!("macro `{}` redefined with different tokens", mac.name),
                at,
            )
            .with_span_label("the new definition applies from here")
            .with_label(old.defined_at, "the earlier definition");
            if at != mac.defined_at {
                d = d.with_label(mac.defined_at, "the new definition");
            }
            self.diags.push(d.with_note(format!(
                "write `#undef {}` before defining it again to say the change is meant",
                mac.name
            )));
        }
        self.env.map.insert(mac.name.clone(), mac);
    }

    /// Replaces a use of `mac` at `use_span` by its tokens, rescanned: nested macros expand, except
    /// one already being expanded.
    fn expand(&mut self, mac: Rc<Macro>, use_span: Span) {
        self.expansions.push(Expansion {
            use_span,
            name: mac.name.clone(),
            defined_at: mac.defined_at,
        });
        // The macros being expanded, outermost first, with the index of the next token of each.
        let mut stack: Vec<(Rc<Macro>, usize)> = vec![(mac, 0)];
        while let Some((top, next)) = stack.last_mut() {
            let Some(kind) = top.body.get(*next).map(|t| t.kind.clone()) else {
                stack.pop();
                continue;
            };
            *next += 1;
            self.steps += 1;
            if self.steps > MAX_MACRO_STEPS {
                let outer = &stack[0].0;
                self.too_much(
                    use_span,
                    format!(
                        "macro `{}` expands to too much (more than {MAX_MACRO_STEPS} tokens and \
                         nested macros in this file)",
                        outer.name
                    ),
                );
                return;
            }
            let nested = match &kind {
                TokenKind::Ident(name) => self
                    .env
                    .get(name)
                    .filter(|m| !stack.iter().any(|(open, _)| open.name == m.name))
                    .cloned(),
                _ => None,
            };
            match nested {
                Some(inner) => {
                    if stack.len() >= MAX_MACRO_DEPTH {
                        let outer = &stack[0].0;
                        self.too_much(
                            use_span,
                            format!(
                                "macro `{}` nests expansions too deeply (more than \
                                 {MAX_MACRO_DEPTH} macros inside one another)",
                                outer.name
                            ),
                        );
                        return;
                    }
                    stack.push((inner, 0));
                }
                None => {
                    self.out.push(Token {
                        kind,
                        span: use_span,
                    });
                }
            }
        }
    }

    fn too_much(&mut self, at: Span, message: String) {
        self.gave_up = true;
        self.diags.push(
            Diagnostic::error(message, at)
                .with_span_label("expanded here")
                .with_note("no macro is expanded after this in the file; simplify the macros"),
        );
    }
}

/// Adds to each diagnostic whose primary span lies inside a macro use the note "in the expansion of
/// macro `NAME` defined at LOCATION", `location` rendering the definition's span (`FILE:LINE`).
pub fn note_expansions(
    diags: &mut [Diagnostic],
    expansions: &[Expansion],
    location: &dyn Fn(Span) -> String,
) {
    if expansions.is_empty() {
        return;
    }
    for d in diags {
        let Some(span) = d.span else { continue };
        // Expansions are in source order per file; a use is a single identifier, so at most one holds
        // the span.
        let hit = expansions.iter().find(|e| {
            e.use_span.file == span.file
                && e.use_span.start <= span.start
                && span.end <= e.use_span.end
        });
        if let Some(e) = hit {
            let note = format!(
                "in the expansion of macro `{}` defined at {}",
                e.name,
                location(e.defined_at)
            );
            if !d.notes.contains(&note) {
                d.notes.push(note);
            }
        }
    }
}
