//! Type expressions: a type name and the array dimensions that follow a declared name.

use super::Parser;
use crate::ast::*;
use crate::lexer::Punct;

impl Parser<'_> {
    pub(super) fn parse_type(&mut self) -> TypeExpr {
        TypeExpr {
            name: self.expect_ident("a type name"),
        }
    }

    pub(super) fn parse_dims(&mut self) -> Vec<ArrayDim> {
        let mut dims = Vec::new();
        while self.is(Punct::LBracket) {
            let start = self.bump().span;
            let size = if self.is(Punct::RBracket) {
                None
            } else {
                Some(self.parse_expr())
            };
            self.expect(Punct::RBracket);
            dims.push(ArrayDim {
                size,
                span: start.to(self.prev_span()),
            });
        }
        dims
    }
}
