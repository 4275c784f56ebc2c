//! Reflection: the global functions and shaders of a [`Unit`] with their signatures, inputs, outputs,
//! defaults and annotations.
//!
//! Types are reported as [`Type`]; its `Display` is the MetaSL spelling, except for user structs and
//! enums, which it shows by id (`struct#0`): [`Unit::type_name`] spells those by name too.

use crate::unit::Unit;
use metasl_ir::{ConstValue, FunctionKind, ParamMode, ShaderKind, Type, VarRole};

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
    /// Shader-level annotations.
    pub annotations: Vec<metasl_ir::Annotation>,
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
                }
            })
            .collect()
    }
}
