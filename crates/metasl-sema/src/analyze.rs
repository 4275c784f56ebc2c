//! The global pass: declarations of all files in dependency order, then bodies, then function order.
//!
//! 1. Types: structs, enums (values folded), typedefs; struct fields; recursive structs rejected.
//! 2. Global `const`s, function signatures (prototypes merged with definitions), shaders and their
//!    variables and method signatures.
//! 3. Bodies: every function, method, const initialiser and variable default ([`crate::body`]).
//! 4. Call graph: recursion is an error; functions are ordered callees first, as the IR requires.
//! 5. [`metasl_ir::validate`]: a failure is an internal error.

use crate::body::{FnLower, Work};
use crate::consts::{fold_int, fold_value};
use crate::context::{Ctx, EVAL_FUNCTION, FnSig, GlobalName, Options, is_reserved_global};
use crate::types::builtin_type;
use metasl_diagnostics::{Diagnostic, Span, has_errors};
use metasl_ir::limits::{
    MAX_CALL_DEPTH, MAX_CALL_STORAGE_SLOTS, MAX_INHERITED_TOKENS, MAX_VALUE_SLOTS,
};
use metasl_ir::validate::slot_count;
use metasl_ir::{
    Annotation, Builtin, EnumDef, EnumId, Expr, Field, FunctionId, FunctionKind, GlobalConst,
    GlobalId, Module, ParamMode, Shader, ShaderId, ShaderKind, StructDef, StructId, Type, VarRole,
};
use metasl_syntax::{Program, ast};
use std::collections::{HashMap, HashSet};

mod shaders;

fn annotations(cx: &mut Ctx, anns: &[ast::Annotation]) -> Vec<Annotation> {
    let mut out = Vec::new();
    for a in anns {
        let mut args = Vec::new();
        for e in &a.args {
            match fold_value(e, cx) {
                Some(v) => args.push(v),
                None => cx.error(
                    Diagnostic::error(
                        format!("argument of annotation `{}` is not a constant", a.name.name),
                        e.span,
                    )
                    .with_span_label(
                        "annotation arguments must be literals or constructors of literals",
                    ),
                ),
            }
        }
        out.push(Annotation {
            name: a.name.name.clone(),
            args,
            span: a.span,
        });
    }
    out
}

pub(crate) fn run(
    program: &Program,
    eval: Option<&ast::Expr>,
    options: &Options,
) -> (Option<Module>, Option<FunctionId>, Vec<Diagnostic>) {
    let (module, eval, mut diags) = run_unsorted(program, eval, options);
    // Declarations are checked before bodies; authors read diagnostics top to bottom.
    diags.sort_by_key(|d| d.span.map(|s| (s.file, s.start)));
    // A derived shader lowers its own copies of its base's methods and defaults: what they report
    // is reported once.
    let mut seen = HashSet::new();
    diags.retain(|d| seen.insert((d.span, d.severity, d.message.clone())));
    (module, eval, diags)
}

fn run_unsorted(
    program: &Program,
    eval: Option<&ast::Expr>,
    options: &Options,
) -> (Option<Module>, Option<FunctionId>, Vec<Diagnostic>) {
    let mut cx = Ctx {
        diags: Vec::new(),
        module: Module::default(),
        options: options.clone(),
        types: HashMap::new(),
        globals: HashMap::new(),
        functions: HashMap::new(),
        sigs: Vec::new(),
        bodies: Vec::new(),
        methods: Vec::new(),
        shader_depth: Vec::new(),
        builtin_ray: None,
        method_slot_depth: HashMap::new(),
        const_ints: HashMap::new(),
        shader_scopes: Vec::new(),
        init_scopes: HashMap::new(),
    };
    let items: Vec<&ast::Item> = program
        .files
        .iter()
        .flat_map(|f| f.ast.items.iter())
        .collect();
    let mut work: Vec<Work> = Vec::new();

    declare_types(&mut cx, &items);
    declare_globals(&mut cx, &items, &mut work);
    declare_functions(&mut cx, &items, &mut work);
    declare_shaders(&mut cx, &items, &mut work);
    let eval_id = eval.map(|e| {
        let id = new_function(
            &mut cx,
            FnSig {
                name: EVAL_FUNCTION.into(),
                params: Vec::new(),
                ret: Type::Void,
                kind: FunctionKind::Global,
                span: e.span,
                defined: true,
            },
        );
        work.push(Work::Eval { id, expr: e });
        id
    });

    for w in work {
        let id = w.id();
        // A shader's methods and defaults see the types declared in its body.
        let scope = match &w {
            // An inherited body, in the scope of the shader that declared it.
            Work::Method { origin, .. } => Some(*origin),
            _ => cx.init_scopes.get(&id).copied(),
        };
        if let Some(s) = scope {
            shaders::enter(&mut cx, s);
        }
        let f = FnLower::lower(&mut cx, w);
        if let Some(s) = scope {
            shaders::leave(&mut cx, s);
        }
        cx.bodies[id.index()] = f;
    }
    if has_errors(&cx.diags) {
        return (None, None, cx.diags);
    }
    check_outputs_written(&mut cx);
    let Some(order) = order_functions(&mut cx) else {
        return (None, None, cx.diags);
    };
    let mut new_id = vec![FunctionId(0); cx.bodies.len()];
    for (new, old) in order.iter().enumerate() {
        new_id[old.index()] = FunctionId(new as u32);
    }
    let mut bodies = std::mem::take(&mut cx.bodies);
    for old in &order {
        let Some(mut f) = bodies[old.index()].take() else {
            continue;
        };
        for node in &mut f.exprs {
            if let Expr::Call { func, .. } = &mut node.kind {
                *func = new_id[func.index()];
            }
        }
        cx.module.functions.push(f);
    }
    for g in &mut cx.module.globals {
        g.init = new_id[g.init.index()];
    }
    for s in &mut cx.module.shaders {
        for m in &mut s.methods {
            *m = new_id[m.index()];
        }
        for v in &mut s.vars {
            if let Some(d) = &mut v.default {
                *d = new_id[d.index()];
            }
        }
    }
    let eval_id = eval_id.map(|e| new_id[e.index()]);
    if let Err(e) = metasl_ir::validate(&cx.module) {
        let span = program
            .files
            .last()
            .map(|f| Span::new(f.id, 0..0))
            .unwrap_or_default();
        cx.diags.push(
            Diagnostic::error(
                format!("internal compiler error: the typed IR failed validation: {e}"),
                span,
            )
            .with_note(
                "this is a bug in metasl; please report it with the source that triggers it",
            ),
        );
        return (None, None, cx.diags);
    }
    (Some(cx.module), eval_id, cx.diags)
}

pub(crate) fn new_function(cx: &mut Ctx, sig: FnSig) -> FunctionId {
    cx.sigs.push(sig);
    cx.bodies.push(None);
    FunctionId(cx.sigs.len() as u32 - 1)
}

fn duplicate(cx: &mut Ctx, what: &str, name: &ast::Ident, previous: Span) {
    cx.error(
        Diagnostic::error(
            format!("duplicate declaration of {what} `{}`", name.name),
            name.span,
        )
        .with_span_label("declared again here")
        .with_label(previous, "first declared here"),
    );
}

fn global_name_taken(cx: &Ctx, name: &str) -> Option<Span> {
    cx.types
        .get(name)
        .map(|(_, s)| *s)
        .or_else(|| cx.globals.get(name).map(|(_, s)| *s))
        .or_else(|| {
            cx.functions
                .get(name)
                .and_then(|ids| ids.first())
                .map(|id| cx.sigs[id.index()].span)
        })
}

fn declare_types(cx: &mut Ctx, items: &[&ast::Item]) {
    // The built-in `Ray` goes before the structs whose fields use it (the IR declares a struct before
    // its users), unless the program declares its own `Ray`.
    let declares = |i: &&ast::Item, n: &str| match i {
        ast::Item::Struct(s) => s.name.name == n,
        ast::Item::Enum(e) => e.name.name == n,
        ast::Item::Typedef(t) => t.name.name == n,
        _ => false,
    };
    let ray_field = |i: &&ast::Item| matches!(i, ast::Item::Struct(s) if s.fields.iter().any(|f| f.ty.name.name == crate::context::RAY));
    if !items.iter().any(|i| declares(i, crate::context::RAY)) && items.iter().any(ray_field) {
        let span = items
            .iter()
            .find_map(|i| match i {
                ast::Item::Struct(s) if ray_field(i) => Some(s.span),
                _ => None,
            })
            .unwrap_or_default();
        cx.type_named(crate::context::RAY, span);
    }
    // Names first, so fields may use structs declared later in the file.
    let mut struct_defs = Vec::new();
    for item in items {
        match item {
            ast::Item::Struct(s) => {
                if let Some(prev) = global_name_taken(cx, &s.name.name) {
                    duplicate(cx, "type", &s.name, prev);
                    continue;
                }
                if builtin_type(&s.name.name).is_some() {
                    cx.error(
                        Diagnostic::error(
                            format!("`{}` is a built-in type", s.name.name),
                            s.name.span,
                        )
                        .with_span_label("choose another name"),
                    );
                    continue;
                }
                let id = StructId(cx.module.structs.len() as u32);
                cx.module.structs.push(StructDef {
                    name: s.name.name.clone(),
                    fields: Vec::new(),
                    span: s.span,
                });
                cx.types
                    .insert(s.name.name.clone(), (Type::Struct(id), s.name.span));
                struct_defs.push((id, s));
            }
            ast::Item::Enum(e) => {
                if let Some(prev) = global_name_taken(cx, &e.name.name) {
                    duplicate(cx, "type", &e.name, prev);
                    continue;
                }
                let id = EnumId(cx.module.enums.len() as u32);
                cx.types
                    .insert(e.name.name.clone(), (Type::Enum(id), e.name.span));
                let mut next: i64 = 0;
                let mut variants = Vec::new();
                for (v, value) in &e.variants {
                    if let Some(value) = value {
                        match fold_int(value, cx) {
                            Some(n) if i32::try_from(n).is_ok() => next = n,
                            _ => {
                                cx.error(
                                    Diagnostic::error(
                                        "enum value must be an integer constant",
                                        value.span,
                                    )
                                    .with_span_label("not an int constant"),
                                );
                            }
                        }
                    }
                    if let Some(prev) = global_name_taken(cx, &v.name) {
                        duplicate(cx, "name", v, prev);
                    } else {
                        let val = next as i32;
                        cx.globals
                            .insert(v.name.clone(), (GlobalName::EnumValue(id, val), v.span));
                        variants.push((v.name.clone(), val));
                    }
                    next += 1;
                }
                cx.module.enums.push(EnumDef {
                    name: e.name.name.clone(),
                    variants,
                    span: e.span,
                });
            }
            ast::Item::Typedef(t) => {
                if let Some(prev) = global_name_taken(cx, &t.name.name) {
                    duplicate(cx, "type", &t.name, prev);
                    continue;
                }
                if let Some(ty) = cx.resolve_type(&t.ty, &t.dims, false) {
                    cx.types.insert(t.name.name.clone(), (ty, t.name.span));
                }
            }
            _ => {}
        }
    }
    for (id, s) in struct_defs {
        let fields = struct_fields(cx, &s.fields);
        cx.module.structs[id.index()].fields = fields;
    }
    check_structs(cx, 0);
}

/// Refuses the structs from `first` on that contain themselves or are too large (clearing their
/// fields, so later checks see finite sizes).
fn check_structs(cx: &mut Ctx, first: usize) {
    // A struct that contains itself (directly or through others) has no finite size.
    let n = cx.module.structs.len();
    for start in first..n {
        let mut stack = vec![StructId(start as u32)];
        let mut seen = vec![false; n];
        while let Some(s) = stack.pop() {
            for f in &cx.module.structs[s.index()].fields {
                let mut t = &f.ty;
                while let Type::Array(e, _) = t {
                    t = e;
                }
                if let Type::Struct(inner) = t {
                    if inner.index() == start {
                        let def = &cx.module.structs[start];
                        let (name, span) = (def.name.clone(), def.span);
                        cx.error(
                            Diagnostic::error(format!("struct `{name}` contains itself"), span)
                                .with_span_label("recursive struct")
                                .with_note("a struct cannot contain a value of its own type"),
                        );
                        cx.module.structs[start].fields.clear();
                        stack.clear();
                        break;
                    }
                    if !seen[inner.index()] {
                        seen[inner.index()] = true;
                        stack.push(*inner);
                    }
                }
            }
        }
    }
    // Now that no struct contains itself, every struct has a size: one past the limit no engine holds.
    for i in first..n {
        let slots = slot_count(&cx.module, &Type::Struct(StructId(i as u32)));
        if slots > MAX_VALUE_SLOTS {
            let def = &cx.module.structs[i];
            let (name, span) = (def.name.clone(), def.span);
            cx.error(
                Diagnostic::error(
                    format!(
                        "struct `{name}` is too large: {slots} scalar values (the limit is {MAX_VALUE_SLOTS})"
                    ),
                    span,
                )
                .with_span_label("too large")
                .with_note("a value may hold at most this many floats, ints or bools"),
            );
            cx.module.structs[i].fields.clear();
        }
    }
}

fn declare_globals<'p>(cx: &mut Ctx, items: &[&'p ast::Item], work: &mut Vec<Work<'p>>) {
    for item in items {
        let ast::Item::Var(decl) = item else { continue };
        if !decl.is_const {
            cx.error(
                Diagnostic::error("global variables must be `const`", decl.span)
                    .with_span_label("not `const`")
                    .with_note("shader parameters are declared as `input:` of a shader"),
            );
            continue;
        }
        for d in &decl.declarators {
            let Some(mut ty) = cx.resolve_type(&decl.ty, &d.dims, true) else {
                continue;
            };
            let Some(init) = &d.init else {
                cx.error(
                    Diagnostic::error(
                        format!("constant `{}` needs a value", d.name.name),
                        d.name.span,
                    )
                    .with_span_label("add `= value`"),
                );
                continue;
            };
            if let (Type::Array(elem, None), ast::ExprKind::InitList(items)) = (&ty, &init.kind) {
                ty = Type::array((**elem).clone(), Some(items.len() as u32));
            }
            if ty.is_unsized_array() {
                cx.error(
                    Diagnostic::error("an array needs a size here", d.name.span)
                        .with_span_label("give a size or an initialiser list"),
                );
                continue;
            }
            if ty == Type::Void || matches!(ty, Type::Texture(_)) {
                cx.error(
                    Diagnostic::error(
                        format!("a constant cannot have type `{}`", cx.type_name(&ty)),
                        d.name.span,
                    )
                    .with_span_label("invalid constant type"),
                );
                continue;
            }
            if let Some(prev) = global_name_taken(cx, &d.name.name) {
                duplicate(cx, "name", &d.name, prev);
                continue;
            }
            if is_reserved_global(&d.name.name) {
                cx.error(
                    Diagnostic::error(format!("`{}` is a built-in name", d.name.name), d.name.span)
                        .with_span_label("choose another name"),
                );
                continue;
            }
            if ty == Type::INT
                && let Some(v) = fold_int(init, cx)
            {
                cx.const_ints.insert(d.name.name.clone(), v);
            }
            let gid = GlobalId(cx.module.globals.len() as u32);
            let init_fn = new_function(
                cx,
                FnSig {
                    name: d.name.name.clone(),
                    params: Vec::new(),
                    ret: ty.clone(),
                    kind: FunctionKind::Init,
                    span: d.span,
                    defined: true,
                },
            );
            cx.module.globals.push(GlobalConst {
                name: d.name.name.clone(),
                ty: ty.clone(),
                init: init_fn,
                span: d.span,
            });
            cx.globals.insert(
                d.name.name.clone(),
                (GlobalName::Const(gid, ty.clone()), d.name.span),
            );
            work.push(Work::Init {
                id: init_fn,
                expr: init,
                ty,
                texture_default: false,
                var: None,
            });
        }
    }
}

fn resolve_params(cx: &mut Ctx, f: &ast::FunctionDef) -> Option<Vec<(Type, ParamMode, String)>> {
    let mut params = Vec::new();
    let mut ok = true;
    for p in &f.params {
        let Some(ty) = cx.resolve_type(&p.ty, &p.dims, true) else {
            ok = false;
            continue;
        };
        if ty == Type::Void {
            cx.error(
                Diagnostic::error("parameter of type `void`", p.span)
                    .with_span_label("parameters need a value type"),
            );
            ok = false;
            continue;
        }
        let mode = match p.mode {
            ast::ParamMode::In => ParamMode::In,
            ast::ParamMode::Out => ParamMode::Out,
            ast::ParamMode::InOut => ParamMode::InOut,
        };
        if mode != ParamMode::In && ty.is_unsized_array() {
            cx.error(
                Diagnostic::error("an unsized array parameter must be `in`", p.span)
                    .with_span_label("`out`/`inout` arrays need a size"),
            );
            ok = false;
        }
        if params
            .iter()
            .any(|(_, _, n): &(Type, ParamMode, String)| *n == p.name.name)
        {
            cx.error(
                Diagnostic::error(
                    format!("duplicate parameter `{}`", p.name.name),
                    p.name.span,
                )
                .with_span_label("already a parameter"),
            );
            ok = false;
        }
        params.push((ty, mode, p.name.name.clone()));
    }
    ok.then_some(params)
}

fn declare_functions<'p>(cx: &mut Ctx, items: &[&'p ast::Item], work: &mut Vec<Work<'p>>) {
    for item in items {
        let ast::Item::Function(f) = item else {
            continue;
        };
        let name = &f.name;
        if Builtin::from_name(&name.name).is_some() {
            cx.error(
                Diagnostic::error(
                    format!(
                        "`{}` is a standard-library function and cannot be redefined",
                        name.name
                    ),
                    name.span,
                )
                .with_span_label("choose another name"),
            );
            continue;
        }
        if builtin_type(&name.name).is_some() || cx.types.contains_key(&name.name) {
            cx.error(
                Diagnostic::error(format!("`{}` is a type name", name.name), name.span)
                    .with_span_label("choose another name"),
            );
            continue;
        }
        if let Some((_, prev)) = cx.globals.get(&name.name) {
            let prev = *prev;
            duplicate(cx, "name", name, prev);
            continue;
        }
        let Some(ret) = cx.resolve_type(&f.ret, &[], false) else {
            continue;
        };
        let Some(params) = resolve_params(cx, f) else {
            continue;
        };
        let sig = FnSig {
            name: name.name.clone(),
            params,
            ret,
            kind: FunctionKind::Global,
            span: f.name.span,
            defined: f.body.is_some(),
        };
        let existing = cx.functions.get(&name.name).cloned().unwrap_or_default();
        let same = existing.iter().copied().find(|id| {
            let s = &cx.sigs[id.index()];
            s.params
                .iter()
                .map(|(t, m, _)| (t, m))
                .eq(sig.params.iter().map(|(t, m, _)| (t, m)))
        });
        let id = match same {
            Some(id) => {
                let prev = cx.sigs[id.index()].clone();
                if prev.ret != sig.ret {
                    cx.error(
                        Diagnostic::error(
                            format!(
                                "`{}` is declared again with a different return type",
                                name.name
                            ),
                            name.span,
                        )
                        .with_span_label(format!("returns `{}` here", cx.type_name(&sig.ret)))
                        .with_label(
                            prev.span,
                            format!("returns `{}` here", cx.type_name(&prev.ret)),
                        ),
                    );
                    continue;
                }
                if prev.defined && sig.defined {
                    cx.error(
                        Diagnostic::error(
                            format!("function `{}` is defined twice", name.name),
                            name.span,
                        )
                        .with_span_label("defined again here")
                        .with_label(prev.span, "first defined here"),
                    );
                    continue;
                }
                if !sig.defined {
                    continue;
                }
                // A definition after a prototype: the definition's names and span win.
                cx.sigs[id.index()] = sig;
                id
            }
            None => {
                let id = new_function(cx, sig);
                cx.functions.entry(name.name.clone()).or_default().push(id);
                id
            }
        };
        if f.body.is_some() {
            work.push(Work::Function { id, def: f });
        }
    }
    // Prototypes never defined.
    let undefined: Vec<(String, Span)> = cx
        .sigs
        .iter()
        .filter(|s| !s.defined)
        .map(|s| (s.name.clone(), s.span))
        .collect();
    for (name, span) in undefined {
        cx.error(
            Diagnostic::error(
                format!("function `{name}` is declared but never defined"),
                span,
            )
            .with_span_label("no body anywhere")
            .with_note("MetaSL has no external functions; give it a body"),
        );
    }
}

fn declare_shaders<'p>(cx: &mut Ctx, items: &[&'p ast::Item], work: &mut Vec<Work<'p>>) {
    // Per declared shader, what a shader derived from it starts with.
    let mut declared: Vec<shaders::Declared<'p>> = Vec::new();
    let mut names = shaders::ShaderNames::new(items);
    // Tokens of inherited declarations lowered again so far (`MAX_INHERITED_TOKENS`).
    let mut inherited_tokens: u64 = 0;
    let mut inherited_too_much = false;
    for item in items {
        let ast::Item::Shader(s) = item else { continue };
        if let Some(prev) = global_name_taken(cx, &s.name.name).or_else(|| {
            names
                .declared
                .get(&s.name.name)
                .map(|id| cx.module.shaders[id.index()].span)
        }) {
            duplicate(cx, "name", &s.name, prev);
            continue;
        }
        let kind = match s.kind {
            ast::ShaderKind::Shader => ShaderKind::Shader,
            ast::ShaderKind::Bsdf => ShaderKind::Bsdf,
            ast::ShaderKind::Technique => ShaderKind::Technique,
            ast::ShaderKind::Brdf => ShaderKind::Brdf,
        };
        if shaders::later_bsdf_method(cx, s) {
            continue;
        }
        if inherited_too_much && s.base.is_some() {
            // After the one error for the bound, derived shaders are not declared.
            continue;
        }
        let Ok(base) = shaders::base_of(cx, s, kind, &names) else {
            continue;
        };
        if let Some(b) = base {
            // A derived shader lowers its base's declarations again: bound the total, so that
            // many shaders derived from a large base cannot multiply a program's size.
            let tokens = declared[b.index()].tokens;
            inherited_tokens = inherited_tokens.saturating_add(tokens);
            if inherited_tokens > MAX_INHERITED_TOKENS {
                cx.error(
                    Diagnostic::error(
                        format!(
                            "shader `{}` inherits too much: the shaders derived so far copy more than {} tokens of their bases' declarations",
                            s.name.name,
                            MAX_INHERITED_TOKENS
                        ),
                        s.name.span,
                    )
                    .with_span_label("derived here")
                    .with_note("each derived shader compiles its own copy of its base's inputs, outputs, members and methods; derive fewer shaders from large bases")
                    .with_note("the shaders derived after this one are not checked"),
                );
                inherited_too_much = true;
                continue;
            }
        }
        let sid = ShaderId(cx.module.shaders.len() as u32);
        let (shader_annotations, shader_type) = shaders::shader_annotations(cx, s, base);
        let mut shader = Shader {
            name: s.name.name.clone(),
            kind,
            vars: Vec::new(),
            methods: Vec::new(),
            annotations: shader_annotations,
            shader_type,
            base,
            brdf_outputs: Vec::new(),
            span: s.span,
        };
        // A derived shader starts with its base's declarations, lowered again as its own.
        let inherited = base
            .map(|b| declared[b.index()].clone())
            .unwrap_or_default();
        let base_name = base.map(|b| cx.module.shaders[b.index()].name.clone());
        let scope = base.map_or_else(Default::default, |b| cx.shader_scopes[b.index()].clone());
        cx.shader_scopes.push(scope);
        shaders::enter(cx, sid);
        shaders::declare_scope(cx, sid, s);
        let inherited_vars = inherited.vars.len();
        let mut own = shaders::Declared {
            tokens: inherited.tokens.saturating_add(u64::from(s.body_tokens)),
            ..Default::default()
        };
        let mut var_spans: HashMap<String, Span> = HashMap::new();
        let mut methods: HashMap<String, Vec<FunctionId>> = HashMap::new();
        let mut method_work = inherited.methods.clone();
        let depth = base.map_or(0, |b| cx.shader_depth[b.index()] + 1);
        for (mi, m) in inherited.vars.iter().copied().chain(&s.members).enumerate() {
            let from_base = mi < inherited_vars;
            match m {
                ast::ShaderMember::Var(section, decl) => {
                    let role = match section {
                        ast::Section::Input => VarRole::Input,
                        ast::Section::Output => VarRole::Output,
                        ast::Section::Member => VarRole::Member,
                    };
                    if decl.is_const && role != VarRole::Member {
                        cx.error(
                            Diagnostic::error(
                                "shader inputs and outputs cannot be `const`",
                                decl.span,
                            )
                            .with_span_label("remove `const`"),
                        );
                    }
                    own.vars.push(m);
                    // An inherited variable's default is analysed in the scope of the shader
                    // that declared it, so the types this one adds do not capture its names.
                    let origin = if from_base {
                        inherited.var_origins[mi]
                    } else {
                        sid
                    };
                    own.var_origins.push(origin);
                    for d in &decl.declarators {
                        shaders::declare_var(
                            cx,
                            shaders::VarSite {
                                shader_name: &s.name.name,
                                sid,
                                decl,
                                role,
                                origin,
                                from_base,
                                base_name: base_name.as_deref(),
                                inherited: &inherited,
                            },
                            d,
                            &mut var_spans,
                            &mut shader,
                            work,
                        );
                    }
                }
                ast::ShaderMember::Method(f) => method_work.push(f),
                ast::ShaderMember::Struct(_)
                | ast::ShaderMember::Enum(_)
                | ast::ShaderMember::Typedef(_) => {}
            }
        }
        let base_shader = base.map(|b| cx.module.shaders[b.index()].clone());
        let resolved = shaders::resolve_methods(
            cx,
            &method_work,
            inherited.methods.len(),
            base_shader.as_ref(),
        );
        shaders::declare_methods(
            cx,
            sid,
            resolved,
            &inherited,
            depth,
            &mut own,
            &mut methods,
            &mut shader,
            work,
        );
        shaders::leave(cx, sid);
        names.declared.insert(shader.name.clone(), sid);
        cx.module.shaders.push(shader);
        cx.methods.push(methods);
        cx.shader_depth.push(depth);
        declared.push(own);
    }
}

/// The fields of a struct declaration (global or declared in a shader body), with its errors:
/// initialisers, `void` fields and duplicate names.
pub(crate) fn struct_fields(cx: &mut Ctx, decls: &[ast::VarDecl]) -> Vec<Field> {
    let mut fields: Vec<Field> = Vec::new();
    for decl in decls {
        for d in &decl.declarators {
            if let Some(init) = &d.init {
                cx.error(
                    Diagnostic::error("struct fields cannot have initialisers", init.span)
                        .with_span_label("remove the initialiser"),
                );
            }
            let Some(ty) = cx.resolve_type(&decl.ty, &d.dims, false) else {
                continue;
            };
            if ty == Type::Void {
                cx.error(
                    Diagnostic::error("field of type `void`", d.name.span)
                        .with_span_label("fields need a value type"),
                );
                continue;
            }
            if fields.iter().any(|f| f.name == d.name.name) {
                cx.error(
                    Diagnostic::error(format!("duplicate field `{}`", d.name.name), d.name.span)
                        .with_span_label("already a field of this struct"),
                );
                continue;
            }
            fields.push(Field {
                name: d.name.name.clone(),
                ty,
            });
        }
    }
    fields
}

/// The length of the default of an array variable declared without a size (`T a[] = ...`): an
/// initialiser list's element count, or a sized global constant array's length. `None` after an
/// error.
fn unsized_default_size(cx: &mut Ctx, init: &ast::Expr, name: &str) -> Option<u32> {
    let n = match &init.kind {
        ast::ExprKind::InitList(items) => items.len() as u32,
        ast::ExprKind::Name(id) => match cx.globals.get(&id.name) {
            Some((GlobalName::Const(_, Type::Array(_, Some(n))), _)) => *n,
            _ => 0,
        },
        _ => 0,
    };
    if n == 0 {
        cx.error(
            Diagnostic::error(
                format!("the default of array `{name}` must give its elements"),
                init.span,
            )
            .with_span_label("not an initialiser list or a constant array")
            .with_note(
                "write `= {a, b, ...}` (or name a global `const` array), or leave the default out",
            ),
        );
        return None;
    }
    Some(n)
}

/// Warns about outputs no method ever writes (often a member meant to follow a `member:` label).
fn check_outputs_written(cx: &mut Ctx) {
    for (si, shader) in cx.module.shaders.iter().enumerate() {
        for (vi, var) in shader.vars.iter().enumerate() {
            if var.role != VarRole::Output {
                continue;
            }
            let written = shader.methods.iter().any(|m| {
                cx.bodies[m.index()]
                    .as_ref()
                    .is_some_and(|f| crate::body::writes_shader_var(f, vi as u32))
            });
            if !written && !shader.methods.is_empty() {
                let _ = si;
                cx.diags.push(
                    Diagnostic::warning(
                        format!("output `{}` is never written", var.name),
                        var.span,
                    )
                    .with_span_label("no method assigns it")
                    .with_note("declare shader members after a `member:` label"),
                );
            }
        }
    }
}

/// Orders functions callees-first; reports recursion.
fn order_functions(cx: &mut Ctx) -> Option<Vec<FunctionId>> {
    let n = cx.bodies.len();
    let callees: Vec<Vec<FunctionId>> = cx
        .bodies
        .iter()
        .map(|b| {
            let mut v: Vec<FunctionId> = b
                .iter()
                .flat_map(|f| f.exprs.iter())
                .filter_map(|e| {
                    if let Expr::Call { func, .. } = &e.kind {
                        Some(*func)
                    } else {
                        None
                    }
                })
                .collect();
            v.sort();
            v.dedup();
            v
        })
        .collect();
    // Iterative depth-first search: 0 = new, 1 = on the stack, 2 = done.
    let mut state = vec![0u8; n];
    let mut order = Vec::with_capacity(n);
    let mut reported = vec![false; n];
    let mut ok = true;
    for root in 0..n {
        if state[root] != 0 {
            continue;
        }
        let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
        state[root] = 1;
        while let Some(&mut (node, ref mut next)) = stack.last_mut() {
            if let Some(&callee) = callees[node].get(*next) {
                *next += 1;
                let c = callee.index();
                match state[c] {
                    0 => {
                        state[c] = 1;
                        stack.push((c, 0));
                    }
                    1 => {
                        // A cycle: the part of the stack from `c` to `node`.
                        let start = stack.iter().position(|&(f, _)| f == c).unwrap_or(0);
                        let cycle: Vec<usize> = stack[start..].iter().map(|&(f, _)| f).collect();
                        if !cycle.iter().any(|&f| reported[f]) {
                            let names: Vec<String> = cycle
                                .iter()
                                .chain(std::iter::once(&c))
                                .map(|&f| format!("`{}`", cx.sigs[f].name))
                                .collect();
                            let span = cx.sigs[c].span;
                            let msg = if cycle.len() == 1 {
                                format!("function `{}` calls itself", cx.sigs[c].name)
                            } else {
                                format!("recursive call cycle: {}", names.join(" -> "))
                            };
                            cx.diags.push(
                                Diagnostic::error(msg, span)
                                    .with_span_label("recursion")
                                    .with_note("MetaSL does not allow recursion (as HLSL and GLSL); use a loop"),
                            );
                            for f in cycle {
                                reported[f] = true;
                            }
                        }
                        ok = false;
                    }
                    _ => {}
                }
            } else {
                state[node] = 2;
                order.push(FunctionId(node as u32));
                stack.pop();
            }
        }
    }
    if !ok {
        return None;
    }
    // Engines inline or recurse along call chains: bound their depth so no input can exhaust a stack,
    // and what one call holds at once so no input can exhaust memory (`MAX_CALL_STORAGE_SLOTS`).
    let mut depth = vec![0usize; n];
    let mut storage = vec![0u64; n];
    for f in &order {
        let slots = call_storage(cx, *f, &storage);
        storage[f.index()] = slots;
        if slots > MAX_CALL_STORAGE_SLOTS {
            let sig = &cx.sigs[f.index()];
            cx.diags.push(
                Diagnostic::error(
                    format!(
                        "`{}` needs too much memory: {slots} scalar values in one call, with what it calls (the limit is {MAX_CALL_STORAGE_SLOTS})",
                        sig.name
                    ),
                    sig.span,
                )
                .with_span_label("too much local storage")
                .with_note("arrays in locals, array temporaries and each call's callee count"),
            );
            return None;
        }
        let d = callees[f.index()]
            .iter()
            .map(|c| depth[c.index()])
            .max()
            .map_or(1, |m| m + 1);
        depth[f.index()] = d;
        if d > MAX_CALL_DEPTH {
            let sig = &cx.sigs[f.index()];
            cx.diags.push(
                Diagnostic::error(
                    format!("call chain too deep: `{}` is {d} calls deep (the limit is {MAX_CALL_DEPTH})", sig.name),
                    sig.span,
                )
                .with_span_label("too many nested calls")
                .with_note("flatten the chain of helper functions"),
            );
            return None;
        }
    }
    Some(order)
}

/// What one call of `f` holds at once at most, in scalar slots ([`MAX_CALL_STORAGE_SLOTS`]): its
/// locals, one temporary per node of array or struct type (what an engine may copy), and what the
/// callee that holds most holds (`storage`, filled callees first): calls run one after the other, so
/// the deepest chain is what is live. Saturating.
fn call_storage(cx: &Ctx, f: FunctionId, storage: &[u64]) -> u64 {
    let Some(body) = &cx.bodies[f.index()] else {
        return 0;
    };
    let m = &cx.module;
    let mut own = 0u64;
    let mut deepest_callee = 0u64;
    for l in &body.locals {
        own = own.saturating_add(slot_count(m, &l.ty));
    }
    for e in &body.exprs {
        if let t @ (Type::Array(..) | Type::Struct(_)) = &e.ty {
            own = own.saturating_add(slot_count(m, t));
        }
        if let Expr::Call { func, .. } = &e.kind {
            deepest_callee = deepest_callee.max(storage.get(func.index()).copied().unwrap_or(0));
        }
    }
    own.saturating_add(deepest_callee)
}
