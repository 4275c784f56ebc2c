//! The module: user types, functions, global constants and shaders.

use crate::expr::{Block, ExprId, ExprNode};
use crate::ids::{FunctionId, LocalId, ShaderId, StructId};
pub use crate::types::ParamMode;
use crate::types::Type;
use metasl_diagnostics::Span;

/// A whole compiled program. Validated by [`crate::validate`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Module {
    /// User structs; `StructId` indexes this. A struct's fields use only earlier structs.
    pub structs: Vec<StructDef>,
    /// User enums; `EnumId` indexes this.
    pub enums: Vec<EnumDef>,
    /// Every function; callees come before callers (there is no recursion). `FunctionId` indexes this.
    pub functions: Vec<Function>,
    /// Global `const` values.
    pub globals: Vec<GlobalConst>,
    /// Shaders, BSDFs and techniques.
    pub shaders: Vec<Shader>,
}

impl Module {
    /// MetaSL spelling of a type, with struct and enum names resolved (`?` for an out-of-range id).
    pub fn type_name(&self, ty: &Type) -> String {
        match ty {
            Type::Struct(id) => self
                .structs
                .get(id.index())
                .map_or("?".into(), |s| s.name.clone()),
            Type::Enum(id) => self
                .enums
                .get(id.index())
                .map_or("?".into(), |e| e.name.clone()),
            Type::Array(e, Some(n)) => format!("{}[{n}]", self.type_name(e)),
            Type::Array(e, None) => format!("{}[]", self.type_name(e)),
            other => other.to_string(),
        }
    }

    /// The function `id` (panics if out of range; a validated module has none).
    pub fn function(&self, id: FunctionId) -> &Function {
        &self.functions[id.index()]
    }

    /// The struct `id`.
    pub fn struct_def(&self, id: StructId) -> &StructDef {
        &self.structs[id.index()]
    }

    /// The first function with this name and kind `Global`.
    pub fn find_function(&self, name: &str) -> Option<FunctionId> {
        self.functions
            .iter()
            .position(|f| f.name == name && f.kind == FunctionKind::Global)
            .map(|i| FunctionId(i as u32))
    }

    /// The shader with this name.
    pub fn find_shader(&self, name: &str) -> Option<ShaderId> {
        self.shaders
            .iter()
            .position(|s| s.name == name)
            .map(|i| ShaderId(i as u32))
    }
}

/// A struct declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct StructDef {
    /// Name.
    pub name: String,
    /// Fields in declaration order.
    pub fields: Vec<Field>,
    /// Where it was declared.
    pub span: Span,
}

/// A struct field.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// Name.
    pub name: String,
    /// Type (sized).
    pub ty: Type,
}

/// An enum declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct EnumDef {
    /// Name.
    pub name: String,
    /// Variant names and values.
    pub variants: Vec<(String, i32)>,
    /// Where it was declared.
    pub span: Span,
}

/// A global `const`; its value is what `init` returns.
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalConst {
    /// Name.
    pub name: String,
    /// Type.
    pub ty: Type,
    /// An `Init` function without parameters returning `ty`.
    pub init: FunctionId,
    /// Where it was declared.
    pub span: Span,
}

/// What a function is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FunctionKind {
    /// A global function.
    Global,
    /// A method of the shader; it may read and write that shader's variables.
    Method(ShaderId),
    /// The initialiser of a global const or of a shader variable's default.
    Init,
}

/// A function parameter. The parameter is also the local `local`.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Name.
    pub name: String,
    /// Type (an unsized array only with mode `In`).
    pub ty: Type,
    /// Passing mode.
    pub mode: ParamMode,
    /// The local holding the parameter inside the body.
    pub local: LocalId,
}

/// A local variable (parameters included).
#[derive(Clone, Debug, PartialEq)]
pub struct Local {
    /// Name (for dumps and debugging; need not be unique).
    pub name: String,
    /// Type.
    pub ty: Type,
}

/// A function body with its expression arena.
#[derive(Clone, Debug, PartialEq)]
pub struct Function {
    /// Name.
    pub name: String,
    /// Global, method or initialiser.
    pub kind: FunctionKind,
    /// Parameters in order.
    pub params: Vec<Param>,
    /// Result type (`Void` for none). Falling off the end returns the zero value of `ret`.
    pub ret: Type,
    /// Locals; `LocalId` indexes this.
    pub locals: Vec<Local>,
    /// Expression nodes; `ExprId` indexes this.
    pub exprs: Vec<ExprNode>,
    /// The statements.
    pub body: Block,
    /// Where it was declared.
    pub span: Span,
}

impl Function {
    /// The node `id` (panics if out of range; a validated module has none).
    pub fn expr(&self, id: ExprId) -> &ExprNode {
        &self.exprs[id.index()]
    }
}

/// Shader, BSDF or technique.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShaderKind {
    /// `shader`
    Shader,
    /// `bsdf`
    Bsdf,
    /// `technique`
    Technique,
    /// `brdf` (MetaSL 1.0): a shading block whose `Brdf` outputs name host BRDFs.
    Brdf,
}

/// What a renderer uses a shader for: its `shader_type("...")` annotation (default `Surface`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ShaderType {
    /// `"surface"` (the default).
    #[default]
    Surface,
    /// `"light"`.
    Light,
    /// `"environment"`.
    Environment,
    /// `"volume"`.
    Volume,
    /// `"displace"`.
    Displace,
    /// `"lens"`.
    Lens,
}

impl ShaderType {
    /// Every shader type, in the order the dialect lists them.
    pub const ALL: [ShaderType; 6] = [
        ShaderType::Surface,
        ShaderType::Light,
        ShaderType::Environment,
        ShaderType::Volume,
        ShaderType::Displace,
        ShaderType::Lens,
    ];

    /// The spelling in `shader_type("...")`.
    pub fn name(self) -> &'static str {
        match self {
            ShaderType::Surface => "surface",
            ShaderType::Light => "light",
            ShaderType::Environment => "environment",
            ShaderType::Volume => "volume",
            ShaderType::Displace => "displace",
            ShaderType::Lens => "lens",
        }
    }

    /// The shader type spelled `name`, if it is one.
    pub fn from_name(name: &str) -> Option<ShaderType> {
        ShaderType::ALL.into_iter().find(|t| t.name() == name)
    }
}

/// An output of type `Brdf`: opaque (no method reads or writes it), it names the host BRDF the
/// renderer evaluates for the shader through its `brdf_type("...")` annotation.
#[derive(Clone, Debug, PartialEq)]
pub struct BrdfOutput {
    /// Name.
    pub name: String,
    /// The `brdf_type` annotation's argument: which host BRDF.
    pub brdf_type: String,
    /// All annotations of the output, `brdf_type` included.
    pub annotations: Vec<Annotation>,
    /// Where it was declared.
    pub span: Span,
}

/// A shader declaration: its variables live in each instance.
#[derive(Clone, Debug, PartialEq)]
pub struct Shader {
    /// Name.
    pub name: String,
    /// Shader, BSDF or technique.
    pub kind: ShaderKind,
    /// Inputs, outputs and members; `ShaderVarId` indexes this.
    pub vars: Vec<ShaderVar>,
    /// Methods (functions of kind `Method(this shader)`).
    pub methods: Vec<FunctionId>,
    /// Annotations on the declaration (a derived shader's: its base's, then its own; an own
    /// annotation replaces the base's of the same name).
    pub annotations: Vec<Annotation>,
    /// What the renderer uses it for (`shader_type` annotation; inherited from the base).
    pub shader_type: ShaderType,
    /// The base shader (`shader B : A`), declared before this one.
    pub base: Option<ShaderId>,
    /// Outputs of type `Brdf`, which are not variables.
    pub brdf_outputs: Vec<BrdfOutput>,
    /// Where it was declared.
    pub span: Span,
}

/// The role of a shader variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VarRole {
    /// Parameter set by the host (may have a default).
    Input,
    /// Result written by the methods.
    Output,
    /// Private state of the instance.
    Member,
}

/// An input, output or member of a shader.
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderVar {
    /// Name.
    pub name: String,
    /// Type (sized, except an input's, which may be an unsized array whose elements the host gives).
    pub ty: Type,
    /// Role.
    pub role: VarRole,
    /// Where it was declared.
    pub span: Span,
    /// An `Init` function without parameters returning `ty` (a sized `T[k]` for an unsized input
    /// `T[]`); `None` means zero (an unsized input: no element).
    pub default: Option<FunctionId>,
    /// The default folded to a constant when it is one (for reflection).
    pub default_value: Option<ConstValue>,
    /// Annotations.
    pub annotations: Vec<Annotation>,
}

/// `name(args)` attached to a declaration; kept as metadata.
#[derive(Clone, Debug, PartialEq)]
pub struct Annotation {
    /// Name.
    pub name: String,
    /// Constant arguments.
    pub args: Vec<ConstValue>,
    /// Where it was written.
    pub span: Span,
}

/// A compile-time constant (annotations, folded defaults).
#[derive(Clone, Debug, PartialEq)]
pub enum ConstValue {
    /// `bool`
    Bool(bool),
    /// `int`, enum value or `Bsdf_components` bits.
    Int(i32),
    /// `float` or `half`.
    Float(f32),
    /// `double`
    Double(f64),
    /// A string.
    String(String),
    /// A value of the composite type: its lanes (vectors, colors, spectra, matrices row-major),
    /// elements (arrays) or fields (structs).
    Composite(Type, Vec<ConstValue>),
}
