//! SUNDIALS' own kernels, re-compiled: a serial N_Vector ([`vector_ops`]) and band-matrix
//! operations ([`band_matrix_ops`]) that perform SUNDIALS 6.4.1's floating-point operations in
//! SUNDIALS' order, as optimised Rust, on SUNDIALS' own content layouts.
//!
//! Why: Debian 12's libsundials 6.4.1 is compiled without optimisation (docs/performance.md,
//! "SUNDIALS' vector operations"); these kernels took IDA to 0.48x and CVODE to 0.39x of its
//! wall time, with every step and every bit of the solution unchanged.
//!
//! This is not wrapping: the code here mirrors private SUNDIALS layouts and behaviour, which a
//! new SUNDIALS release may change. `src/kernels/SYNC.md` lists every such mirrored internal,
//! the SUNDIALS version it was checked against, and the test that checks it; the tests compare
//! with Debian's own kernels bit for bit. [`crate::sundials`] (the wrapper) chooses between these
//! and Debian's at construction ([`crate::sundials::nvector`], [`crate::sundials::matrix`]).

pub(crate) mod band_matrix_ops;
pub(crate) mod vector_ops;

/// A raw SUNContext for the kernels' tests, freed on drop (the wrapper's [`Context`] hides
/// its pointer).
///
/// [`Context`]: crate::sundials::context::Context
#[cfg(test)]
pub(crate) struct TestContext(crate::ffi::SUNContext);

#[cfg(test)]
impl TestContext {
    pub(crate) fn new() -> Self {
        let mut raw: crate::ffi::SUNContext = std::ptr::null_mut();
        // SAFETY: SUNContext_Create writes a fresh context into `raw`; a null comm means no MPI.
        let flag = unsafe { crate::ffi::SUNContext_Create(std::ptr::null_mut(), &mut raw) };
        assert!(flag == 0 && !raw.is_null(), "SUNContext_Create");
        Self(raw)
    }

    pub(crate) fn raw(&self) -> crate::ffi::SUNContext {
        self.0
    }
}

#[cfg(test)]
impl Drop for TestContext {
    fn drop(&mut self) {
        // SAFETY: made by SUNContext_Create; every test frees its vectors and matrices first.
        unsafe {
            crate::ffi::SUNContext_Free(&mut self.0);
        }
    }
}
