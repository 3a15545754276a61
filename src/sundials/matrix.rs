//! SUNDIALS band matrices and a bounds-checked Rust view of their storage.

use super::context::Context;
use super::error::{null_error, SundialsError};
use super::ffi;
use crate::kernels::band_matrix_ops;
use std::rc::Rc;

#[cfg(feature = "comparisons")]
thread_local! {
    /// Whether new band matrices of this thread use Debian's operations instead of
    /// [`band_matrix_ops`]'s compiled ones (same results bit for bit).
    static DEBIAN_KERNELS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Makes every band matrix this thread creates from now on use Debian's
/// libsundials-sunmatrixband operations (`true`) or this crate's ([`band_matrix_ops`], the
/// default, `false`). Only for comparisons of the two (`benches/solvers.rs`, a test of band
/// widths; feature `comparisons`).
#[cfg(feature = "comparisons")]
pub fn use_debian_matrix_kernels(yes: bool) {
    DEBIAN_KERNELS.with(|d| d.set(yes));
}

/// Whether a new band matrix takes Debian's operations ([`use_debian_matrix_kernels`]).
fn debian_kernels() -> bool {
    #[cfg(feature = "comparisons")]
    return DEBIAN_KERNELS.with(std::cell::Cell::get);
    #[cfg(not(feature = "comparisons"))]
    false
}

/// Owns one `SUNBandMatrix` of order n with half-bandwidths mu (upper) and ml (lower).
#[derive(Debug)]
pub struct BandMatrix {
    raw: ffi::SUNMatrix,
    _ctx: Rc<Context>,
}

impl BandMatrix {
    /// An n x n band matrix (SUNDIALS also stores mu + ml extra upper diagonals for its LU).
    pub fn new(ctx: &Rc<Context>, n: usize, mu: usize, ml: usize) -> Result<Self, SundialsError> {
        let (n, mu, ml) = (
            n as ffi::sunindextype,
            mu as ffi::sunindextype,
            ml as ffi::sunindextype,
        );
        let raw = if debian_kernels() {
            // SAFETY: plain constructor; the result is owned by the returned struct.
            unsafe { ffi::SUNBandMatrix(n, mu, ml, ctx.raw()) }
        } else {
            // SAFETY: as above, with this crate's operations ([`band_matrix_ops`]); the stored
            // upper bandwidth is SUNBandMatrix's, mu + ml (room for the LU's fill).
            unsafe { band_matrix_ops::new_band_matrix(n, mu, ml, mu + ml, ctx.raw()) }
        };
        if raw.is_null() {
            return Err(null_error("SUNBandMatrix"));
        }
        Ok(Self {
            raw,
            _ctx: Rc::clone(ctx),
        })
    }

    pub(super) fn raw(&self) -> ffi::SUNMatrix {
        self.raw
    }
}

impl Drop for BandMatrix {
    fn drop(&mut self) {
        // SAFETY: `raw` came from SUNBandMatrix or `new_band_matrix` (whose destroy is
        // SUNDIALS' band destroy) and is freed once, here.
        unsafe { ffi::SUNMatDestroy(self.raw) }
    }
}

/// A mutable view of a band matrix's storage during a Jacobian callback.
///
/// Element (i, j) with -mu <= i - j <= ml lives at `data[j * ldim + smu + i - j]`
/// (SUNDIALS' `SM_COLUMN_ELEMENT_B`, column-major, `smu` the stored upper bandwidth).
#[derive(Debug)]
pub struct BandMut<'a> {
    data: &'a mut [f64],
    n: usize,
    mu: usize,
    ml: usize,
    smu: usize,
    ldim: usize,
}

impl<'a> BandMut<'a> {
    /// A view over raw band storage (used by the trampolines and by tests of the layout).
    pub fn from_storage(
        data: &'a mut [f64],
        n: usize,
        mu: usize,
        ml: usize,
        smu: usize,
        ldim: usize,
    ) -> Self {
        assert!(smu >= mu && ldim > smu + ml && data.len() >= n * ldim);
        Self {
            data,
            n,
            mu,
            ml,
            smu,
            ldim,
        }
    }

    /// A view of `m`'s storage.
    ///
    /// # Safety
    /// `m` must be a live band matrix not otherwise accessed while the view is alive.
    pub(super) unsafe fn of(m: ffi::SUNMatrix) -> BandMut<'a> {
        // SAFETY: the caller upholds this function's `# Safety` conditions.
        unsafe {
            let n = ffi::SUNBandMatrix_Columns(m) as usize;
            let mu = ffi::SUNBandMatrix_UpperBandwidth(m) as usize;
            let ml = ffi::SUNBandMatrix_LowerBandwidth(m) as usize;
            let smu = ffi::SUNBandMatrix_StoredUpperBandwidth(m) as usize;
            let ldim = ffi::SUNBandMatrix_LDim(m) as usize;
            let data = std::slice::from_raw_parts_mut(ffi::SUNBandMatrix_Data(m), n * ldim);
            BandMut::from_storage(data, n, mu, ml, smu, ldim)
        }
    }

    /// Order of the matrix.
    pub fn order(&self) -> usize {
        self.n
    }

    /// Upper and lower half-bandwidths.
    pub fn bandwidths(&self) -> (usize, usize) {
        (self.mu, self.ml)
    }

    /// The stored elements with the stored upper bandwidth `smu` and column length `ldim`, for
    /// the custom band solver's factorisation.
    pub(super) fn storage(&self) -> (&[f64], usize, usize) {
        (self.data, self.smu, self.ldim)
    }

    /// Sets every stored element to zero.
    pub fn zero(&mut self) {
        self.data.fill(0.0);
    }

    #[inline]
    fn index(&self, i: usize, j: usize) -> usize {
        assert!(
            i < self.n && j < self.n && j <= i + self.mu && i <= j + self.ml,
            "element ({i}, {j}) outside the band (mu = {}, ml = {})",
            self.mu,
            self.ml
        );
        j * self.ldim + self.smu + i - j
    }

    /// Sets element (row i, column j); panics outside the band.
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, value: f64) {
        let k = self.index(i, j);
        self.data[k] = value;
    }

    /// Element (row i, column j); panics outside the band.
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[self.index(i, j)]
    }
}
