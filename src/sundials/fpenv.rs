//! Flush-to-zero for the duration of a solve (the C shim `wrapper/fpenv.c`).
//!
//! Why: a cell that empties decays through ever smaller positive phi; once subnormal, every
//! operation on it is slow (a microcode assist on x86), which slowed a prototype of this model up
//! to 8x. FTZ/DAZ makes the hardware treat such values as zero. The change is thread-local and
//! undone when the guard drops; it only replaces magnitudes below 2.2e-308 by zero, far below
//! every tolerance of the solvers. A no-op on targets other than x86/x86_64.

use super::ffi;

/// While alive, subnormal results and inputs are flushed to zero on this thread.
#[derive(Debug)]
#[must_use = "the flush lasts only as long as the guard"]
pub struct FlushSubnormals {
    saved: u32,
    // Thread-local state: the guard must not move to another thread.
    _not_send: std::marker::PhantomData<*const ()>,
}

impl FlushSubnormals {
    /// Saves the floating-point control state and sets FTZ/DAZ.
    pub fn new() -> Self {
        // SAFETY: reads and writes only this thread's MXCSR (or nothing, on other targets).
        let saved = unsafe { ffi::gelc_fpenv_flush_subnormals() };
        Self {
            saved,
            _not_send: std::marker::PhantomData,
        }
    }

    /// Whether the flush has an effect on this target.
    pub fn supported() -> bool {
        // SAFETY: a pure query.
        unsafe { ffi::gelc_fpenv_supported() != 0 }
    }
}

impl Default for FlushSubnormals {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for FlushSubnormals {
    fn drop(&mut self) {
        // SAFETY: restores the state saved by `new` on the same thread.
        unsafe { ffi::gelc_fpenv_restore(self.saved) }
    }
}
