//! Expressions (a typed tree per function, stored in `Function::exprs`) and statements.

use crate::builtins::Builtin;
pub use crate::ids::ExprId;
use crate::ids::{FunctionId, LocalId, ShaderVarId};
use crate::state::StateVar;
use crate::types::Type;
use metasl_diagnostics::Span;

/// One expression node with its type.
#[derive(Clone, Debug, PartialEq)]
pub struct ExprNode {
    /// What it computes.
    pub kind: Expr,
    /// Its type (`Void` only for calls of void functions).
    pub ty: Type,
    /// Where it was written.
    pub span: Span,
}

/// A literal. `Int` also types enum values and `Bsdf_components` flags; `Float` also types `half`.
#[derive(Clone, Debug, PartialEq)]
pub enum Literal {
    /// `true` / `false`
    Bool(bool),
    /// Integer (or enum value, or flag bits).
    Int(i32),
    /// `float` or `half`.
    Float(f32),
    /// `double`
    Double(f64),
    /// String.
    String(String),
}

/// Unary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnaryOp {
    /// `-x` (numeric; wrapping on ints)
    Neg,
    /// `!x` (bool-based)
    Not,
    /// `~x` (int-based or `Bsdf_components`)
    BitNot,
}

/// Binary operators. `And`/`Or` short-circuit on scalars; `Xor` is the logical `^^`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinaryOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*` (lane-wise; also matrix by scalar)
    Mul,
    /// `/`
    Div,
    /// `%` (fmod on floats)
    Rem,
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `&&`
    And,
    /// `||`
    Or,
    /// `^^`
    Xor,
    /// `&`
    BitAnd,
    /// `|`
    BitOr,
    /// `^`
    BitXor,
    /// `<<`
    Shl,
    /// `>>` (arithmetic)
    Shr,
    /// `M * v`, `v * M`, `A * B`
    MatMul,
}

impl BinaryOp {
    /// The MetaSL operator (`MatMul` prints as `*`).
    pub fn symbol(self) -> &'static str {
        match self {
            BinaryOp::Add => "+",
            BinaryOp::Sub => "-",
            BinaryOp::Mul | BinaryOp::MatMul => "*",
            BinaryOp::Div => "/",
            BinaryOp::Rem => "%",
            BinaryOp::Eq => "==",
            BinaryOp::Ne => "!=",
            BinaryOp::Lt => "<",
            BinaryOp::Le => "<=",
            BinaryOp::Gt => ">",
            BinaryOp::Ge => ">=",
            BinaryOp::And => "&&",
            BinaryOp::Or => "||",
            BinaryOp::Xor => "^^",
            BinaryOp::BitAnd => "&",
            BinaryOp::BitOr => "|",
            BinaryOp::BitXor => "^",
            BinaryOp::Shl => "<<",
            BinaryOp::Shr => ">>",
        }
    }

    /// Comparison operators (`==` ... `>=`).
    pub fn is_comparison(self) -> bool {
        matches!(
            self,
            BinaryOp::Eq | BinaryOp::Ne | BinaryOp::Lt | BinaryOp::Le | BinaryOp::Gt | BinaryOp::Ge
        )
    }
}

/// `ddx` or `ddy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    /// `ddx`
    X,
    /// `ddy`
    Y,
}

/// An expression. Operands are other nodes of the same function.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A literal.
    Literal(Literal),
    /// Read a place.
    Load(Place),
    /// Read a state variable.
    State(StateVar),
    /// Unary operator.
    Unary {
        /// Operator.
        op: UnaryOp,
        /// Operand.
        arg: ExprId,
    },
    /// Binary operator.
    Binary {
        /// Operator.
        op: BinaryOp,
        /// Left operand.
        lhs: ExprId,
        /// Right operand.
        rhs: ExprId,
    },
    /// `cond ? then : else_`; only one arm is evaluated.
    Select {
        /// Scalar bool.
        cond: ExprId,
        /// Value if true.
        then: ExprId,
        /// Value if false.
        else_: ExprId,
    },
    /// Component-wise `cond ? then : else_` (dialect section 11): `cond` is a `boolN`, `then` and
    /// `else_` have the node's type of N lanes (a vector or a colour); lane i is `then`'s when `cond`'s
    /// lane i is true. All three are evaluated, in the order `cond`, `then`, `else_`.
    SelectLanes {
        /// `boolN`, N the node type's lane count.
        cond: ExprId,
        /// Lanes taken where `cond` is true.
        then: ExprId,
        /// Lanes taken where `cond` is false.
        else_: ExprId,
    },
    /// Conversion to the node's type.
    Convert {
        /// Value converted.
        arg: ExprId,
    },
    /// Constructor of the node's type.
    Construct {
        /// Pieces (lanes: scalars/vectors of the lane kind; struct fields; array elements).
        args: Vec<ExprId>,
    },
    /// R-value swizzle.
    Swizzle {
        /// Vector, color or scalar.
        base: ExprId,
        /// Lanes of the base, 1..=4 of them.
        lanes: Vec<u8>,
    },
    /// Struct field.
    Field {
        /// Struct value.
        base: ExprId,
        /// Field index.
        field: u32,
    },
    /// `a.count`: the element count of an array (`int`). Sema folds it for sized arrays, so this
    /// node reads the length of an unsized one (a parameter's at the call, an input's of the
    /// instance); the array itself is not copied.
    ArrayLength {
        /// An array-typed operand (a `Load` of an unsized parameter or input).
        array: ExprId,
    },
    /// Array element, vector/color lane or matrix row; out of bounds reads zero.
    Index {
        /// Indexed value.
        base: ExprId,
        /// Scalar int.
        index: ExprId,
    },
    /// Call of a user function (or a global const's init function).
    Call {
        /// Callee (an earlier function).
        func: FunctionId,
        /// One per parameter.
        args: Vec<Arg>,
    },
    /// Call of a standard-library function (never `ddx`/`ddy`: those are `Derivative`).
    Builtin {
        /// The function.
        func: Builtin,
        /// One per parameter of the matching overload.
        args: Vec<Arg>,
    },
    /// `ddx` / `ddy`.
    Derivative {
        /// Direction.
        axis: Axis,
        /// The expression differentiated, as written. Quad kernels differentiate it by lane
        /// differences; single-point kernels do not evaluate it.
        arg: ExprId,
        /// The single-point form sema built from `arg`: an ordinary expression of this node's type
        /// computing the derivative from the state differentials ([`Expr::StateDifferential`]) by
        /// the forward-mode rules. What single-point kernels evaluate. `None` when the argument is
        /// outside the rules (only when sema allows non-linear derivatives): single-point kernels
        /// fail there.
        single_point: Option<ExprId>,
    },
    /// d/dx or d/dy of a state variable: the host's differential, typed like the variable. Sema
    /// writes it into the single-point form of [`Expr::Derivative`].
    StateDifferential {
        /// A floating-point state variable (or an array of them).
        var: StateVar,
        /// `X` for d/dx, `Y` for d/dy.
        axis: Axis,
    },
    /// Assignment (`op`: compound assignment); the value is the stored value.
    Assign {
        /// Target.
        place: Place,
        /// `Some(op)` for `op=`.
        op: Option<BinaryOp>,
        /// Right-hand side.
        value: ExprId,
    },
    /// `++`/`--`, prefix or postfix.
    IncDec {
        /// Target (int- or float-based scalar or vector).
        place: Place,
        /// `++` rather than `--`.
        increment: bool,
        /// Value is the new (prefix) or old (postfix) value.
        prefix: bool,
    },
}

/// The operands of one expression ([`Expr::operands`]).
pub type Operands = smallvec::SmallVec<[ExprId; 4]>;

impl Expr {
    /// Every operand node this expression reads, in evaluation order (place index expressions
    /// included). Inline up to four: the validator and the lowering ask for every node's. A
    /// `Derivative` lists its argument, then its single-point form: an engine evaluates one of
    /// them.
    pub fn operands(&self) -> Operands {
        fn place(p: &Place, out: &mut Operands) {
            for proj in &p.path {
                if let Projection::Index(e) = proj {
                    out.push(*e);
                }
            }
        }
        fn args(a: &[Arg], out: &mut Operands) {
            for arg in a {
                match arg {
                    Arg::Value(e) => out.push(*e),
                    Arg::Place(p) => place(p, out),
                }
            }
        }
        let mut out = Operands::new();
        match self {
            Expr::Literal(_) | Expr::State(_) | Expr::StateDifferential { .. } => {}
            Expr::Load(p) | Expr::IncDec { place: p, .. } => place(p, &mut out),
            Expr::Unary { arg, .. } | Expr::Convert { arg } => out.push(*arg),
            Expr::ArrayLength { array } => out.push(*array),
            Expr::Derivative {
                arg, single_point, ..
            } => {
                out.push(*arg);
                out.extend(*single_point);
            }
            Expr::Binary { lhs, rhs, .. } => out.extend([*lhs, *rhs]),
            Expr::Select { cond, then, else_ } | Expr::SelectLanes { cond, then, else_ } => {
                out.extend([*cond, *then, *else_])
            }
            Expr::Construct { args } => out.extend(args.iter().copied()),
            Expr::Swizzle { base, .. } | Expr::Field { base, .. } => out.push(*base),
            Expr::Index { base, index } => out.extend([*base, *index]),
            Expr::Call { args: a, .. } | Expr::Builtin { args: a, .. } => args(a, &mut out),
            Expr::Assign {
                place: p, value, ..
            } => {
                place(p, &mut out);
                out.push(*value);
            }
        }
        out
    }
}

/// An argument: a value for `in` parameters, a place for `out`/`inout` ones.
#[derive(Clone, Debug, PartialEq)]
pub enum Arg {
    /// By value.
    Value(ExprId),
    /// By reference (copy-in/copy-out).
    Place(Place),
}

/// A storage location: a root and a path of projections.
#[derive(Clone, Debug, PartialEq)]
pub struct Place {
    /// Local or shader variable.
    pub root: PlaceRoot,
    /// Projections applied in order.
    pub path: Vec<Projection>,
}

impl Place {
    /// A local with no projection.
    pub fn local(id: LocalId) -> Place {
        Place {
            root: PlaceRoot::Local(id),
            path: Vec::new(),
        }
    }

    /// A shader variable with no projection.
    pub fn shader_var(id: ShaderVarId) -> Place {
        Place {
            root: PlaceRoot::ShaderVar(id),
            path: Vec::new(),
        }
    }
}

/// Where a place starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlaceRoot {
    /// A local of the current function.
    Local(LocalId),
    /// A variable of the current method's shader instance.
    ShaderVar(ShaderVarId),
}

/// One step of a place.
#[derive(Clone, Debug, PartialEq)]
pub enum Projection {
    /// Struct field.
    Field(u32),
    /// Array element, vector/color lane or matrix row (scalar int index; out of bounds: read zero,
    /// write dropped).
    Index(ExprId),
    /// Swizzle; only as the last projection, lanes distinct when the place is written.
    Swizzle(Vec<u8>),
}

/// A sequence of statements.
pub type Block = Vec<Stmt>;

/// A statement.
#[derive(Clone, Debug, PartialEq)]
pub enum Stmt {
    /// Evaluate for side effects.
    Expr(ExprId),
    /// Declaration: `None` zero-initialises (every time it runs).
    Init {
        /// The local declared.
        local: LocalId,
        /// Initial value.
        value: Option<ExprId>,
    },
    /// `if`.
    If {
        /// Scalar bool.
        cond: ExprId,
        /// Taken branch.
        then: Block,
        /// Other branch (may be empty).
        else_: Block,
    },
    /// Endless loop; `continue` runs `continuing` then restarts `body`; `break` leaves.
    Loop {
        /// Body.
        body: Block,
        /// Run after the body and on `continue` (a `for` increment); contains no break/continue of
        /// this loop.
        continuing: Block,
    },
    /// C `switch` with fall-through from one case body into the next.
    Switch {
        /// Scalar int or enum.
        selector: ExprId,
        /// Cases in source order.
        cases: Vec<SwitchCase>,
    },
    /// Leave the innermost loop or switch.
    Break,
    /// Next iteration of the innermost loop.
    Continue,
    /// Return (a value unless the function is void).
    Return(Option<ExprId>),
    /// A nested scope.
    Block(Block),
}

/// One `case`/`default` group of a switch.
#[derive(Clone, Debug, PartialEq)]
pub struct SwitchCase {
    /// Labels (`case 1: case 2:`).
    pub values: Vec<i32>,
    /// Also the `default:` label.
    pub default: bool,
    /// Statements until the next label.
    pub body: Block,
}
