//! Text dump of a module (placeholder until the dump lands).

use crate::Module;

/// Readable text form of a module.
pub fn dump(m: &Module) -> String {
    format!("{m:?}")
}
