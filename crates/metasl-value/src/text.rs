//! The text form of values: MetaSL constructor syntax (`float3(1, 0.5, -2)`), written by
//! [`format_value`] and read back by [`parse_value`] (the CLI's `eval` output, test expectations).

use crate::value::Value;
use metasl_ir::{Module, Scalar, Type};
use metasl_runtime::TextureHandle;
use std::fmt;

/// Shortest decimal that reads back to the same f32, in the text form's spelling.
fn fmt_f32(x: f32) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else if x == 0.0 && x.is_sign_negative() {
        "-0".into()
    } else {
        format!("{x}")
    }
}

fn fmt_f64(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else if x == 0.0 && x.is_sign_negative() {
        "-0".into()
    } else {
        format!("{x}")
    }
}

fn lane_strings(v: &Value) -> Vec<String> {
    match v {
        Value::Bools(v) => v.iter().map(|b| b.to_string()).collect(),
        Value::Ints(v) => v.iter().map(|i| i.to_string()).collect(),
        Value::Floats(v) => v.iter().map(|x| fmt_f32(*x)).collect(),
        Value::Doubles(v) => v.iter().map(|x| fmt_f64(*x)).collect(),
        _ => Vec::new(),
    }
}

/// MetaSL constructor syntax: `float3(1, 0.5, -2)`, `Color(1, 0, 0, 1)`, `float2x3(1, 2, 3, 4, 5, 6)`
/// (row-major), `Spectrum(0.5)` for a constant spectrum, `float[3](1, 2, 3)`, `Name(fields)`;
/// scalars bare (`0.25`, `7`, `true`); floats as the shortest decimal that reads back exactly,
/// `NaN`, `inf`, `-inf`, `-0`. Strings are quoted with Rust/C escapes, textures print as
/// `texture2D(handle)`, flag sets and enum values as their integer.
pub fn format_value(v: &Value, ty: &Type, m: &Module) -> String {
    match (v, ty) {
        (Value::Bool(b), _) => b.to_string(),
        (Value::Int(i), _) => i.to_string(),
        (Value::Float(x), _) => fmt_f32(*x),
        (Value::Double(x), _) => fmt_f64(*x),
        (Value::BsdfComponents(b), _) => b.to_string(),
        (Value::String(s), _) => format!("{s:?}"),
        (Value::Texture(h), _) => format!("{}({})", ty, h.0),
        (Value::Floats(lanes), Type::Spectrum)
            if lanes.iter().all(|x| x.to_bits() == lanes[0].to_bits()) =>
        {
            format!("Spectrum({})", fmt_f32(lanes[0]))
        }
        (Value::Array(items), Type::Array(e, _)) => {
            let parts: Vec<String> = items.iter().map(|x| format_value(x, e, m)).collect();
            format!("{}[{}]({})", m.type_name(e), items.len(), parts.join(", "))
        }
        (Value::Struct(fields), Type::Struct(id)) => {
            let parts: Vec<String> = fields
                .iter()
                .zip(&m.structs[id.index()].fields)
                .map(|(x, f)| format_value(x, &f.ty, m))
                .collect();
            format!("{}({})", m.type_name(ty), parts.join(", "))
        }
        _ => format!("{}({})", m.type_name(ty), lane_strings(v).join(", ")),
    }
}

/// Why text could not be read as a value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// The whole input.
    pub text: String,
    /// The expected type.
    pub ty: String,
    /// What went wrong.
    pub reason: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "cannot read `{}` as {}: {}",
            self.text, self.ty, self.reason
        )
    }
}

impl std::error::Error for ParseError {}

/// Reads the text form of [`format_value`] back as a value of type `ty`. Also accepted: a bare
/// scalar for a lane type (broadcast, like `float3(1)`), ints where floats are expected, enum
/// variant names, `bsdf::NAME` flags joined by `|`, and `NaN`/`inf` in any letter case.
pub fn parse_value(text: &str, ty: &Type, m: &Module) -> Result<Value, ParseError> {
    let mut p = Parser {
        s: text.as_bytes(),
        pos: 0,
        m,
    };
    let err = |reason: String| ParseError {
        text: text.to_string(),
        ty: m.type_name(ty),
        reason,
    };
    let v = p.value(ty).map_err(err)?;
    p.ws();
    if p.pos != p.s.len() {
        return Err(err(format!("unexpected text at byte {}", p.pos)));
    }
    Ok(v)
}

struct Parser<'a> {
    s: &'a [u8],
    pos: usize,
    m: &'a Module,
}

impl Parser<'_> {
    fn ws(&mut self) {
        while self.pos < self.s.len() && self.s[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.s.get(self.pos).copied()
    }

    fn eat(&mut self, c: u8) -> Result<(), String> {
        if self.peek() == Some(c) {
            self.pos += 1;
            Ok(())
        } else {
            Err(format!("expected `{}` at byte {}", c as char, self.pos))
        }
    }

    /// A bare word: number, identifier, `bsdf::name`.
    fn word(&mut self) -> String {
        self.ws();
        let start = self.pos;
        while self.pos < self.s.len() {
            let c = self.s[self.pos];
            if c.is_ascii_alphanumeric() || matches!(c, b'.' | b'_' | b'+' | b'-' | b':') {
                self.pos += 1;
            } else {
                break;
            }
        }
        String::from_utf8_lossy(&self.s[start..self.pos]).into_owned()
    }

    /// Everything before the next `(`, without whitespace (the type prefix of a constructor).
    fn prefix(&mut self) -> Option<String> {
        self.ws();
        let rest = &self.s[self.pos..];
        let open = rest.iter().position(|&c| c == b'(')?;
        let stop = rest
            .iter()
            .position(|&c| c == b',' || c == b')')
            .unwrap_or(usize::MAX);
        if stop < open {
            return None;
        }
        let p: String = String::from_utf8_lossy(&rest[..open])
            .chars()
            .filter(|c| !c.is_whitespace())
            .collect();
        if p.is_empty() {
            return None;
        }
        self.pos += open;
        Some(p)
    }

    fn list(&mut self, ty: &Type) -> Result<Vec<Value>, String> {
        self.eat(b'(')?;
        let mut out = Vec::new();
        if self.peek() == Some(b')') {
            self.pos += 1;
            return Ok(out);
        }
        loop {
            out.push(self.value(ty)?);
            match self.peek() {
                Some(b',') => self.pos += 1,
                Some(b')') => {
                    self.pos += 1;
                    return Ok(out);
                }
                _ => return Err(format!("expected `,` or `)` at byte {}", self.pos)),
            }
        }
    }

    fn float(&mut self) -> Result<f64, String> {
        let w = self.word();
        let lower = w.to_ascii_lowercase();
        match lower.as_str() {
            "nan" | "-nan" | "+nan" => return Ok(f64::NAN),
            "inf" | "+inf" | "infinity" => return Ok(f64::INFINITY),
            "-inf" | "-infinity" => return Ok(f64::NEG_INFINITY),
            _ => {}
        }
        let trimmed = lower.trim_end_matches(['f', 'h', 'd']);
        trimmed
            .parse::<f64>()
            .map_err(|_| format!("`{w}` is not a number"))
    }

    fn scalar(&mut self, ty: &Type) -> Result<Value, String> {
        match ty {
            Type::Scalar(Scalar::Bool) => match self.word().as_str() {
                "true" => Ok(Value::Bool(true)),
                "false" => Ok(Value::Bool(false)),
                w => Err(format!("`{w}` is not a bool")),
            },
            Type::Scalar(Scalar::Int) => {
                let w = self.word();
                w.parse::<i32>()
                    .map(Value::Int)
                    .map_err(|_| format!("`{w}` is not an int"))
            }
            Type::Enum(id) => {
                let w = self.word();
                if let Ok(i) = w.parse::<i32>() {
                    return Ok(Value::Int(i));
                }
                let e = &self.m.enums[id.index()];
                let name = w.rsplit("::").next().unwrap_or(&w);
                e.variants
                    .iter()
                    .find(|(n, _)| n == name)
                    .map(|&(_, v)| Value::Int(v))
                    .ok_or(format!("`{w}` is not a variant of {}", e.name))
            }
            Type::BsdfComponents => {
                let mut bits = 0u32;
                loop {
                    let w = self.word();
                    bits |= match w.parse::<u32>() {
                        Ok(b) => b,
                        Err(_) => metasl_ir::bsdf::flag(w.trim_start_matches("bsdf::"))
                            .ok_or(format!("`{w}` is not a flag"))?,
                    };
                    if self.peek() == Some(b'|') {
                        self.pos += 1;
                    } else {
                        return Ok(Value::BsdfComponents(bits));
                    }
                }
            }
            Type::Scalar(Scalar::Double) => self.float().map(Value::Double),
            _ => self.float().map(|x| Value::Float(x as f32)),
        }
    }

    fn value(&mut self, ty: &Type) -> Result<Value, String> {
        match ty {
            Type::Scalar(_) | Type::Enum(_) | Type::BsdfComponents => self.scalar(ty),
            Type::String => {
                self.eat(b'"')?;
                let mut out = String::new();
                let mut chars = std::str::from_utf8(&self.s[self.pos..])
                    .map_err(|e| e.to_string())?
                    .char_indices();
                while let Some((i, c)) = chars.next() {
                    match c {
                        '"' => {
                            self.pos += i + 1;
                            return Ok(Value::String(out));
                        }
                        '\\' => match chars.next().map(|(_, c)| c) {
                            Some('n') => out.push('\n'),
                            Some('t') => out.push('\t'),
                            Some('r') => out.push('\r'),
                            Some('0') => out.push('\0'),
                            Some(c) => out.push(c),
                            None => break,
                        },
                        c => out.push(c),
                    }
                }
                Err("unterminated string".into())
            }
            Type::Texture(_) => {
                self.prefix();
                self.eat(b'(')?;
                let w = self.word();
                let h = w
                    .parse::<u32>()
                    .map_err(|_| format!("`{w}` is not a texture handle"))?;
                self.eat(b')')?;
                Ok(Value::Texture(TextureHandle(h)))
            }
            Type::Array(e, n) => {
                if let Some(p) = self.prefix() {
                    let elem = self.m.type_name(e).replace(' ', "");
                    if !p.starts_with(&elem) {
                        return Err(format!("expected an array of {elem}, found `{p}`"));
                    }
                }
                let items = self.list(e)?;
                if n.is_some_and(|n| n as usize != items.len()) {
                    return Err(format!(
                        "{} elements for {}",
                        items.len(),
                        self.m.type_name(ty)
                    ));
                }
                Ok(Value::Array(items))
            }
            Type::Struct(id) => {
                let s = &self.m.structs[id.index()];
                let p = self.prefix().unwrap_or_default();
                if p != s.name {
                    return Err(format!("expected `{}(...)`", s.name));
                }
                self.eat(b'(')?;
                let mut out = Vec::new();
                for (i, f) in s.fields.iter().enumerate() {
                    if i > 0 {
                        self.eat(b',')?;
                    }
                    out.push(self.value(&f.ty)?);
                }
                self.eat(b')')?;
                Ok(Value::Struct(out))
            }
            Type::Void => Err("no value has type void".into()),
            _ => {
                let (Some(s), Some(n)) = (ty.scalar(), ty.component_count()) else {
                    return Err("unsupported type".into());
                };
                let lane_ty = Type::Scalar(s);
                let lanes = match self.prefix() {
                    Some(p) => {
                        if p != ty.to_string() {
                            return Err(format!("expected `{ty}(...)`, found `{p}(...)`"));
                        }
                        self.list(&lane_ty)?
                    }
                    None => vec![self.scalar(&lane_ty)?],
                };
                let mut all = lanes;
                if all.is_empty() {
                    return Err("no values".into());
                }
                if all.len() == 1 {
                    all = vec![all[0].clone(); n as usize];
                }
                if all.len() != n as usize {
                    return Err(format!("{} values for {n} lanes", all.len()));
                }
                Ok(flat_lanes(all, s))
            }
        }
    }
}

/// Scalars of lane kind `s` (as [`Parser::scalar`] reads them) as one lane-structured value.
fn flat_lanes(lanes: Vec<Value>, s: Scalar) -> Value {
    let lanes = lanes.iter();
    match s {
        Scalar::Bool => Value::Bools(lanes.map(|v| matches!(v, Value::Bool(true))).collect()),
        Scalar::Int => Value::Ints(
            lanes
                .map(|v| if let Value::Int(i) = v { *i } else { 0 })
                .collect(),
        ),
        Scalar::Float | Scalar::Half => Value::Floats(
            lanes
                .map(|v| if let Value::Float(x) = v { *x } else { 0.0 })
                .collect(),
        ),
        Scalar::Double => Value::Doubles(
            lanes
                .map(|v| if let Value::Double(x) = v { *x } else { 0.0 })
                .collect(),
        ),
    }
}
