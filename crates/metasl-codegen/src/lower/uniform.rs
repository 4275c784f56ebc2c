//! Which values of a quad kernel are the same in every executing lane, so the control flow that depends
//! on them can stay real branches (no masks, no blends) in a quad kernel.
//!
//! Uniform are literals, constants, the shader inputs that are the same for every point (not following
//! the state, `default_to_state`, and with a default that reads neither the state nor other variables),
//! parameters the call site passes uniform values, and whatever is computed from uniform values only,
//! outside divergent control flow. State, derivatives (their lanes' neighbours may be off), texture
//! lookups and calls of user functions are not. A local is uniform when every write to it is a uniform
//! value written where every executing lane writes it (no divergent `if`, `?:`, `&&`/`||`, `switch` or
//! loop around it); that is decided for all locals of a function together, as a fixed point (each pass
//! can only take locals out).
//!
//! A loop is uniform when it is entered in uniform control flow and every `break` and `continue` that
//! leaves it is taken by all executing lanes together; a `return` inside does not matter (the lanes that
//! return stop, the others still agree). Uniform here means uniform among the executing lanes: lanes that
//! are off may hold anything, which is why a uniform condition is read from an executing lane.
//!
//! Uniform values are also *computed* once, at one lane, where that saves work ([`ScalarForm`]): a
//! uniform expression whose four-lane form would run something once per lane (integer division, the
//! runtime's spectrum services, a builtin without a four-lane lowering) or, in precise mode, a
//! transcendental (one libm call instead of the four-lane polynomial) is lowered at one point in scalar
//! registers and broadcast where a varying value meets it; its result is then the single-point one bit
//! for bit. The expression's leaves (variables read from memory or registers) are read at four lanes and
//! lane 0 taken: inputs and literals are the same in every lane, and a uniform local is the same in
//! every lane that executed its writes, which is every lane when all four execute where it is read
//! (executing lanes only leave a function activation's uniform control flow, never rejoin it).

use metasl_ir::{
    Arg, Builtin, Expr, ExprId, FunctionId, Module, Place, PlaceRoot, Projection, Stmt, VarRole,
};
use std::cell::RefCell;
use std::collections::HashSet;

/// The uniformity of one inlined activation of a function.
pub(super) struct Uniformity {
    func: FunctionId,
    locals: Vec<bool>,
    /// Per shader variable of the function's shader: the same in every lane.
    inputs: Vec<bool>,
    /// Loops (by the address of their statement) whose exits every executing lane takes together.
    loops: HashSet<usize>,
    memo: RefCell<Vec<Option<bool>>>,
    /// Per expression: its [`ScalarForm`] (once asked).
    scalar: RefCell<Vec<Option<ScalarForm>>>,
}

/// Whether, and how, a uniform expression can be computed once at one lane ([`Uniformity::scalar_form`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct ScalarForm {
    /// Every node is pure and of a flat type of float, int and bool lanes; leaves are reads.
    pub(super) ok: bool,
    /// Its four-lane form would do something once per lane, or call a precise transcendental.
    pub(super) gain: bool,
    /// A leaf reads a local, or at an index computed from one (lane 0 is right only where all four lanes
    /// execute).
    pub(super) reads_locals: bool,
}

/// Per shader variable of `shader`: whether it is an input that is the same for every point.
pub(super) fn uniform_inputs(ir: &Module, shader: metasl_ir::ShaderId) -> Vec<bool> {
    let sh = &ir.shaders[shader.index()];
    sh.vars
        .iter()
        .map(|v| {
            v.role == VarRole::Input
                && !v.annotations.iter().any(|a| a.name == "default_to_state")
                && v.default.is_none_or(|init| !reads_point_values(ir, init))
        })
        .collect()
}

/// Whether `f`, or a function it calls, reads the state or a shader variable.
fn reads_point_values(ir: &Module, f: FunctionId) -> bool {
    let mut todo = vec![f];
    let mut seen = HashSet::new();
    while let Some(f) = todo.pop() {
        if !seen.insert(f) {
            continue;
        }
        for e in &ir.function(f).exprs {
            match &e.kind {
                Expr::State(_) | Expr::StateDifferential { .. } => return true,
                Expr::Load(p) if matches!(p.root, PlaceRoot::ShaderVar(_)) => return true,
                Expr::Call { func, .. } => todo.push(*func),
                _ => {}
            }
        }
    }
    false
}

/// Whether `ty` is flat and made of float, int and bool lanes only (what one lane computes in scalar
/// registers and a broadcast widens).
fn scalar_lanes(ir: &Module, ty: &metasl_ir::Type) -> bool {
    use crate::layout::LaneKind;
    *ty != metasl_ir::Type::Void
        && crate::layout::is_flat(ir, ty)
        && crate::layout::flat_lanes(ir, ty)
            .iter()
            .all(|k| matches!(k, LaneKind::F32 | LaneKind::I32 | LaneKind::Bool))
}

fn loop_key(s: &Stmt) -> usize {
    s as *const Stmt as usize
}

impl Uniformity {
    /// The analysis of `func` called with parameters of the given uniformity; `inputs` as
    /// [`uniform_inputs`] gives them for its shader (empty for a global function).
    pub(super) fn analyze(
        ir: &Module,
        func: FunctionId,
        params: &[bool],
        inputs: Vec<bool>,
    ) -> Self {
        let f = ir.function(func);
        let mut locals = vec![true; f.locals.len()];
        for (p, &u) in f.params.iter().zip(params) {
            locals[p.local.index()] = u;
        }
        let mut u = Uniformity {
            func,
            locals,
            inputs,
            loops: HashSet::new(),
            memo: RefCell::new(vec![None; f.exprs.len()]),
            scalar: RefCell::new(vec![None; f.exprs.len()]),
        };
        loop {
            let before = u.locals.clone();
            u.memo.borrow_mut().iter_mut().for_each(|m| *m = None);
            u.loops.clear();
            u.walk(ir, &f.body, true);
            if u.locals == before {
                break;
            }
        }
        u
    }

    /// Whether loop statement `s` is uniform.
    pub(super) fn is_uniform_loop(&self, s: &Stmt) -> bool {
        self.loops.contains(&loop_key(s))
    }

    /// Whether the value of `e` is the same in every executing lane.
    pub(super) fn expr(&self, ir: &Module, e: ExprId) -> bool {
        if let Some(u) = self.memo.borrow().get(e.index()).copied().flatten() {
            return u;
        }
        // Recursion follows the expression tree, as the lowering's does (`Lower::expr`).
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.expr_of(ir, e))
    }

    fn expr_of(&self, ir: &Module, e: ExprId) -> bool {
        let f = ir.function(self.func);
        let kind = &f.exprs[e.index()].kind;
        let u = match kind {
            Expr::Literal(_) => true,
            Expr::Load(p) => self.place(ir, p),
            Expr::State(_) | Expr::StateDifferential { .. } | Expr::Derivative { .. } => false,
            Expr::Call { .. } => false,
            Expr::Builtin { func, args } => {
                !matches!(
                    func,
                    Builtin::Tex1D | Builtin::Tex2D | Builtin::Tex3D | Builtin::TexCube
                ) && args.iter().all(|a| match a {
                    Arg::Value(v) => self.expr(ir, *v),
                    Arg::Place(_) => false,
                })
            }
            Expr::Assign { place, op, value } => {
                self.expr(ir, *value) && (op.is_none() || self.place(ir, place))
            }
            Expr::IncDec { place, .. } => self.place(ir, place),
            other => other.operands().into_iter().all(|o| self.expr(ir, o)),
        };
        if let Some(m) = self.memo.borrow_mut().get_mut(e.index()) {
            *m = Some(u);
        }
        u
    }

    /// How `e` (a uniform expression) can be computed at one lane; `precise`: the math mode calls libm.
    pub(super) fn scalar_form(&self, ir: &Module, e: ExprId, precise: bool) -> ScalarForm {
        if let Some(s) = self.scalar.borrow().get(e.index()).copied().flatten() {
            return s;
        }
        // Recursion follows the expression tree, as the lowering's does (`Lower::expr`).
        let s = stacker::maybe_grow(64 * 1024, 1024 * 1024, || {
            self.scalar_form_of(ir, e, precise)
        });
        if let Some(m) = self.scalar.borrow_mut().get_mut(e.index()) {
            *m = Some(s);
        }
        s
    }

    fn scalar_form_of(&self, ir: &Module, e: ExprId, precise: bool) -> ScalarForm {
        let no = ScalarForm::default();
        let f = ir.function(self.func);
        let node = &f.exprs[e.index()];
        if !self.expr(ir, e) || !scalar_lanes(ir, &node.ty) {
            return no;
        }
        let leaf = |reads_locals: bool| ScalarForm {
            ok: true,
            gain: false,
            reads_locals,
        };
        let non_flat = |x: &ExprId| !crate::layout::is_flat(ir, &f.exprs[x.index()].ty);
        let (gain, operands) = match &node.kind {
            Expr::Literal(_) => return leaf(false),
            // Lane 0 of a local, or of an element at an index that may read one, is right only where
            // all four lanes execute.
            Expr::Load(p) => {
                let computed_index = p.path.iter().any(|proj| {
                    matches!(proj, Projection::Index(i)
                        if !matches!(f.exprs[i.index()].kind, Expr::Literal(_)))
                });
                return leaf(matches!(p.root, PlaceRoot::Local(_)) || computed_index);
            }
            // Elements and fields of memory values are reads too.
            Expr::Index { base, .. } | Expr::Field { base, .. } if non_flat(base) => {
                return leaf(true);
            }
            Expr::ArrayLength { .. } => return leaf(true),
            Expr::State(_)
            | Expr::StateDifferential { .. }
            | Expr::Derivative { .. }
            | Expr::Call { .. }
            | Expr::Assign { .. }
            | Expr::IncDec { .. } => return no,
            Expr::Builtin { func, args } => {
                let mut vals = Vec::with_capacity(args.len());
                for a in args {
                    match a {
                        Arg::Value(v) => vals.push(*v),
                        Arg::Place(_) => return no,
                    }
                }
                let tys: Vec<metasl_ir::Type> =
                    vals.iter().map(|v| f.exprs[v.index()].ty.clone()).collect();
                // In precise mode a transcendental is one libm call instead of the four-lane code.
                let transcendental = super::builtin::libm_fn(*func).is_some();
                let gain =
                    !super::builtin::runs_at_four_lanes(*func, &tys) || precise && transcendental;
                (gain, vals)
            }
            Expr::Binary { op, lhs, rhs } => {
                use metasl_ir::BinaryOp::*;
                let ints = node.ty.is_int_based();
                (
                    ints && matches!(op, Div | Rem | Shl | Shr),
                    vec![*lhs, *rhs],
                )
            }
            Expr::Convert { arg } => {
                let from = &f.exprs[arg.index()].ty;
                let spectrum =
                    (*from == metasl_ir::Type::Spectrum) != (node.ty == metasl_ir::Type::Spectrum);
                (spectrum, vec![*arg])
            }
            other => (false, other.operands().into_iter().collect()),
        };
        let mut form = ScalarForm {
            ok: true,
            gain,
            reads_locals: false,
        };
        for o in operands {
            let s = self.scalar_form(ir, o, precise);
            if !s.ok {
                return no;
            }
            form.gain |= s.gain;
            form.reads_locals |= s.reads_locals;
        }
        form
    }

    fn place(&self, ir: &Module, p: &Place) -> bool {
        let root = match p.root {
            PlaceRoot::Local(l) => self.locals[l.index()],
            PlaceRoot::ShaderVar(v) => self.inputs.get(v.index()).copied().unwrap_or(false),
        };
        root && p.path.iter().all(|proj| match proj {
            Projection::Index(e) => self.expr(ir, *e),
            _ => true,
        })
    }

    fn make_varying(&mut self, p: &Place) {
        if let PlaceRoot::Local(l) = p.root
            && self.locals[l.index()]
        {
            self.locals[l.index()] = false;
            self.memo.borrow_mut().iter_mut().for_each(|m| *m = None);
        }
    }

    /// Marks what `e` writes in control flow of uniformity `ctx`.
    fn effects(&mut self, ir: &Module, e: ExprId, ctx: bool) {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.effects_of(ir, e, ctx))
    }

    fn effects_of(&mut self, ir: &Module, e: ExprId, ctx: bool) {
        let f = ir.function(self.func);
        let kind = &f.exprs[e.index()].kind;
        match kind {
            Expr::Assign { place, value, .. } => {
                self.effects(ir, *value, ctx);
                if !ctx || !self.expr(ir, e) || !self.place_indices(ir, place) {
                    self.make_varying(place);
                }
            }
            Expr::IncDec { place, .. } => {
                if !ctx || !self.place(ir, place) {
                    self.make_varying(place);
                }
            }
            Expr::Call { args, .. } | Expr::Builtin { args, .. } => {
                for a in args {
                    match a {
                        Arg::Value(v) => self.effects(ir, *v, ctx),
                        // What a call writes back is not analysed: varying.
                        Arg::Place(p) => self.make_varying(p),
                    }
                }
            }
            Expr::Select { cond, then, else_ } => {
                self.effects(ir, *cond, ctx);
                let c = ctx && self.expr(ir, *cond);
                self.effects(ir, *then, c);
                self.effects(ir, *else_, c);
            }
            Expr::Binary {
                op: metasl_ir::BinaryOp::And | metasl_ir::BinaryOp::Or,
                lhs,
                rhs,
            } => {
                self.effects(ir, *lhs, ctx);
                let c = ctx && self.expr(ir, *lhs);
                self.effects(ir, *rhs, c);
            }
            other => {
                for o in other.operands() {
                    self.effects(ir, o, ctx);
                }
            }
        }
    }

    fn place_indices(&self, ir: &Module, p: &Place) -> bool {
        p.path.iter().all(|proj| match proj {
            Projection::Index(e) => self.expr(ir, *e),
            _ => true,
        })
    }

    fn walk(&mut self, ir: &Module, stmts: &[Stmt], ctx: bool) {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.walk_block(ir, stmts, ctx))
    }

    fn walk_block(&mut self, ir: &Module, stmts: &[Stmt], ctx: bool) {
        for s in stmts {
            match s {
                Stmt::Expr(e) => self.effects(ir, *e, ctx),
                Stmt::Init { local, value } => {
                    if let Some(v) = value {
                        self.effects(ir, *v, ctx);
                    }
                    let uniform = ctx && value.is_none_or(|v| self.expr(ir, v));
                    if !uniform && self.locals[local.index()] {
                        self.locals[local.index()] = false;
                        self.memo.borrow_mut().iter_mut().for_each(|m| *m = None);
                    }
                }
                Stmt::If { cond, then, else_ } => {
                    self.effects(ir, *cond, ctx);
                    let c = ctx && self.expr(ir, *cond);
                    self.walk(ir, then, c);
                    self.walk(ir, else_, c);
                }
                Stmt::Loop { body, continuing } => {
                    let uniform = ctx && self.exits_uniform(ir, body, true, true, true);
                    if uniform {
                        self.loops.insert(loop_key(s));
                    }
                    self.walk(ir, body, uniform);
                    self.walk(ir, continuing, uniform);
                }
                Stmt::Switch { selector, cases } => {
                    self.effects(ir, *selector, ctx);
                    let uniform = ctx
                        && self.expr(ir, *selector)
                        && cases
                            .iter()
                            .all(|c| self.exits_uniform(ir, &c.body, true, true, false));
                    for c in cases {
                        self.walk(ir, &c.body, uniform);
                    }
                }
                Stmt::Block(b) => self.walk(ir, b, ctx),
                Stmt::Break | Stmt::Continue | Stmt::Return(_) => {
                    if let Stmt::Return(Some(v)) = s {
                        self.effects(ir, *v, ctx);
                    }
                }
            }
        }
    }

    /// Whether every exit in `stmts` that leaves the construct being checked is in control flow of
    /// uniformity `ctx`: its `break`s when `breaks` (not those of a nested loop or `switch`), its
    /// `continue`s when `continues` (a loop's: not those of a nested loop; a `switch` passes them on).
    fn exits_uniform(
        &self,
        ir: &Module,
        stmts: &[Stmt],
        ctx: bool,
        breaks: bool,
        continues: bool,
    ) -> bool {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || {
            self.exits_uniform_in(ir, stmts, ctx, breaks, continues)
        })
    }

    fn exits_uniform_in(
        &self,
        ir: &Module,
        stmts: &[Stmt],
        ctx: bool,
        breaks: bool,
        continues: bool,
    ) -> bool {
        stmts.iter().all(|s| match s {
            Stmt::Break => ctx || !breaks,
            Stmt::Continue => ctx || !continues,
            Stmt::If { cond, then, else_ } => {
                let c = ctx && self.expr(ir, *cond);
                self.exits_uniform(ir, then, c, breaks, continues)
                    && self.exits_uniform(ir, else_, c, breaks, continues)
            }
            Stmt::Block(b) => self.exits_uniform(ir, b, ctx, breaks, continues),
            Stmt::Switch { selector, cases } => {
                let c = ctx && self.expr(ir, *selector);
                cases
                    .iter()
                    .all(|k| self.exits_uniform(ir, &k.body, c, false, continues))
            }
            Stmt::Loop { .. } | Stmt::Expr(_) | Stmt::Init { .. } | Stmt::Return(_) => true,
        })
    }
}
