//! The instantiation plan: the language's rules for binding a shader instance's variables, computed
//! once from the IR and executed by both engines (`metasl_interp::Interpreter::instantiate` and
//! `metasl_jit::Unit::instantiate`), so the two cannot disagree on where a value comes from.
//!
//! ```text
//! Plan::new(&module)                       once per module: one ShaderPlan per shader
//!   ShaderPlan.vars[i].fallback            what variable i starts as when the host leaves it unbound
//!   ShaderPlan.vars[i].follow              default_to_state: the input follows a state variable
//!   ShaderPlan.vars[i].per_point           a default over state or earlier inputs
//!   ShaderPlan::bind(&module, inputs, &textures) -> Binding     names and types checked
//!     Binding.sources[i]                   Given / LoadTexture / Constant / Run / Zero
//!     Binding.follows                      the unbound inputs that follow the state per call
//!     Binding.refresh                      what is redone before every method call, in order
//! ```
//!
//! The engine then runs the sources in declaration order (an initialiser runs against the default
//! [`State`], a default that is a method of the shader with the instance's values so far; a texture
//! file is loaded into the instance's texture store and an error names the input), writes the values
//! into its instance, and resolves each follow with [`StateFollow::resolve`] once the values are known
//! (the index input of a per-texture-space variable is read then). Before every method call the
//! engine does the steps of [`Binding::refresh`] in order: it runs the per-point defaults against the
//! call's state (with the instance, for a default that is a method) and writes their results into
//! their inputs, and copies the followed state into the inputs that follow it ([`Follow::apply`] for
//! values; the JIT copies the same lanes as bytes).
//!
//! The rules (also in `docs/language.md`, section "Instances"):
//! - only inputs can be bound; a name that is not an input of the shader is an error, and so is a
//!   value whose type is not the input's;
//! - a texture input takes a file name (`Value::String`, loaded at instantiation) or a handle of the
//!   engine's texture store (`Value::Texture`: [`TextureHandle::UNBOUND`] or a texture of that kind
//!   in the store, anything else is an error);
//! - an unsized input array `T name[]` takes a `Value::Array` of `T`s of any length within
//!   `MAX_ARRAY_LENGTH` elements and `MAX_VALUE_SLOTS` scalars (an element of another type, or too many,
//!   is an error naming the input, and the element's index); unbound, its default's elements or none;
//! - an unbound variable starts as its default folded to a constant when the front end folded it,
//!   as its initialiser's result otherwise, and as zero without a default; a texture input's default
//!   is its file name, loaded at instantiation (an empty name leaves it unbound; a name that is not a
//!   literal or a global `const String` is left to the initialiser, which loads it when run);
//! - an unbound input annotated `default_to_state("state_var")` or
//!   `default_to_state("state_var", "index_input")` starts as its default and, before every method
//!   call, takes the first float lanes of that state variable (element `index_input`, clamped, of a
//!   per-texture-space one). Float inputs and float state variables only; other annotations of that
//!   name are ignored;
//! - an unbound input whose default reads the state (itself or through the functions it calls), or
//!   reads an earlier input that is itself per point in this binding (unbound, with such a default or
//!   following the state), is evaluated per point: before every method call, in declaration order
//!   (its default first, then its `default_to_state` follow, if it has both). Other defaults that read
//!   earlier inputs run once, at instantiation, after those inputs are set.

use crate::state::State;
use crate::value::Value;
use metasl_ir::{
    ConstValue, Expr, FunctionId, Literal, Module, PlaceRoot, Scalar, ShaderId, StateVar, Stmt,
    TextureKind, Type, VarRole,
};
use metasl_runtime::{TextureHandle, TextureStore};
use std::fmt;

/// What a shader variable starts as when the host does not bind it.
#[derive(Clone, Debug, PartialEq)]
pub enum Fallback {
    /// The zero value of its type: no default (outputs, members and inputs without one, a texture
    /// input whose default file name is empty).
    Zero,
    /// The default, folded to a constant by the front end.
    Constant(Value),
    /// The default's initialiser (an `Init` function without parameters), run once at instantiation
    /// against the default [`State`].
    Run(FunctionId),
    /// A texture input's default file, loaded at instantiation.
    TextureFile {
        /// The file name as written (resolved against the engine's texture search path).
        file: String,
        /// The input's texture kind.
        kind: TextureKind,
    },
}

/// An input annotated `default_to_state`: while the host leaves it unbound it takes the value of a
/// state variable before every method call.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StateFollow {
    /// The state variable.
    pub state: StateVar,
    /// For a per-texture-space state variable: its element count, and the shader variable (an `int`)
    /// whose value selects the element (element 0 without one).
    pub elements: Option<(u32, Option<usize>)>,
    /// The float lanes copied: the first `lanes` of the state element into the first `lanes` of the
    /// input (`float2 uv` from the `float4` texture coordinate takes two).
    pub lanes: u32,
}

/// A [`StateFollow`] of one instance with its element chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Follow {
    /// The shader variable that follows (an index into `Shader::vars`).
    pub var: usize,
    /// The state variable.
    pub state: StateVar,
    /// The element of a per-texture-space state variable (`None` for the others).
    pub element: Option<usize>,
    /// Float lanes copied from the start of the state value (element).
    pub lanes: u32,
}

/// The plan of one shader variable.
#[derive(Clone, Debug, PartialEq)]
pub struct VarPlan {
    /// Name.
    pub name: String,
    /// Type.
    pub ty: Type,
    /// Input, output or member (only inputs can be bound).
    pub role: VarRole,
    /// What it starts as when unbound.
    pub fallback: Fallback,
    /// Set for an input that follows a state variable while unbound.
    pub follow: Option<StateFollow>,
    /// Set for an input whose default reads the state or earlier inputs, so may be per point.
    pub per_point: Option<PerPointDefault>,
}

/// An input's default that reads the state or earlier inputs: evaluated per shading point while the
/// input is unbound, when it reads the state or an input that is itself per point.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PerPointDefault {
    /// The default: an `Init` function, or a method of the shader when it reads shader variables.
    pub init: FunctionId,
    /// Whether it reads state variables (itself or in a function it calls).
    pub reads_state: bool,
    /// The shader variables (earlier inputs) it reads, as indices into `Shader::vars`.
    pub reads: Vec<usize>,
}

/// One step of [`Binding::refresh`], done before every method call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Refresh<'a> {
    /// Run the default `init` against the call's state (with the instance when it is a method) and
    /// store its result in variable `var`.
    Default {
        /// The input.
        var: usize,
        /// Its default.
        init: FunctionId,
    },
    /// Copy the followed state lanes into variable `var` (a `default_to_state` input).
    Follow {
        /// The input.
        var: usize,
        /// What it follows.
        follow: &'a StateFollow,
    },
}

/// The plan of one shader: one [`VarPlan`] per `Shader::vars` entry, in declaration order.
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderPlan {
    /// The shader.
    pub shader: ShaderId,
    /// Its name.
    pub name: String,
    /// Its variables.
    pub vars: Vec<VarPlan>,
}

/// The plans of every shader of a module, indexed by [`ShaderId`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plan {
    /// One per shader.
    pub shaders: Vec<ShaderPlan>,
}

/// Where one variable of a new instance gets its value from (a step of [`Binding::sources`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Source<'a> {
    /// The host's value (its type checked).
    Given(&'a Value),
    /// A texture file to load: a name the host bound or the input's default file.
    LoadTexture {
        /// The file name.
        file: &'a str,
        /// The input's texture kind.
        kind: TextureKind,
    },
    /// The folded default.
    Constant(&'a Value),
    /// The default's initialiser to run.
    Run(FunctionId),
    /// The zero value of the type.
    Zero,
}

/// The outcome of [`ShaderPlan::bind`]: what every variable starts as and which inputs follow the
/// state.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding<'a> {
    /// One per shader variable, in declaration order.
    pub sources: Vec<Source<'a>>,
    /// The unbound inputs that follow a state variable: (variable index, its follow).
    pub follows: Vec<(usize, &'a StateFollow)>,
    /// What the engine redoes before every method call, in this order: per-point defaults and
    /// follows, in declaration order of their inputs.
    pub refresh: Vec<Refresh<'a>>,
}

/// Why the host's inputs cannot be bound.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BindError {
    /// The name is not an input of the shader (no such variable, or an output or member).
    NotAnInput {
        /// The name the host gave.
        name: String,
    },
    /// The value does not have the input's type.
    WrongType {
        /// The input.
        input: String,
        /// Its type, as MetaSL spells it.
        expected: String,
    },
    /// An element of a host array bound to an unsized input array does not have the element type.
    WrongElementType {
        /// The input.
        input: String,
        /// The first element that does not fit.
        index: usize,
        /// The element type, as MetaSL spells it.
        expected: String,
    },
    /// A host array bound to an unsized input array has more elements (or scalars) than one value
    /// may hold (`metasl_limits::MAX_ARRAY_LENGTH`, `MAX_VALUE_SLOTS`).
    TooManyElements {
        /// The input.
        input: String,
        /// The elements given.
        given: usize,
        /// The most this input takes.
        max: usize,
    },
    /// A texture handle that is not a texture of the input's kind in the engine's store.
    BadTexture {
        /// The input.
        input: String,
        /// What is wrong with the handle.
        why: String,
    },
}

impl fmt::Display for BindError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BindError::NotAnInput { name } => write!(f, "no input named `{name}`"),
            BindError::WrongType { input, expected } => {
                write!(f, "input `{input}` must be a `{expected}`")
            }
            BindError::WrongElementType {
                input,
                index,
                expected,
            } => write!(f, "input `{input}`: element {index} must be a `{expected}`"),
            BindError::TooManyElements { input, given, max } => write!(
                f,
                "input `{input}`: {given} elements given, at most {max} fit"
            ),
            BindError::BadTexture { input, why } => write!(f, "input `{input}`: {why}"),
        }
    }
}

impl std::error::Error for BindError {}

/// The runtime's texture kind of an IR texture kind.
pub fn runtime_texture_kind(k: TextureKind) -> metasl_runtime::TextureKind {
    match k {
        TextureKind::Tex1D => metasl_runtime::TextureKind::Tex1D,
        TextureKind::Tex2D => metasl_runtime::TextureKind::Tex2D,
        TextureKind::Tex3D => metasl_runtime::TextureKind::Tex3D,
        TextureKind::Cube => metasl_runtime::TextureKind::Cube,
    }
}

impl Plan {
    /// The plan of every shader of a validated module.
    pub fn new(m: &Module) -> Plan {
        Plan {
            shaders: (0..m.shaders.len())
                .map(|i| ShaderPlan::new(m, ShaderId(i as u32)))
                .collect(),
        }
    }

    /// The plan of a shader.
    pub fn shader(&self, id: ShaderId) -> Option<&ShaderPlan> {
        self.shaders.get(id.index())
    }
}

impl ShaderPlan {
    /// The plan of shader `id` of a validated module (panics if there is no such shader).
    pub fn new(m: &Module, id: ShaderId) -> ShaderPlan {
        let s = &m.shaders[id.index()];
        let mut state_memo = vec![None; m.functions.len()];
        let vars = s
            .vars
            .iter()
            .map(|var| {
                let fallback = fallback(m, var);
                let per_point = match (&fallback, var.role) {
                    (Fallback::Run(init), VarRole::Input)
                        if !matches!(var.ty, Type::Texture(_)) =>
                    {
                        let reads_state = reads_state(m, *init, &mut state_memo);
                        let reads = shader_vars_read(m, *init);
                        (reads_state || !reads.is_empty()).then_some(PerPointDefault {
                            init: *init,
                            reads_state,
                            reads,
                        })
                    }
                    _ => None,
                };
                VarPlan {
                    name: var.name.clone(),
                    ty: var.ty.clone(),
                    role: var.role,
                    fallback,
                    follow: (var.role == VarRole::Input)
                        .then(|| state_follow(s, var))
                        .flatten(),
                    per_point,
                }
            })
            .collect();
        ShaderPlan {
            shader: id,
            name: s.name.clone(),
            vars,
        }
    }

    /// The index of the input `name`.
    pub fn input(&self, name: &str) -> Option<usize> {
        self.vars
            .iter()
            .position(|v| v.name == name && v.role == VarRole::Input)
    }

    /// Binds the host's `inputs` (by name; the first of a repeated name counts): checks that every
    /// name is an input, then every value's type (in declaration order), and returns what each
    /// variable starts as. `textures` is the store the instance will sample: a bound texture handle
    /// must be one of its textures, of the input's kind.
    pub fn bind<'a>(
        &'a self,
        m: &Module,
        inputs: &'a [(&str, Value)],
        textures: &TextureStore,
    ) -> Result<Binding<'a>, BindError> {
        if let Some((name, _)) = inputs.iter().find(|(n, _)| self.input(n).is_none()) {
            return Err(BindError::NotAnInput {
                name: name.to_string(),
            });
        }
        let mut sources = Vec::with_capacity(self.vars.len());
        let mut follows = Vec::new();
        let mut refresh = Vec::new();
        // Which variables change per point in this binding.
        let mut live = vec![false; self.vars.len()];
        for (i, var) in self.vars.iter().enumerate() {
            let given = match var.role {
                VarRole::Input => inputs.iter().find(|(n, _)| *n == var.name).map(|(_, v)| v),
                _ => None,
            };
            let source = match (given, &var.ty) {
                (Some(Value::String(file)), Type::Texture(kind)) => {
                    Source::LoadTexture { file, kind: *kind }
                }
                (Some(v), Type::Array(elem, None)) => {
                    check_unsized(m, &var.name, elem, v)?;
                    Source::Given(v)
                }
                (Some(v), ty) if v.has_type(ty, m) => {
                    if let (Value::Texture(h), Type::Texture(kind)) = (v, ty) {
                        check_texture(textures, &var.name, *h, *kind)?;
                    }
                    Source::Given(v)
                }
                (Some(_), ty) => {
                    return Err(BindError::WrongType {
                        input: var.name.clone(),
                        expected: m.type_name(ty),
                    });
                }
                (None, _) => {
                    if let Some(p) = &var.per_point
                        && (p.reads_state || p.reads.iter().any(|&j| live.get(j) == Some(&true)))
                    {
                        live[i] = true;
                        refresh.push(Refresh::Default {
                            var: i,
                            init: p.init,
                        });
                    }
                    if let Some(f) = &var.follow {
                        live[i] = true;
                        follows.push((i, f));
                        refresh.push(Refresh::Follow { var: i, follow: f });
                    }
                    match &var.fallback {
                        Fallback::Zero => Source::Zero,
                        Fallback::Constant(v) => Source::Constant(v),
                        Fallback::Run(f) => Source::Run(*f),
                        Fallback::TextureFile { file, kind } => {
                            Source::LoadTexture { file, kind: *kind }
                        }
                    }
                }
            };
            sources.push(source);
        }
        Ok(Binding {
            sources,
            follows,
            refresh,
        })
    }
}

/// A host value for an unsized input array `T name[]`: a `Value::Array` of at most
/// `MAX_ARRAY_LENGTH` elements and `MAX_VALUE_SLOTS` scalars, each of type `T`.
fn check_unsized(m: &Module, input: &str, elem: &Type, v: &Value) -> Result<(), BindError> {
    let Value::Array(items) = v else {
        return Err(BindError::WrongType {
            input: input.to_string(),
            expected: format!("{}[]", m.type_name(elem)),
        });
    };
    let per = metasl_ir::validate::slot_count(m, elem).max(1);
    let max =
        (metasl_ir::limits::MAX_ARRAY_LENGTH as u64).min(metasl_ir::limits::MAX_VALUE_SLOTS / per);
    if items.len() as u64 > max {
        return Err(BindError::TooManyElements {
            input: input.to_string(),
            given: items.len(),
            max: max as usize,
        });
    }
    match items.iter().position(|x| !x.has_type(elem, m)) {
        Some(index) => Err(BindError::WrongElementType {
            input: input.to_string(),
            index,
            expected: m.type_name(elem),
        }),
        None => Ok(()),
    }
}

fn check_texture(
    textures: &TextureStore,
    input: &str,
    h: TextureHandle,
    kind: TextureKind,
) -> Result<(), BindError> {
    if h == TextureHandle::UNBOUND {
        return Ok(());
    }
    let why = match textures.get(h) {
        None => format!(
            "texture handle {} is not in the engine's texture store ({} textures)",
            h.0,
            textures.len()
        ),
        Some(t) if t.kind() != runtime_texture_kind(kind) => format!(
            "texture handle {} is a {:?} texture, the input is a {:?} one",
            h.0,
            t.kind(),
            runtime_texture_kind(kind)
        ),
        Some(_) => return Ok(()),
    };
    Err(BindError::BadTexture {
        input: input.to_string(),
        why,
    })
}

/// What an unbound variable starts as.
fn fallback(m: &Module, var: &metasl_ir::ShaderVar) -> Fallback {
    if let Type::Texture(kind) = var.ty {
        let (file, init) = match (&var.default_value, var.default) {
            (Some(ConstValue::String(file)), _) => (Some(file.clone()), None),
            (_, Some(init)) => (const_string(m, init), Some(init)),
            (_, None) => return Fallback::Zero,
        };
        return match (file, init) {
            (Some(file), _) if file.is_empty() => Fallback::Zero,
            (Some(file), _) => Fallback::TextureFile { file, kind },
            // A name computed otherwise: the initialiser converts it (and loads the file) when run.
            (None, Some(init)) => Fallback::Run(init),
            (None, None) => Fallback::Zero,
        };
    }
    match (&var.default_value, var.default) {
        (Some(cv), _) => Fallback::Constant(Value::from_const(cv, &var.ty, m)),
        (None, Some(init)) => Fallback::Run(init),
        (None, None) => Fallback::Zero,
    }
}

/// The string an initialiser returns when it is a constant: a literal, a conversion of one, or a
/// global `const String` (a call of its initialiser), followed through any chain of those.
fn const_string(m: &Module, init: FunctionId) -> Option<String> {
    let f = m.functions.get(init.index())?;
    let [Stmt::Return(Some(e))] = f.body.as_slice() else {
        return None;
    };
    let mut e = *e;
    loop {
        match &f.exprs.get(e.index())?.kind {
            Expr::Literal(Literal::String(s)) => return Some(s.clone()),
            Expr::Convert { arg } => e = *arg,
            // Callees come before their callers in a validated module, so this ends.
            Expr::Call { func, args } if args.is_empty() && func.index() < init.index() => {
                return const_string(m, *func);
            }
            _ => return None,
        }
    }
}

/// Whether function `f` reads state variables, itself or in a function it calls (memoised per
/// function; callees come before their callers in a validated module, so the recursion ends).
fn reads_state(m: &Module, f: FunctionId, memo: &mut Vec<Option<bool>>) -> bool {
    if let Some(Some(known)) = memo.get(f.index()) {
        return *known;
    }
    let Some(func) = m.functions.get(f.index()) else {
        return false;
    };
    let mut found = false;
    for node in &func.exprs {
        found = match &node.kind {
            Expr::State(_) | Expr::StateDifferential { .. } => true,
            Expr::Call { func: callee, .. } if callee.index() < f.index() => {
                reads_state(m, *callee, memo)
            }
            _ => false,
        };
        if found {
            break;
        }
    }
    if let Some(slot) = memo.get_mut(f.index()) {
        *slot = Some(found);
    }
    found
}

/// The shader variables a default reads (a default that is a method reads earlier inputs).
fn shader_vars_read(m: &Module, f: FunctionId) -> Vec<usize> {
    let Some(func) = m.functions.get(f.index()) else {
        return Vec::new();
    };
    let mut vars: Vec<usize> = func
        .exprs
        .iter()
        .filter_map(|node| match &node.kind {
            Expr::Load(p) => match p.root {
                PlaceRoot::ShaderVar(v) => Some(v.index()),
                PlaceRoot::Local(_) => None,
            },
            _ => None,
        })
        .collect();
    vars.sort_unstable();
    vars.dedup();
    vars
}

/// The float lane count of a float-based type (`half` excluded).
fn float_lanes(t: &Type) -> Option<u32> {
    (t.scalar() == Some(Scalar::Float))
        .then(|| t.component_count())
        .flatten()
}

/// The `default_to_state` annotation of an input, when it names a float state variable the input
/// can take lanes of.
fn state_follow(s: &metasl_ir::Shader, var: &metasl_ir::ShaderVar) -> Option<StateFollow> {
    let ann = var
        .annotations
        .iter()
        .find(|a| a.name == "default_to_state")?;
    let Some(ConstValue::String(state_name)) = ann.args.first() else {
        return None;
    };
    let state = StateVar::from_name(state_name)?;
    let (elem, elements) = match state.ty() {
        Type::Array(e, Some(n)) => {
            let index = match ann.args.get(1) {
                Some(ConstValue::String(idx)) => s
                    .vars
                    .iter()
                    .position(|v| v.name == *idx && v.ty == Type::INT),
                _ => None,
            };
            (*e, Some((n, index)))
        }
        t => (t, None),
    };
    let lanes = float_lanes(&var.ty)?.min(float_lanes(&elem)?);
    Some(StateFollow {
        state,
        elements,
        lanes,
    })
}

impl StateFollow {
    /// The follow of variable `var` of one instance; `index` is the instance's value of the index
    /// input (`elements.1`), read once the instance's values are set. A missing or non-`int` index
    /// selects element 0; an index out of range is clamped.
    pub fn resolve(&self, var: usize, index: Option<&Value>) -> Follow {
        let element = self.elements.map(|(n, _)| {
            let k = match index {
                Some(Value::Int(k)) => *k,
                _ => 0,
            };
            k.clamp(0, n as i32 - 1) as usize
        });
        Follow {
            var,
            state: self.state,
            element,
            lanes: self.lanes,
        }
    }
}

impl Follow {
    /// Copies the followed lanes of `state` into `value` (the input's current value), keeping its
    /// other lanes.
    pub fn apply(&self, state: &State, value: &mut Value) {
        let mut src = state.get(self.state);
        if let (Some(k), Value::Array(items)) = (self.element, src) {
            src = &items[k];
        }
        let from: &[f32] = match src {
            Value::Float(x) => std::slice::from_ref(x),
            Value::Floats(v) => v,
            _ => return,
        };
        let n = self.lanes as usize;
        match value {
            Value::Float(x) if n >= 1 => *x = from[0],
            Value::Floats(v) => v[..n].copy_from_slice(&from[..n]),
            _ => {}
        }
    }
}
