//! Turns MetaSL source text into tokens.
//!
//! The lexer never fails: malformed input (an unterminated comment or string, a bad literal, a stray
//! character) becomes a diagnostic plus an [`TokenKind::Error`] token, so the parser can go on and report
//! more than one mistake per run.
//!
//! Directives are lexed here, each to the end of its line (a backslash before the line break continues
//! it): `#import`/`#include` become [`TokenKind::Import`], `#define`/`#undef` become
//! [`TokenKind::Define`]/[`TokenKind::Undef`] with the macro's tokens, for [`crate::preprocess`] to
//! apply. Function-like macros, conditional compilation and unknown directives are refused here with a
//! diagnostic naming the directive, and their line is skipped.

use metasl_diagnostics::{Diagnostic, FileId, Span};

/// Suffix of a floating-point literal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FloatSuffix {
    /// No suffix, or `f`/`F`: float.
    None,
    /// `h`/`H`: half.
    Half,
    /// `d`/`D`: double.
    Double,
}

/// What a token is.
#[derive(Clone, Debug, PartialEq)]
pub enum TokenKind {
    /// An identifier (type names are identifiers too; the parser decides).
    Ident(String),
    /// An integer literal: its value (at most `u32::MAX`) and whether it was decimal.
    Int {
        /// The value.
        value: u64,
        /// Written in decimal.
        decimal: bool,
    },
    /// A float literal: the digits as written (without suffix) and the suffix.
    Float {
        /// The digits.
        text: String,
        /// The suffix.
        suffix: FloatSuffix,
    },
    /// A string literal, escapes resolved.
    Str(String),
    /// `#import <path>` or `#import "path"` (also spelled `#include`).
    Import {
        /// The path.
        path: String,
        /// Written with `<>`.
        angle: bool,
    },
    /// `#define NAME tokens`: an object-like macro (consumed by [`crate::preprocess`]).
    Define {
        /// The macro's name.
        name: String,
        /// Where the name is written.
        name_span: Span,
        /// The replacement tokens (possibly none).
        body: Vec<Token>,
    },
    /// `#undef NAME` (consumed by [`crate::preprocess`]).
    Undef {
        /// The macro's name.
        name: String,
    },
    /// A keyword.
    Keyword(Keyword),
    /// An operator or punctuation mark.
    Punct(Punct),
    /// Something the lexer could not read (already reported).
    Error,
    /// End of input.
    Eof,
}

macro_rules! keywords {
    ($($variant:ident = $text:literal,)*) => {
        /// Reserved words.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum Keyword { $(#[doc = $text] $variant,)* }
        impl Keyword {
            /// The keyword for a word, if it is one.
            pub fn from_word(s: &str) -> Option<Keyword> {
                match s { $($text => Some(Keyword::$variant),)* _ => None }
            }
            /// How the keyword is written.
            pub fn as_str(self) -> &'static str {
                match self { $(Keyword::$variant => $text,)* }
            }
        }
    };
}

keywords! {
    Shader = "shader", Bsdf = "bsdf", Technique = "technique", Struct = "struct", Enum = "enum",
    Typedef = "typedef", Const = "const", In = "in", Out = "out", Inout = "inout", If = "if",
    Else = "else", Switch = "switch", Case = "case", Default = "default", While = "while", Do = "do",
    For = "for", Break = "break", Continue = "continue", Return = "return", True = "true",
    False = "false",
}

macro_rules! puncts {
    ($($variant:ident = $text:literal,)*) => {
        /// Operators and punctuation.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum Punct { $(#[doc = $text] $variant,)* }
        impl Punct {
            /// How the mark is written.
            pub fn as_str(self) -> &'static str {
                match self { $(Punct::$variant => $text,)* }
            }
            /// All marks, longest first: maximal munch by list, the reference `punct_at` is tested against.
            #[cfg(test)]
            const ALL: &'static [Punct] = &[$(Punct::$variant,)*];
        }
    };
}

// Ordered longest first: the lexer takes the first that matches.
puncts! {
    ShlAssign = "<<=", ShrAssign = ">>=",
    ColonColon = "::", PlusPlus = "++", MinusMinus = "--", PlusAssign = "+=", MinusAssign = "-=",
    StarAssign = "*=", SlashAssign = "/=", PercentAssign = "%=", AmpAssign = "&=", PipeAssign = "|=",
    CaretAssign = "^=", EqEq = "==", NotEq = "!=", LtEq = "<=", GtEq = ">=", AndAnd = "&&",
    OrOr = "||", CaretCaret = "^^", Shl = "<<", Shr = ">>",
    LParen = "(", RParen = ")", LBrace = "{", RBrace = "}", LBracket = "[", RBracket = "]",
    Semi = ";", Comma = ",", Dot = ".", Colon = ":", Question = "?", Assign = "=", Plus = "+",
    Minus = "-", Star = "*", Slash = "/", Percent = "%", Lt = "<", Gt = ">", Bang = "!",
    Tilde = "~", Amp = "&", Pipe = "|", Caret = "^",
}

/// A token and where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    /// What it is.
    pub kind: TokenKind,
    /// Where it is.
    pub span: Span,
}

/// How a token is shown in "expected X, found Y" messages.
pub fn describe(kind: &TokenKind) -> String {
    match kind {
        TokenKind::Ident(s) => format!("identifier `{s}`"),
        TokenKind::Int { .. } => "integer literal".into(),
        TokenKind::Float { .. } => "float literal".into(),
        TokenKind::Str(_) => "string literal".into(),
        TokenKind::Import { .. } => "`#import`".into(),
        TokenKind::Define { .. } => "`#define`".into(),
        TokenKind::Undef { .. } => "`#undef`".into(),
        TokenKind::Keyword(k) => format!("keyword `{}`", k.as_str()),
        TokenKind::Punct(p) => format!("`{}`", p.as_str()),
        TokenKind::Error => "invalid token".into(),
        TokenKind::Eof => "end of file".into(),
    }
}

/// Splits `text` into tokens, ending with [`TokenKind::Eof`]; problems go to `diags`.
pub fn lex(file: FileId, text: &str, diags: &mut Vec<Diagnostic>) -> Vec<Token> {
    let mut lx = Lexer {
        file,
        src: text,
        bytes: text.as_bytes(),
        pos: 0,
        line_mode: false,
        diags,
        // Shader source averages a token per four to five bytes; reserving that up front saves the
        // copies of growing the vector (capped: an oversized estimate only costs address space).
        tokens: Vec::with_capacity((text.len() / 4).min(1 << 16)),
    };
    lx.run();
    lx.tokens
}

struct Lexer<'a, 'd> {
    file: FileId,
    src: &'a str,
    bytes: &'a [u8],
    pos: usize,
    /// Lexing a directive's line: trivia stops at a line break that no backslash continues.
    line_mode: bool,
    diags: &'d mut Vec<Diagnostic>,
    tokens: Vec<Token>,
}

impl Lexer<'_, '_> {
    fn span(&self, start: usize, end: usize) -> Span {
        Span::new(self.file, start..end)
    }

    fn error(&mut self, msg: impl Into<String>, start: usize, end: usize, label: &str) {
        let d = Diagnostic::error(msg, self.span(start, end)).with_span_label(label);
        self.diags.push(d);
    }

    fn push(&mut self, kind: TokenKind, start: usize) {
        let span = self.span(start, self.pos);
        self.tokens.push(Token { kind, span });
    }

    fn peek(&self, off: usize) -> u8 {
        self.bytes.get(self.pos + off).copied().unwrap_or(0)
    }

    fn run(&mut self) {
        loop {
            self.skip_trivia();
            let start = self.pos;
            if self.pos >= self.bytes.len() {
                self.push(TokenKind::Eof, start);
                return;
            }
            if self.bytes[self.pos] == b'#' {
                self.directive(start);
            } else {
                self.token(start);
            }
        }
    }

    /// Lexes one token (not a directive) at `start`, after trivia.
    fn token(&mut self, start: usize) {
        let c = self.bytes[self.pos];
        if c.is_ascii_alphabetic() || c == b'_' {
            while self.peek(0).is_ascii_alphanumeric() || self.peek(0) == b'_' {
                self.pos += 1;
            }
            let word = &self.src[start..self.pos];
            let kind = match Keyword::from_word(word) {
                Some(k) => TokenKind::Keyword(k),
                None => TokenKind::Ident(word.to_string()),
            };
            self.push(kind, start);
        } else if c.is_ascii_digit() || (c == b'.' && self.peek(1).is_ascii_digit()) {
            self.number(start);
        } else if c == b'"' {
            self.string(start);
        } else if let Some(p) = self.punct() {
            self.pos += p.as_str().len();
            self.push(TokenKind::Punct(p), start);
        } else {
            let ch = self.src[self.pos..].chars().next().unwrap_or('\u{fffd}');
            self.pos += ch.len_utf8();
            let shown = if ch.is_control() {
                format!("{:?}", ch)
            } else {
                format!("`{ch}`")
            };
            self.error(
                format!("unexpected character {shown}"),
                start,
                self.pos,
                "not valid in MetaSL",
            );
            self.push(TokenKind::Error, start);
        }
    }

    /// The longest mark at the current position (maximal munch), decided on its bytes: trying every
    /// mark in turn with `starts_with` made punctuation most of the lexing time.
    fn punct(&self) -> Option<Punct> {
        punct_at(self.peek(0), self.peek(1), self.peek(2))
    }

    fn skip_trivia(&mut self) {
        loop {
            let c = self.peek(0);
            if self.line_mode && c == b'\n' {
                return;
            } else if self.line_mode && c == b'\\' && self.line_continues(self.pos + 1) {
                // A backslash before the line break continues the directive.
                while self.bytes[self.pos] != b'\n' {
                    self.pos += 1;
                }
                self.pos += 1;
            } else if c == b' ' || c == b'\t' || c == b'\n' || c == b'\r' || c == 0x0c || c == 0x0b
            {
                self.pos += 1;
            } else if c == b'/' && self.peek(1) == b'/' {
                while self.pos < self.bytes.len() && self.bytes[self.pos] != b'\n' {
                    self.pos += 1;
                }
            } else if c == b'/' && self.peek(1) == b'*' {
                let start = self.pos;
                match self.src[self.pos + 2..].find("*/") {
                    Some(i) => self.pos += 2 + i + 2,
                    None => {
                        self.pos = self.bytes.len();
                        self.error(
                            "unterminated block comment",
                            start,
                            start + 2,
                            "comment starts here",
                        );
                    }
                }
            } else {
                return;
            }
        }
    }

    fn number(&mut self, start: usize) {
        let b = self.bytes;
        // Hexadecimal.
        if b[start] == b'0' && matches!(self.peek(1), b'x' | b'X') {
            self.pos += 2;
            let digits = self.pos;
            while self.peek(0).is_ascii_hexdigit() {
                self.pos += 1;
            }
            let end_digits = self.pos;
            self.eat_ident_tail();
            let text = &self.src[digits..end_digits];
            if text.is_empty() || self.pos != end_digits {
                let lit = self.src[start..self.pos].to_string();
                self.error(
                    format!("invalid hexadecimal literal `{lit}`"),
                    start,
                    self.pos,
                    "not a number",
                );
                self.push(TokenKind::Error, start);
                return;
            }
            self.int_token(start, u64::from_str_radix(text, 16).ok(), false);
            return;
        }
        while self.peek(0).is_ascii_digit() {
            self.pos += 1;
        }
        let mut is_float = false;
        if self.peek(0) == b'.' {
            is_float = true;
            self.pos += 1;
            while self.peek(0).is_ascii_digit() {
                self.pos += 1;
            }
        }
        if matches!(self.peek(0), b'e' | b'E') {
            let save = self.pos;
            self.pos += 1;
            if matches!(self.peek(0), b'+' | b'-') {
                self.pos += 1;
            }
            if self.peek(0).is_ascii_digit() {
                is_float = true;
                while self.peek(0).is_ascii_digit() {
                    self.pos += 1;
                }
            } else {
                self.pos = save + 1;
                self.eat_ident_tail();
                let lit = self.src[start..self.pos].to_string();
                self.error(
                    format!("invalid float literal `{lit}`"),
                    start,
                    self.pos,
                    "exponent has no digits",
                );
                self.push(TokenKind::Error, start);
                return;
            }
        }
        let end_digits = self.pos;
        let suffix = match self.peek(0) {
            b'f' | b'F' => Some(FloatSuffix::None),
            b'h' | b'H' => Some(FloatSuffix::Half),
            b'd' | b'D' => Some(FloatSuffix::Double),
            _ => None,
        };
        if let Some(s) = suffix {
            let after = self.peek(1);
            if !(after.is_ascii_alphanumeric() || after == b'_') {
                self.pos += 1;
                let text = self.src[start..end_digits].to_string();
                self.push(TokenKind::Float { text, suffix: s }, start);
                return;
            }
        }
        self.eat_ident_tail();
        if self.pos != end_digits {
            let lit = self.src[start..self.pos].to_string();
            self.error(
                format!("invalid numeric literal `{lit}`"),
                start,
                self.pos,
                "unexpected suffix",
            );
            self.push(TokenKind::Error, start);
            return;
        }
        let text = &self.src[start..end_digits];
        if is_float {
            self.push(
                TokenKind::Float {
                    text: text.to_string(),
                    suffix: FloatSuffix::None,
                },
                start,
            );
        } else if text.len() > 1 && text.starts_with('0') {
            if text.bytes().any(|d| d >= b'8') {
                self.error(
                    format!("invalid octal literal `{text}`"),
                    start,
                    self.pos,
                    "octal digits are 0 to 7",
                );
                self.push(TokenKind::Error, start);
            } else {
                self.int_token(start, u64::from_str_radix(&text[1..], 8).ok(), false);
            }
        } else {
            self.int_token(start, text.parse::<u64>().ok(), true);
        }
    }

    fn int_token(&mut self, start: usize, value: Option<u64>, decimal: bool) {
        match value {
            Some(v) if v <= u32::MAX as u64 => {
                self.push(TokenKind::Int { value: v, decimal }, start)
            }
            _ => {
                let lit = self.src[start..self.pos].to_string();
                self.error(
                    format!("integer literal `{lit}` is too large"),
                    start,
                    self.pos,
                    "does not fit in 32 bits",
                );
                self.push(TokenKind::Error, start);
            }
        }
    }

    fn eat_ident_tail(&mut self) {
        while self.peek(0).is_ascii_alphanumeric() || self.peek(0) == b'_' {
            self.pos += 1;
        }
    }

    fn string(&mut self, start: usize) {
        self.pos += 1;
        let mut out = String::new();
        loop {
            let Some(ch) = self.src[self.pos..].chars().next() else {
                self.error(
                    "unterminated string literal",
                    start,
                    start + 1,
                    "string starts here",
                );
                self.push(TokenKind::Error, start);
                return;
            };
            match ch {
                '"' => {
                    self.pos += 1;
                    break;
                }
                '\n' => {
                    self.error(
                        "unterminated string literal",
                        start,
                        start + 1,
                        "string starts here",
                    );
                    self.push(TokenKind::Error, start);
                    return;
                }
                '\\' => {
                    let esc_start = self.pos;
                    self.pos += 1;
                    let Some(e) = self.src[self.pos..].chars().next() else {
                        continue;
                    };
                    self.pos += e.len_utf8();
                    let decoded = match e {
                        'n' => Some('\n'),
                        't' => Some('\t'),
                        'r' => Some('\r'),
                        '0' => Some('\0'),
                        '\\' => Some('\\'),
                        '"' => Some('"'),
                        '\'' => Some('\''),
                        'a' => Some('\x07'),
                        'b' => Some('\x08'),
                        'f' => Some('\x0c'),
                        'v' => Some('\x0b'),
                        '?' => Some('?'),
                        _ => None,
                    };
                    match decoded {
                        Some(c) => out.push(c),
                        None => self.error(
                            format!("unknown escape sequence `\\{e}`"),
                            esc_start,
                            self.pos,
                            "valid escapes: \\n \\t \\r \\0 \\\\ \\\" \\' \\a \\b \\f \\v \\?",
                        ),
                    }
                }
                c => {
                    self.pos += c.len_utf8();
                    out.push(c);
                }
            }
        }
        self.push(TokenKind::Str(out), start);
    }

    /// Whether the bytes from `at` are an optional `\r` and a line break (a backslash before them
    /// continues a directive's line).
    fn line_continues(&self, at: usize) -> bool {
        match self.bytes.get(at) {
            Some(b'\n') => true,
            Some(b'\r') => self.bytes.get(at + 1) == Some(&b'\n'),
            _ => false,
        }
    }

    /// Lexes the rest of a directive's logical line into tokens (lexing problems are reported);
    /// stops before the line break that ends it.
    fn rest_of_line(&mut self) -> Vec<Token> {
        let mark = self.tokens.len();
        self.line_mode = true;
        loop {
            self.skip_trivia();
            let start = self.pos;
            if start >= self.bytes.len() || self.bytes[start] == b'\n' {
                break;
            }
            if self.bytes[start] == b'#' {
                self.pos += 1;
                self.error(
                    "`#` inside a directive",
                    start,
                    self.pos,
                    "metasl macros have no `#` or `##` operators",
                );
                self.push(TokenKind::Error, start);
                continue;
            }
            self.token(start);
        }
        self.line_mode = false;
        self.tokens.split_off(mark)
    }

    /// Skips the rest of a refused directive's line; what is on it is not reported.
    fn skip_line(&mut self) {
        let reported = self.diags.len();
        self.rest_of_line();
        self.diags.truncate(reported);
    }

    /// Refuses the directive `#word` that starts at `start` and skips its line.
    fn refuse(&mut self, start: usize, message: String, label: &str, note: &str) {
        let d = Diagnostic::error(message, self.span(start, self.pos.max(start + 1)))
            .with_span_label(label)
            .with_note(note);
        self.diags.push(d);
        self.skip_line();
    }

    fn directive(&mut self, start: usize) {
        self.pos += 1;
        while self.peek(0) == b' ' || self.peek(0) == b'\t' {
            self.pos += 1;
        }
        let word_start = self.pos;
        self.eat_ident_tail();
        let word = self.src[word_start..self.pos].to_string();
        match word.as_str() {
            "import" | "include" => self.import(start, &word),
            "define" => self.define(start),
            "undef" => self.undef(start),
            "if" | "ifdef" | "ifndef" | "elif" | "else" | "endif" => self.refuse(
                start,
                format!("`#{word}`: conditional compilation is not supported"),
                "conditional compilation",
                "keep one version of the code; to choose at run time, use a `const bool` or an input and `if`",
            ),
            _ => {
                let shown = if word.is_empty() {
                    "#".to_string()
                } else {
                    format!("#{word}")
                };
                self.refuse(
                    start,
                    format!("unknown directive `{shown}`"),
                    "not a MetaSL directive",
                    "metasl knows `#import`, `#include`, `#define NAME tokens` and `#undef NAME`",
                );
            }
        }
    }

    /// The macro name after `#define` or `#undef` (at the current position, after blanks), or `None`
    /// after reporting what is there instead (the line is then skipped).
    fn macro_name(&mut self, start: usize, directive: &str) -> Option<(String, Span)> {
        self.line_mode = true;
        self.skip_trivia();
        self.line_mode = false;
        let name_start = self.pos;
        let c = self.peek(0);
        if !(c.is_ascii_alphabetic() || c == b'_') {
            self.pos = self.pos.max(start + 1);
            let d = Diagnostic::error(
                format!("expected a macro name after `#{directive}`"),
                self.span(start, self.pos),
            )
            .with_span_label("no name")
            .with_note(format!("write `#{directive} NAME`"));
            self.diags.push(d);
            self.skip_line();
            return None;
        }
        self.eat_ident_tail();
        let name = self.src[name_start..self.pos].to_string();
        if Keyword::from_word(&name).is_some() {
            let d = Diagnostic::error(
                format!("`#{directive}` of the keyword `{name}`"),
                self.span(name_start, self.pos),
            )
            .with_span_label("a keyword cannot be a macro name")
            .with_note("choose another name for the macro");
            self.diags.push(d);
            self.skip_line();
            return None;
        }
        Some((name, self.span(name_start, self.pos)))
    }

    /// `#define NAME tokens` (object-like; a `(` right after the name makes it function-like).
    fn define(&mut self, start: usize) {
        let Some((name, name_span)) = self.macro_name(start, "define") else {
            return;
        };
        if self.peek(0) == b'(' {
            self.pos += 1;
            let d = Diagnostic::error(
                format!("`#define {name}(...)`: function-like macros are not supported"),
                self.span(start, self.pos),
            )
            .with_span_label("a macro with parameters")
            .with_note(format!(
                "write a function, e.g. `float {name}(float x) {{ return x * x; }}`; \
                 object-like macros (`#define NAME tokens`, a space before any `(`) are supported"
            ));
            self.diags.push(d);
            self.skip_line();
            return;
        }
        let body = self.rest_of_line();
        self.tokens.push(Token {
            kind: TokenKind::Define {
                name,
                name_span,
                body,
            },
            span: self.span(start, name_span.end as usize),
        });
    }

    /// `#undef NAME`.
    fn undef(&mut self, start: usize) {
        let Some((name, name_span)) = self.macro_name(start, "undef") else {
            return;
        };
        let extra = self.rest_of_line();
        if let (Some(first), Some(last)) = (extra.first(), extra.last()) {
            let d = Diagnostic::error(
                format!("unexpected tokens after `#undef {name}`"),
                first.span.to(last.span),
            )
            .with_span_label("expected the end of the line")
            .with_note("`#undef` takes one macro name");
            self.diags.push(d);
        }
        self.tokens.push(Token {
            kind: TokenKind::Undef { name },
            span: self.span(start, name_span.end as usize),
        });
    }

    /// `#import <path>` / `#import "path"`, also spelled `#include`.
    fn import(&mut self, start: usize, word: &str) {
        while self.peek(0) == b' ' || self.peek(0) == b'\t' {
            self.pos += 1;
        }
        let (close, angle) = match self.peek(0) {
            b'<' => (b'>', true),
            b'"' => (b'"', false),
            _ => {
                self.error(
                    format!("expected `<file>` or `\"file\"` after `#{word}`"),
                    start,
                    self.pos,
                    "import needs a file",
                );
                self.push(TokenKind::Error, start);
                return;
            }
        };
        let path_start = self.pos + 1;
        let mut end = path_start;
        while end < self.bytes.len() && self.bytes[end] != close && self.bytes[end] != b'\n' {
            end += 1;
        }
        if end >= self.bytes.len() || self.bytes[end] != close {
            self.pos = end;
            self.error(
                format!("unterminated `#{word}` path"),
                start,
                end,
                "missing closing delimiter",
            );
            self.push(TokenKind::Error, start);
            return;
        }
        let path = self.src[path_start..end].to_string();
        self.pos = end + 1;
        self.push(TokenKind::Import { path, angle }, start);
    }
}

/// The longest mark spelled by the bytes `a b c` (0 past the end), or `None`.
fn punct_at(a: u8, b: u8, c: u8) -> Option<Punct> {
    use Punct::*;
    Some(match (a, b, c) {
        (b'<', b'<', b'=') => ShlAssign,
        (b'>', b'>', b'=') => ShrAssign,
        (b':', b':', _) => ColonColon,
        (b'+', b'+', _) => PlusPlus,
        (b'-', b'-', _) => MinusMinus,
        (b'+', b'=', _) => PlusAssign,
        (b'-', b'=', _) => MinusAssign,
        (b'*', b'=', _) => StarAssign,
        (b'/', b'=', _) => SlashAssign,
        (b'%', b'=', _) => PercentAssign,
        (b'&', b'=', _) => AmpAssign,
        (b'|', b'=', _) => PipeAssign,
        (b'^', b'=', _) => CaretAssign,
        (b'=', b'=', _) => EqEq,
        (b'!', b'=', _) => NotEq,
        (b'<', b'=', _) => LtEq,
        (b'>', b'=', _) => GtEq,
        (b'&', b'&', _) => AndAnd,
        (b'|', b'|', _) => OrOr,
        (b'^', b'^', _) => CaretCaret,
        (b'<', b'<', _) => Shl,
        (b'>', b'>', _) => Shr,
        (b'(', _, _) => LParen,
        (b')', _, _) => RParen,
        (b'{', _, _) => LBrace,
        (b'}', _, _) => RBrace,
        (b'[', _, _) => LBracket,
        (b']', _, _) => RBracket,
        (b';', _, _) => Semi,
        (b',', _, _) => Comma,
        (b'.', _, _) => Dot,
        (b':', _, _) => Colon,
        (b'?', _, _) => Question,
        (b'=', _, _) => Assign,
        (b'+', _, _) => Plus,
        (b'-', _, _) => Minus,
        (b'*', _, _) => Star,
        (b'/', _, _) => Slash,
        (b'%', _, _) => Percent,
        (b'<', _, _) => Lt,
        (b'>', _, _) => Gt,
        (b'!', _, _) => Bang,
        (b'~', _, _) => Tilde,
        (b'&', _, _) => Amp,
        (b'|', _, _) => Pipe,
        (b'^', _, _) => Caret,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The byte decision agrees with maximal munch over the mark list (longest first) on every triple of
    /// punctuation bytes, end of input (0) and a letter.
    #[test]
    fn punct_at_is_maximal_munch_over_all_marks() {
        // 0 is what `peek` gives past the end of the input.
        let alphabet = b"<>=:+-*/%&|^!()[]{};,.?~a\0";
        let mut checked = 0;
        for &a in alphabet {
            for &b in alphabet {
                for &c in alphabet {
                    let text: Vec<u8> = [a, b, c].into_iter().take_while(|&x| x != 0).collect();
                    // Past the end every byte is 0.
                    let (b, c) = if a == 0 || b == 0 { (0, 0) } else { (b, c) };
                    let by_list = Punct::ALL
                        .iter()
                        .copied()
                        .find(|p| text.starts_with(p.as_str().as_bytes()));
                    assert_eq!(
                        punct_at(a, b, c),
                        by_list,
                        "{:?}",
                        String::from_utf8_lossy(&text)
                    );
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, alphabet.len().pow(3));
        for p in Punct::ALL {
            let t = p.as_str().as_bytes();
            let at = |i: usize| t.get(i).copied().unwrap_or(0);
            assert_eq!(punct_at(at(0), at(1), at(2)), Some(*p));
        }
    }

    fn kinds(src: &str) -> (Vec<TokenKind>, Vec<Diagnostic>) {
        let mut d = Vec::new();
        let t = lex(FileId(0), src, &mut d);
        (t.into_iter().map(|t| t.kind).collect(), d)
    }

    #[test]
    fn literals() {
        let (k, d) = kinds("0x1F 017 12 1.0 1. .5 1e-3 2.5E+2f 3h 4d \"a\\n\"");
        assert!(d.is_empty(), "{d:?}");
        assert_eq!(
            k[0],
            TokenKind::Int {
                value: 31,
                decimal: false
            }
        );
        assert_eq!(
            k[1],
            TokenKind::Int {
                value: 15,
                decimal: false
            }
        );
        assert_eq!(
            k[2],
            TokenKind::Int {
                value: 12,
                decimal: true
            }
        );
        assert_eq!(
            k[3],
            TokenKind::Float {
                text: "1.0".into(),
                suffix: FloatSuffix::None
            }
        );
        assert_eq!(
            k[4],
            TokenKind::Float {
                text: "1.".into(),
                suffix: FloatSuffix::None
            }
        );
        assert_eq!(
            k[5],
            TokenKind::Float {
                text: ".5".into(),
                suffix: FloatSuffix::None
            }
        );
        assert_eq!(
            k[7],
            TokenKind::Float {
                text: "2.5E+2".into(),
                suffix: FloatSuffix::None
            }
        );
        assert_eq!(
            k[8],
            TokenKind::Float {
                text: "3".into(),
                suffix: FloatSuffix::Half
            }
        );
        assert_eq!(
            k[9],
            TokenKind::Float {
                text: "4".into(),
                suffix: FloatSuffix::Double
            }
        );
        assert_eq!(k[10], TokenKind::Str("a\n".into()));
    }

    #[test]
    fn maximal_munch() {
        let (k, _) = kinds("a<<=b^^c::d");
        assert_eq!(k[1], TokenKind::Punct(Punct::ShlAssign));
        assert_eq!(k[3], TokenKind::Punct(Punct::CaretCaret));
        assert_eq!(k[5], TokenKind::Punct(Punct::ColonColon));
    }

    #[test]
    fn bad_input_is_reported_not_fatal() {
        let (k, d) = kinds("09 0x 1e+ @ \"abc");
        assert_eq!(d.len(), 5, "{d:?}");
        assert_eq!(*k.last().unwrap(), TokenKind::Eof);
    }
}
