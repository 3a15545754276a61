//! The SUNDIALS context (SUNDIALS 6: `SUNContext_Create(comm, &ctx)`, no MPI here).

use super::error::{null_error, SundialsError};
use super::ffi;
use std::rc::Rc;

/// Owns one `SUNContext`; every other handle holds an `Rc` to it so that it is freed last.
#[derive(Debug)]
pub struct Context {
    raw: ffi::SUNContext,
}

impl Context {
    /// Creates a context without an MPI communicator.
    pub fn new() -> Result<Rc<Self>, SundialsError> {
        let mut raw: ffi::SUNContext = std::ptr::null_mut();
        // SAFETY: SUNContext_Create writes a fresh context into `raw`; a null comm means no MPI.
        let flag = unsafe { ffi::SUNContext_Create(std::ptr::null_mut(), &mut raw) };
        if flag != 0 || raw.is_null() {
            return Err(null_error("SUNContext_Create"));
        }
        Ok(Rc::new(Self { raw }))
    }

    pub(super) fn raw(&self) -> ffi::SUNContext {
        self.raw
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        // SAFETY: `raw` came from SUNContext_Create and every object made with it is gone (they
        // hold an Rc to this context).
        unsafe {
            ffi::SUNContext_Free(&mut self.raw);
        }
    }
}
