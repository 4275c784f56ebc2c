//! Evaluation of functions, statements, expressions and places; shader instances.
//!
//! A tree-walking interpreter over a validated module. It favours obviousness over speed: it is
//! the reference the compiled code is compared with. Values are copied freely; places are
//! resolved to a path of concrete steps once (so side effects in index expressions run once, as
//! in compound assignment), then read or written.

use crate::lanes::{Lanes, ValueExt};
use metasl_ir::{
    Arg, Axis, BinaryOp, Block, Expr, ExprId, Function, FunctionId, FunctionKind, Literal, Module,
    ParamMode, PlaceRoot, Scalar, ShaderId, Stmt, Type, UnaryOp, ValidationError,
};
use metasl_runtime::TextureStore;
use metasl_value::plan::{BindError, Follow, Plan, Refresh, Source, runtime_texture_kind};
use metasl_value::{State, Value};
use std::cell::{Cell, RefCell};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

mod places;

/// Why a call failed. Validated IR never fails otherwise: every defined-behaviour case of dialect
/// section 10 yields a value.
#[derive(Debug, thiserror::Error)]
pub enum InterpError {
    /// The module did not validate.
    #[error(transparent)]
    Invalid(#[from] ValidationError),
    /// The host call would have spent more than its [`Options::budget`] of this many units (one per
    /// function entered, one per loop iteration that goes round again). The JIT's
    /// `CallError::BudgetExhausted` is the same failure, with the same message.
    #[error("budget of {0} units exceeded (one per function entered and loop iteration)")]
    BudgetExhausted(u64),
    /// The [`Options::interrupt`] flag was set at a check point (a function entry or a loop back edge).
    #[error("interrupted")]
    Interrupted,
    /// The host passed arguments or inputs that do not fit.
    #[error("bad arguments: {0}")]
    BadArguments(String),
    /// A name the host asked for does not exist.
    #[error("not found: {0}")]
    NotFound(String),
    /// `ddx`/`ddy` of an expression single-point mode cannot differentiate.
    #[error("ddx/ddy argument is not a linear combination of state variables ({0})")]
    NonLinearDerivative(String),
    /// A texture file could not be loaded.
    #[error("texture: {0}")]
    Texture(String),
}

/// Interpreter settings. The defaults are the JIT's (`EngineConfig::default()`): no budget, no
/// interrupt flag.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// The units of work each host call may spend (all of it: nested calls, loops, and for
    /// [`Interpreter::instantiate`] each initialiser run on its own): one on entering any function or
    /// method (the called one itself and every one it calls; initialisers, single expressions, spend
    /// nothing) and one on every loop iteration that goes round again (a back edge; a loop left by
    /// `break` or `return` spends nothing more). A call that would spend more fails with
    /// [`InterpError::BudgetExhausted`]. These are the points and the order where the JIT checks
    /// (`EngineConfig::budget`), so a program completes or fails alike in both engines. `None`:
    /// unbounded.
    pub budget: Option<u64>,
    /// A flag read at every check point (after the budget): once another thread sets it, running and
    /// later calls fail with [`InterpError::Interrupted`] until it is cleared.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// The reference interpreter for one module.
pub struct Interpreter<'m> {
    pub(crate) m: &'m Module,
    /// How instances of each shader are bound (shared with the JIT: `metasl_value::plan`).
    plan: Plan,
    options: Options,
    pub(crate) textures: RefCell<TextureStore>,
    budget: Cell<u64>,
}

/// A shader instance: the values of its inputs, outputs and members.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// The shader.
    pub shader: ShaderId,
    /// One value per `Shader::vars` entry.
    pub vars: Vec<Value>,
    /// What is redone before every method call, in order (the plan's `Binding::refresh`): unbound
    /// inputs whose default is per point, and those that follow a state variable (`default_to_state`).
    refresh: Vec<RefreshStep>,
}

/// One resolved step of an instance's refresh before a method call.
#[derive(Clone, Debug, PartialEq)]
enum RefreshStep {
    /// Run a per-point default (an initialiser, or a method of the shader) and store it in `var`.
    Default { var: usize, init: FunctionId },
    /// Copy followed state lanes.
    Follow(Follow),
}

/// Which method to call.
#[derive(Clone, Copy, Debug)]
pub enum Method<'a> {
    /// By name.
    Name(&'a str),
    /// By function id.
    Id(FunctionId),
}

pub(crate) enum Flow {
    Normal,
    Break,
    Continue,
    Return(Value),
}

/// A resolved projection.
#[derive(Clone, Debug)]
pub(crate) enum Step {
    Field(usize),
    Index(i32),
    Swizzle(Vec<u8>),
}

pub(crate) struct Frame<'a> {
    pub(crate) f: &'a Function,
    locals: Vec<Value>,
    shader: Option<(ShaderId, &'a mut Vec<Value>)>,
    pub(crate) state: &'a State,
}

type R<T> = Result<T, InterpError>;

impl<'m> Interpreter<'m> {
    /// Validates the module and prepares to run it, with an empty texture store.
    pub fn new(m: &'m Module) -> R<Interpreter<'m>> {
        Interpreter::with_options(m, Options::default(), TextureStore::new())
    }

    /// Like [`Interpreter::new`] with explicit options and textures (file-name defaults of
    /// texture inputs are loaded into `textures`).
    pub fn with_options(
        m: &'m Module,
        options: Options,
        textures: TextureStore,
    ) -> R<Interpreter<'m>> {
        metasl_ir::validate(m)?;
        Ok(Interpreter {
            m,
            plan: Plan::new(m),
            options,
            textures: RefCell::new(textures),
            budget: Cell::new(0),
        })
    }

    /// The module.
    pub fn module(&self) -> &'m Module {
        self.m
    }

    /// Changes [`Options::budget`] for the calls that follow.
    pub fn set_budget(&mut self, budget: Option<u64>) {
        self.options.budget = budget;
    }

    /// A new host call starts with the whole budget.
    fn refill_budget(&self) {
        self.budget.set(self.options.budget.unwrap_or(0));
    }

    /// A check point: a function entry or a loop back edge. Spends one unit of the budget, then reads
    /// the interrupt flag (the JIT's order, `metasl_codegen::lower`).
    fn check_point(&self) -> R<()> {
        if let Some(total) = self.options.budget {
            let left = self.budget.get();
            if left == 0 {
                return Err(InterpError::BudgetExhausted(total));
            }
            self.budget.set(left - 1);
        }
        if let Some(flag) = &self.options.interrupt
            && flag.load(Ordering::Relaxed)
        {
            return Err(InterpError::Interrupted);
        }
        Ok(())
    }

    /// The texture store (to insert textures and bind their handles as inputs).
    pub fn textures(&self) -> std::cell::RefMut<'_, TextureStore> {
        self.textures.borrow_mut()
    }

    /// Calls a global or init function with the default [`State`]; see [`Self::call_function_with_state`].
    pub fn call_function(&self, f: FunctionId, args: &[Value]) -> R<(Value, Vec<Value>)> {
        self.call_function_with_state(f, args, &State::default())
    }

    /// Calls a global or init function. `args` has one value per parameter (the value of an `out`
    /// parameter is ignored). Returns the result (`Value::Struct(vec![])` for void) and the final
    /// values of the `out`/`inout` parameters in order.
    pub fn call_function_with_state(
        &self,
        f: FunctionId,
        args: &[Value],
        state: &State,
    ) -> R<(Value, Vec<Value>)> {
        let func = self
            .m
            .functions
            .get(f.index())
            .ok_or_else(|| InterpError::NotFound(format!("function #{}", f.0)))?;
        if let FunctionKind::Method(_) = func.kind {
            return Err(InterpError::BadArguments(format!(
                "`{}` is a method: call it on an instance",
                func.name
            )));
        }
        self.refill_budget();
        self.host_call(func, args, None, state)
    }

    fn host_call(
        &self,
        func: &Function,
        args: &[Value],
        shader: Option<(ShaderId, &mut Vec<Value>)>,
        state: &State,
    ) -> R<(Value, Vec<Value>)> {
        if args.len() != func.params.len() {
            return Err(InterpError::BadArguments(format!(
                "`{}` takes {} arguments, got {}",
                func.name,
                func.params.len(),
                args.len()
            )));
        }
        let mut ins = Vec::with_capacity(args.len());
        for (p, a) in func.params.iter().zip(args) {
            if p.mode == ParamMode::Out {
                ins.push(Value::zero(&p.ty, self.m));
            } else if a.has_type(&p.ty, self.m) {
                ins.push(a.clone());
            } else {
                return Err(InterpError::BadArguments(format!(
                    "argument `{}` of `{}` must be a {}",
                    p.name,
                    func.name,
                    self.m.type_name(&p.ty)
                )));
            }
        }
        self.invoke(func, ins, shader, state)
    }

    /// Creates an instance by executing the shader's instantiation plan (`metasl_value::plan`): inputs
    /// from `overrides` (by name; a texture input also takes a file name, loaded into
    /// [`Self::textures`]), everything else from its folded default, its initialiser (run against the
    /// default [`State`], in declaration order), its default texture file, or zero. Unbound inputs
    /// annotated `default_to_state` then follow the state on every method call.
    pub fn instantiate(&self, shader: ShaderId, overrides: &[(&str, Value)]) -> R<Instance> {
        let plan = self
            .plan
            .shader(shader)
            .ok_or_else(|| InterpError::NotFound(format!("shader #{}", shader.0)))?;
        let binding = plan
            .bind(self.m, overrides, &self.textures.borrow())
            .map_err(|e| match e {
                BindError::NotAnInput { name } => {
                    InterpError::NotFound(format!("input `{name}` of shader `{}`", plan.name))
                }
                BindError::WrongType { input, expected } => {
                    InterpError::BadArguments(format!("input `{input}` must be a {expected}"))
                }
                e @ (BindError::BadTexture { .. }
                | BindError::WrongElementType { .. }
                | BindError::TooManyElements { .. }) => InterpError::BadArguments(e.to_string()),
            })?;
        let state = State::default();
        // Zero first: a default that is a method of the shader reads the earlier variables.
        let mut vars: Vec<Value> = plan
            .vars
            .iter()
            .map(|v| Value::zero(&v.ty, self.m))
            .collect();
        for (i, (var, source)) in plan.vars.iter().zip(&binding.sources).enumerate() {
            vars[i] = match *source {
                Source::Given(v) | Source::Constant(v) => v.clone(),
                Source::LoadTexture { file, kind } => {
                    let handle = self
                        .textures
                        .borrow_mut()
                        .load(file, runtime_texture_kind(kind), &Default::default())
                        .map_err(|e| InterpError::Texture(e.to_string()))?;
                    Value::Texture(handle)
                }
                Source::Run(init) => self.run_default(shader, init, &mut vars, &state)?,
                Source::Zero => Value::zero(&var.ty, self.m),
            };
        }
        let refresh = binding
            .refresh
            .iter()
            .map(|step| match *step {
                Refresh::Default { var, init } => RefreshStep::Default { var, init },
                Refresh::Follow { var, follow } => {
                    let index = follow
                        .elements
                        .and_then(|(_, index)| index)
                        .map(|j| &vars[j]);
                    RefreshStep::Follow(follow.resolve(var, index))
                }
            })
            .collect();
        Ok(Instance {
            shader,
            vars,
            refresh,
        })
    }

    /// Runs a shader variable's default against `state`, with its own budget: an initialiser, or a
    /// method of the shader (a default over earlier inputs) reading the instance's `vars`.
    fn run_default(
        &self,
        shader: ShaderId,
        init: FunctionId,
        vars: &mut Vec<Value>,
        state: &State,
    ) -> R<Value> {
        self.refill_budget();
        let f = self.m.function(init);
        let inst = matches!(f.kind, FunctionKind::Method(_)).then_some((shader, vars));
        Ok(self.invoke(f, Vec::new(), inst, state)?.0)
    }

    /// Calls a method without parameters on an instance.
    pub fn call_method(&self, inst: &mut Instance, method: Method<'_>, state: &State) -> R<()> {
        self.call_method_with_args(inst, method, &[], state)
            .map(|_| ())
    }

    /// Calls a method with arguments (as [`Self::call_function_with_state`]).
    pub fn call_method_with_args(
        &self,
        inst: &mut Instance,
        method: Method<'_>,
        args: &[Value],
        state: &State,
    ) -> R<(Value, Vec<Value>)> {
        let sh = self
            .m
            .shaders
            .get(inst.shader.index())
            .ok_or_else(|| InterpError::NotFound(format!("shader #{}", inst.shader.0)))?;
        let id = match method {
            Method::Id(id) => sh.methods.iter().copied().find(|&m| m == id),
            Method::Name(n) => sh
                .methods
                .iter()
                .copied()
                .find(|&m| self.m.function(m).name == n),
        }
        .ok_or_else(|| {
            InterpError::NotFound(format!("method {method:?} of shader `{}`", sh.name))
        })?;
        if inst.vars.len() != sh.vars.len()
            || !inst
                .vars
                .iter()
                .zip(&sh.vars)
                .all(|(v, d)| v.has_type(&d.ty, self.m))
        {
            return Err(InterpError::BadArguments(
                "instance variables do not match the shader".into(),
            ));
        }
        for step in &inst.refresh {
            match step {
                RefreshStep::Default { var, init } => {
                    let v = self.run_default(inst.shader, *init, &mut inst.vars, state)?;
                    inst.vars[*var] = v;
                }
                RefreshStep::Follow(f) => f.apply(state, &mut inst.vars[f.var]),
            }
        }
        self.refill_budget();
        self.host_call(
            self.m.function(id),
            args,
            Some((inst.shader, &mut inst.vars)),
            state,
        )
    }

    /// Runs a function body on prepared parameter values (one per parameter).
    fn invoke(
        &self,
        func: &Function,
        params: Vec<Value>,
        shader: Option<(ShaderId, &mut Vec<Value>)>,
        state: &State,
    ) -> R<(Value, Vec<Value>)> {
        // Initialisers (global constants and defaults) are single expressions: no check point of
        // their own, as in the JIT.
        if func.kind != FunctionKind::Init {
            self.check_point()?;
        }
        let mut locals: Vec<Value> = func
            .locals
            .iter()
            .map(|l| Value::zero(&l.ty, self.m))
            .collect();
        for (p, v) in func.params.iter().zip(params) {
            locals[p.local.index()] = v;
        }
        let mut frame = Frame {
            f: func,
            locals,
            shader,
            state,
        };
        let ret = match self.block(&mut frame, &func.body)? {
            Flow::Return(v) => v,
            _ => Value::zero(&func.ret, self.m),
        };
        let outs = func
            .params
            .iter()
            .filter(|p| p.mode != ParamMode::In)
            .map(|p| frame.locals[p.local.index()].clone())
            .collect();
        Ok((ret, outs))
    }

    /// Runs a block. An `else if` chain nests blocks as deep as it is long (the front end does not count
    /// chains as nesting): grow the stack on demand.
    fn block(&self, fr: &mut Frame<'_>, b: &Block) -> R<Flow> {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.block_inner(fr, b))
    }

    fn block_inner(&self, fr: &mut Frame<'_>, b: &Block) -> R<Flow> {
        for s in b {
            match self.stmt(fr, s)? {
                Flow::Normal => {}
                other => return Ok(other),
            }
        }
        Ok(Flow::Normal)
    }

    fn stmt(&self, fr: &mut Frame<'_>, s: &Stmt) -> R<Flow> {
        match s {
            Stmt::Expr(e) => {
                self.eval(fr, *e)?;
            }
            Stmt::Init { local, value } => {
                let v = match value {
                    Some(e) => self.eval(fr, *e)?,
                    None => Value::zero(&fr.f.locals[local.index()].ty, self.m),
                };
                fr.locals[local.index()] = v;
            }
            Stmt::If { cond, then, else_ } => {
                let c = self.eval(fr, *cond)?.b();
                return self.block(fr, if c { then } else { else_ });
            }
            Stmt::Loop { body, continuing } => loop {
                match self.block(fr, body)? {
                    Flow::Break => break,
                    Flow::Return(v) => return Ok(Flow::Return(v)),
                    Flow::Normal | Flow::Continue => {}
                }
                if let Flow::Return(v) = self.block(fr, continuing)? {
                    return Ok(Flow::Return(v));
                }
                // Going round again: the back edge, where the JIT checks.
                self.check_point()?;
            },
            Stmt::Switch { selector, cases } => {
                let sel = self.eval(fr, *selector)?.i();
                let start = cases
                    .iter()
                    .position(|c| c.values.contains(&sel))
                    .or_else(|| cases.iter().position(|c| c.default));
                if let Some(start) = start {
                    for c in &cases[start..] {
                        match self.block(fr, &c.body)? {
                            Flow::Normal => {}
                            Flow::Break => break,
                            other => return Ok(other),
                        }
                    }
                }
            }
            Stmt::Break => return Ok(Flow::Break),
            Stmt::Continue => return Ok(Flow::Continue),
            Stmt::Return(e) => {
                let v = match e {
                    Some(e) => self.eval(fr, *e)?,
                    None => Value::zero(&Type::Void, self.m),
                };
                return Ok(Flow::Return(v));
            }
            Stmt::Block(b) => return self.block(fr, b),
        }
        Ok(Flow::Normal)
    }

    pub(crate) fn ty<'f>(&self, fr: &Frame<'f>, e: ExprId) -> &'f Type {
        &fr.f.exprs[e.index()].ty
    }

    /// Evaluates one expression (growing the stack on demand: expression depth and call chains are
    /// bounded by the front end, but a host may run on a thread with a small stack).
    pub(crate) fn eval(&self, fr: &mut Frame<'_>, id: ExprId) -> R<Value> {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.eval_inner(fr, id))
    }

    pub(crate) fn eval_inner(&self, fr: &mut Frame<'_>, id: ExprId) -> R<Value> {
        let f = fr.f;
        let node = &f.exprs[id.index()];
        let ty = &node.ty;
        Ok(match &node.kind {
            Expr::Literal(l) => match l {
                Literal::Bool(b) => Value::Bool(*b),
                Literal::Int(i) if *ty == Type::BsdfComponents => Value::BsdfComponents(*i as u32),
                Literal::Int(i) => Value::Int(*i),
                Literal::Float(x) => Value::Float(*x),
                Literal::Double(x) => Value::Double(*x),
                Literal::String(s) => Value::String(s.clone()),
            },
            Expr::Load(p) => {
                let (root, steps) = self.resolve(fr, p)?;
                self.read(fr, root, &steps, ty)
            }
            Expr::State(v) => fr.state.get(*v).clone(),
            Expr::Unary { op, arg } => {
                let a = self.eval(fr, *arg)?;
                unary(*op, &a, ty)
            }
            Expr::Binary {
                op: BinaryOp::And,
                lhs,
                rhs,
            } if ty.is_scalar() => {
                Value::Bool(self.eval(fr, *lhs)?.b() && self.eval(fr, *rhs)?.b())
            }
            Expr::Binary {
                op: BinaryOp::Or,
                lhs,
                rhs,
            } if ty.is_scalar() => {
                Value::Bool(self.eval(fr, *lhs)?.b() || self.eval(fr, *rhs)?.b())
            }
            Expr::Binary { op, lhs, rhs } => {
                let (lt, rt) = (self.ty(fr, *lhs), self.ty(fr, *rhs));
                let a = self.eval(fr, *lhs)?;
                let b = self.eval(fr, *rhs)?;
                binary(*op, &a, lt, &b, rt, ty)
            }
            Expr::Select { cond, then, else_ } => {
                let c = self.eval(fr, *cond)?.b();
                self.eval(fr, if c { *then } else { *else_ })?
            }
            Expr::SelectLanes { cond, then, else_ } => {
                let mask = match self.eval(fr, *cond)?.lanes() {
                    Lanes::B(m) => m,
                    other => unreachable!("validated IR: lane mask {other:?}"),
                };
                let a = self.eval(fr, *then)?.lanes();
                let b = self.eval(fr, *else_)?.lanes();
                a.pick(&mask, b).into_value(ty)
            }
            Expr::Convert { arg } => {
                let from = self.ty(fr, *arg);
                let v = self.eval(fr, *arg)?;
                self.convert(v, from, ty)?
            }
            Expr::Construct { args } => {
                let mut vals = Vec::with_capacity(args.len());
                for a in args {
                    vals.push(self.eval(fr, *a)?);
                }
                construct(vals, ty)
            }
            Expr::Swizzle { base, lanes } => {
                let v = self.eval(fr, *base)?;
                let idx: Vec<usize> = lanes.iter().map(|&l| usize::from(l)).collect();
                v.lanes().select(&idx).into_value(ty)
            }
            Expr::Field { base, field } => match self.eval(fr, *base)? {
                Value::Struct(mut fs) => fs.swap_remove(*field as usize),
                other => unreachable!("validated IR: field of {other:?}"),
            },
            Expr::ArrayLength { array } => {
                // The length of a variable is read where it is, without copying the array.
                let len = match &f.exprs[array.index()].kind {
                    Expr::Load(p) => {
                        let (root, steps) = self.resolve(fr, p)?;
                        match self.read_ref(fr, root, &steps) {
                            Some(Value::Array(items)) => items.len(),
                            _ => 0,
                        }
                    }
                    _ => match self.eval(fr, *array)? {
                        Value::Array(items) => items.len(),
                        _ => 0,
                    },
                };
                Value::Int(len as i32)
            }
            Expr::Index { base, index } => {
                let bt = self.ty(fr, *base);
                let v = self.eval(fr, *base)?;
                let i = self.eval(fr, *index)?.i();
                self.child(&v, bt, &Step::Index(i))
                    .unwrap_or_else(|| Value::zero(ty, self.m))
            }
            Expr::Call { func, args } => {
                let callee = self.m.function(*func);
                let modes: Vec<ParamMode> = callee.params.iter().map(|p| p.mode).collect();
                let (ins, places) = self.args(
                    fr,
                    args,
                    &modes,
                    &callee
                        .params
                        .iter()
                        .map(|p| p.ty.clone())
                        .collect::<Vec<_>>(),
                )?;
                let shader = match (&callee.kind, &mut fr.shader) {
                    (FunctionKind::Method(_), Some((s, vars))) => Some((*s, &mut **vars)),
                    _ => None,
                };
                let (ret, outs) = self.invoke(callee, ins, shader, fr.state)?;
                self.write_back(fr, places, outs);
                ret
            }
            Expr::Builtin { func, args } => crate::builtins::call(self, fr, *func, args, ty)?,
            // Single-point: the form sema built from the argument (dialect section 8).
            Expr::Derivative {
                single_point: Some(d),
                ..
            } => self.eval(fr, *d)?,
            Expr::Derivative {
                arg,
                single_point: None,
                ..
            } => {
                return Err(InterpError::NonLinearDerivative(
                    format!("{:?}", f.exprs[arg.index()].kind)
                        .chars()
                        .take(60)
                        .collect(),
                ));
            }
            Expr::StateDifferential { var, axis } => match axis {
                Axis::X => fr.state.dx(*var).clone(),
                Axis::Y => fr.state.dy(*var).clone(),
            },
            Expr::Assign { place, op, value } => {
                let (root, steps) = self.resolve(fr, place)?;
                let v = self.eval(fr, *value)?;
                let new = match op {
                    None => v,
                    Some(op) => {
                        let old = self.read(fr, root, &steps, ty);
                        binary(*op, &old, ty, &v, self.ty(fr, *value), ty)
                    }
                };
                self.write(fr, root, &steps, new.clone());
                new
            }
            Expr::IncDec {
                place,
                increment,
                prefix,
            } => {
                let (root, steps) = self.resolve(fr, place)?;
                let old = self.read(fr, root, &steps, ty);
                let one = Lanes::I(vec![1])
                    .convert(ty.scalar().unwrap_or(Scalar::Int))
                    .broadcast(old.lanes().len());
                let one = one.into_value(ty);
                let new = binary(
                    if *increment {
                        BinaryOp::Add
                    } else {
                        BinaryOp::Sub
                    },
                    &old,
                    ty,
                    &one,
                    ty,
                    ty,
                );
                self.write(fr, root, &steps, new.clone());
                if *prefix { new } else { old }
            }
        })
    }

    /// Evaluates call arguments: values for `in`, current values (`inout`) or zero (`out`) for
    /// places, which are returned resolved for the copy-back.
    #[allow(clippy::type_complexity)]
    pub(crate) fn args(
        &self,
        fr: &mut Frame<'_>,
        args: &[Arg],
        modes: &[ParamMode],
        types: &[Type],
    ) -> R<(Vec<Value>, Vec<(PlaceRoot, Vec<Step>)>)> {
        let mut ins = Vec::with_capacity(args.len());
        let mut places = Vec::new();
        for ((a, mode), pty) in args.iter().zip(modes).zip(types) {
            match a {
                Arg::Value(e) => ins.push(self.eval(fr, *e)?),
                Arg::Place(p) => {
                    let (root, steps) = self.resolve(fr, p)?;
                    ins.push(match mode {
                        ParamMode::Out => Value::zero(pty, self.m),
                        _ => self.read(fr, root, &steps, pty),
                    });
                    places.push((root, steps));
                }
            }
        }
        Ok((ins, places))
    }

    pub(crate) fn write_back(
        &self,
        fr: &mut Frame<'_>,
        places: Vec<(PlaceRoot, Vec<Step>)>,
        outs: Vec<Value>,
    ) {
        for ((root, steps), v) in places.into_iter().zip(outs) {
            self.write(fr, root, &steps, v);
        }
    }
}

pub(crate) fn to_spectrum(v: &Value) -> metasl_runtime::MslSpectrum {
    let mut s = metasl_runtime::MslSpectrum::splat(0.0);
    for (d, x) in s.samples.iter_mut().zip(v.floats()) {
        *d = x;
    }
    s
}

/// `Expr::Construct` of lane types, structs and arrays.
fn construct(vals: Vec<Value>, ty: &Type) -> Value {
    match ty {
        Type::Struct(_) => Value::Struct(vals),
        Type::Array(..) => Value::Array(vals),
        _ => {
            let mut it = vals.iter();
            let mut lanes = it
                .next()
                .expect("validated IR: constructor has pieces")
                .lanes();
            for v in it {
                lanes.extend(v.lanes());
            }
            lanes
                .broadcast(ty.component_count().unwrap_or(1) as usize)
                .into_value(ty)
        }
    }
}

fn unary(op: UnaryOp, a: &Value, ty: &Type) -> Value {
    if let Value::BsdfComponents(b) = a {
        return Value::BsdfComponents(!b);
    }
    let l = match (op, a.lanes()) {
        (UnaryOp::Neg, Lanes::I(v)) => Lanes::I(v.into_iter().map(i32::wrapping_neg).collect()),
        (UnaryOp::Neg, Lanes::F(v)) => Lanes::F(v.into_iter().map(|x| -x).collect()),
        (UnaryOp::Neg, Lanes::D(v)) => Lanes::D(v.into_iter().map(|x| -x).collect()),
        (UnaryOp::Not, Lanes::B(v)) => Lanes::B(v.into_iter().map(|x| !x).collect()),
        (UnaryOp::BitNot, Lanes::I(v)) => Lanes::I(v.into_iter().map(|x| !x).collect()),
        _ => unreachable!("validated IR: {op:?} on {a:?}"),
    };
    l.into_value(ty)
}

fn int_div(a: i32, b: i32) -> i32 {
    if b == 0 { 0 } else { a.wrapping_div(b) }
}

fn int_rem(a: i32, b: i32) -> i32 {
    if b == 0 { 0 } else { a.wrapping_rem(b) }
}

fn zip<T: Copy, U>(a: &[T], b: &[T], f: impl Fn(T, T) -> U) -> Vec<U> {
    let n = a.len().max(b.len());
    // One side may be a single scalar lane (matrix-by-scalar): repeat it.
    (0..n)
        .map(|i| {
            f(
                a[if a.len() == 1 { 0 } else { i }],
                b[if b.len() == 1 { 0 } else { i }],
            )
        })
        .collect()
}

/// A binary operator on evaluated operands (`And`/`Or` here are the lane-wise, non-short-circuit
/// forms; scalars short-circuit in `eval`).
pub(crate) fn binary(op: BinaryOp, a: &Value, at: &Type, b: &Value, bt: &Type, ty: &Type) -> Value {
    use BinaryOp::*;
    match (a, b) {
        (Value::String(x), Value::String(y)) => {
            return Value::Bool(if op == Eq { x == y } else { x != y });
        }
        (Value::BsdfComponents(x), Value::BsdfComponents(y)) => {
            return match op {
                BitAnd => Value::BsdfComponents(x & y),
                BitOr => Value::BsdfComponents(x | y),
                BitXor => Value::BsdfComponents(x ^ y),
                Eq => Value::Bool(x == y),
                _ => Value::Bool(x != y),
            };
        }
        _ => {}
    }
    if op == MatMul {
        return matmul(a, at, b, bt, ty);
    }
    let (la, lb) = (a.lanes(), b.lanes());
    if op.is_comparison() {
        let cmp: Vec<bool> = match (&la, &lb) {
            (Lanes::B(x), Lanes::B(y)) => zip(x, y, |p, q| compare(op, p, q)),
            (Lanes::I(x), Lanes::I(y)) => zip(x, y, |p, q| compare(op, p, q)),
            (Lanes::F(x), Lanes::F(y)) => zip(x, y, |p, q| compare(op, p, q)),
            (Lanes::D(x), Lanes::D(y)) => zip(x, y, |p, q| compare(op, p, q)),
            _ => unreachable!("validated IR: comparison operands agree"),
        };
        // Spectrum and matrix equality is one bool: all lanes equal (==) / any differs (!=).
        return if ty.is_scalar() && cmp.len() > 1 {
            Value::Bool(if op == Ne {
                cmp.iter().any(|&x| x)
            } else {
                cmp.iter().all(|&x| x)
            })
        } else {
            Lanes::B(cmp).into_value(ty)
        };
    }
    let out = match (la, lb) {
        (Lanes::B(x), Lanes::B(y)) => Lanes::B(zip(&x, &y, |p, q| match op {
            And => p && q,
            Or => p || q,
            _ => p != q,
        })),
        (Lanes::I(x), Lanes::I(y)) => Lanes::I(zip(&x, &y, |p, q| match op {
            Add => p.wrapping_add(q),
            Sub => p.wrapping_sub(q),
            Mul => p.wrapping_mul(q),
            Div => int_div(p, q),
            Rem => int_rem(p, q),
            BitAnd => p & q,
            BitOr => p | q,
            BitXor => p ^ q,
            Shl => p.wrapping_shl(q as u32),
            Shr => p.wrapping_shr(q as u32),
            _ => unreachable!("validated IR: {op:?} on ints"),
        })),
        (Lanes::F(x), Lanes::F(y)) => Lanes::F(zip(&x, &y, |p, q| match op {
            Add => p + q,
            Sub => p - q,
            Mul => p * q,
            Div => p / q,
            Rem => libm::fmodf(p, q),
            _ => unreachable!("validated IR: {op:?} on floats"),
        })),
        (Lanes::D(x), Lanes::D(y)) => Lanes::D(zip(&x, &y, |p, q| match op {
            Add => p + q,
            Sub => p - q,
            Mul => p * q,
            Div => p / q,
            Rem => libm::fmod(p, q),
            _ => unreachable!("validated IR: {op:?} on doubles"),
        })),
        _ => unreachable!("validated IR: operand lane kinds agree"),
    };
    out.into_value(ty)
}

fn compare<T: PartialOrd>(op: BinaryOp, a: T, b: T) -> bool {
    match op {
        BinaryOp::Eq => a == b,
        BinaryOp::Ne => a != b,
        BinaryOp::Lt => a < b,
        BinaryOp::Le => a <= b,
        BinaryOp::Gt => a > b,
        _ => a >= b,
    }
}

/// `M * v`, `v * M`, `A * B` with row-major storage; sums accumulate left to right.
fn matmul(a: &Value, at: &Type, b: &Value, bt: &Type, ty: &Type) -> Value {
    let (x, y) = (a.lanes(), b.lanes());
    // (rows of the left operand, inner dimension, columns of the right operand)
    let (r, k, c) = match (at, bt) {
        (Type::Matrix(_, r, k), Type::Vector(..)) => (*r, *k, 1),
        (Type::Vector(_, k), Type::Matrix(_, _, c)) => (1, *k, *c),
        (Type::Matrix(_, r, k), Type::Matrix(_, _, c)) => (*r, *k, *c),
        _ => unreachable!("validated IR: matmul shapes"),
    };
    let (r, k, c) = (usize::from(r), usize::from(k), usize::from(c));
    macro_rules! mm {
        ($p:expr, $q:expr, $zero:expr) => {{
            let mut out = vec![$zero; r * c];
            for i in 0..r {
                for j in 0..c {
                    let mut s = $zero;
                    for t in 0..k {
                        s += $p[i * k + t] * $q[t * c + j];
                    }
                    out[i * c + j] = s;
                }
            }
            out
        }};
    }
    match (x, y) {
        (Lanes::F(p), Lanes::F(q)) => Lanes::F(mm!(p, q, 0.0f32)),
        (Lanes::D(p), Lanes::D(q)) => Lanes::D(mm!(p, q, 0.0f64)),
        _ => unreachable!("validated IR: matmul of float matrices"),
    }
    .into_value(ty)
}
