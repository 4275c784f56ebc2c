//! Runtime values, their zero values, and the MetaSL constructor-syntax text form.
//!
//! Lane-structured values (vectors, matrices row-major, `Color`, `Color3`, `Spectrum`) are flat
//! vectors of one lane kind; scalars have their own variants. The type (always known from the IR)
//! says which shape a flat vector has, so the representation stays small and uniform.

use metasl_ir::{Module, Scalar, Type};
use metasl_runtime::TextureHandle;

/// A value of some MetaSL type.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `bool`
    Bool(bool),
    /// `int` and enum values.
    Int(i32),
    /// `float` and `half`.
    Float(f32),
    /// `double`
    Double(f64),
    /// Lanes of a bool vector.
    Bools(Vec<bool>),
    /// Lanes of an int vector.
    Ints(Vec<i32>),
    /// Lanes of a float/half vector or matrix, `Color`, `Color3` or `Spectrum`.
    Floats(Vec<f32>),
    /// Lanes of a double vector or matrix.
    Doubles(Vec<f64>),
    /// Array elements.
    Array(Vec<Value>),
    /// Struct fields.
    Struct(Vec<Value>),
    /// `String`
    String(String),
    /// A texture of the interpreter's texture store ([`TextureHandle::UNBOUND`] samples as zero).
    Texture(TextureHandle),
    /// `Bsdf_components` flag bits.
    BsdfComponents(u32),
}

/// Lanes of one kind, the working form of lane-wise arithmetic.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Lanes {
    B(Vec<bool>),
    I(Vec<i32>),
    F(Vec<f32>),
    D(Vec<f64>),
}

impl Lanes {
    pub(crate) fn len(&self) -> usize {
        match self {
            Lanes::B(v) => v.len(),
            Lanes::I(v) => v.len(),
            Lanes::F(v) => v.len(),
            Lanes::D(v) => v.len(),
        }
    }

    /// Converts every lane to `kind` (C conversions; float to int saturates, NaN gives 0).
    pub(crate) fn convert(self, kind: Scalar) -> Lanes {
        match (self, kind) {
            (Lanes::B(v), Scalar::Bool) => Lanes::B(v),
            (Lanes::B(v), Scalar::Int) => Lanes::I(v.into_iter().map(i32::from).collect()),
            (Lanes::B(v), Scalar::Float | Scalar::Half) => {
                Lanes::F(v.into_iter().map(|b| f32::from(u8::from(b))).collect())
            }
            (Lanes::B(v), Scalar::Double) => Lanes::D(v.into_iter().map(f64::from).collect()),
            (Lanes::I(v), Scalar::Bool) => Lanes::B(v.into_iter().map(|x| x != 0).collect()),
            (Lanes::I(v), Scalar::Int) => Lanes::I(v),
            (Lanes::I(v), Scalar::Float | Scalar::Half) => {
                Lanes::F(v.into_iter().map(|x| x as f32).collect())
            }
            (Lanes::I(v), Scalar::Double) => Lanes::D(v.into_iter().map(f64::from).collect()),
            (Lanes::F(v), Scalar::Bool) => Lanes::B(v.into_iter().map(|x| x != 0.0).collect()),
            // `as` saturates and maps NaN to 0: exactly dialect section 10.
            (Lanes::F(v), Scalar::Int) => Lanes::I(v.into_iter().map(|x| x as i32).collect()),
            (Lanes::F(v), Scalar::Float | Scalar::Half) => Lanes::F(v),
            (Lanes::F(v), Scalar::Double) => Lanes::D(v.into_iter().map(f64::from).collect()),
            (Lanes::D(v), Scalar::Bool) => Lanes::B(v.into_iter().map(|x| x != 0.0).collect()),
            (Lanes::D(v), Scalar::Int) => Lanes::I(v.into_iter().map(|x| x as i32).collect()),
            (Lanes::D(v), Scalar::Float | Scalar::Half) => {
                Lanes::F(v.into_iter().map(|x| x as f32).collect())
            }
            (Lanes::D(v), Scalar::Double) => Lanes::D(v),
        }
    }

    /// Repeats a single lane `n` times (scalar broadcast); other lengths are kept.
    pub(crate) fn broadcast(self, n: usize) -> Lanes {
        if self.len() != 1 || n == 1 {
            return self;
        }
        match self {
            Lanes::B(v) => Lanes::B(vec![v[0]; n]),
            Lanes::I(v) => Lanes::I(vec![v[0]; n]),
            Lanes::F(v) => Lanes::F(vec![v[0]; n]),
            Lanes::D(v) => Lanes::D(vec![v[0]; n]),
        }
    }

    /// The value of type `ty` (a lane-structured type) holding these lanes.
    pub(crate) fn into_value(self, ty: &Type) -> Value {
        let scalar = ty.is_scalar();
        match self {
            Lanes::B(v) if scalar => Value::Bool(v[0]),
            Lanes::I(v) if scalar => Value::Int(v[0]),
            Lanes::F(v) if scalar => Value::Float(v[0]),
            Lanes::D(v) if scalar => Value::Double(v[0]),
            Lanes::B(v) => Value::Bools(v),
            Lanes::I(v) => Value::Ints(v),
            Lanes::F(v) => Value::Floats(v),
            Lanes::D(v) => Value::Doubles(v),
        }
    }

    pub(crate) fn select(&self, idx: &[usize]) -> Lanes {
        match self {
            Lanes::B(v) => Lanes::B(idx.iter().map(|&i| v[i]).collect()),
            Lanes::I(v) => Lanes::I(idx.iter().map(|&i| v[i]).collect()),
            Lanes::F(v) => Lanes::F(idx.iter().map(|&i| v[i]).collect()),
            Lanes::D(v) => Lanes::D(idx.iter().map(|&i| v[i]).collect()),
        }
    }

    pub(crate) fn extend(&mut self, other: Lanes) {
        match (self, other) {
            (Lanes::B(a), Lanes::B(b)) => a.extend(b),
            (Lanes::I(a), Lanes::I(b)) => a.extend(b),
            (Lanes::F(a), Lanes::F(b)) => a.extend(b),
            (Lanes::D(a), Lanes::D(b)) => a.extend(b),
            _ => unreachable!("validated IR concatenates lanes of one kind"),
        }
    }
}

impl Value {
    /// The zero value of a type: what uninitialised locals, out parameters and out-of-bounds
    /// reads give. Textures are unbound, strings empty.
    pub fn zero(ty: &Type, m: &Module) -> Value {
        match ty {
            Type::Void => Value::Struct(Vec::new()),
            Type::Scalar(Scalar::Bool) => Value::Bool(false),
            Type::Scalar(Scalar::Int) | Type::Enum(_) => Value::Int(0),
            Type::Scalar(Scalar::Float | Scalar::Half) => Value::Float(0.0),
            Type::Scalar(Scalar::Double) => Value::Double(0.0),
            Type::Texture(_) => Value::Texture(TextureHandle::UNBOUND),
            Type::BsdfComponents => Value::BsdfComponents(0),
            Type::String => Value::String(String::new()),
            Type::Array(e, n) => Value::Array(vec![Value::zero(e, m); n.unwrap_or(0) as usize]),
            Type::Struct(id) => Value::Struct(
                m.structs[id.index()]
                    .fields
                    .iter()
                    .map(|f| Value::zero(&f.ty, m))
                    .collect(),
            ),
            _ => {
                let n = ty.component_count().unwrap_or(1) as usize;
                match ty.scalar() {
                    Some(Scalar::Bool) => Value::Bools(vec![false; n]),
                    Some(Scalar::Int) => Value::Ints(vec![0; n]),
                    Some(Scalar::Double) => Value::Doubles(vec![0.0; n]),
                    _ => Value::Floats(vec![0.0; n]),
                }
            }
        }
    }

    /// Whether the value has the shape of `ty` (arrays: any length for an unsized array).
    pub fn has_type(&self, ty: &Type, m: &Module) -> bool {
        let n = ty.component_count().unwrap_or(0) as usize;
        match (self, ty) {
            (Value::Bool(_), Type::Scalar(Scalar::Bool)) => true,
            (Value::Int(_), Type::Scalar(Scalar::Int) | Type::Enum(_)) => true,
            (Value::Float(_), Type::Scalar(Scalar::Float | Scalar::Half)) => true,
            (Value::Double(_), Type::Scalar(Scalar::Double)) => true,
            (Value::Bools(v), _) => {
                !ty.is_scalar() && ty.scalar() == Some(Scalar::Bool) && v.len() == n
            }
            (Value::Ints(v), _) => {
                !ty.is_scalar() && ty.scalar() == Some(Scalar::Int) && v.len() == n
            }
            (Value::Floats(v), _) => {
                !ty.is_scalar()
                    && matches!(ty.scalar(), Some(Scalar::Float | Scalar::Half))
                    && v.len() == n
            }
            (Value::Doubles(v), _) => {
                !ty.is_scalar() && ty.scalar() == Some(Scalar::Double) && v.len() == n
            }
            (Value::Array(v), Type::Array(e, len)) => {
                len.is_none_or(|l| l as usize == v.len()) && v.iter().all(|x| x.has_type(e, m))
            }
            (Value::Struct(v), Type::Struct(id)) => m.structs.get(id.index()).is_some_and(|s| {
                s.fields.len() == v.len()
                    && s.fields.iter().zip(v).all(|(f, x)| x.has_type(&f.ty, m))
            }),
            (Value::String(_), Type::String) => true,
            (Value::Texture(_), Type::Texture(_)) => true,
            (Value::BsdfComponents(_), Type::BsdfComponents) => true,
            _ => false,
        }
    }

    /// The lanes of a scalar or lane-structured value.
    pub(crate) fn lanes(&self) -> Lanes {
        match self {
            Value::Bool(b) => Lanes::B(vec![*b]),
            Value::Int(i) => Lanes::I(vec![*i]),
            Value::Float(x) => Lanes::F(vec![*x]),
            Value::Double(x) => Lanes::D(vec![*x]),
            Value::Bools(v) => Lanes::B(v.clone()),
            Value::Ints(v) => Lanes::I(v.clone()),
            Value::Floats(v) => Lanes::F(v.clone()),
            Value::Doubles(v) => Lanes::D(v.clone()),
            Value::BsdfComponents(b) => Lanes::I(vec![*b as i32]),
            other => unreachable!("validated IR takes lanes of lane types only, not {other:?}"),
        }
    }

    /// The lanes as f32 (float-based values, as the builtins over S take them).
    pub(crate) fn floats(&self) -> Vec<f32> {
        match self.lanes().convert(Scalar::Float) {
            Lanes::F(v) => v,
            _ => unreachable!(),
        }
    }

    /// A scalar as f32.
    pub(crate) fn f(&self) -> f32 {
        self.floats()[0]
    }

    /// An int scalar (ints, enum values, flag bits).
    pub(crate) fn i(&self) -> i32 {
        match self {
            Value::Int(i) => *i,
            Value::BsdfComponents(b) => *b as i32,
            Value::Bool(b) => i32::from(*b),
            other => unreachable!("validated IR: {other:?} is not an int"),
        }
    }

    /// A bool scalar.
    pub(crate) fn b(&self) -> bool {
        match self {
            Value::Bool(b) => *b,
            other => unreachable!("validated IR: {other:?} is not a bool"),
        }
    }

    /// `Bsdf_components` bits.
    pub(crate) fn bits(&self) -> u32 {
        match self {
            Value::BsdfComponents(b) => *b,
            Value::Int(i) => *i as u32,
            other => unreachable!("validated IR: {other:?} is not Bsdf_components"),
        }
    }
}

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
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot read `{text}` as {ty}: {reason}")]
pub struct ParseError {
    /// The whole input.
    pub text: String,
    /// The expected type.
    pub ty: String,
    /// What went wrong.
    pub reason: String,
}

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
                let mut all = lane_values(&lanes)?;
                if all.len() == 1 {
                    all = all.broadcast(n as usize);
                }
                if all.len() != n as usize {
                    return Err(format!("{} values for {n} lanes", all.len()));
                }
                Ok(all.into_value(ty))
            }
        }
    }
}

fn lane_values(v: &[Value]) -> Result<Lanes, String> {
    let mut out: Option<Lanes> = None;
    for x in v {
        let l = x.lanes();
        match &mut out {
            None => out = Some(l),
            Some(o) => o.extend(l),
        }
    }
    out.ok_or_else(|| "no values".into())
}
