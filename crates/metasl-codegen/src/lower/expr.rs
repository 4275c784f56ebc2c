//! The expression dispatch: one `match` over [`Expr`] sending each node to its lowering, plus the nodes
//! lowered here directly (literals, unary operators, `?:` with a branch and component-wise, swizzles, constructors,
//! assignments and `++`/`--`, state variables and their differentials, single-point derivatives).

use crate::error::Result;
use crate::layout::{array_stride, field_offset, is_flat, lane_count};
use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{Block, InstBuilder, Value, types};
use cranelift_module::Module;
use metasl_ir::{Axis, Expr, ExprId, Literal, Scalar, StateVar, Type, UnaryOp};
use smallvec::smallvec;

use crate::lower::place::{literal_index, struct_field};
use crate::lower::stmt::SPECULATION_BUDGET;
use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, unsupported};

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// A scalar value (one lane).
    pub(super) fn scalar(&mut self, e: ExprId) -> Result<Value> {
        match self.expr(e)? {
            Val::Lanes(l) if l.len() == 1 => Ok(l[0]),
            _ => Err(unsupported("non-scalar condition")),
        }
    }

    pub(super) fn lanes_of(&mut self, e: ExprId) -> Result<LaneValues> {
        match self.expr(e)? {
            Val::Lanes(l) => Ok(l),
            _ => Err(unsupported("array value where lanes are expected")),
        }
    }

    /// Lowers one expression. Recursion follows the expression tree and, through inlined calls, the call
    /// chain; both are bounded by the front end, and the stack grows on demand so a small host thread
    /// stack suffices.
    pub(super) fn expr(&mut self, id: ExprId) -> Result<Val> {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || {
            if self.x4() {
                if let Some(v) = self.quad_uniform_expr(id) {
                    return v;
                }
            } else if self.uniform_leaves && self.is_uniform_leaf(id) {
                return self.uniform_leaf(id);
            }
            self.expr_inner(id)
        })
    }

    pub(super) fn expr_inner(&mut self, id: ExprId) -> Result<Val> {
        let f = self.func();
        let node = &f.exprs[id.index()];
        let ty = &node.ty;
        match &node.kind {
            Expr::Literal(lit) if self.x4() => Ok(Val::Lanes(smallvec![match lit {
                Literal::Bool(v) => self.konst(types::I32X4, if *v { u64::MAX } else { 0 }),
                Literal::Int(v) => self.konst(types::I32X4, i64::from(*v) as u64),
                Literal::Float(v) => self.fconst(*v),
                Literal::Double(_) => return Err(unsupported("double in a quad kernel")),
                Literal::String(_) => return Err(unsupported("String values")),
            }])),
            Expr::Literal(lit) => Ok(Val::Lanes(smallvec![match lit {
                Literal::Bool(v) => self.konst(types::I8, u64::from(*v)),
                Literal::Int(v) => self.konst(types::I32, i64::from(*v) as u64),
                Literal::Float(v) => self.fconst(*v),
                Literal::Double(v) => self.konst(types::F64, v.to_bits()),
                Literal::String(_) => return Err(unsupported("String values")),
            }])),
            Expr::Load(place) => {
                let loc = self.place(place)?;
                self.read_loc(&loc)
            }
            Expr::State(v) => self.state_var(*v, self.state),
            Expr::Unary { op, arg } => {
                let a = self.lanes_of(*arg)?;
                let s = ty.scalar();
                let out = a
                    .into_iter()
                    .map(|x| match (op, s) {
                        (UnaryOp::Neg, Some(Scalar::Int)) => self.b.ins().ineg(x),
                        (UnaryOp::Neg, _) => self.b.ins().fneg(x),
                        (UnaryOp::Not, _) if self.x4() => self.b.ins().bnot(x),
                        (UnaryOp::Not, _) => self.b.ins().icmp_imm_s(IntCC::Equal, x, 0),
                        (UnaryOp::BitNot, _) => self.b.ins().bnot(x),
                    })
                    .collect();
                Ok(Val::Lanes(out))
            }
            Expr::Binary { op, lhs, rhs } => self.binary(*op, *lhs, *rhs, ty),
            Expr::Select { cond, then, else_ } => {
                let c = self.scalar(*cond)?;
                let mut budget = SPECULATION_BUDGET;
                if self.speculatable(*then, &mut budget) && self.speculatable(*else_, &mut budget) {
                    // Both arms are cheap and pure: evaluate both, no branch to mispredict.
                    let (a, b) = (self.lanes_of(*then)?, self.lanes_of(*else_)?);
                    let lanes = a
                        .iter()
                        .zip(&b)
                        .map(|(x, y)| self.select_branchless(c, *x, *y))
                        .collect();
                    return Ok(Val::Lanes(lanes));
                }
                if self.x4() && self.is_uniform(*cond) {
                    let cs = self.uniform_condition(c);
                    return self.branch_value(cs, *then, *else_, ty);
                }
                if self.x4() {
                    return self.quad_select(c, *then, *else_, ty);
                }
                self.branch_value(c, *then, *else_, ty)
            }
            // Component-wise `?:`: the mask, then both operands, then one `select` per lane.
            Expr::SelectLanes { cond, then, else_ } => {
                let mask = self.lanes_of(*cond)?;
                let a = self.lanes_of(*then)?;
                let b = self.lanes_of(*else_)?;
                let lanes = mask
                    .iter()
                    .zip(a.iter().zip(&b))
                    .map(|(c, (x, y))| self.select_branchless(*c, *x, *y))
                    .collect();
                Ok(Val::Lanes(lanes))
            }
            Expr::Convert { arg } => {
                let from = self.node_ty(*arg).clone();
                let v = self.expr(*arg)?;
                self.convert(v, &from, ty)
            }
            Expr::Construct { args } => self.construct(args, ty),
            Expr::Swizzle { base, lanes } => {
                let v = self.lanes_of(*base)?;
                Ok(Val::Lanes(lanes.iter().map(|&l| v[l as usize]).collect()))
            }
            Expr::Field { base, field } => {
                let bty = self.node_ty(*base).clone();
                let v = self.expr(*base)?;
                self.field_of(v, &bty, *field)
            }
            Expr::ArrayLength { array } => match self.expr(*array)? {
                Val::Unsized { len, .. } => {
                    let len = if self.b.func.dfg.value_type(len).is_vector() {
                        len
                    } else {
                        self.widen(crate::layout::LaneKind::I32, len)
                    };
                    Ok(Val::Lanes(smallvec![len]))
                }
                _ => match self.node_ty(*array) {
                    Type::Array(_, Some(n)) => {
                        let t = self.reg(crate::layout::LaneKind::I32);
                        Ok(Val::Lanes(smallvec![self.konst(t, i64::from(*n) as u64)]))
                    }
                    _ => Err(unsupported("length of a value that is not an array")),
                },
            },
            Expr::Index { base, index } => {
                let bty = self.node_ty(*base).clone();
                let v = self.expr(*base)?;
                if let Some(k) = literal_index(self.func(), *index)
                    && let Some(element) = self.index_literal(&v, &bty, k)?
                {
                    return Ok(element);
                }
                let i = self.scalar(*index)?;
                self.index_of(v, &bty, i)
            }
            Expr::Call { func, args } => self.call(*func, args),
            Expr::Builtin { func, args } => self.builtin(*func, args, ty),
            // Quad kernels: differences across the quad, of any argument.
            Expr::Derivative { axis, arg, .. } if self.x4() => self.quad_derivative(*axis, *arg),
            // Single-point: the form sema built from the argument (dialect section 8).
            Expr::Derivative {
                single_point: Some(d),
                ..
            } => self.expr(*d),
            Expr::Derivative {
                single_point: None, ..
            } => Err(crate::error::CodegenError::Compile {
                function: String::new(),
                message: "`ddx`/`ddy` of an expression that is not linear in the state has no \
                          single-point form (dialect section 8): call this through its quad kernel"
                    .into(),
            }),
            Expr::StateDifferential { var, axis } => {
                let block = match axis {
                    Axis::X => self.state_dx,
                    Axis::Y => self.state_dy,
                };
                self.state_var(*var, block)
            }
            Expr::Assign { place, op, value } => {
                let loc = self.place(place)?;
                let v = self.expr(*value)?;
                let new = match op {
                    None => v,
                    Some(op) => {
                        let old = self.read_loc(&loc)?;
                        let vty = self.node_ty(*value).clone();
                        self.binary_values(*op, old, &loc.ty.clone(), v, &vty, ty)?
                    }
                };
                self.write_loc(&loc, &new)?;
                Ok(new)
            }
            Expr::IncDec {
                place,
                increment,
                prefix,
            } => {
                let loc = self.place(place)?;
                let old = self.read_loc(&loc)?;
                let s = ty.scalar().unwrap_or(Scalar::Int);
                let new: Vec<Value> = old
                    .lanes()
                    .iter()
                    .map(|&x| match (s, increment) {
                        (Scalar::Int, inc) if self.x4() => {
                            let one = self.konst(types::I32X4, 1);
                            if *inc {
                                self.b.ins().iadd(x, one)
                            } else {
                                self.b.ins().isub(x, one)
                            }
                        }
                        (Scalar::Int, true) => self.b.ins().iadd_imm_s(x, 1),
                        (Scalar::Int, false) => self.b.ins().iadd_imm_s(x, -1),
                        (Scalar::Double, inc) => {
                            let one = self.b.ins().f64const(1.0);
                            if *inc {
                                self.b.ins().fadd(x, one)
                            } else {
                                self.b.ins().fsub(x, one)
                            }
                        }
                        (_, inc) => {
                            let one = self.fconst(1.0);
                            if *inc {
                                self.b.ins().fadd(x, one)
                            } else {
                                self.b.ins().fsub(x, one)
                            }
                        }
                    })
                    .collect();
                let new = Val::Lanes(new.into());
                self.write_loc(&loc, &new)?;
                Ok(if *prefix { new } else { old })
            }
        }
    }

    pub(super) fn state_var(&mut self, v: StateVar, block: Value) -> Result<Val> {
        let off = self.env.state_layout.offsets[v.index()] * self.scale();
        let addr = self.b.ins().iadd_imm_s(block, i64::from(off));
        let ty = v.ty();
        if !is_flat(self.ir(), &ty) {
            // The state blocks are read-only during a call: an array is used in place, not copied.
            return Ok(Val::Mem { addr, ty });
        }
        self.load_value(addr, &ty)
    }

    /// `c ? then : else` with only one arm evaluated; the result flows through block parameters.
    pub(super) fn branch_value(
        &mut self,
        c: Value,
        then: ExprId,
        else_: ExprId,
        ty: &Type,
    ) -> Result<Val> {
        let (tb, eb, merge) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        self.b.ins().brif(c, tb, &[], eb, &[]);
        self.enter(tb);
        let a = self.expr(then)?;
        let a_args = self.val_params(&a, ty, merge)?;
        self.b.ins().jump(merge, &a_args);
        self.enter(eb);
        let b = self.expr(else_)?;
        let b_args: Vec<cranelift_codegen::ir::BlockArg> = match &b {
            Val::Lanes(l) => l.iter().map(|v| (*v).into()).collect(),
            Val::Mem { addr, .. } => vec![(*addr).into()],
            Val::Unsized { addr, len, .. } => vec![(*addr).into(), (*len).into()],
        };
        self.b.ins().jump(merge, &b_args);
        self.enter(merge);
        let params = self.b.block_params(merge).to_vec();
        Ok(match a {
            Val::Lanes(_) => Val::Lanes(params.into()),
            Val::Mem { ty, .. } => Val::Mem {
                addr: params[0],
                ty,
            },
            Val::Unsized { elem, .. } => Val::Unsized {
                addr: params[0],
                len: params[1],
                elem,
            },
        })
    }

    /// Appends block parameters to `merge` for a value's shape; returns the value as jump arguments.
    pub(super) fn val_params(
        &mut self,
        v: &Val,
        _ty: &Type,
        merge: Block,
    ) -> Result<Vec<cranelift_codegen::ir::BlockArg>> {
        Ok(match v {
            Val::Lanes(l) => {
                for x in l {
                    let t = self.b.func.dfg.value_type(*x);
                    self.b.append_block_param(merge, t);
                }
                l.iter().map(|v| (*v).into()).collect()
            }
            Val::Mem { addr, .. } => {
                self.b.append_block_param(merge, self.ptr);
                vec![(*addr).into()]
            }
            Val::Unsized { addr, len, .. } => {
                self.b.append_block_param(merge, self.ptr);
                self.b.append_block_param(merge, types::I32);
                vec![(*addr).into(), (*len).into()]
            }
        })
    }

    pub(super) fn construct(&mut self, args: &[ExprId], ty: &Type) -> Result<Val> {
        let m = self.ir();
        match ty {
            Type::Struct(_) | Type::Array(..) if !is_flat(m, ty) => {
                let (size, align) = self.mem_size_align(ty);
                let addr = self.stack_alloc(size, align)?;
                let scale = self.scale();
                for (k, a) in args.iter().enumerate() {
                    let (off, ety) = match ty {
                        Type::Array(elem, _) => {
                            (array_stride(m, elem) * k as u32, (**elem).clone())
                        }
                        _ => (field_offset(m, ty, k as u32), struct_field(m, ty, k as u32)),
                    };
                    let off = off * scale;
                    let v = self.expr(*a)?;
                    let at = self.b.ins().iadd_imm_s(addr, i64::from(off));
                    self.store_value(at, &ety, &v)?;
                }
                Ok(Val::Mem {
                    addr,
                    ty: ty.clone(),
                })
            }
            _ => {
                let mut lanes = Vec::new();
                for a in args {
                    lanes.extend(self.lanes_of(*a)?);
                }
                let n = lane_count(m, ty);
                if lanes.len() == 1 && n > 1 {
                    lanes = vec![lanes[0]; n];
                }
                Ok(Val::Lanes(lanes.into()))
            }
        }
    }
}
