//! The syntax tree of one MetaSL file.
//!
//! A value type with spans and no semantic information: names are strings, types are names as written,
//! and a call `float3(1)` is a call whatever its callee turns out to be. Semantic analysis (another crate)
//! gives it meaning.

use crate::lexer::FloatSuffix;
use metasl_diagnostics::Span;

/// A name and where it is written.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    /// The name.
    pub name: String,
    /// Where.
    pub span: Span,
}

/// A parsed file: its top-level items in source order.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct File {
    /// Items in source order.
    pub items: Vec<Item>,
}

/// A top-level declaration.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// `#import <path>` / `#import "path"`.
    Import(Import),
    /// A global function definition or prototype.
    Function(FunctionDef),
    /// A global variable declaration (MetaSL allows only `const` ones; semantic analysis checks).
    Var(VarDecl),
    /// `struct Name { ... };`
    Struct(StructDef),
    /// `enum Name { A, B = 2 };`
    Enum(EnumDef),
    /// `typedef T Name;`
    Typedef(TypedefDef),
    /// `shader`, `bsdf` or `technique` declaration.
    Shader(ShaderDef),
}

/// An import directive.
#[derive(Clone, Debug, PartialEq)]
pub struct Import {
    /// The path as written.
    pub path: String,
    /// `<path>` rather than `"path"`.
    pub angle: bool,
    /// The whole directive.
    pub span: Span,
}

/// A type as written: a name, e.g. `float3`, `Color`, `MyStruct`.
#[derive(Clone, Debug, PartialEq)]
pub struct TypeExpr {
    /// The type's name.
    pub name: Ident,
}

/// An array dimension after a declarator: `[4]` or `[]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ArrayDim {
    /// The size expression; `None` for `[]`.
    pub size: Option<Expr>,
    /// The brackets.
    pub span: Span,
}

/// Parameter passing mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamMode {
    /// `in` (also the default).
    In,
    /// `out`.
    Out,
    /// `inout`.
    InOut,
}

/// A function parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Passing mode.
    pub mode: ParamMode,
    /// Whether `in`/`out`/`inout` was written.
    pub explicit_mode: bool,
    /// `const` was written.
    pub is_const: bool,
    /// Element type.
    pub ty: TypeExpr,
    /// Name.
    pub name: Ident,
    /// Array dimensions after the name.
    pub dims: Vec<ArrayDim>,
    /// The whole parameter.
    pub span: Span,
}

/// A function or method.
#[derive(Clone, Debug, PartialEq)]
pub struct FunctionDef {
    /// Return type.
    pub ret: TypeExpr,
    /// Name.
    pub name: Ident,
    /// Parameters.
    pub params: Vec<Param>,
    /// Body; `None` for a prototype `float f(float x);`.
    pub body: Option<Block>,
    /// From the return type to the closing brace.
    pub span: Span,
}

/// One annotation call in an annotation block: `soft_range(0, 1)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Annotation {
    /// Annotation name.
    pub name: Ident,
    /// Arguments.
    pub args: Vec<Expr>,
    /// The whole call.
    pub span: Span,
}

/// One name in a declaration: `x`, `a[4] = {...}`, `base = float3(0.8) { display_name("Base"); }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Declarator {
    /// The declared name.
    pub name: Ident,
    /// Array dimensions.
    pub dims: Vec<ArrayDim>,
    /// Initialiser.
    pub init: Option<Expr>,
    /// Annotation block (shader inputs).
    pub annotations: Vec<Annotation>,
    /// From the name to the end of the initialiser or annotations.
    pub span: Span,
}

/// A declaration of one or more variables of one type.
#[derive(Clone, Debug, PartialEq)]
pub struct VarDecl {
    /// `const` was written.
    pub is_const: bool,
    /// The type.
    pub ty: TypeExpr,
    /// The declared names.
    pub declarators: Vec<Declarator>,
    /// The whole declaration.
    pub span: Span,
}

/// A struct declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct StructDef {
    /// Name.
    pub name: Ident,
    /// Field declarations.
    pub fields: Vec<VarDecl>,
    /// Whole declaration.
    pub span: Span,
}

/// An enum declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct EnumDef {
    /// Name.
    pub name: Ident,
    /// Variants with optional explicit values.
    pub variants: Vec<(Ident, Option<Expr>)>,
    /// Whole declaration.
    pub span: Span,
}

/// A typedef.
#[derive(Clone, Debug, PartialEq)]
pub struct TypedefDef {
    /// The aliased type.
    pub ty: TypeExpr,
    /// The new name.
    pub name: Ident,
    /// Array dimensions after the name.
    pub dims: Vec<ArrayDim>,
    /// Whole declaration.
    pub span: Span,
}

/// Which class-like declaration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShaderKind {
    /// `shader`.
    Shader,
    /// `bsdf`.
    Bsdf,
    /// `technique`.
    Technique,
    /// `brdf` (the MetaSL 1.0 spelling of a shading block; a contextual keyword, written only at
    /// the start of a top-level declaration).
    Brdf,
}

/// Which section a shader variable is declared in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Section {
    /// After `input:`.
    Input,
    /// After `output:`.
    Output,
    /// Before any label, after `member:`, or after the first method.
    Member,
}

/// A member of a shader declaration.
#[derive(Clone, Debug, PartialEq)]
pub enum ShaderMember {
    /// A variable declaration in a section.
    Var(Section, VarDecl),
    /// A method.
    Method(FunctionDef),
    /// `struct` declared inside the shader (in any section): a type scoped to the shader.
    Struct(StructDef),
    /// `enum` declared inside the shader: a type scoped to the shader, with its enumerators.
    Enum(EnumDef),
    /// `typedef` declared inside the shader: a type name scoped to the shader.
    Typedef(TypedefDef),
}

/// A `shader`, `bsdf` or `technique` declaration.
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderDef {
    /// Which keyword.
    pub kind: ShaderKind,
    /// Name.
    pub name: Ident,
    /// `: Base` superclass, if written.
    pub base: Option<Ident>,
    /// Members in source order.
    pub members: Vec<ShaderMember>,
    /// Annotation block after the closing brace, if any.
    pub annotations: Vec<Annotation>,
    /// How many tokens the body has between its braces, macro expansions included: the size of what a shader derived
    /// from this one lowers again (sema bounds the total, `MAX_INHERITED_TOKENS`).
    pub body_tokens: u32,
    /// Whole declaration.
    pub span: Span,
}

/// A `{ ... }` block.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// Statements.
    pub stmts: Vec<Stmt>,
    /// The braces.
    pub span: Span,
}

/// A statement.
#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    /// What kind.
    pub kind: StmtKind,
    /// Where.
    pub span: Span,
}

/// One `case`/`default` group of a switch: its labels and the statements after them.
#[derive(Clone, Debug, PartialEq)]
pub struct SwitchCase {
    /// `case` values; `None` is `default`.
    pub labels: Vec<Option<Expr>>,
    /// Statements up to the next label.
    pub body: Vec<Stmt>,
    /// The labels.
    pub span: Span,
}

/// Statement kinds.
#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    /// `;`
    Empty,
    /// `{ ... }`
    Block(Block),
    /// A local declaration.
    Var(VarDecl),
    /// An expression followed by `;`.
    Expr(Expr),
    /// `if (c) a else b`.
    If(Expr, Box<Stmt>, Option<Box<Stmt>>),
    /// `while (c) body`.
    While(Expr, Box<Stmt>),
    /// `do body while (c);`.
    DoWhile(Box<Stmt>, Expr),
    /// `for (init; cond; step) body`.
    For {
        /// Init statement (declaration or expression), if any.
        init: Option<Box<Stmt>>,
        /// Condition, if any.
        cond: Option<Expr>,
        /// Step expression, if any.
        step: Option<Expr>,
        /// Body.
        body: Box<Stmt>,
    },
    /// `switch (e) { case ...: ... }`.
    Switch(Expr, Vec<SwitchCase>),
    /// `break;`
    Break,
    /// `continue;`
    Continue,
    /// `return e;` / `return;`
    Return(Option<Expr>),
    /// A statement that could not be parsed (already reported).
    Error,
}

/// An expression.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    /// What kind.
    pub kind: ExprKind,
    /// Where.
    pub span: Span,
}

/// Unary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnaryOp {
    /// `-x`
    Neg,
    /// `+x`
    Plus,
    /// `!x`
    Not,
    /// `~x`
    BitNot,
    /// `++x`
    PreInc,
    /// `--x`
    PreDec,
    /// `x++`
    PostInc,
    /// `x--`
    PostDec,
}

impl UnaryOp {
    /// How the operator is written.
    pub fn as_str(self) -> &'static str {
        match self {
            UnaryOp::Neg => "-",
            UnaryOp::Plus => "+",
            UnaryOp::Not => "!",
            UnaryOp::BitNot => "~",
            UnaryOp::PreInc | UnaryOp::PostInc => "++",
            UnaryOp::PreDec | UnaryOp::PostDec => "--",
        }
    }
}

/// Binary operators (also the operator of a compound assignment).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinaryOp {
    /// `||`
    Or,
    /// `^^` (logical xor)
    Xor,
    /// `&&`
    And,
    /// `|`
    BitOr,
    /// `^`
    BitXor,
    /// `&`
    BitAnd,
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
    /// `<<`
    Shl,
    /// `>>`
    Shr,
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `%`
    Rem,
}

impl BinaryOp {
    /// How the operator is written.
    pub fn as_str(self) -> &'static str {
        match self {
            BinaryOp::Or => "||",
            BinaryOp::Xor => "^^",
            BinaryOp::And => "&&",
            BinaryOp::BitOr => "|",
            BinaryOp::BitXor => "^",
            BinaryOp::BitAnd => "&",
            BinaryOp::Eq => "==",
            BinaryOp::Ne => "!=",
            BinaryOp::Lt => "<",
            BinaryOp::Le => "<=",
            BinaryOp::Gt => ">",
            BinaryOp::Ge => ">=",
            BinaryOp::Shl => "<<",
            BinaryOp::Shr => ">>",
            BinaryOp::Add => "+",
            BinaryOp::Sub => "-",
            BinaryOp::Mul => "*",
            BinaryOp::Div => "/",
            BinaryOp::Rem => "%",
        }
    }
}

/// Expression kinds.
#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// Integer literal (value up to `u32::MAX`; range is checked by semantic analysis).
    Int {
        /// The value.
        value: u64,
        /// Written in decimal (hex and octal literals may use all 32 bits).
        decimal: bool,
    },
    /// Float literal as written, without suffix.
    Float {
        /// The digits.
        text: String,
        /// Suffix.
        suffix: FloatSuffix,
    },
    /// `true` / `false`.
    Bool(bool),
    /// String literal (adjacent literals already concatenated).
    Str(String),
    /// A name.
    Name(Ident),
    /// `state::NAME`.
    State(Ident),
    /// `bsdf::NAME`.
    BsdfFlag(Ident),
    /// Prefix or postfix unary operator.
    Unary(UnaryOp, Box<Expr>),
    /// Binary operator.
    Binary(BinaryOp, Box<Expr>, Box<Expr>),
    /// `a = b` (`None`) or `a op= b`.
    Assign(Option<BinaryOp>, Box<Expr>, Box<Expr>),
    /// `c ? a : b`.
    Ternary(Box<Expr>, Box<Expr>, Box<Expr>),
    /// `callee(args)`: a function call or a constructor.
    Call(Box<Expr>, Vec<Expr>),
    /// `base.name`: a field or a swizzle.
    Member(Box<Expr>, Ident),
    /// `base[index]`.
    Index(Box<Expr>, Box<Expr>),
    /// `{a, b, c}` initialiser list.
    InitList(Vec<Expr>),
    /// An expression that could not be parsed (already reported).
    Error,
}

// Chains (`a + b + ...`, `a = b = ...`, `else if`) are not nesting for the parser, so a tree can be as
// deep as a chain is long. The compiler-made drop would recurse once per level and could exhaust a small
// stack; these take the children out first and drop them from a list.

impl Drop for Expr {
    fn drop(&mut self) {
        let mut pending = Vec::new();
        take_operands(&mut self.kind, &mut pending);
        while let Some(mut e) = pending.pop() {
            // Emptied before it drops, so its own drop finds no children.
            take_operands(&mut e.kind, &mut pending);
        }
    }
}

/// Moves the operands of `kind` to `out`, leaving `kind` without any.
fn take_operands(kind: &mut ExprKind, out: &mut Vec<Expr>) {
    let has_operands = matches!(
        kind,
        ExprKind::Unary(..)
            | ExprKind::Binary(..)
            | ExprKind::Assign(..)
            | ExprKind::Ternary(..)
            | ExprKind::Call(..)
            | ExprKind::Member(..)
            | ExprKind::Index(..)
            | ExprKind::InitList(_)
    );
    if !has_operands {
        return;
    }
    match std::mem::replace(kind, ExprKind::Error) {
        ExprKind::Unary(_, a) | ExprKind::Member(a, _) => out.push(*a),
        ExprKind::Binary(_, a, b) | ExprKind::Assign(_, a, b) | ExprKind::Index(a, b) => {
            out.push(*a);
            out.push(*b);
        }
        ExprKind::Ternary(a, b, c) => {
            out.push(*a);
            out.push(*b);
            out.push(*c);
        }
        ExprKind::Call(callee, args) => {
            out.push(*callee);
            out.extend(args);
        }
        ExprKind::InitList(items) => out.extend(items),
        _ => {}
    }
}

impl Drop for Stmt {
    fn drop(&mut self) {
        // An `else if` chain: each `if`'s `else` is the next `if`; unlink them one by one.
        let StmtKind::If(_, _, else_) = &mut self.kind else {
            return;
        };
        let mut next = else_.take();
        while let Some(mut s) = next {
            next = match &mut s.kind {
                StmtKind::If(_, _, else_) => else_.take(),
                _ => None,
            };
        }
    }
}
