//! Module validation.

use crate::Module;

/// Why a module is invalid.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ValidationError(pub String);

/// Checks a module.
pub fn validate(_m: &Module) -> Result<(), ValidationError> {
    Ok(())
}
