//! Serial N_Vectors as owned Rust values with slice access.

use super::context::Context;
use super::error::{null_error, SundialsError};
use super::ffi;
use crate::kernels::vector_ops;
use std::rc::Rc;

#[cfg(feature = "comparisons")]
thread_local! {
    /// Whether new vectors of this thread use Debian's serial operations instead of
    /// [`vector_ops`]'s compiled Rust ones (same results bit for bit).
    static DEBIAN_KERNELS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Makes every vector this thread creates from now on use the serial operations of Debian's
/// libsundials-nvecserial (`true`) or this crate's ([`vector_ops`], the default, `false`).
/// Vectors that exist keep theirs, and so do the integrators' clones of them. Only for
/// comparisons of the two (`benches/solvers.rs`; feature `comparisons`).
#[cfg(feature = "comparisons")]
pub fn use_debian_vector_kernels(yes: bool) {
    DEBIAN_KERNELS.with(|d| d.set(yes));
}

/// Whether a new vector takes Debian's operations ([`use_debian_vector_kernels`]).
fn debian_kernels() -> bool {
    #[cfg(feature = "comparisons")]
    return DEBIAN_KERNELS.with(std::cell::Cell::get);
    #[cfg(not(feature = "comparisons"))]
    false
}

/// Owns one serial `N_Vector`.
#[derive(Debug)]
pub struct NVector {
    raw: ffi::N_Vector,
    len: usize,
    _ctx: Rc<Context>,
}

impl NVector {
    /// A serial vector holding a copy of `values`.
    pub fn from_slice(ctx: &Rc<Context>, values: &[f64]) -> Result<Self, SundialsError> {
        let len = values.len();
        let raw = if debian_kernels() {
            // SAFETY: creates a vector of `len` reals owned by the returned struct.
            unsafe { ffi::N_VNew_Serial(len as ffi::sunindextype, ctx.raw()) }
        } else {
            // SAFETY: as above, with this crate's operations ([`vector_ops`]).
            unsafe { vector_ops::new_vector(len, ctx.raw()) }
        };
        if raw.is_null() {
            return Err(null_error("N_VNew_Serial"));
        }
        let mut v = Self {
            raw,
            len,
            _ctx: Rc::clone(ctx),
        };
        v.as_mut_slice().copy_from_slice(values);
        Ok(v)
    }

    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        // SAFETY: a serial vector stores `len` contiguous reals that live as long as `self`.
        unsafe { slice_of(self.raw, self.len) }
    }

    /// The values, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        // SAFETY: as in `as_slice`, and `&mut self` gives exclusive access.
        unsafe { slice_of_mut(self.raw, self.len) }
    }

    pub(super) fn raw(&self) -> ffi::N_Vector {
        self.raw
    }
}

impl Drop for NVector {
    fn drop(&mut self) {
        // SAFETY: `raw` came from N_VNew_Serial or vector_ops::new_vector and is freed once,
        // here, by its own destroy operation.
        unsafe { ffi::N_VDestroy(self.raw) }
    }
}

/// The data of a serial vector SUNDIALS handed to a callback.
///
/// # Safety
/// `v` must be a live serial N_Vector of length `len` not mutated while the slice is alive.
pub(super) unsafe fn slice_of<'a>(v: ffi::N_Vector, len: usize) -> &'a [f64] {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let p = ffi::N_VGetArrayPointer(v);
        if len == 0 || p.is_null() {
            return &[];
        }
        std::slice::from_raw_parts(p, len)
    }
}

/// Mutable data of a serial vector SUNDIALS handed to a callback.
///
/// # Safety
/// As [`slice_of`], and no other slice of `v` may be alive.
pub(super) unsafe fn slice_of_mut<'a>(v: ffi::N_Vector, len: usize) -> &'a mut [f64] {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let p = ffi::N_VGetArrayPointer(v);
        if len == 0 || p.is_null() {
            return &mut [];
        }
        std::slice::from_raw_parts_mut(p, len)
    }
}

/// Length of a vector SUNDIALS handed to a callback.
///
/// # Safety
/// `v` must be a live N_Vector.
pub(super) unsafe fn len_of(v: ffi::N_Vector) -> usize {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { ffi::N_VGetLength(v) as usize }
}
