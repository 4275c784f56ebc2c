//! The shader-library dialect's parts of a shader declaration (dialect section 11), used by
//! [`super::declare_shaders`]:
//!
//! - inheritance: what a derived shader starts with ([`Declared`]: its base's variable declarations
//!   and methods after overriding, as syntax, so that the derived shader lowers its own copies that
//!   address its own variables and call its own overrides), the base lookup with its errors, and
//!   overriding ([`resolve_methods`]);
//! - the types declared in a shader body (`struct`, `enum`, `typedef`, written in `input:` by library
//!   code), scoped to the shader and its derived shaders ([`declare_scope`]; [`enter`] and [`leave`]
//!   make them visible while the shader's declarations and bodies are analysed);
//! - shader annotations after the body, inherited, with `shader_type` checked ([`shader_annotations`]);
//! - `Brdf` outputs ([`brdf_output`]) and the one error for a `brdf` block that uses a method of
//!   MetaSL 1.2's `bsdf` ([`later_bsdf_method`]);
//! - declaring one variable ([`declare_var`]) and the methods ([`declare_methods`]) of a shader, own
//!   and inherited alike.

use super::{
    FnSig, Work, annotations, duplicate, global_name_taken, new_function, struct_fields,
    unsized_default_size,
};
use crate::consts::fold_default;
use crate::context::{Ctx, GlobalName, ShaderScope, suggest};
use crate::types::builtin_type;
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{
    Annotation, BrdfOutput, Builtin, ConstValue, EnumDef, EnumId, FunctionId, FunctionKind,
    ParamMode, Shader, ShaderId, ShaderKind, ShaderType, ShaderVar, StructDef, StructId, Type,
    VarRole,
};
use metasl_syntax::ast;
use std::collections::HashMap;

/// A declared shader as its derived shaders see it: variable declarations (base's first) and the
/// methods left after overriding (base's first, an override in its base method's place).
#[derive(Clone, Default)]
pub(crate) struct Declared<'p> {
    /// `ShaderMember::Var`s only.
    pub vars: Vec<&'p ast::ShaderMember>,
    /// The shader that declared each variable (the shader or one of its bases).
    pub var_origins: Vec<ShaderId>,
    /// The methods.
    pub methods: Vec<&'p ast::FunctionDef>,
    /// Per method: the shader that declared its body, and the depth of the shader that first
    /// declared its place (`Ctx::method_slot_depth`).
    pub method_origins: Vec<(ShaderId, u32)>,
    /// The tokens of the bodies of the shader and its bases: what a derived shader lowers again.
    pub tokens: u64,
}

impl Declared<'_> {
    /// Whether one of the variables is the name declared at `name_span`.
    pub fn declares(&self, name_span: Span) -> bool {
        self.vars.iter().any(|v| {
            matches!(v, ast::ShaderMember::Var(_, x)
                if x.declarators.iter().any(|d| d.name.span == name_span))
        })
    }
}

/// The shader names of a program, looked up once per shader declaration (a linear search each
/// would make a file of many shaders quadratic).
#[derive(Default)]
pub(crate) struct ShaderNames {
    /// The shaders declared so far, by name.
    pub declared: HashMap<String, ShaderId>,
    /// Every shader item by name: (start of the item, span of its name), in source order; where the
    /// error for a base declared after its derived shader finds the later declaration.
    pub items: HashMap<String, Vec<(u32, Span)>>,
}

impl ShaderNames {
    /// The index of `items`' shader declarations.
    pub fn new(items: &[&ast::Item]) -> Self {
        let mut names = ShaderNames::default();
        for i in items {
            if let ast::Item::Shader(x) = i {
                names
                    .items
                    .entry(x.name.name.clone())
                    .or_default()
                    .push((x.span.start, x.name.span));
            }
        }
        for spans in names.items.values_mut() {
            spans.sort_by_key(|(start, _)| *start);
        }
        names
    }
}

/// The MetaSL 1.2 `bsdf` methods a MetaSL 1.0 `brdf` block cannot have.
const LATER_BSDF_METHODS: [&str; 2] = ["eval", "sample"];

/// The spelling of a shader kind.
fn kind_name(kind: ShaderKind) -> &'static str {
    match kind {
        ShaderKind::Shader => "shader",
        ShaderKind::Bsdf => "bsdf",
        ShaderKind::Technique => "technique",
        ShaderKind::Brdf => "brdf",
    }
}

/// The base of `s`, if it names one: `Ok(None)` without a base, `Err(())` after an error (unknown
/// base, declared later, of another kind).
pub(crate) fn base_of(
    cx: &mut Ctx,
    s: &ast::ShaderDef,
    kind: ShaderKind,
    names: &ShaderNames,
) -> Result<Option<ShaderId>, ()> {
    let Some(base) = &s.base else {
        return Ok(None);
    };
    if let Some(&id) = names.declared.get(&base.name) {
        let b = &cx.module.shaders[id.index()];
        if b.kind != kind {
            let (bk, bspan) = (kind_name(b.kind), b.span);
            cx.error(
                Diagnostic::error(
                    format!(
                        "`{}` is a {bk}, so the {} `{}` cannot derive from it",
                        base.name,
                        kind_name(kind),
                        s.name.name
                    ),
                    base.span,
                )
                .with_span_label(format!("a {bk}"))
                .with_label(bspan, "declared here")
                .with_note("a shader derives from a shader, a bsdf from a bsdf, and so on"),
            );
            return Err(());
        }
        return Ok(Some(id));
    }
    let mut d = Diagnostic::error(format!("unknown base shader `{}`", base.name), base.span)
        .with_span_label("no shader of this name is declared before");
    if let Some(s) = cx
        .may_suggest()
        .then(|| {
            suggest(
                &base.name,
                cx.module.shaders.iter().map(|x| x.name.as_str()),
            )
        })
        .flatten()
    {
        d = d.with_note(format!("did you mean `{s}`?"));
    }
    let later = names.items.get(&base.name).and_then(|spans| {
        let i = spans.partition_point(|(start, _)| *start <= s.span.start);
        spans.get(i).map(|(_, name)| *name)
    });
    if base.name == s.name.name {
        d = d.with_note("a shader cannot derive from itself");
    } else if let Some(later) = later {
        d = d.with_label(later, "declared later here").with_note(
            "a base shader must be declared (or imported) before the shaders derived from it",
        );
    } else if cx.module.shaders.is_empty() {
        d = d.with_note(format!(
            "no shader is declared before `{}`; declare the base first or `#import` the file that declares it",
            s.name.name
        ));
    } else {
        // At most a few names: a note per error that listed every shader would make a file of
        // many such errors print a quadratic amount.
        const LISTED: usize = 8;
        let shaders = &cx.module.shaders;
        let mut list: Vec<String> = shaders
            .iter()
            .take(LISTED)
            .map(|x| format!("`{}`", x.name))
            .collect();
        if shaders.len() > LISTED {
            list.push(format!("{} more", shaders.len() - LISTED));
        }
        d = d.with_note(format!(
            "the shaders declared before `{}` are {}",
            s.name.name,
            list.join(", ")
        ));
    }
    cx.error(d);
    Err(())
}

/// The one error for a `brdf` block that declares a method only MetaSL 1.2's `bsdf` has; `true`
/// when it was reported (the block is then not analysed further, so nothing cascades from it).
pub(crate) fn later_bsdf_method(cx: &mut Ctx, s: &ast::ShaderDef) -> bool {
    if s.kind != ast::ShaderKind::Brdf {
        return false;
    }
    let found = s.members.iter().find_map(|m| match m {
        ast::ShaderMember::Method(f) if LATER_BSDF_METHODS.contains(&f.name.name.as_str()) => {
            Some(&f.name)
        }
        _ => None,
    });
    let Some(name) = found else {
        return false;
    };
    cx.error(
        Diagnostic::error(
            format!(
                "`brdf` block `{}` declares the method `{}`, which only a MetaSL 1.2 `bsdf` has",
                s.name.name, name.name
            ),
            name.span,
        )
        .with_span_label("a `bsdf` method of MetaSL 1.2")
        .with_note(format!(
            "write `bsdf {} {{ ... }};` for a BSDF with `eval`/`sample` methods; a MetaSL 1.0 `brdf` block names a host BRDF through an output `Brdf name {{ brdf_type(\"...\"); }};`",
            s.name.name
        )),
    );
    true
}

/// The shader's annotations and its `shader_type`: the base's annotations whose names the shader
/// does not annotate again, then its own; the type is its own `shader_type`, else the base's.
pub(crate) fn shader_annotations(
    cx: &mut Ctx,
    s: &ast::ShaderDef,
    base: Option<ShaderId>,
) -> (Vec<Annotation>, ShaderType) {
    let own = annotations(cx, &s.annotations);
    let (mut out, mut shader_type) = match base {
        Some(b) => {
            let b = &cx.module.shaders[b.index()];
            let kept: Vec<Annotation> = b
                .annotations
                .iter()
                .filter(|a| !own.iter().any(|o| o.name == a.name))
                .cloned()
                .collect();
            (kept, b.shader_type)
        }
        None => (Vec::new(), ShaderType::Surface),
    };
    for a in own.iter().filter(|a| a.name == "shader_type") {
        match a.args.as_slice() {
            [ConstValue::String(t)] => match ShaderType::from_name(t) {
                Some(t) => shader_type = t,
                None => cx.error(
                    Diagnostic::error(format!("unknown shader type \"{t}\""), a.span)
                        .with_span_label("not a shader type")
                        .with_note(shader_type_list()),
                ),
            },
            _ => cx.error(
                Diagnostic::error("`shader_type` takes one string", a.span)
                    .with_span_label("write e.g. `shader_type(\"light\")`")
                    .with_note(shader_type_list()),
            ),
        }
    }
    out.extend(own);
    (out, shader_type)
}

fn shader_type_list() -> String {
    let names: Vec<String> = ShaderType::ALL
        .iter()
        .map(|t| format!("\"{}\"", t.name()))
        .collect();
    format!(
        "a shader type is one of {} (the default is \"surface\")",
        names.join(", ")
    )
}

/// Declares the types written in the shader's body in `cx.shader_scopes[sid]`, which starts as a
/// copy of the base's scope. Call with the scope entered ([`enter`]) so that a type may use the
/// shader's earlier types; each new name is made visible at once.
pub(crate) fn declare_scope(cx: &mut Ctx, sid: ShaderId, s: &ast::ShaderDef) {
    let first_struct = cx.module.structs.len();
    for m in &s.members {
        match m {
            ast::ShaderMember::Struct(st) => {
                if !new_type_name(cx, &st.name) {
                    continue;
                }
                let id = StructId(cx.module.structs.len() as u32);
                cx.module.structs.push(StructDef {
                    name: st.name.name.clone(),
                    fields: Vec::new(),
                    span: st.span,
                });
                add_type(cx, sid, &st.name, Type::Struct(id));
                let fields = struct_fields(cx, &st.fields);
                cx.module.structs[id.index()].fields = fields;
            }
            ast::ShaderMember::Enum(e) => {
                if !new_type_name(cx, &e.name) {
                    continue;
                }
                let id = EnumId(cx.module.enums.len() as u32);
                cx.module.enums.push(EnumDef {
                    name: e.name.name.clone(),
                    variants: Vec::new(),
                    span: e.span,
                });
                add_type(cx, sid, &e.name, Type::Enum(id));
                let mut next: i64 = 0;
                for (v, value) in &e.variants {
                    if let Some(value) = value {
                        match crate::consts::fold_int(value, cx) {
                            Some(n) if i32::try_from(n).is_ok() => next = n,
                            _ => cx.error(
                                Diagnostic::error(
                                    "enum value must be an integer constant",
                                    value.span,
                                )
                                .with_span_label("not an int constant"),
                            ),
                        }
                    }
                    if let Some(prev) = global_name_taken(cx, &v.name) {
                        duplicate(cx, "name", v, prev);
                    } else {
                        let val = next as i32;
                        let entry = (GlobalName::EnumValue(id, val), v.span);
                        cx.globals.insert(v.name.clone(), entry.clone());
                        cx.shader_scopes[sid.index()]
                            .names
                            .push((v.name.clone(), entry));
                        cx.module.enums[id.index()]
                            .variants
                            .push((v.name.clone(), val));
                    }
                    next += 1;
                }
            }
            ast::ShaderMember::Typedef(t) => {
                if !new_type_name(cx, &t.name) {
                    continue;
                }
                if let Some(ty) = cx.resolve_type(&t.ty, &t.dims, false) {
                    add_type(cx, sid, &t.name, ty);
                }
            }
            ast::ShaderMember::Var(..) | ast::ShaderMember::Method(_) => {}
        }
    }
    super::check_structs(cx, first_struct);
}

/// Whether `name` may name a new type of the shader (reports why not).
fn new_type_name(cx: &mut Ctx, name: &ast::Ident) -> bool {
    if builtin_type(&name.name).is_some() {
        cx.error(
            Diagnostic::error(format!("`{}` is a built-in type", name.name), name.span)
                .with_span_label("choose another name"),
        );
        return false;
    }
    // Global names and the shader's (and its bases') own names, which are entered in `cx` now;
    // the built-in `Ray`, which an earlier shader's use may have added, a shader's type may hide.
    let builtin_ray = cx
        .builtin_ray
        .as_ref()
        .is_some_and(|(t, _)| cx.types.get(&name.name).is_some_and(|(u, _)| u == t));
    if let Some(prev) = global_name_taken(cx, &name.name).filter(|_| !builtin_ray) {
        duplicate(cx, "type", name, prev);
        return false;
    }
    true
}

fn add_type(cx: &mut Ctx, sid: ShaderId, name: &ast::Ident, ty: Type) {
    let entry = (ty, name.span);
    cx.types.insert(name.name.clone(), entry.clone());
    cx.shader_scopes[sid.index()]
        .types
        .push((name.name.clone(), entry));
}

/// Makes the shader's own types and enumerators visible (they never collide with a global name:
/// [`declare_scope`] refuses those).
pub(crate) fn enter(cx: &mut Ctx, sid: ShaderId) {
    let scope: &ShaderScope = &cx.shader_scopes[sid.index()];
    for (n, e) in &scope.types {
        cx.types.insert(n.clone(), e.clone());
    }
    for (n, e) in &scope.names {
        cx.globals.insert(n.clone(), e.clone());
    }
}

/// Hides what [`enter`] made visible.
pub(crate) fn leave(cx: &mut Ctx, sid: ShaderId) {
    let scope = &cx.shader_scopes[sid.index()];
    for (n, _) in &scope.types {
        cx.types.remove(n);
        // The one global type a shader's type may hide: the built-in `Ray`, added on first use
        // (perhaps after the shader's scope was declared).
        if n == crate::context::RAY
            && let Some(ray) = &cx.builtin_ray
        {
            cx.types.insert(n.clone(), ray.clone());
        }
    }
    for (n, _) in &scope.names {
        cx.globals.remove(n);
    }
}

/// Whether a declaration's type is the opaque `Brdf` (unless a user type of that name hides it).
pub(crate) fn is_brdf(cx: &Ctx, ty: &ast::TypeExpr) -> bool {
    ty.name.name == "Brdf" && !cx.types.contains_key("Brdf")
}

/// A `Brdf` output: only an output, not an array, no default, with `brdf_type("name")`.
pub(crate) fn brdf_output(cx: &mut Ctx, role: VarRole, d: &ast::Declarator) -> Option<BrdfOutput> {
    let name = &d.name;
    let fail = |cx: &mut Ctx, msg: String, label: &str| {
        cx.error(
            Diagnostic::error(msg, name.span)
                .with_span_label(label.to_string())
                .with_note(
                    "`Brdf` is opaque: it names a host BRDF through `brdf_type(\"...\")`, and no method reads or writes it; write e.g. `output: Brdf result { brdf_type(\"phong\"); };`",
                ),
        );
        None
    };
    if role != VarRole::Output {
        return fail(
            cx,
            format!("`{}` cannot have type `Brdf` here", name.name),
            "`Brdf` is an output type only",
        );
    }
    if !d.dims.is_empty() || d.init.is_some() {
        return fail(
            cx,
            format!(
                "the `Brdf` output `{}` cannot be an array or have a default",
                name.name
            ),
            "a single `Brdf`",
        );
    }
    let anns = annotations(cx, &d.annotations);
    let ty = anns
        .iter()
        .find(|a| a.name == "brdf_type")
        .map(|a| a.args.clone());
    match ty.as_deref() {
        Some([ConstValue::String(t)]) => Some(BrdfOutput {
            name: name.name.clone(),
            brdf_type: t.clone(),
            annotations: anns,
            span: d.span,
        }),
        Some(_) => fail(
            cx,
            format!("`brdf_type` of `{}` takes one string", name.name),
            "write e.g. `brdf_type(\"phong\")`",
        ),
        None => fail(
            cx,
            format!(
                "the `Brdf` output `{}` needs a `brdf_type` annotation",
                name.name
            ),
            "which host BRDF?",
        ),
    }
}

/// A method with its resolved signature.
pub(crate) struct ResolvedMethod<'p> {
    pub def: &'p ast::FunctionDef,
    /// Its index in the methods given to [`resolve_methods`].
    pub index: usize,
    /// The index of the inherited method whose place it takes (itself, or the one it overrides).
    pub slot: Option<usize>,
    pub ret: Type,
    pub params: Vec<(Type, ParamMode, String)>,
}

/// Resolves the signatures of `methods` (the first `inherited` of them are the base's) and applies
/// overriding: a method of the shader with an inherited method's name and parameter types (and
/// modes) takes that method's place. What fails to resolve is reported and left out.
pub(crate) fn resolve_methods<'p>(
    cx: &mut Ctx,
    methods: &[&'p ast::FunctionDef],
    inherited: usize,
    base: Option<&Shader>,
) -> Vec<ResolvedMethod<'p>> {
    let base_name = base.map(|b| b.name.clone()).unwrap_or_default();
    let mut out: Vec<ResolvedMethod<'p>> = Vec::new();
    // How many of `out` are the base's (they come first).
    let mut kept_inherited = 0;
    for (i, f) in methods.iter().enumerate() {
        let Some(ret) = cx.resolve_type(&f.ret, &[], false) else {
            continue;
        };
        let Some(params) = super::resolve_params(cx, f) else {
            continue;
        };
        let m = ResolvedMethod {
            def: f,
            index: i,
            slot: (i < inherited).then_some(i),
            ret,
            params,
        };
        if i >= inherited {
            let same = |o: &ResolvedMethod<'_>| {
                o.def.name.name == f.name.name
                    && o.params
                        .iter()
                        .map(|(t, m, _)| (t, m))
                        .eq(m.params.iter().map(|(t, m, _)| (t, m)))
            };
            let overridden = out[..kept_inherited].iter().position(same);
            if let Some(j) = overridden {
                if out[j].ret != m.ret {
                    let (was, now) = (cx.type_name(&out[j].ret), cx.type_name(&m.ret));
                    let base_span = out[j].def.name.span;
                    cx.error(
                        Diagnostic::error(
                            format!(
                                "`{}` overrides the method of base shader `{base_name}` but returns `{now}`, not `{was}`",
                                f.name.name
                            ),
                            f.name.span,
                        )
                        .with_span_label(format!("returns `{now}`"))
                        .with_label(base_span, format!("returns `{was}`"))
                        .with_note("an overriding method has its base method's parameter and return types"),
                    );
                    continue;
                }
                out[j] = ResolvedMethod {
                    slot: out[j].slot,
                    ..m
                };
                continue;
            }
        }
        kept_inherited += usize::from(i < inherited);
        out.push(m);
    }
    out
}

/// The error for a variable declared again: by the shader's base, or by the shader itself.
pub(crate) fn duplicate_var(cx: &mut Ctx, name: &ast::Ident, previous: Span, base: Option<&str>) {
    match base {
        Some(b) => cx.error(
            Diagnostic::error(
                format!("`{}` is already declared by base shader `{b}`", name.name),
                name.span,
            )
            .with_span_label("declared again here")
            .with_label(previous, format!("declared in `{b}` here"))
            .with_note("a derived shader inherits its base's inputs, outputs and members; choose another name"),
        ),
        None => duplicate(cx, "shader variable", name, previous),
    }
}

/// Where a shader variable is declared: what [`declare_var`] needs of the declaration around it.
pub(super) struct VarSite<'a, 'p> {
    pub(super) shader_name: &'a str,
    pub(super) sid: ShaderId,
    pub(super) decl: &'p ast::VarDecl,
    pub(super) role: VarRole,
    /// The shader that declared the variable (this one or a base).
    pub(super) origin: ShaderId,
    /// Whether the variable is inherited.
    pub(super) from_base: bool,
    pub(super) base_name: Option<&'a str>,
    pub(super) inherited: &'a Declared<'p>,
}

/// Declares one declarator `d` of a shader variable declaration: its type (an unsized input array keeps
/// its type, another unsized array takes its default's size), the checks of its role, and its default
/// (an `Init` function queued for lowering, folded when constant); `Brdf` outputs go to the shader's
/// `brdf_outputs`.
pub(super) fn declare_var<'p>(
    cx: &mut Ctx,
    site: VarSite<'_, 'p>,
    d: &'p ast::Declarator,
    var_spans: &mut HashMap<String, Span>,
    shader: &mut Shader,
    work: &mut Vec<Work<'p>>,
) {
    let VarSite {
        shader_name,
        sid,
        decl,
        role,
        origin,
        from_base,
        base_name,
        inherited,
    } = site;
    if is_brdf(cx, &decl.ty) {
        if let Some(prev) = var_spans.get(&d.name.name) {
            let prev = *prev;
            duplicate_var(cx, &d.name, prev, None);
        } else if let Some(out) = brdf_output(cx, role, d) {
            var_spans.insert(d.name.name.clone(), d.name.span);
            shader.brdf_outputs.push(out);
        }
        return;
    }
    let Some(mut ty) = cx.resolve_type(&decl.ty, &d.dims, true) else {
        return;
    };
    // An unsized input array (dialect section 11) keeps its type; its default,
    // if any, is a sized array. Other variables take their size from the list.
    let unsized_input = role == VarRole::Input && ty.is_unsized_array();
    let mut default_ty = None;
    if let (Type::Array(elem, None), Some(init)) = (&ty, &d.init) {
        let sized = unsized_default_size(cx, init, &d.name.name);
        let Some(n) = sized else { return };
        let sized = Type::array((**elem).clone(), Some(n));
        if unsized_input {
            default_ty = Some(sized);
        } else {
            ty = sized;
        }
    }
    if ty == Type::Void || (ty.is_unsized_array() && !unsized_input) {
        let mut diag = Diagnostic::error(
            format!(
                "shader variable `{}` cannot have type `{}`",
                d.name.name,
                cx.type_name(&ty)
            ),
            d.name.span,
        )
        .with_span_label("invalid type");
        if ty.is_unsized_array() {
            diag = diag.with_note(
                "only an input may be an unsized array (the host gives its elements): give this one a size",
            );
        }
        cx.error(diag);
        return;
    }
    if let Some(prev) = var_spans.get(&d.name.name) {
        let prev = *prev;
        let b = base_name.filter(|_| !from_base && inherited.declares(prev));
        duplicate_var(cx, &d.name, prev, b);
        return;
    }
    if role == VarRole::Output && d.init.is_some() {
        cx.error(
            Diagnostic::error(
                format!("output `{}` cannot have a default", d.name.name),
                d.name.span,
            )
            .with_span_label("outputs are written by the methods"),
        );
    }
    if role != VarRole::Input && !d.annotations.is_empty() {
        cx.error(
            Diagnostic::warning(
                format!(
                    "annotations on `{}` are ignored: only inputs carry annotations",
                    d.name.name
                ),
                d.name.span,
            )
            .with_span_label("not an input"),
        );
    }
    var_spans.insert(d.name.name.clone(), d.name.span);
    let anns = annotations(cx, &d.annotations);
    let mut var = ShaderVar {
        name: d.name.name.clone(),
        ty: ty.clone(),
        role,
        span: d.span,
        default: None,
        default_value: None,
        annotations: anns,
    };
    if let (Some(init), false) = (&d.init, role == VarRole::Output) {
        let init_ty = default_ty.unwrap_or_else(|| ty.clone());
        let id = new_function(
            cx,
            FnSig {
                name: format!("{}.{}", shader_name, d.name.name),
                params: Vec::new(),
                ret: init_ty.clone(),
                kind: FunctionKind::Init,
                span: d.span,
                defined: true,
            },
        );
        var.default = Some(id);
        cx.init_scopes.insert(id, origin);
        var.default_value = fold_default(init, &init_ty, &cx.module, cx);
        work.push(Work::Init {
            id,
            expr: init,
            ty: init_ty,
            texture_default: matches!(ty, Type::Texture(_)),
            var: Some((sid, shader.vars.len() as u32)),
        });
    }
    shader.vars.push(var);
}

/// Declares the methods of shader `sid` (`resolved`: its base's, with overrides in their places, then its
/// own) as IR functions, reporting prototypes without a body, standard-library names and duplicates, and
/// queues their bodies; `own` records each method's origin for the shaders derived from this one.
#[allow(clippy::too_many_arguments)]
pub(super) fn declare_methods<'p>(
    cx: &mut Ctx,
    sid: ShaderId,
    resolved: Vec<ResolvedMethod<'p>>,
    inherited: &Declared<'p>,
    depth: u32,
    own: &mut Declared<'p>,
    methods: &mut HashMap<String, Vec<FunctionId>>,
    shader: &mut Shader,
    work: &mut Vec<Work<'p>>,
) {
    for ResolvedMethod {
        def: f,
        index,
        slot,
        ret,
        params,
    } in resolved
    {
        let body_origin = match index < inherited.methods.len() {
            true => inherited.method_origins[index].0,
            false => sid,
        };
        let slot_depth = slot.map_or(depth, |j| inherited.method_origins[j].1);
        own.methods.push(f);
        own.method_origins.push((body_origin, slot_depth));
        if f.body.is_none() {
            cx.error(
                Diagnostic::error(
                    format!("method `{}` needs a body", f.name.name),
                    f.name.span,
                )
                .with_span_label("prototype without definition"),
            );
            continue;
        }
        if Builtin::from_name(&f.name.name).is_some() {
            cx.error(
                Diagnostic::error(
                    format!(
                        "`{}` is a standard-library function and cannot be redefined",
                        f.name.name
                    ),
                    f.name.span,
                )
                .with_span_label("choose another name"),
            );
            continue;
        }
        let entry = methods.entry(f.name.name.clone()).or_default();
        if let Some(prev) = entry.iter().find(|id| {
            cx.sigs[id.index()]
                .params
                .iter()
                .map(|(t, m, _)| (t, m))
                .eq(params.iter().map(|(t, m, _)| (t, m)))
        }) {
            let prev_span = cx.sigs[prev.index()].span;
            cx.error(
                Diagnostic::error(
                    format!("method `{}` is defined twice", f.name.name),
                    f.name.span,
                )
                .with_span_label("defined again here")
                .with_label(prev_span, "first defined here"),
            );
            continue;
        }
        let id = new_function(
            cx,
            FnSig {
                name: f.name.name.clone(),
                params,
                ret,
                kind: FunctionKind::Method(sid),
                span: f.name.span,
                defined: true,
            },
        );
        methods.entry(f.name.name.clone()).or_default().push(id);
        cx.method_slot_depth.insert(id, slot_depth);
        shader.methods.push(id);
        work.push(Work::Method {
            id,
            shader: sid,
            def: f,
            origin: body_origin,
        });
    }
}
