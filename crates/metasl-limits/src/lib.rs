//! The resource limits of the compiler and the engines, in one place.
//!
//! Each limit bounds one resource, and says which stage checks it. The rule they serve: the front
//! end (the parser and sema) refuses, with a diagnostic, every program some engine could not run,
//! and a program `metaslc check` accepts runs on every engine (the interpreter, the JIT and
//! ahead-of-time objects). The limits after the front end's (the machine stack and the scratch
//! memory of compiled code) are sized so the front end's limits keep programs inside them; the
//! back end still checks them, as the guard that would catch a mistake in that reasoning.
//!
//! This crate is constants only and depends on nothing, so every stage can see it: `metasl-syntax`
//! directly, the others through `metasl_ir::limits`. The older paths (`metasl_syntax::MAX_NESTING`,
//! `metasl_codegen::abi::MAX_STACK_BYTES`, ...) re-export these.

#![no_std]

// ---- source text and syntax (checked by `metasl-syntax`) -------------------------------------------

/// Largest source file accepted, in bytes. Checked by `metasl_syntax::decode_source` (every file the
/// front end loads, imports included); the CLI reads at most this much plus one byte of a file.
pub const MAX_SOURCE_BYTES: usize = 16 * 1024 * 1024;

/// The deepest *real* nesting of expressions and statements the parser accepts: parentheses, blocks,
/// unary operators, postfix operators (calls, members, indices), the operands of a `?:`, statement
/// bodies. Chains the parser builds in a loop are not nesting: a left-associated chain of binary
/// operators (`a + b + c + ...`), an `else if` chain, the `else` arm of chained `?:`, and chained
/// assignments (`a = b = c = ...`) add nothing, however long. Checked by the parser (one "nesting is
/// too deep" diagnostic, then the rest of the file is skipped), so the parser's own recursion is bounded;
/// the tree a chain makes is as deep as the chain is long, and the passes after the parser that
/// recurse over trees grow their stack on demand (`stacker`).
pub const MAX_NESTING: u32 = 200;

/// After this many errors in one file the parser stops reporting (a bound on output, not on what runs).
pub const MAX_ERRORS: usize = 50;

/// The deepest nesting of macro expansions (a macro whose tokens name a macro whose tokens name ...).
/// Checked by `metasl_syntax::preprocess` (one error at the use site, then no more expansion in that
/// file); bounds the preprocessor's stack of expansions and its self-reference check.
pub const MAX_MACRO_DEPTH: usize = 256;

/// Most steps macro expansion may take in one file: each token a use produces and each nested macro it
/// opens count one. Checked by `metasl_syntax::preprocess` (one error at the use site, then no more
/// expansion in that file), so macros that double at each level (`#define B A A`, `#define C B B`,
/// ...) cannot exhaust memory or time, nor can empty macros opened an exponential number of times.
pub const MAX_MACRO_STEPS: usize = 1 << 20;

// ---- semantic limits (checked by `metasl-sema`, re-checked by `metasl_ir::validate`) ----------------

/// Most tokens of inherited declarations one program may lower again: a derived shader
/// (`shader B : A`, dialect section 11) compiles its own copy of its base's inputs, outputs, members
/// and methods, so `N` shaders derived from a base of `T` tokens cost as much as `N * T` tokens of
/// source. Checked by sema at each derived shader (the tokens of the bodies of its base and the
/// base's bases, macro expansions included; one error at the first shader over the bound, which
/// is then not declared); bounds the work and memory inheritance adds to a program's at about that
/// of a largest source file (`MAX_SOURCE_BYTES` of short tokens).
pub const MAX_INHERITED_TOKENS: u64 = 1 << 22;

/// The deepest chain of nested function calls a program may have (the IR has no recursion). Checked
/// by sema when it orders functions; bounds the recursion of the interpreter's calls and of the
/// lowering's inlining, and the number of out-of-line frames compiled code stacks up.
pub const MAX_CALL_DEPTH: usize = 64;

/// Most elements one array may have. Checked by sema where an array type is written (`T a[N]`), and
/// by the instantiation plan (`metasl_value::plan`) for the host's elements of an unsized input array.
pub const MAX_ARRAY_LENGTH: u32 = 65_536;

/// Largest number of scalar slots one value may hold (a lane of a vector, matrix or colour, a field,
/// an element: `float4 a[65536]` is 262,144 slots). Checked by sema on every declared type (locals,
/// parameters, results, struct fields, shader variables, global constants) and again by the validator;
/// bounds the memory an engine allocates for one value.
pub const MAX_VALUE_SLOTS: u64 = 1 << 24;

/// Largest number of scalar slots one call of a function may hold at once: its locals, one temporary
/// per expression whose value is an array or a struct (what an engine may copy), and what the callee
/// that holds most holds (calls run one after the other). Checked by sema (saturating, over the call
/// graph callee first); bounds the memory one call takes in the interpreter, and the scratch memory of
/// compiled code where each function holding large arrays is lowered once per chain of calls
/// ([`MAX_SCRATCH_BYTES`] is the guard where inlining copies one many times).
pub const MAX_CALL_STORAGE_SLOTS: u64 = 1 << 25;

// ---- compiled code (checked by `metasl-codegen`) -----------------------------------------------------

/// A local or temporary in memory (an array, or a struct holding one) of at least this many bytes is
/// placed in the call's scratch memory (`CallContext::scratch`, heap memory the host provides and the
/// JIT keeps per unit and instance) instead of the machine stack. Smaller ones stay in stack slots, so
/// their code is what it was before scratch memory existed. Applied by the lowering's allocator
/// (`lower/values.rs`).
pub const SCRATCH_THRESHOLD_BYTES: u32 = 128 * 1024;

/// Most machine stack one compiled frame gives its locals and temporaries in memory: an allocation
/// that would take the frame past this goes to scratch memory instead, whatever its size, so a single
/// entry never approaches [`MAX_STACK_BYTES`]. Applied by the lowering's allocator.
pub const MAX_FRAME_STACK_BYTES: u32 = 512 * 1024;

/// Largest machine-stack use of one chain of compiled frames (an entry and the out-of-line calls below
/// it), each counted as its own allocations plus [`FRAME_ALLOWANCE`]. Checked by the module driver
/// (`metasl_codegen::driver`, `LowerEnv::check_stack`) when an entry is compiled: a refusal is a
/// compile error of that entry. Each frame holds at most [`MAX_FRAME_STACK_BYTES`], so only a chain of
/// out-of-line calls whose frames each hold hundreds of KiB of small arrays reaches it.
pub const MAX_STACK_BYTES: u32 = 1 << 20;

/// Stack counted per compiled frame on top of its own allocations: spill slots, saved registers and the
/// return address. Part of the check of [`MAX_STACK_BYTES`].
pub const FRAME_ALLOWANCE: u32 = 1 << 10;

/// Largest scratch memory one call of compiled code may need (its frame's scratch area plus those of
/// the deepest chain of out-of-line calls below it). Checked by the module driver
/// (`LowerEnv::check_stack`), a compile error of the entry. A program within
/// [`MAX_CALL_STORAGE_SLOTS`] needs at most half of it unless the lowering inlines a function holding
/// large arrays at many call sites (each inlined copy has its own area); this is the guard for that case.
pub const MAX_SCRATCH_BYTES: u64 = 16 * MAX_CALL_STORAGE_SLOTS;
