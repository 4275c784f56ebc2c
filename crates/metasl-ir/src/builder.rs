//! Building IR functions by hand, without source text: for the engines' and the validator's own tests,
//! and for tools that generate programs. Nothing here checks types; run [`crate::validate`] on the
//! finished module.

use crate::builtins::Builtin;
use crate::expr::{Arg, BinaryOp, Expr, ExprId, ExprNode, Literal, Place, Stmt};
use crate::ids::FunctionId;
use crate::ids::LocalId;
use crate::module::{
    Function, FunctionKind, Local, Module, Param, ParamMode, Shader, ShaderKind, ShaderType,
    ShaderVar, VarRole,
};
use crate::types::Type;
use metasl_diagnostics::Span;

/// A global function under construction.
pub struct FnBuilder {
    /// The function so far; set `f.body` (and anything else) directly.
    pub f: Function,
}

impl FnBuilder {
    /// An empty global function.
    pub fn new(name: &str, ret: Type) -> FnBuilder {
        FnBuilder {
            f: Function {
                name: name.into(),
                kind: FunctionKind::Global,
                params: Vec::new(),
                ret,
                locals: Vec::new(),
                exprs: Vec::new(),
                body: Vec::new(),
                span: Span::default(),
            },
        }
    }

    /// Adds a parameter (and its local).
    pub fn param(&mut self, ty: Type, mode: ParamMode) -> LocalId {
        let l = self.local(ty.clone());
        self.f.params.push(Param {
            name: format!("p{}", l.0),
            ty,
            mode,
            local: l,
        });
        l
    }

    /// Adds a local.
    pub fn local(&mut self, ty: Type) -> LocalId {
        self.f.locals.push(Local {
            name: format!("v{}", self.f.locals.len()),
            ty,
        });
        LocalId(self.f.locals.len() as u32 - 1)
    }

    /// Adds an expression node of type `ty`.
    pub fn e(&mut self, kind: Expr, ty: Type) -> ExprId {
        self.f.exprs.push(ExprNode {
            kind,
            ty,
            span: Span::default(),
        });
        ExprId(self.f.exprs.len() as u32 - 1)
    }

    /// An `int` literal.
    pub fn int(&mut self, x: i32) -> ExprId {
        self.e(Expr::Literal(Literal::Int(x)), Type::INT)
    }

    /// A `float` literal.
    pub fn float(&mut self, x: f32) -> ExprId {
        self.e(Expr::Literal(Literal::Float(x)), Type::FLOAT)
    }

    /// A load of a local, typed as the local.
    pub fn load(&mut self, l: LocalId) -> ExprId {
        let ty = self.f.locals[l.index()].ty.clone();
        self.load_as(l, ty)
    }

    /// A load of a local with an explicit node type (validator tests give wrong ones on purpose).
    pub fn load_as(&mut self, l: LocalId, ty: Type) -> ExprId {
        self.e(Expr::Load(Place::local(l)), ty)
    }

    /// `lhs op rhs`, typed as `lhs` (or `bool` for a comparison).
    pub fn bin(&mut self, op: BinaryOp, lhs: ExprId, rhs: ExprId) -> ExprId {
        let ty = self.f.exprs[lhs.index()].ty.clone();
        let ty = if op.is_comparison() { Type::BOOL } else { ty };
        self.e(Expr::Binary { op, lhs, rhs }, ty)
    }

    /// `place op= value` as a statement, typed as `value`.
    pub fn assign(&mut self, place: Place, value: ExprId, op: Option<BinaryOp>) -> Stmt {
        let ty = self.f.exprs[value.index()].ty.clone();
        Stmt::Expr(self.e(Expr::Assign { place, op, value }, ty))
    }

    /// A builtin call with result type `ty`.
    pub fn builtin(&mut self, func: Builtin, args: Vec<Arg>, ty: Type) -> ExprId {
        self.e(Expr::Builtin { func, args }, ty)
    }
}

/// A module holding just these functions (in callee-first order).
pub fn module(functions: Vec<Function>) -> Module {
    Module {
        functions,
        ..Module::default()
    }
}

/// A shader variable of type `ty` with no annotations and no folded default.
pub fn shader_var(name: &str, ty: Type, role: VarRole, default: Option<FunctionId>) -> ShaderVar {
    ShaderVar {
        name: name.into(),
        ty,
        role,
        span: Span::default(),
        default,
        default_value: None,
        annotations: Vec::new(),
    }
}

/// A `shader` declaration with these variables and methods.
pub fn shader(name: &str, vars: Vec<ShaderVar>, methods: Vec<FunctionId>) -> Shader {
    Shader {
        name: name.into(),
        kind: ShaderKind::Shader,
        vars,
        methods,
        annotations: Vec::new(),
        shader_type: ShaderType::Surface,
        base: None,
        brdf_outputs: Vec::new(),
        span: Span::default(),
    }
}
