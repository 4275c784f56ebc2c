//! [`InterruptHandle`]: stops a unit's calls from another thread.
//!
//! A unit compiled with [`EngineConfig::interruptible`](crate::EngineConfig::interruptible) reads one
//! flag at every check point of its code (function entries and loop back edges, the points where the
//! budget is spent); the handle sets and clears that flag. It is the cooperative counterpart of the
//! budget, as wasmtime's epoch interruption is of its fuel: a budget bounds the work of each call in
//! advance, an interrupt ends calls whenever the host decides (a render was cancelled, a deadline
//! passed), and a host may use either, both or neither.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Stops the running and future calls of one [`Unit`](crate::Unit) (its clones, its instances and their
/// specialised code included) at their next check point, with
/// [`CallError::Interrupted`](crate::CallError::Interrupted), until [`InterruptHandle::reset`].
///
/// Obtained from [`Unit::interrupt_handle`](crate::Unit::interrupt_handle) (or
/// [`Instance::interrupt_handle`](crate::Instance::interrupt_handle)) when the engine was configured
/// `interruptible`. Cheap to clone; `Send + Sync`, so any thread may hold one. A check point is reached
/// at least once per loop iteration and per function entered, so a call stops within one loop iteration
/// or function entry of the flag being seen; a call that has already returned is not affected.
#[derive(Clone, Debug)]
pub struct InterruptHandle {
    pub(crate) flag: Arc<AtomicBool>,
}

impl InterruptHandle {
    /// A handle with the flag clear, for a new unit.
    pub(crate) fn new() -> InterruptHandle {
        InterruptHandle {
            flag: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Sets the flag: calls running now end at their next check point, and every call made after this
    /// ends at its first (the entry), until [`Self::reset`].
    pub fn interrupt(&self) {
        self.flag.store(true, Ordering::SeqCst);
    }

    /// Clears the flag, so calls run again.
    pub fn reset(&self) {
        self.flag.store(false, Ordering::SeqCst);
    }

    /// Whether the flag is set.
    pub fn is_interrupted(&self) -> bool {
        self.flag.load(Ordering::SeqCst)
    }

    /// The address compiled code reads the flag at (`CallContext::interrupt`); valid while any handle of
    /// the unit lives.
    pub(crate) fn flag_ptr(&self) -> *const AtomicBool {
        Arc::as_ptr(&self.flag)
    }
}
