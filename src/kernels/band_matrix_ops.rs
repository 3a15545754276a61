//! A SUNDIALS band matrix whose hot operations (zero, copy, I + cA, clone) are compiled Rust,
//! built through SUNDIALS' public API for user-supplied matrices (SUNMatNewEmpty, SUNMatCopyOps).
//!
//! Why: Debian's libsundials 6.4.1 is compiled without optimisation (docs/performance.md,
//! "SUNDIALS' vector operations"), and IDA's and CVODE's linear-solver interfaces zero the
//! Newton matrix before every Jacobian (SUNMatZero). In a perf profile of IDA to t = 1e4 t_s
//! (N = 1000, rtol 1e-8), `SUNMatZero_Band` was 11% of the run: a loop over the 7 (2N - 1)
//! stored reals that keeps its index on the stack. CVODE also copies the saved Jacobian and forms
//! I - gamma J with SUNMatCopy and SUNMatScaleAddI.
//!
//! The content is SUNDIALS' own: it is allocated by `SUNBandMatrixStorage` (Debian's), whose
//! content is then moved into a new matrix object that carries this table, so the layout, the
//! allocator and the ID (SUNMATRIX_BAND) are exactly those of a Debian band matrix. Every band
//! solver and `SM_*_B` accessor reads it as one, and SUNDIALS' own destroy, scale-add, matvec
//! and space functions (kept in the table) stay valid on it. The Rust operations do the same
//! floating-point operations as SUNDIALS' (tested bit for bit against them below).

use crate::ffi;

type Content = ffi::_SUNMatrixContent_Band;

/// The band content of `a`.
///
/// # Safety
/// `a` is a live band matrix (made by SUNDIALS or by [`new_band_matrix`]).
#[inline]
unsafe fn content<'a>(a: ffi::SUNMatrix) -> &'a Content {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { &*((*a).content as *const Content) }
}

/// A new zeroed n x n band matrix with half-bandwidths `mu`, `ml` and stored upper bandwidth
/// `smu`, on `ctx`, with this module's operations; null if SUNDIALS cannot allocate one.
///
/// # Safety
/// `ctx` is a live SUNContext.
pub(crate) unsafe fn new_band_matrix(
    n: ffi::sunindextype,
    mu: ffi::sunindextype,
    ml: ffi::sunindextype,
    smu: ffi::sunindextype,
    ctx: ffi::SUNContext,
) -> ffi::SUNMatrix {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let storage = ffi::SUNBandMatrixStorage(n, mu, ml, smu, ctx);
        if storage.is_null() {
            return storage;
        }
        let a = ffi::SUNMatNewEmpty(ctx);
        if a.is_null() || ffi::SUNMatCopyOps(storage, a) != 0 {
            if !a.is_null() {
                ffi::SUNMatFreeEmpty(a);
            }
            ffi::SUNMatDestroy(storage);
            return std::ptr::null_mut();
        }
        // Move the content: `storage` keeps none, so its destroy frees only its struct and table.
        (*a).content = (*storage).content;
        (*storage).content = std::ptr::null_mut();
        ffi::SUNMatDestroy(storage);
        let ops = &mut *(*a).ops;
        ops.clone = Some(clone);
        ops.zero = Some(zero);
        ops.copy = Some(copy);
        ops.scaleaddi = Some(scale_add_identity);
        a
    }
}

unsafe extern "C" fn clone(a: ffi::SUNMatrix) -> ffi::SUNMatrix {
    // SAFETY: SUNDIALS calls the operations of this table only on live band matrices (made by
    // `new_band_matrix`, or SUNDIALS' own as a copy's target).
    unsafe {
        let c = content(a);
        new_band_matrix(c.N, c.mu, c.ml, c.s_mu, (*a).sunctx)
    }
}

/// The stored reals of `a` (`ldata` of them: every column's `ldim`, padding included).
#[inline]
///
/// # Safety
/// `a` is a live band matrix whose storage nothing else borrows while the slice lives.
unsafe fn storage<'a>(a: ffi::SUNMatrix) -> &'a mut [f64] {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let c = content(a);
        if c.ldata <= 0 || c.data.is_null() {
            return &mut [];
        }
        std::slice::from_raw_parts_mut(c.data, c.ldata as usize)
    }
}

/// Every stored real to zero, as `SUNMatZero_Band`.
unsafe extern "C" fn zero(a: ffi::SUNMatrix) -> std::os::raw::c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on live band matrices (made by
    // `new_band_matrix`, or SUNDIALS' own as a copy's target).
    unsafe {
        storage(a).fill(0.0);
        ffi::SUNMAT_SUCCESS as std::os::raw::c_int
    }
}

/// B = A, as `SUNMatCopy_Band`: B zeroed, then A's band (rows -mu_A..=ml_A of each column)
/// copied. Where A's bandwidths exceed B's (B must grow), where the storage has no room for the
/// band (smu < mu), or where B is not a band matrix, SUNDIALS' own function decides.
unsafe extern "C" fn copy(a: ffi::SUNMatrix, b: ffi::SUNMatrix) -> std::os::raw::c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on live band matrices (made by
    // `new_band_matrix`, or SUNDIALS' own as a copy's target).
    unsafe {
        if a == b || ffi::SUNMatGetID(b) != ffi::SUNMatrix_ID_SUNMATRIX_BAND {
            return ffi::SUNMatCopy_Band(a, b);
        }
        // The fields as values: no reference into either content outlives this block.
        let (m_a, n_a, mu, ml, lda, sa, data_a) = {
            let c = content(a);
            (c.M, c.N, c.mu, c.ml, c.ldim, c.s_mu, c.data)
        };
        let (m_b, n_b, mu_b, ml_b, ldb, sb) = {
            let c = content(b);
            (c.M, c.N, c.mu, c.ml, c.ldim, c.s_mu)
        };
        if m_a != m_b || n_a != n_b {
            return ffi::SUNMAT_ILL_INPUT;
        }
        if mu > mu_b || ml > ml_b || sa < mu || sb < mu {
            return ffi::SUNMatCopy_Band(a, b);
        }
        let (mu, ml, lda, ldb, sa, sb) = (
            mu as usize,
            ml as usize,
            lda as usize,
            ldb as usize,
            sa as usize,
            sb as usize,
        );
        let n = n_b as usize;
        let dst = storage(b);
        dst.fill(0.0);
        for j in 0..n {
            // A and B are distinct matrices with distinct storage (a == b went to SUNDIALS).
            let from = std::slice::from_raw_parts(data_a.add(j * lda + sa - mu), mu + ml + 1);
            dst[j * ldb + sb - mu..=j * ldb + sb + ml].copy_from_slice(from);
        }
        ffi::SUNMAT_SUCCESS as std::os::raw::c_int
    }
}

/// A = c A + I, as `SUNMatScaleAddI_Band`: each column's band (rows -mu..=ml, padding rows
/// beyond the matrix included) scaled, then one added to the diagonal.
unsafe extern "C" fn scale_add_identity(c: f64, a: ffi::SUNMatrix) -> std::os::raw::c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on live band matrices (made by
    // `new_band_matrix`, or SUNDIALS' own as a copy's target).
    unsafe {
        let ct = content(a);
        if ct.s_mu < ct.mu {
            return ffi::SUNMatScaleAddI_Band(c, a);
        }
        let (mu, ml, ld, smu) = (
            ct.mu as usize,
            ct.ml as usize,
            ct.ldim as usize,
            ct.s_mu as usize,
        );
        let n = ct.N as usize;
        let data = storage(a);
        for j in 0..n {
            let col = &mut data[j * ld + smu - mu..=j * ld + smu + ml];
            for x in col.iter_mut() {
                *x *= c;
            }
            col[mu] += 1.0;
        }
        ffi::SUNMAT_SUCCESS as std::os::raw::c_int
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::TestContext as Context;

    /// A Debian band matrix and one of ours with the same pseudo-random storage (padding too).
    unsafe fn pair(
        ctx: &Context,
        n: i64,
        mu: i64,
        ml: i64,
        seed: u64,
    ) -> (ffi::SUNMatrix, ffi::SUNMatrix) {
        // SAFETY: the caller (a test of this module) upholds this function's conditions: live
        // handles made here, of the lengths given.
        unsafe {
            // Stored upper bandwidth mu + ml, as SUNBandMatrix (and `BandMatrix::new`) give it.
            let d = ffi::SUNBandMatrix(n, mu, ml, ctx.raw());
            let r = new_band_matrix(n, mu, ml, mu + ml, ctx.raw());
            assert!(!d.is_null() && !r.is_null());
            let mut rnd = crate::test_util::uniform(seed);
            for (x, y) in storage(d).iter_mut().zip(storage(r).iter_mut()) {
                *x = rnd() - 0.3;
                *y = *x;
            }
            (d, r)
        }
    }

    /// A table entry's address (entries are compared by address: the same C function).
    fn addr<F: Copy>(f: Option<F>) -> Option<usize> {
        f.map(|f| {
            assert_eq!(std::mem::size_of::<F>(), std::mem::size_of::<usize>());
            // SAFETY: F is a function pointer type, which has the size of a usize (checked).
            unsafe { std::mem::transmute_copy::<F, usize>(&f) }
        })
    }

    unsafe fn same_bits(a: ffi::SUNMatrix, b: ffi::SUNMatrix) -> bool {
        // SAFETY: the caller (a test of this module) upholds this function's conditions: live
        // handles made here, of the lengths given.
        unsafe {
            let (ca, cb) = (content(a), content(b));
            (ca.M, ca.N, ca.mu, ca.ml, ca.s_mu, ca.ldim, ca.ldata)
                == (cb.M, cb.N, cb.mu, cb.ml, cb.s_mu, cb.ldim, cb.ldata)
                && storage(a)
                    .iter()
                    .zip(storage(b).iter())
                    .all(|(x, y)| x.to_bits() == y.to_bits())
        }
    }

    #[test]
    fn operations_match_sundials_bit_for_bit() {
        let ctx = Context::new();
        // Bandwidths beyond the order too (n = 1 with mu = ml = 1, n = 2 with mu = 2).
        for (n, mu, ml) in [
            (1, 0, 0),
            (1, 1, 1),
            (2, 2, 1),
            (3, 3, 0),
            (7, 2, 2),
            (40, 4, 4),
            (9, 1, 3),
            (5, 3, 0),
        ] {
            // SAFETY: matrices made here and destroyed at the end of each case.
            unsafe {
                let (d, r) = pair(&ctx, n, mu, ml, n as u64);
                assert_eq!(ffi::SUNMatGetID(r), ffi::SUNMatGetID(d));
                assert_eq!(ffi::SUNMatScaleAddI(-0.37, d), 0);
                assert_eq!(ffi::SUNMatScaleAddI(-0.37, r), 0);
                assert!(same_bits(d, r), "I + cA, n = {n}, ({mu}, {ml})");
                // Copies into matrices of equal and of wider bandwidths, and the zero.
                for (wmu, wml) in [(mu, ml), (mu + 1, ml + 2)] {
                    let (dd, rr) = pair(&ctx, n, wmu, wml, 99);
                    assert_eq!(ffi::SUNMatCopy(d, dd), 0);
                    assert_eq!(ffi::SUNMatCopy(r, rr), 0);
                    assert!(same_bits(dd, rr), "copy, n = {n}, into ({wmu}, {wml})");
                    ffi::SUNMatDestroy(dd);
                    ffi::SUNMatDestroy(rr);
                }
                // A copy that must grow the target (SUNDIALS' path), still ours afterwards.
                if mu > 0 && ml > 0 {
                    let (dd, rr) = pair(&ctx, n, mu - 1, ml - 1, 5);
                    assert_eq!(ffi::SUNMatCopy(d, dd), 0);
                    assert_eq!(ffi::SUNMatCopy(r, rr), 0);
                    assert!(same_bits(dd, rr), "growing copy, n = {n}");
                    ffi::SUNMatDestroy(dd);
                    ffi::SUNMatDestroy(rr);
                }
                // A copy onto itself (SUNDIALS zeroes it: the target is zeroed first).
                let (dc, rc) = (ffi::SUNMatClone(d), ffi::SUNMatClone(r));
                assert_eq!(ffi::SUNMatCopy(d, dc), 0);
                assert_eq!(ffi::SUNMatCopy(r, rc), 0);
                assert_eq!(ffi::SUNMatCopy(dc, dc), 0);
                assert_eq!(ffi::SUNMatCopy(rc, rc), 0);
                assert!(same_bits(dc, rc), "self copy, n = {n}");
                assert_eq!(ffi::SUNMatCopy(d, dc), 0);
                assert_eq!(ffi::SUNMatCopy(r, rc), 0);
                assert!(same_bits(dc, rc), "clone, n = {n}");
                assert_eq!(addr((*(*rc).ops).zero), Some(zero as *const () as usize));
                assert_eq!(ffi::SUNMatZero(r), 0);
                assert_eq!(ffi::SUNMatZero(d), 0);
                assert!(same_bits(d, r), "zero, n = {n}");
                for m in [d, r, dc, rc] {
                    ffi::SUNMatDestroy(m);
                }
            }
        }
    }

    #[test]
    fn the_table_is_sundials_band_table_but_for_the_compiled_entries() {
        let ctx = Context::new();
        // SAFETY: as above.
        unsafe {
            let (d, r) = pair(&ctx, 6, 2, 2, 1);
            let (od, or) = (&*(*d).ops, &*(*r).ops);
            assert_eq!(addr(or.getid), addr(od.getid), "getid");
            assert_eq!(addr(or.destroy), addr(od.destroy), "destroy");
            assert_eq!(addr(or.scaleadd), addr(od.scaleadd), "scaleadd");
            assert_eq!(addr(or.matvecsetup), addr(od.matvecsetup), "matvecsetup");
            assert_eq!(addr(or.matvec), addr(od.matvec), "matvec");
            assert_eq!(addr(or.space), addr(od.space), "space");
            assert_eq!(addr(or.clone), Some(clone as *const () as usize), "clone");
            assert_eq!(addr(or.zero), Some(zero as *const () as usize), "zero");
            assert_eq!(addr(or.copy), Some(copy as *const () as usize), "copy");
            assert_eq!(
                addr(or.scaleaddi),
                Some(scale_add_identity as *const () as usize),
                "scaleaddi"
            );
            ffi::SUNMatDestroy(d);
            ffi::SUNMatDestroy(r);
        }
    }
}
