//! Geometry builtins: `dot`, `cross`, `length`, `distance`, `normalize`, `faceforward`, `reflect`,
//! `refract`, `transpose`, the basis transforms and `rotate_basis`, inline from the dialect's formulas.

use crate::error::Result;
use cranelift_codegen::ir::condcodes::FloatCC;
use cranelift_codegen::ir::{InstBuilder, Value};
use cranelift_module::Module;
use metasl_ir::{Builtin, Type};

use super::{BuiltinArgs, misrouted, one};
use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, unsupported};

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Vector and matrix geometry, each sum left to right as the interpreter computes it.
    // Lane loops index several argument vectors in step; an index reads clearer than zipped iterators.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn builtin_geometry(&mut self, func: Builtin, a: &BuiltinArgs) -> Result<Val> {
        use Builtin::*;
        let vals = &a.vals;
        let tys = &a.tys;
        let locs = &a.locs;
        match func {
            Transpose => {
                let Type::Matrix(_, r, c) = tys[0] else {
                    return Err(unsupported("transpose"));
                };
                let (r, c) = (usize::from(r), usize::from(c));
                let x = vals[0].lanes();
                one((0..c)
                    .flat_map(|j| (0..r).map(move |i| i * c + j))
                    .map(|k| x[k])
                    .collect::<LaneValues>())
            }
            Cross => {
                let (p, q) = (vals[0].lanes().to_vec(), vals[1].lanes().to_vec());
                let mut out = Vec::new();
                for (a, b, c, d) in [(1, 2, 2, 1), (2, 0, 0, 2), (0, 1, 1, 0)] {
                    let l = self.b.ins().fmul(p[a], q[b]);
                    let r = self.b.ins().fmul(p[c], q[d]);
                    out.push(self.b.ins().fsub(l, r));
                }
                one(out)
            }
            Dot => {
                let (p, q) = (vals[0].lanes().to_vec(), vals[1].lanes().to_vec());
                if tys[0].is_int_based() {
                    let t = self.reg(crate::layout::LaneKind::I32);
                    let mut s = self.konst(t, 0);
                    for i in 0..p.len() {
                        let m = self.b.ins().imul(p[i], q[i]);
                        s = self.b.ins().iadd(s, m);
                    }
                    return one(vec![s]);
                }
                one(vec![self.dot(&p, &q)])
            }
            Length => {
                let v = vals[0].lanes().to_vec();
                let d = self.dot(&v, &v);
                one(vec![self.sqrt(d)])
            }
            Distance => {
                let (p, q) = (vals[0].lanes().to_vec(), vals[1].lanes().to_vec());
                let d: Vec<Value> = p
                    .iter()
                    .zip(&q)
                    .map(|(a, b)| self.b.ins().fsub(*a, *b))
                    .collect();
                let s = self.dot(&d, &d);
                one(vec![self.sqrt(s)])
            }
            Normalize => {
                let v = vals[0].lanes().to_vec();
                let d = self.dot(&v, &v);
                let len = self.sqrt(d);
                let z = self.fconst(0.0);
                let is_zero = self.b.ins().fcmp(FloatCC::Equal, len, z);
                one(v
                    .iter()
                    .map(|x| {
                        let q = self.b.ins().fdiv(*x, len);
                        self.select_any(is_zero, *x, q)
                    })
                    .collect::<LaneValues>())
            }
            Faceforward => {
                let (nn, i, ng) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes().to_vec(),
                );
                let d = self.dot(&i, &ng);
                let z = self.fconst(0.0);
                let lt = self.b.ins().fcmp(FloatCC::LessThan, d, z);
                one(nn
                    .iter()
                    .map(|x| {
                        let neg = self.b.ins().fneg(*x);
                        self.select_any(lt, *x, neg)
                    })
                    .collect::<LaneValues>())
            }
            Reflect => {
                let (i, nn) = (vals[0].lanes().to_vec(), vals[1].lanes().to_vec());
                let dd = self.dot(&nn, &i);
                let two = self.fconst(2.0);
                let d = self.b.ins().fmul(two, dd);
                one((0..3)
                    .map(|k| {
                        let m = self.b.ins().fmul(d, nn[k]);
                        self.b.ins().fsub(i[k], m)
                    })
                    .collect::<LaneValues>())
            }
            Refract => {
                let (i, nn, eta) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes()[0],
                );
                let c = self.dot(&nn, &i);
                let o = self.fconst(1.0);
                let cc = self.b.ins().fmul(c, c);
                let omc = self.b.ins().fsub(o, cc);
                let ee = self.b.ins().fmul(eta, eta);
                let t = self.b.ins().fmul(ee, omc);
                let k = self.b.ins().fsub(o, t);
                let z = self.fconst(0.0);
                let tir = self.b.ins().fcmp(FloatCC::LessThan, k, z);
                let ec = self.b.ins().fmul(eta, c);
                let sk = self.sqrt(k);
                let s = self.b.ins().fadd(ec, sk);
                one((0..3)
                    .map(|j| {
                        let a = self.b.ins().fmul(eta, i[j]);
                        let bb = self.b.ins().fmul(s, nn[j]);
                        let r = self.b.ins().fsub(a, bb);
                        self.select_any(tir, z, r)
                    })
                    .collect::<LaneValues>())
            }
            TransformToLocal => {
                let d = vals[0].lanes().to_vec();
                let mut out = Vec::new();
                for k in 1..4 {
                    let basis = vals[k].lanes().to_vec();
                    out.push(self.dot(&d, &basis));
                }
                one(out)
            }
            TransformFromLocal => {
                let (d, u, v, w) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes().to_vec(),
                    vals[3].lanes().to_vec(),
                );
                one((0..3)
                    .map(|k| {
                        let a = self.b.ins().fmul(d[0], u[k]);
                        let b = self.b.ins().fmul(d[1], v[k]);
                        let c = self.b.ins().fmul(d[2], w[k]);
                        let s = self.b.ins().fadd(a, b);
                        self.b.ins().fadd(s, c)
                    })
                    .collect::<LaneValues>())
            }
            RotateBasis => {
                let (u, v, a) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes()[0],
                );
                let s = self.transcendental(Sin, &[a])?;
                let c = self.transcendental(Cos, &[a])?;
                let nu: Vec<Value> = (0..3)
                    .map(|k| {
                        let p = self.b.ins().fmul(c, u[k]);
                        let q = self.b.ins().fmul(s, v[k]);
                        self.b.ins().fadd(p, q)
                    })
                    .collect();
                let nv: Vec<Value> = (0..3)
                    .map(|k| {
                        let p = self.b.ins().fmul(c, v[k]);
                        let q = self.b.ins().fmul(s, u[k]);
                        self.b.ins().fsub(p, q)
                    })
                    .collect();
                if let Some(Some(loc)) = locs.first() {
                    self.write_loc(loc, &Val::Lanes(nu.into()))?;
                }
                if let Some(Some(loc)) = locs.get(1) {
                    self.write_loc(loc, &Val::Lanes(nv.into()))?;
                }
                one(Vec::new())
            }
            _ => Err(misrouted(func)),
        }
    }
}
