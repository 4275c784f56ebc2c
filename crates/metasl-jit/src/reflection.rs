//! Reflection: the global functions and shaders of a [`Unit`] with their signatures, inputs, outputs,
//! defaults and annotations.
//!
//! Types are reported as [`Type`]; its `Display` is the MetaSL spelling, except for user structs and
//! enums, which it shows by id (`struct#0`): [`Unit::type_name`] spells those by name too.

use crate::unit::Unit;
use metasl_ir::{
    BrdfOutput, ConstValue, FunctionKind, Module, ParamMode, ShaderKind, ShaderType, Type, VarRole,
};

/// A parameter of a function, as reflection shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    /// Name.
    pub name: String,
    /// Type.
    pub ty: Type,
    /// `in`, `out` or `inout` (`ParamMode::name` spells it).
    pub mode: ParamMode,
}

/// A global function of a unit.
#[derive(Clone, Debug, PartialEq)]
pub struct FunctionInfo {
    /// Name.
    pub name: String,
    /// Parameters.
    pub params: Vec<ParamInfo>,
    /// Result type.
    pub ret: Type,
}

/// A shader input, output or member.
#[derive(Clone, Debug, PartialEq)]
pub struct VarInfo {
    /// Name.
    pub name: String,
    /// Type.
    pub ty: Type,
    /// The default, when it is a constant.
    pub default: Option<ConstValue>,
    /// Annotations with their constant arguments.
    pub annotations: Vec<metasl_ir::Annotation>,
    /// For a variable of an enum type: the enum's name and enumerators.
    pub enum_type: Option<EnumInfo>,
}

impl VarInfo {
    /// The name of the enumerator the default is, for an enum variable with a constant default.
    pub fn default_enumerator(&self) -> Option<&str> {
        let (Some(e), Some(ConstValue::Int(v))) = (&self.enum_type, &self.default) else {
            return None;
        };
        e.enumerators
            .iter()
            .find(|(_, x)| x == v)
            .map(|(n, _)| n.as_str())
    }
}

/// An enum type as reflection shows it. A host binds an enum input with `Value::Int` of an
/// enumerator's value (the text form `parse_value` also takes the enumerator's name).
#[derive(Clone, Debug, PartialEq)]
pub struct EnumInfo {
    /// The enum's name (an enum declared in a shader's `input:` is named without the shader).
    pub name: String,
    /// Enumerator names and values, in declaration order.
    pub enumerators: Vec<(String, i32)>,
}

/// A shader, BSDF or technique.
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderInfo {
    /// Name.
    pub name: String,
    /// `shader`, `bsdf` or `technique`.
    pub kind: ShaderKind,
    /// Inputs in declaration order.
    pub inputs: Vec<VarInfo>,
    /// Outputs.
    pub outputs: Vec<VarInfo>,
    /// Members.
    pub members: Vec<VarInfo>,
    /// Method signatures.
    pub methods: Vec<FunctionInfo>,
    /// Shader-level annotations (a derived shader's include those it inherits).
    pub annotations: Vec<metasl_ir::Annotation>,
    /// The `shader_type` annotation's value (`Surface` when none; inherited from the base).
    pub shader_type: ShaderType,
    /// The base shader's name (`shader B : A`), whose inputs, outputs, members and methods this
    /// shader's lists include.
    pub base: Option<String>,
    /// Outputs of the opaque type `Brdf`, each naming a host BRDF (`brdf_type`); they are not among
    /// `outputs`, since no method writes them.
    pub brdf_outputs: Vec<BrdfOutput>,
}

fn enum_info(m: &Module, ty: &Type) -> Option<EnumInfo> {
    let Type::Enum(id) = ty else { return None };
    let e = m.enums.get(id.index())?;
    Some(EnumInfo {
        name: e.name.clone(),
        enumerators: e.variants.clone(),
    })
}

fn function_info(f: &metasl_ir::Function) -> FunctionInfo {
    FunctionInfo {
        name: f.name.clone(),
        params: f
            .params
            .iter()
            .map(|p| ParamInfo {
                name: p.name.clone(),
                ty: p.ty.clone(),
                mode: p.mode,
            })
            .collect(),
        ret: f.ret.clone(),
    }
}

impl Unit {
    /// The MetaSL spelling of `ty`, with user structs and enums (also as array elements) by name.
    pub fn type_name(&self, ty: &Type) -> String {
        self.inner.module.type_name(ty)
    }

    /// Global functions with their signatures.
    pub fn functions(&self) -> Vec<FunctionInfo> {
        let m = &self.inner.module;
        m.functions
            .iter()
            .filter(|f| f.kind == FunctionKind::Global)
            .map(function_info)
            .collect()
    }

    /// Shaders with their inputs (types, defaults, annotations), outputs and methods.
    pub fn shaders(&self) -> Vec<ShaderInfo> {
        let m = &self.inner.module;
        m.shaders
            .iter()
            .map(|s| {
                let vars = |role: VarRole| -> Vec<VarInfo> {
                    s.vars
                        .iter()
                        .filter(|v| v.role == role)
                        .map(|v| VarInfo {
                            name: v.name.clone(),
                            ty: v.ty.clone(),
                            default: v.default_value.clone(),
                            annotations: v.annotations.clone(),
                            enum_type: enum_info(m, &v.ty),
                        })
                        .collect()
                };
                ShaderInfo {
                    name: s.name.clone(),
                    kind: s.kind,
                    inputs: vars(VarRole::Input),
                    outputs: vars(VarRole::Output),
                    members: vars(VarRole::Member),
                    methods: s
                        .methods
                        .iter()
                        .map(|id| function_info(m.function(*id)))
                        .collect(),
                    annotations: s.annotations.clone(),
                    shader_type: s.shader_type,
                    base: s.base.map(|b| m.shaders[b.index()].name.clone()),
                    brdf_outputs: s.brdf_outputs.clone(),
                }
            })
            .collect()
    }
}
