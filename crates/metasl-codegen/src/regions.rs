//! Alias regions and read-only facts, so Cranelift's alias analysis can keep arrays, structs and outputs
//! in registers.
//!
//! The lowering keeps arrays (and structs holding them) in stack slots, and shader variables, state and
//! arguments in host blocks. Untagged, every load and store is in one "other" memory region, and a store
//! there is a barrier to everything: a store to an output makes Cranelift forget what it knew about every
//! array, so it can neither forward a store to a later load nor drop a store that is overwritten.
//!
//! [`assign_alias_regions`] gives each *root* its own region: every stack slot, and every host block
//! reached through a pointer the entry loads from its call context (runtime table, state blocks,
//! instance block, argument block; separate allocations, see `lower::CallContext`). That is exactly
//! true: a root is reached only through its own `stack_addr` or pointer, and no other access can touch
//! it. A root accessed only at fixed offsets by 4-byte loads and stores gets one region per lane, so the
//! elements of an array are tracked one by one (the analysis forwards a store to a load only while it is
//! the last store to its region). Then stores forward to loads, repeated loads merge and overwritten
//! stores disappear.
//!
//! A root whose address escapes keeps the default region, with every access to it: an address escapes
//! when it is used other than as the address of a load or store or as the base of further address
//! arithmetic (`iadd` of an offset), i.e. stored to memory as data, passed through a block parameter,
//! compared or selected. A call that receives the address is fine: calls are barriers for every region.
//! Memory reached through a pointer loaded from memory (the data of an unsized array argument) is never a
//! root and stays in the default region, whose stores remain barriers.
//!
//! Two more facts the lowering knows and Cranelift cannot see are applied in the same walk:
//! - Reads of the state blocks and the runtime table are `readonly` and `can_move`: nothing writes them
//!   during a call, so Cranelift computes a state read where it is used rather than holding it across
//!   the math calls in between (SysV preserves no float register).
//! - A store to a lane of a non-escaping slot that a later store to the same lane overwrites, in the same
//!   block and with no read in between, is removed. Cranelift does this itself, but stops at every call;
//!   here only a call that receives a pointer into the slot stops it (the zeroing of a declared array
//!   that is then filled around a `pow`).

use cranelift_codegen::ir::{
    AliasRegion, AliasRegionData, Function, Inst, InstructionData, Opcode, StackSlot, Type, Value,
    ValueDef, types,
};
use std::collections::{BTreeMap, BTreeSet};

/// Address arithmetic is followed this many steps back (the lowering's chains are two or three long).
const MAX_CHAIN: usize = 8;

/// A piece of memory no other piece overlaps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Root {
    /// A stack slot.
    Slot(StackSlot),
    /// The host block whose pointer is loaded (read-only) from this offset of the entry's first
    /// parameter, the call context: the runtime table, the state blocks, the instance block, the
    /// argument block (`lower::CallContext`; the host allocates them apart).
    Block(i32),
}

/// The root each value points into, computed once per value.
struct Roots {
    /// The entry's first parameter: the call context.
    context: Option<Value>,
    /// Per value index: `None` not computed yet, `Some(root)` computed.
    memo: Vec<Option<Option<Root>>>,
    /// The type of addresses (that of the call context).
    pointer: Type,
}

impl Roots {
    fn new(func: &Function) -> Roots {
        let context = func
            .layout
            .entry_block()
            .and_then(|b| func.dfg.block_params(b).first().copied());
        Roots {
            context,
            memo: vec![None; func.dfg.num_values()],
            pointer: context.map_or(types::I64, |c| func.dfg.value_type(c)),
        }
    }

    /// The root `v` points into: a `stack_addr` or a host-block pointer plus any chain of `iadd`s of
    /// offsets to it.
    fn of(&mut self, func: &Function, v: Value) -> Option<Root> {
        self.of_within(func, v, MAX_CHAIN)
    }

    fn of_within(&mut self, func: &Function, v: Value, steps: usize) -> Option<Root> {
        // Only pointer-sized integers can be addresses; most values of a shader are floats.
        if func.dfg.value_type(v) != self.pointer {
            return None;
        }
        let v = func.dfg.resolve_aliases(v);
        if let Some(Some(known)) = self.memo.get(v.as_u32() as usize) {
            return *known;
        }
        let root = self.compute(func, v, steps);
        if let Some(slot) = self.memo.get_mut(v.as_u32() as usize) {
            *slot = Some(root);
        }
        root
    }

    fn compute(&mut self, func: &Function, v: Value, steps: usize) -> Option<Root> {
        if steps == 0 {
            return None;
        }
        let ValueDef::Result(inst, 0) = func.dfg.value_def(v) else {
            return None;
        };
        match func.dfg.insts[inst] {
            InstructionData::StackAddr {
                opcode: Opcode::StackAddr,
                stack_slot,
                ..
            } => Some(Root::Slot(stack_slot)),
            InstructionData::Load {
                opcode: Opcode::Load,
                arg,
                flags,
                offset,
            } if Some(func.dfg.resolve_aliases(arg)) == self.context
                && func.dfg.mem_flags[flags].readonly() =>
            {
                Some(Root::Block(offset.into()))
            }
            InstructionData::Binary {
                opcode: Opcode::Iadd,
                args: [a, b],
            } => {
                // Base plus offset: exactly one operand may point into a root.
                match (
                    self.of_within(func, a, steps - 1),
                    self.of_within(func, b, steps - 1),
                ) {
                    (Some(r), None) | (None, Some(r)) => Some(r),
                    _ => None,
                }
            }
            _ => None,
        }
    }
}

/// `v` as a base and a constant: `iadd(base, iconst k)` chains folded, `None` when `v` is no such sum.
fn split_constant_offset(func: &Function, v: Value) -> Option<(Value, i64)> {
    let mut v = func.dfg.resolve_aliases(v);
    let mut total = 0i64;
    let mut folded = false;
    for _ in 0..MAX_CHAIN {
        let ValueDef::Result(inst, 0) = func.dfg.value_def(v) else {
            break;
        };
        let InstructionData::Binary {
            opcode: Opcode::Iadd,
            args: [a, b],
        } = func.dfg.insts[inst]
        else {
            break;
        };
        let constant = |x: Value| match func.dfg.value_def(func.dfg.resolve_aliases(x)) {
            ValueDef::Result(i, 0) => match func.dfg.insts[i] {
                InstructionData::UnaryImm {
                    opcode: Opcode::Iconst,
                    imm,
                } => Some(imm.bits()),
                _ => None,
            },
            _ => None,
        };
        match (constant(a), constant(b)) {
            (None, Some(k)) => {
                total = total.checked_add(k)?;
                v = func.dfg.resolve_aliases(a);
            }
            (Some(k), None) => {
                total = total.checked_add(k)?;
                v = func.dfg.resolve_aliases(b);
            }
            _ => break,
        }
        folded = true;
    }
    folded.then_some((v, total))
}

/// Moves constant address arithmetic into the offset field of loads and stores (`load (p + 8), 4`
/// becomes `load p, 12`), so that accesses to one location have one address expression: the alias
/// analysis matches locations by expression.
fn fold_address_offsets(func: &mut Function) {
    let blocks: Vec<_> = func.layout.blocks().collect();
    for block in blocks {
        let insts: Vec<_> = func.layout.block_insts(block).collect();
        for inst in insts {
            let (addr, offset) = match func.dfg.insts[inst] {
                InstructionData::Load { arg, offset, .. } => (arg, offset),
                InstructionData::Store {
                    args: [_, addr],
                    offset,
                    ..
                } => (addr, offset),
                _ => continue,
            };
            let Some((base, k)) = split_constant_offset(func, addr) else {
                continue;
            };
            let Some(new) = i64::from(i32::from(offset))
                .checked_add(k)
                .and_then(|o| i32::try_from(o).ok())
            else {
                continue;
            };
            match &mut func.dfg.insts[inst] {
                InstructionData::Load { arg, offset, .. } => {
                    *arg = base;
                    *offset = new.into();
                }
                InstructionData::Store {
                    args: [_, addr],
                    offset,
                    ..
                } => {
                    *addr = base;
                    *offset = new.into();
                }
                _ => {}
            }
        }
    }
}

/// Gives every root of `func` whose address does not escape its own alias region, or one per lane (see
/// the module docs), after folding constant address arithmetic into load and store offsets.
pub fn assign_alias_regions(func: &mut Function) {
    fold_address_offsets(func);
    // Accesses to tag, and roots whose address escapes.
    let mut roots = Roots::new(func);
    let mut accesses = Vec::new();
    let mut escaped = BTreeSet::new();
    for block in func.layout.blocks() {
        for inst in func.layout.block_insts(block) {
            let data = &func.dfg.insts[inst];
            let opcode = data.opcode();
            match data {
                InstructionData::Load { arg, .. } => {
                    if let Some(s) = roots.of(func, *arg) {
                        accesses.push((inst, s));
                    }
                }
                InstructionData::Store {
                    args: [data, addr], ..
                } => {
                    if let Some(s) = roots.of(func, *addr) {
                        accesses.push((inst, s));
                    }
                    if let Some(s) = roots.of(func, *data) {
                        escaped.insert(s);
                    }
                }
                _ if opcode.is_call() || opcode == Opcode::StackAddr => {}
                InstructionData::Binary {
                    opcode: Opcode::Iadd,
                    args: [a, b],
                } => {
                    // Address arithmetic is followed by `Roots`; a sum of two addresses is not.
                    if let (Some(x), Some(y)) = (roots.of(func, *a), roots.of(func, *b)) {
                        escaped.extend([x, y]);
                    }
                }
                _ => {
                    for v in func.dfg.inst_values(inst) {
                        if let Some(s) = roots.of(func, v) {
                            escaped.insert(s);
                        }
                    }
                }
            }
        }
    }
    // A root reached only at fixed offsets by 4-byte accesses is a set of disjoint lanes: one region
    // per lane, so a store to one element does not hide what is known of the others (the alias analysis
    // forwards a store to a load only while it is the last store to its region).
    let lane_of = |func: &Function, inst| -> Option<i64> {
        let (addr, offset, ty) = match func.dfg.insts[inst] {
            InstructionData::Load { arg, offset, .. } => (
                arg,
                offset,
                func.dfg.value_type(func.dfg.first_result(inst)),
            ),
            InstructionData::Store {
                args: [data, addr],
                offset,
                ..
            } => (addr, offset, func.dfg.value_type(data)),
            _ => return None,
        };
        let addr = func.dfg.resolve_aliases(addr);
        let ValueDef::Result(def, 0) = func.dfg.value_def(addr) else {
            return None;
        };
        let base_offset = match func.dfg.insts[def] {
            InstructionData::StackAddr { offset, .. } => i32::from(offset),
            // A host-block pointer itself (its root is checked by the caller).
            InstructionData::Load { .. } => 0,
            _ => return None,
        };
        let at = i64::from(base_offset) + i64::from(i32::from(offset));
        (ty.bytes() == 4 && at % 4 == 0).then_some(at)
    };
    // Few roots and lanes per function: ordered maps, no hashing.
    let accesses: Vec<(Inst, Root, Option<i64>)> = accesses
        .into_iter()
        .map(|(inst, slot)| (inst, slot, lane_of(func, inst)))
        .collect();
    let mut lanes_only: BTreeMap<Root, bool> = BTreeMap::new();
    for &(_, slot, lane) in &accesses {
        *lanes_only.entry(slot).or_insert(true) &= lane.is_some();
    }
    for inst in overwritten_stores(func, &mut roots, &accesses, &escaped, &lanes_only) {
        func.layout.remove_inst(inst);
    }
    let mut regions: BTreeMap<(Root, Option<i64>), AliasRegion> = BTreeMap::new();
    for (inst, slot, lane) in accesses {
        if read_only_block(slot) && func.dfg.insts[inst].opcode() == Opcode::Load {
            mark_read_only(func, inst);
            continue;
        }
        if escaped.contains(&slot) {
            continue;
        }
        let lane = if lanes_only.get(&slot).copied().unwrap_or(false) {
            lane
        } else {
            None
        };
        let next_id = regions.len() as u32;
        let region = *regions.entry((slot, lane)).or_insert_with(|| {
            func.dfg.alias_regions.insert(AliasRegionData {
                user_id: next_id,
                description: match slot {
                    Root::Slot(_) => "stack slot".into(),
                    Root::Block(_) => "host block".into(),
                },
            })
        });
        let Some(flags) = func.dfg.insts[inst].memflags() else {
            continue;
        };
        let tagged = func.dfg.mem_flags[flags].with_alias_region(Some(region));
        let Ok(tagged) = func.dfg.mem_flags.insert(tagged) else {
            // Too many distinct flags (not with this lowering's handful): leave the access untagged,
            // and the whole slot with it.
            return untag(func, slot);
        };
        if let Some(f) = func.dfg.insts[inst].memflags_mut() {
            *f = tagged;
        }
    }
}

/// Stores to a lane of a stack slot that a later store to the same lane in the same block overwrites
/// before anything can read it: the zeroing of a declared array that is then filled, for one, across a
/// call of a math function. (Cranelift removes such a store itself, but not across a call, which it
/// must assume reads memory.) Only slots whose address does not escape and that are accessed in whole
/// lanes qualify: then the loads of the slot's lanes are all that can read it, besides a call that
/// receives its address, which ends the search for that slot. The last store to a lane stays, read or
/// not: it keeps its value computed where it is, once, in place of a copy in every branch that reads it.
fn overwritten_stores(
    func: &Function,
    roots: &mut Roots,
    accesses: &[(Inst, Root, Option<i64>)],
    escaped: &BTreeSet<Root>,
    lanes_only: &BTreeMap<Root, bool>,
) -> Vec<Inst> {
    let lane_access: BTreeMap<Inst, (Root, i64)> = accesses
        .iter()
        .filter(|(_, root, _)| {
            matches!(root, Root::Slot(_))
                && !escaped.contains(root)
                && lanes_only.get(root).copied().unwrap_or(false)
        })
        .filter_map(|&(inst, root, lane)| Some((inst, (root, lane?))))
        .collect();
    let mut dead = Vec::new();
    if lane_access.is_empty() {
        return dead;
    }
    for block in func.layout.blocks() {
        let mut unread: BTreeMap<(Root, i64), Inst> = BTreeMap::new();
        for inst in func.layout.block_insts(block) {
            if func.dfg.insts[inst].opcode().is_call() {
                for v in func.dfg.inst_values(inst) {
                    if let Some(passed) = roots.of(func, v) {
                        unread.retain(|(root, _), _| *root != passed);
                    }
                }
                continue;
            }
            let Some(&at) = lane_access.get(&inst) else {
                continue;
            };
            match func.dfg.insts[inst] {
                InstructionData::Load { .. } => {
                    unread.remove(&at);
                }
                InstructionData::Store { .. } => {
                    if let Some(before) = unread.insert(at, inst) {
                        dead.push(before);
                    }
                }
                _ => {}
            }
        }
    }
    dead
}

/// Whether `root` is a host block that no code writes while a call runs: the state blocks (state
/// variables are never places, so nothing in a shader assigns them, and the host passes them shared) and
/// the runtime table.
fn read_only_block(root: Root) -> bool {
    use crate::lower::CallContext;
    use std::mem::offset_of;
    const READ_ONLY: [usize; 4] = [
        offset_of!(CallContext, runtime),
        offset_of!(CallContext, state),
        offset_of!(CallContext, state_dx),
        offset_of!(CallContext, state_dy),
    ];
    matches!(root, Root::Block(at) if READ_ONLY.iter().any(|&o| o as i64 == i64::from(at)))
}

/// Marks a load `readonly` and `can_move`: no store can change what it reads, and its address is valid
/// for the whole call (state reads are in bounds by construction, a dynamic index clamped), so Cranelift
/// may compute it where it is first needed. A state variable read at the top of a shader is then no
/// longer held across the calls in between (SysV preserves no float register: each such value was
/// spilled and reloaded around every call).
fn mark_read_only(func: &mut Function, inst: Inst) {
    let Some(flags) = func.dfg.insts[inst].memflags() else {
        return;
    };
    let data = func.dfg.mem_flags[flags].with_readonly().with_can_move();
    if let Ok(flags) = func.dfg.mem_flags.insert(data)
        && let Some(f) = func.dfg.insts[inst].memflags_mut()
    {
        *f = flags;
    }
}

/// Takes the region off every access to `slot` again (a root's accesses are tagged all or none).
fn untag(func: &mut Function, slot: Root) {
    let mut roots = Roots::new(func);
    let blocks: Vec<_> = func.layout.blocks().collect();
    for block in blocks {
        let insts: Vec<_> = func.layout.block_insts(block).collect();
        for inst in insts {
            let addr = match func.dfg.insts[inst] {
                InstructionData::Load { arg, .. } => arg,
                InstructionData::Store {
                    args: [_, addr], ..
                } => addr,
                _ => continue,
            };
            if roots.of(func, addr) != Some(slot) {
                continue;
            }
            let Some(flags) = func.dfg.insts[inst].memflags() else {
                continue;
            };
            let plain = func.dfg.mem_flags[flags].with_alias_region(None);
            if let Ok(plain) = func.dfg.mem_flags.insert(plain)
                && let Some(f) = func.dfg.insts[inst].memflags_mut()
            {
                *f = plain;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cranelift_codegen::ir::{
        AbiParam, ExtFuncData, ExternalName, InstBuilder, MemFlagsData, Signature, StackSlotData,
        StackSlotKind, UserExternalName, UserFuncName,
    };
    use cranelift_codegen::isa::CallConv;
    use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};

    /// `f(ctx)`: store 1.0 to lane 0 of a 4-byte stack slot, call a function (given the slot's address
    /// when `pass_slot`, the context pointer otherwise), store 2.0 to the same lane, load it and return
    /// it. Returns the number of stores left after [`assign_alias_regions`].
    fn store_call_store(pass_slot: bool) -> usize {
        let mut sig = Signature::new(CallConv::SystemV);
        sig.params.push(AbiParam::new(types::I64));
        sig.returns.push(AbiParam::new(types::F32));
        let mut func = Function::with_name_signature(UserFuncName::user(0, 0), sig);
        let mut fbc = FunctionBuilderContext::new();
        {
            let mut b = FunctionBuilder::new(&mut func, &mut fbc);
            let mut callee = Signature::new(CallConv::SystemV);
            callee.params.push(AbiParam::new(types::I64));
            let sig_ref = b.import_signature(callee);
            let name = b
                .func
                .declare_imported_user_function(UserExternalName::new(0, 1));
            let callee = b.import_function(ExtFuncData {
                name: ExternalName::user(name),
                signature: sig_ref,
                colocated: false,
                patchable: false,
            });
            let slot =
                b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, 4, 2));
            let block = b.create_block();
            b.append_block_params_for_function_params(block);
            b.switch_to_block(block);
            let ctx = b.block_params(block)[0];
            let flags = MemFlagsData::trusted();
            let addr = b.ins().stack_addr(types::I64, slot, 0);
            let one = b.ins().f32const(1.0);
            b.ins().store(flags, one, addr, 0);
            let arg = if pass_slot { addr } else { ctx };
            b.ins().call(callee, &[arg]);
            let two = b.ins().f32const(2.0);
            b.ins().store(flags, two, addr, 0);
            let v = b.ins().load(types::F32, flags, addr, 0);
            b.ins().return_(&[v]);
            b.seal_all_blocks();
            b.finalize(cranelift_codegen::isa::TargetFrontendConfig {
                default_call_conv: CallConv::SystemV,
                pointer_width: target_lexicon::PointerWidth::U64,
                page_size_align_log2: 12,
            });
        }
        assign_alias_regions(&mut func);
        let entry = func.layout.entry_block().unwrap();
        func.layout
            .block_insts(entry)
            .filter(|&i| func.dfg.insts[i].opcode() == Opcode::Store)
            .count()
    }

    #[test]
    fn an_overwritten_store_goes_unless_a_call_may_read_it() {
        // The call is not given the slot: nothing can read the first store before the second.
        assert_eq!(store_call_store(false), 1);
        // The call receives the slot's address and may read the first store.
        assert_eq!(store_call_store(true), 2);
    }
}
