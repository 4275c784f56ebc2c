//! Expressions by precedence climbing (dialect section 3): assignment, `?:`, binary operators,
//! unary prefixes, postfix calls, members and indexing, and primary expressions; plus a standalone
//! expression (what `metaslc eval` parses).

use super::Parser;
use crate::ast::*;
use crate::lexer::{Keyword, Punct, TokenKind, describe};
use metasl_diagnostics::Diagnostic;

type Prec = u8;

fn binary_op(p: Punct) -> Option<(BinaryOp, Prec)> {
    Some(match p {
        Punct::OrOr => (BinaryOp::Or, 1),
        Punct::CaretCaret => (BinaryOp::Xor, 2),
        Punct::AndAnd => (BinaryOp::And, 3),
        Punct::Pipe => (BinaryOp::BitOr, 4),
        Punct::Caret => (BinaryOp::BitXor, 5),
        Punct::Amp => (BinaryOp::BitAnd, 6),
        Punct::EqEq => (BinaryOp::Eq, 7),
        Punct::NotEq => (BinaryOp::Ne, 7),
        Punct::Lt => (BinaryOp::Lt, 8),
        Punct::LtEq => (BinaryOp::Le, 8),
        Punct::Gt => (BinaryOp::Gt, 8),
        Punct::GtEq => (BinaryOp::Ge, 8),
        Punct::Shl => (BinaryOp::Shl, 9),
        Punct::Shr => (BinaryOp::Shr, 9),
        Punct::Plus => (BinaryOp::Add, 10),
        Punct::Minus => (BinaryOp::Sub, 10),
        Punct::Star => (BinaryOp::Mul, 11),
        Punct::Slash => (BinaryOp::Div, 11),
        Punct::Percent => (BinaryOp::Rem, 11),
        _ => return None,
    })
}

fn assign_op(p: Punct) -> Option<Option<BinaryOp>> {
    Some(match p {
        Punct::Assign => None,
        Punct::PlusAssign => Some(BinaryOp::Add),
        Punct::MinusAssign => Some(BinaryOp::Sub),
        Punct::StarAssign => Some(BinaryOp::Mul),
        Punct::SlashAssign => Some(BinaryOp::Div),
        Punct::PercentAssign => Some(BinaryOp::Rem),
        Punct::AmpAssign => Some(BinaryOp::BitAnd),
        Punct::PipeAssign => Some(BinaryOp::BitOr),
        Punct::CaretAssign => Some(BinaryOp::BitXor),
        Punct::ShlAssign => Some(BinaryOp::Shl),
        Punct::ShrAssign => Some(BinaryOp::Shr),
        _ => return None,
    })
}

impl Parser<'_> {
    pub(crate) fn parse_expr(&mut self) -> Expr {
        self.parse_assign()
    }

    fn error_expr(&self) -> Expr {
        Expr {
            kind: ExprKind::Error,
            span: self.span(),
        }
    }

    /// An expression with assignments: `a = b = c` is a chain, read in a loop and built from the right
    /// (`a = (b = c)`), so however many targets it has it is one level of nesting.
    pub(super) fn parse_assign(&mut self) -> Expr {
        if !self.enter() {
            return self.error_expr();
        }
        let mut targets = Vec::new();
        let mut value = self.parse_ternary();
        while let TokenKind::Punct(p) = self.kind() {
            let Some(op) = assign_op(*p) else { break };
            self.bump();
            targets.push((value, op));
            value = self.parse_ternary();
        }
        while let Some((lhs, op)) = targets.pop() {
            let span = lhs.span.to(value.span);
            value = Expr {
                kind: ExprKind::Assign(op, Box::new(lhs), Box::new(value)),
                span,
            };
        }
        self.leave();
        value
    }

    /// `c ? a : b`. The `else` arm of one `?:` may be another (`c1 ? a : c2 ? b : d`): that chain is
    /// read in a loop and built from the right, so only each `then` arm is a level of nesting.
    pub(super) fn parse_ternary(&mut self) -> Expr {
        let mut arms = Vec::new();
        let mut last = self.parse_binary(1);
        while self.is(Punct::Question) {
            if !self.enter() {
                return self.error_expr();
            }
            self.bump();
            let then = self.parse_assign();
            self.leave();
            self.expect(Punct::Colon);
            arms.push((last, then));
            last = self.parse_binary(1);
        }
        while let Some((cond, then)) = arms.pop() {
            let span = cond.span.to(last.span);
            last = Expr {
                kind: ExprKind::Ternary(Box::new(cond), Box::new(then), Box::new(last)),
                span,
            };
        }
        last
    }

    /// Binary operators by precedence climbing. A left-associated chain (`a + b + c`) is a loop here,
    /// not nesting: only the right operand of an operator of higher precedence recurses, at most once
    /// per precedence level.
    fn parse_binary(&mut self, min_prec: Prec) -> Expr {
        let mut lhs = self.parse_unary();
        while let Some((op, prec)) = match self.kind() {
            TokenKind::Punct(p) => binary_op(*p).filter(|x| x.1 >= min_prec),
            _ => None,
        } {
            self.bump();
            let rhs = self.parse_binary(prec + 1);
            let span = lhs.span.to(rhs.span);
            lhs = Expr {
                kind: ExprKind::Binary(op, Box::new(lhs), Box::new(rhs)),
                span,
            };
        }
        lhs
    }

    fn parse_unary(&mut self) -> Expr {
        let op = match self.kind() {
            TokenKind::Punct(Punct::Minus) => UnaryOp::Neg,
            TokenKind::Punct(Punct::Plus) => UnaryOp::Plus,
            TokenKind::Punct(Punct::Bang) => UnaryOp::Not,
            TokenKind::Punct(Punct::Tilde) => UnaryOp::BitNot,
            TokenKind::Punct(Punct::PlusPlus) => UnaryOp::PreInc,
            TokenKind::Punct(Punct::MinusMinus) => UnaryOp::PreDec,
            _ => return self.parse_postfix(),
        };
        if !self.enter() {
            return self.error_expr();
        }
        let start = self.bump().span;
        let arg = self.parse_unary();
        self.leave();
        let span = start.to(arg.span);
        Expr {
            kind: ExprKind::Unary(op, Box::new(arg)),
            span,
        }
    }

    pub(super) fn parse_args(&mut self) -> Vec<Expr> {
        let mut args = Vec::new();
        if self.eat(Punct::RParen) {
            return args;
        }
        loop {
            args.push(self.parse_assign());
            if self.eat(Punct::Comma) {
                continue;
            }
            self.expect(Punct::RParen);
            break;
        }
        args
    }

    fn parse_postfix(&mut self) -> Expr {
        #[derive(Clone, Copy)]
        enum Op {
            Member,
            Index,
            Call,
            Inc,
            Dec,
        }
        let mut e = self.parse_primary();
        let depth_before = self.depth;
        loop {
            let op = match self.kind() {
                TokenKind::Punct(Punct::Dot) => Op::Member,
                TokenKind::Punct(Punct::LBracket) => Op::Index,
                TokenKind::Punct(Punct::LParen) => Op::Call,
                TokenKind::Punct(Punct::PlusPlus) => Op::Inc,
                TokenKind::Punct(Punct::MinusMinus) => Op::Dec,
                _ => break,
            };
            // Each postfix operator nests the tree one level deeper.
            if !self.enter() {
                break;
            }
            self.bump();
            let base_span = e.span;
            let base = Box::new(std::mem::replace(
                &mut e,
                Expr {
                    kind: ExprKind::Error,
                    span: base_span,
                },
            ));
            let kind = match op {
                Op::Member => {
                    let field = self.expect_ident("a field or swizzle name after `.`");
                    ExprKind::Member(base, field)
                }
                Op::Index => {
                    let index = self.parse_expr();
                    self.expect(Punct::RBracket);
                    ExprKind::Index(base, Box::new(index))
                }
                Op::Call => ExprKind::Call(base, self.parse_args()),
                Op::Inc => ExprKind::Unary(UnaryOp::PostInc, base),
                Op::Dec => ExprKind::Unary(UnaryOp::PostDec, base),
            };
            e = Expr {
                kind,
                span: base_span.to(self.prev_span()),
            };
        }
        self.depth = depth_before;
        e
    }

    fn parse_primary(&mut self) -> Expr {
        let start = self.span();
        let kind = match self.kind() {
            &TokenKind::Int { value, decimal } => {
                self.bump();
                ExprKind::Int { value, decimal }
            }
            &TokenKind::Float { suffix, .. } => ExprKind::Float {
                text: self.bump_text(),
                suffix,
            },
            TokenKind::Keyword(Keyword::True) => {
                self.bump();
                ExprKind::Bool(true)
            }
            TokenKind::Keyword(Keyword::False) => {
                self.bump();
                ExprKind::Bool(false)
            }
            TokenKind::Str(_) => {
                let mut s = self.bump_text();
                // Adjacent string literals concatenate, as in C.
                while let TokenKind::Str(_) = self.kind() {
                    let more = self.bump_text();
                    s.push_str(&more);
                }
                ExprKind::Str(s)
            }
            TokenKind::Ident(name)
                if name == "state"
                    && matches!(self.nth(1), TokenKind::Punct(Punct::ColonColon)) =>
            {
                self.bump();
                self.bump();
                ExprKind::State(self.expect_ident("a state variable name after `state::`"))
            }
            TokenKind::Keyword(Keyword::Bsdf)
                if matches!(self.nth(1), TokenKind::Punct(Punct::ColonColon)) =>
            {
                self.bump();
                self.bump();
                ExprKind::BsdfFlag(self.expect_ident("a component name after `bsdf::`"))
            }
            TokenKind::Ident(_) => {
                let span = self.span();
                ExprKind::Name(Ident {
                    name: self.bump_text(),
                    span,
                })
            }
            TokenKind::Punct(Punct::LParen) => {
                if !self.enter() {
                    return self.error_expr();
                }
                self.bump();
                let mut inner = self.parse_expr();
                self.expect(Punct::RParen);
                self.leave();
                // Keep the parenthesised span so diagnostics underline what the author wrote.
                return Expr {
                    kind: std::mem::replace(&mut inner.kind, ExprKind::Error),
                    span: start.to(self.prev_span()),
                };
            }
            TokenKind::Punct(Punct::LBrace) => {
                if !self.enter() {
                    return self.error_expr();
                }
                self.bump();
                let mut items = Vec::new();
                while !self.is(Punct::RBrace) && !self.at_eof() {
                    items.push(self.parse_assign());
                    if !self.eat(Punct::Comma) {
                        break;
                    }
                }
                self.expect(Punct::RBrace);
                self.leave();
                ExprKind::InitList(items)
            }
            TokenKind::Error => {
                self.bump();
                self.quiet = true;
                ExprKind::Error
            }
            _ => {
                self.error_here("an expression");
                return self.error_expr();
            }
        };
        Expr {
            kind,
            span: start.to(self.prev_span()),
        }
    }

    pub(crate) fn parse_standalone_expr(&mut self) -> Expr {
        let e = self.parse_expr();
        if !self.at_eof() {
            let found = describe(self.kind());
            let span = self.span();
            self.error(
                Diagnostic::error(format!("unexpected {found} after the expression"), span)
                    .with_span_label("expected end of expression"),
            );
        }
        e
    }
}
