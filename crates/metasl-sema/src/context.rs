//! What the whole analysis of one program shares: the options, the global tables (types, globals,
//! functions and their signatures, shader methods, lowered bodies), the module being built and the
//! diagnostics sink ([`Ctx`]), plus name helpers used by both the global pass ([`crate::analyze`]) and
//! body lowering ([`crate::body`]).

use crate::consts::{ConstEnv, fold_int};
use crate::types::{builtin_type, builtin_type_names};
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::limits::{MAX_ARRAY_LENGTH, MAX_VALUE_SLOTS};
use metasl_ir::validate::slot_count;
use metasl_ir::{
    EnumId, Function, FunctionId, FunctionKind, GlobalId, Module, ParamMode, Signature, Type,
};
use metasl_syntax::ast;
use std::collections::HashMap;

/// What the analysis accepts beyond the single-point default.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Accept `ddx`/`ddy` of arguments that are not linear in state variables (quad kernels compute
    /// those from neighbouring lanes). Single-point kernels reject them.
    pub allow_nonlinear_derivatives: bool,
}

/// The built-in struct type of dialect section 11 (see [`Ctx::type_named`]).
pub const RAY: &str = "Ray";

/// The name given to the function that wraps an `eval` expression.
pub const EVAL_FUNCTION: &str = "__eval";

/// A global name other than a function or type.
#[derive(Clone, Debug)]
pub(crate) enum GlobalName {
    /// A `const` global.
    Const(GlobalId, Type),
    /// An enum value.
    EnumValue(EnumId, i32),
}

/// A function's signature, known before bodies are lowered.
#[derive(Clone, Debug)]
pub(crate) struct FnSig {
    pub name: String,
    pub params: Vec<(Type, ParamMode, String)>,
    pub ret: Type,
    pub kind: FunctionKind,
    pub span: Span,
    pub defined: bool,
}

impl FnSig {
    pub fn signature(&self) -> Signature {
        Signature {
            params: self
                .params
                .iter()
                .map(|(t, m, _)| (t.clone(), *m))
                .collect(),
            ret: self.ret.clone(),
        }
    }
}

/// The types and enumerators declared in a shader's body (and its bases'), visible only while that
/// shader's declarations and bodies are analysed (`analyze::shaders`).
#[derive(Clone, Debug, Default)]
pub(crate) struct ShaderScope {
    pub types: Vec<(String, (Type, Span))>,
    pub names: Vec<(String, (GlobalName, Span))>,
}

/// Everything the analysis of one program shares.
pub(crate) struct Ctx {
    pub diags: Vec<Diagnostic>,
    pub module: Module,
    pub options: Options,
    pub types: HashMap<String, (Type, Span)>,
    pub globals: HashMap<String, (GlobalName, Span)>,
    pub functions: HashMap<String, Vec<FunctionId>>,
    pub sigs: Vec<FnSig>,
    pub bodies: Vec<Option<Function>>,
    pub methods: Vec<HashMap<String, Vec<FunctionId>>>,
    /// Per shader: how many bases it has. A body a shader inherits from base `O` sees the shader as
    /// `O` declares it (dialect section 11): `O`'s variables (they come first) and the methods in
    /// the places of `O`'s and its bases' methods (inherited or overriding), in `O`'s type scope.
    /// A name a derived shader adds does not capture a name an inherited body uses.
    pub shader_depth: Vec<u32>,
    /// The built-in struct `Ray` once a use added it ([`Ctx::type_named`]): a shader's own `Ray`
    /// hides it only inside that shader ([`crate::analyze::shaders::leave`] brings it back).
    pub builtin_ray: Option<(Type, Span)>,
    /// Per method: the depth (`shader_depth`) of the shader that first declared its place.
    pub method_slot_depth: HashMap<FunctionId, u32>,
    /// Integer values of global consts that fold (for array sizes and case labels).
    pub const_ints: HashMap<String, i64>,
    /// Per shader (`ShaderId` indexes it): the types declared in its body and its bases'.
    pub shader_scopes: Vec<ShaderScope>,
    /// The shader whose scope a shader variable's default initialiser is analysed in.
    pub init_scopes: HashMap<FunctionId, metasl_ir::ShaderId>,
}

impl ConstEnv for Ctx {
    fn int_value(&self, name: &str) -> Option<i64> {
        match self.globals.get(name) {
            Some((GlobalName::EnumValue(_, v), _)) => Some(i64::from(*v)),
            Some((GlobalName::Const(..), _)) => self.const_ints.get(name).copied(),
            None => None,
        }
    }

    fn array_len(&self, name: &str) -> Option<i64> {
        match self.globals.get(name) {
            Some((GlobalName::Const(_, Type::Array(_, Some(n))), _)) => Some(i64::from(*n)),
            _ => None,
        }
    }
}

/// After this many diagnostics, errors about unknown names no longer look for similar names: each
/// look-up scans every name in scope, so a file of many such errors would take quadratic time.
pub(crate) const SUGGESTING_DIAGNOSTICS: usize = 100;

impl Ctx {
    pub fn error(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    /// Whether an error about an unknown name may still suggest similar names
    /// ([`SUGGESTING_DIAGNOSTICS`]).
    pub fn may_suggest(&self) -> bool {
        self.diags.len() < SUGGESTING_DIAGNOSTICS
    }

    /// The type a name denotes without reporting anything: a built-in type, a declared one, or the
    /// built-in struct `Ray` (dialect section 11: `float3 origin, direction`), added to the module on
    /// first use unless the program declares its own `Ray`.
    pub fn type_named(&mut self, name: &str, span: Span) -> Option<Type> {
        if let Some(t) = builtin_type(name) {
            return Some(t);
        }
        if let Some((t, _)) = self.types.get(name) {
            return Some(t.clone());
        }
        if name != RAY {
            return None;
        }
        let id = metasl_ir::StructId(self.module.structs.len() as u32);
        let field = |name: &str| metasl_ir::Field {
            name: name.to_string(),
            ty: Type::FLOAT3,
        };
        self.module.structs.push(metasl_ir::StructDef {
            name: RAY.to_string(),
            fields: vec![field("origin"), field("direction")],
            span,
        });
        self.types.insert(RAY.to_string(), (Type::Struct(id), span));
        self.builtin_ray = Some((Type::Struct(id), span));
        Some(Type::Struct(id))
    }

    /// Resolves a type name written in source.
    pub fn resolve_type_name(&mut self, name: &ast::Ident) -> Option<Type> {
        if let Some(t) = self.type_named(&name.name, name.span) {
            return Some(t);
        }
        if name.name == "Brdf" {
            self.error(
                Diagnostic::error("`Brdf` is an output type only", name.span)
                    .with_span_label("not a value type")
                    .with_note("a `Brdf` output of a shading block names a host BRDF (`output: Brdf result { brdf_type(\"phong\"); };`); nothing else has this type"),
            );
            return None;
        }
        let mut d = Diagnostic::error(format!("unknown type `{}`", name.name), name.span)
            .with_span_label("not a type");
        if self.may_suggest() {
            let mut known = builtin_type_names();
            known.extend(self.types.keys().cloned());
            if let Some(s) = suggest(&name.name, known.iter().map(String::as_str)) {
                d = d.with_note(format!("did you mean `{s}`?"));
            }
        }
        self.error(d);
        None
    }

    /// Resolves `T name[dims]`.
    pub fn resolve_type(
        &mut self,
        ty: &ast::TypeExpr,
        dims: &[ast::ArrayDim],
        allow_unsized: bool,
    ) -> Option<Type> {
        let mut t = self.resolve_type_name(&ty.name)?;
        if dims.len() > 1 {
            self.error(
                Diagnostic::error("arrays of arrays are not supported", dims[1].span)
                    .with_span_label("second dimension"),
            );
            return None;
        }
        if let Some(d) = dims.first() {
            if t == Type::Void {
                self.error(
                    Diagnostic::error("array of `void`", d.span)
                        .with_span_label("arrays need an element type"),
                );
                return None;
            }
            let size = match &d.size {
                None if allow_unsized => None,
                None => {
                    self.error(
                        Diagnostic::error("an array needs a size here", d.span)
                            .with_span_label("size missing")
                            .with_note(
                                "unsized arrays `T a[]` are allowed only as function parameters",
                            ),
                    );
                    return None;
                }
                Some(e) => match fold_int(e, self) {
                    Some(n) if (1..=i64::from(MAX_ARRAY_LENGTH)).contains(&n) => Some(n as u32),
                    Some(n) => {
                        self.error(
                            Diagnostic::error(format!("array size {n} is out of range"), e.span)
                                .with_span_label(format!(
                                    "must be between 1 and {MAX_ARRAY_LENGTH}"
                                )),
                        );
                        return None;
                    }
                    None => {
                        self.error(
                            Diagnostic::error("array size must be an integer constant", e.span)
                                .with_span_label("not a constant"),
                        );
                        return None;
                    }
                },
            };
            t = Type::array(t, size);
            // An array of structs holding arrays can pass the length bound and still be more than any
            // engine holds.
            let slots = slot_count(&self.module, &t);
            if slots > MAX_VALUE_SLOTS {
                self.error(
                    Diagnostic::error(
                        format!(
                            "array of type `{}` is too large: {slots} scalar values (the limit is {MAX_VALUE_SLOTS})",
                            self.module.type_name(&t)
                        ),
                        d.span,
                    )
                    .with_span_label("too large")
                    .with_note("a value may hold at most this many floats, ints or bools"),
                );
                return None;
            }
        }
        Some(t)
    }

    pub fn type_name(&self, t: &Type) -> String {
        self.module.type_name(t)
    }
}

/// The closest of `names` to `name`, if it is close enough to be a likely typo.
pub(crate) fn suggest<'a>(name: &str, names: impl Iterator<Item = &'a str>) -> Option<String> {
    let mut best: Option<(f64, &str)> = None;
    for n in names {
        if n == name || n.starts_with("__") {
            continue;
        }
        let score = strsim::jaro_winkler(name, n);
        if score > 0.8 && best.is_none_or(|(b, _)| score > b) {
            best = Some((score, n));
        }
    }
    best.map(|(_, n)| n.to_string())
}

pub(crate) fn is_reserved_global(name: &str) -> bool {
    matches!(name, "WAVELENGTH_MIN" | "WAVELENGTH_MAX" | "state")
}
