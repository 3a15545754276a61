//! A serial N_Vector whose operations are compiled Rust, built through SUNDIALS' public API for
//! user-supplied vector implementations (N_VNewEmpty, then this module's operations table).
//!
//! Why: Debian's libsundials-nvecserial 6.4.1 is compiled without optimisation (every loop
//! variable lives on the stack: `objdump -d` of N_VWSqrSumLocal_Serial shows each element
//! loaded, multiplied and stored through `-0x..(%rbp)`), so its loops cost about 20 instructions
//! per element (callgrind: N_VLinearSum's kernel 20 334 instructions per call on 1000 reals).
//! Those operations were 61% of a CVODE run and 56% of a CVODES sensitivity run
//! (docs/performance.md, "SUNDIALS' vector operations").
//!
//! The content is laid out exactly as SUNDIALS' serial content (`_N_VectorContent_Serial`:
//! length, own_data, data) and the vector reports the serial ID, so every SUNDIALS module that
//! reads a serial vector (band matrices, linear solvers, NV_DATA_S) reads this one correctly.
//! Each operation performs the same floating-point operations in the same order as the serial
//! implementation (including N_VLinearSum's special cases), so results are bit for bit those of
//! the Debian library (tested below against it). The table has the entries of a Debian serial
//! vector (tested), plus three fused operations that IDA and CVODE call at every step
//! (N_VLinearCombination, N_VScaleAddMulti, N_VLinearSumVectorArray). Debian leaves those NULL,
//! and SUNDIALS then composes them from N_VScale and N_VLinearSum; this module runs exactly that
//! composition, block by block, so their results are bit for bit the unfused ones (tested) with
//! less memory traffic. The other fused and vector-array entries stay NULL (SUNDIALS composes
//! N_VScaleAddMultiVectorArray and N_VLinearCombinationVectorArray, CVODES' sensitivity
//! updates, from these three, vector by vector: the same bits again); the buffer,
//! printing and multi-dot-product entries are SUNDIALS' own serial functions, which read the
//! same content.

use crate::ffi;
use multiversion::multiversion;
use std::os::raw::c_int;

type Content = ffi::_N_VectorContent_Serial;

/// The content of a vector of this module: SUNDIALS' serial content first, as SUNDIALS' serial
/// functions in the table (printing, buffers) read it, then the allocation this module made.
///
/// `serial.data` is what the operations read and write, and N_VSetArrayPointer may point it at
/// memory of the caller's; `owned` is the only memory [`destroy`] frees. SUNDIALS' serial vector
/// instead frees whatever `data` points to if `own_data` is set, which would hand Rust's
/// deallocator a pointer it did not allocate.
#[repr(C)]
struct Owned {
    serial: Content,
    /// The `serial.length` reals this module allocated (null for [`clone_empty`]'s vectors).
    owned: *mut f64,
}

/// The serial content of `v`.
///
/// # Safety
/// `v` is a live vector made by [`new_vector`] or cloned from one.
#[inline]
unsafe fn content<'a>(v: ffi::N_Vector) -> &'a mut Content {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { &mut (*((*v).content as *mut Owned)).serial }
}

/// The whole content of `v`, with the allocation it owns.
///
/// # Safety
/// As [`content`].
#[inline]
unsafe fn owned<'a>(v: ffi::N_Vector) -> &'a mut Owned {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { &mut *((*v).content as *mut Owned) }
}

#[inline]
/// # Safety
/// As [`content`].
unsafe fn data(v: ffi::N_Vector) -> *mut f64 {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { content(v).data }
}

#[inline]
/// # Safety
/// As [`content`].
unsafe fn len(v: ffi::N_Vector) -> usize {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { content(v).length.max(0) as usize }
}

/// A new vector of `length` reals (zeroed) on `ctx`, or null if SUNDIALS cannot allocate one.
///
/// # Safety
/// `ctx` is a live SUNContext.
pub(crate) unsafe fn new_vector(length: usize, ctx: ffi::SUNContext) -> ffi::N_Vector {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let v = ffi::N_VNewEmpty(ctx);
        if v.is_null() {
            return v;
        }
        attach_ops(v);
        attach_content(v, length);
        v
    }
}

/// Fills the operations table of the empty vector `v`.
///
/// # Safety
/// `v` is fresh from N_VNewEmpty: its operations table is allocated and ours to fill.
unsafe fn attach_ops(v: ffi::N_Vector) {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let ops = &mut *(*v).ops;
        ops.nvgetvectorid = Some(vector_id);
        ops.nvclone = Some(clone);
        ops.nvcloneempty = Some(clone_empty);
        ops.nvdestroy = Some(destroy);
        ops.nvspace = Some(space);
        ops.nvgetarraypointer = Some(array_pointer);
        ops.nvsetarraypointer = Some(set_array_pointer);
        ops.nvgetlength = Some(length);
        ops.nvlinearsum = Some(linear_sum);
        ops.nvconst = Some(constant);
        ops.nvprod = Some(prod);
        ops.nvdiv = Some(div);
        ops.nvscale = Some(scale);
        ops.nvabs = Some(abs);
        ops.nvinv = Some(inv);
        ops.nvaddconst = Some(add_const);
        ops.nvdotprod = Some(dot_prod);
        ops.nvmaxnorm = Some(max_norm);
        ops.nvwrmsnorm = Some(wrms_norm);
        ops.nvwrmsnormmask = Some(wrms_norm_mask);
        ops.nvmin = Some(min);
        ops.nvwl2norm = Some(wl2_norm);
        ops.nvl1norm = Some(l1_norm);
        ops.nvcompare = Some(compare);
        ops.nvinvtest = Some(inv_test);
        ops.nvconstrmask = Some(constr_mask);
        ops.nvminquotient = Some(min_quotient);
        ops.nvdotprodlocal = Some(dot_prod);
        ops.nvmaxnormlocal = Some(max_norm);
        ops.nvminlocal = Some(min);
        ops.nvl1normlocal = Some(l1_norm);
        ops.nvinvtestlocal = Some(inv_test);
        ops.nvconstrmasklocal = Some(constr_mask);
        ops.nvminquotientlocal = Some(min_quotient);
        ops.nvwsqrsumlocal = Some(wsqr_sum);
        ops.nvwsqrsummasklocal = Some(wsqr_sum_mask);
        ops.nvgetlocallength = Some(length);
        // Fused operations that IDA's and CVODE's steps call (IDA's predictor and history update,
        // CVODE's history update): block by block, with the unfused sequence's results bit for bit.
        ops.nvlinearcombination = Some(linear_combination);
        ops.nvscaleaddmulti = Some(scale_add_multi);
        ops.nvlinearsumvectorarray = Some(linear_sum_vector_array);
        // Not on any hot path (reductions across processes, message buffers, printing): SUNDIALS'
        // serial functions, which read the same content layout.
        ops.nvdotprodmultilocal = Some(ffi::N_VDotProdMulti_Serial);
        ops.nvbufsize = Some(ffi::N_VBufSize_Serial);
        ops.nvbufpack = Some(ffi::N_VBufPack_Serial);
        ops.nvbufunpack = Some(ffi::N_VBufUnpack_Serial);
        ops.nvprint = Some(ffi::N_VPrint_Serial);
        ops.nvprintfile = Some(ffi::N_VPrintFile_Serial);
    }
}

/// Gives `v` (with no content) its own zeroed data of `length` reals.
///
/// # Safety
/// `v` is a live vector without content.
unsafe fn attach_content(v: ffi::N_Vector, length: usize) {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let values: Box<[f64]> = vec![0.0; length].into_boxed_slice();
        let data = Box::into_raw(values) as *mut f64;
        let content = Box::new(Owned {
            serial: Content {
                length: length as ffi::sunindextype,
                own_data: 1,
                data,
            },
            owned: data,
        });
        (*v).content = Box::into_raw(content).cast();
    }
}

/// The serial ID, though this is not SUNDIALS' serial vector: SUNDIALS 6.4.1's constructors of
/// the band and dense linear solvers (SUNLinSol_Band, SUNLinSol_Dense) and the band matrix-vector
/// product (SUNMatMatvec_Band) refuse a vector whose ID is not serial, OpenMP or Pthreads, and
/// SUNLinSol_Band still factors every band the fixed-bandwidth LU does not cover (and all of them
/// with `BandFactorisation::Sundials`). All three only need the data as one array, which this
/// vector gives through N_VGetArrayPointer. SUNDIALS 7 checks for that operation instead; the
/// test `sundials_band_solver_still_requires_the_serial_id` fails when the check goes, and the
/// honest ID (SUNDIALS_NVEC_CUSTOM) can then be reported.
unsafe extern "C" fn vector_id(_v: ffi::N_Vector) -> ffi::N_Vector_ID {
    ffi::N_Vector_ID_SUNDIALS_NVEC_SERIAL
}

/// A vector with `w`'s operations and no content yet, or null if SUNDIALS cannot make one.
///
/// # Safety
/// `w` is a live vector.
unsafe fn with_ops_of(w: ffi::N_Vector) -> ffi::N_Vector {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let v = ffi::N_VNewEmpty((*w).sunctx);
        if !v.is_null() && ffi::N_VCopyOps(w, v) != 0 {
            ffi::N_VFreeEmpty(v);
            return std::ptr::null_mut();
        }
        v
    }
}

unsafe extern "C" fn clone_empty(w: ffi::N_Vector) -> ffi::N_Vector {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let v = with_ops_of(w);
        if !v.is_null() {
            let content = Box::new(Owned {
                serial: Content {
                    length: content(w).length,
                    own_data: 0,
                    data: std::ptr::null_mut(),
                },
                owned: std::ptr::null_mut(),
            });
            (*v).content = Box::into_raw(content).cast();
        }
        v
    }
}

unsafe extern "C" fn clone(w: ffi::N_Vector) -> ffi::N_Vector {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let v = with_ops_of(w);
        if !v.is_null() {
            attach_content(v, len(w));
        }
        v
    }
}

unsafe extern "C" fn destroy(v: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        if v.is_null() {
            return;
        }
        if !(*v).content.is_null() {
            let c = Box::from_raw((*v).content as *mut Owned);
            if !c.owned.is_null() {
                let n = c.serial.length.max(0) as usize;
                drop(Box::from_raw(std::ptr::slice_from_raw_parts_mut(
                    c.owned, n,
                )));
            }
            (*v).content = std::ptr::null_mut();
        }
        ffi::N_VFreeEmpty(v);
    }
}

unsafe extern "C" fn space(
    v: ffi::N_Vector,
    lrw: *mut ffi::sunindextype,
    liw: *mut ffi::sunindextype,
) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        *lrw = content(v).length;
        *liw = 1;
    }
}

unsafe extern "C" fn array_pointer(v: ffi::N_Vector) -> *mut f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { data(v) }
}

/// Points `v` at `values` (as SUNDIALS' serial vector does, only for a non-empty vector). The
/// vector's own allocation stays its own, freed by [`destroy`] whatever `data` points to; the
/// caller's memory is never freed here (`own_data` tells which of the two `data` is).
unsafe extern "C" fn set_array_pointer(values: *mut f64, v: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let c = owned(v);
        if c.serial.length > 0 {
            c.serial.data = values;
            c.serial.own_data = c_int::from(!c.owned.is_null() && values == c.owned);
        }
    }
}

unsafe extern "C" fn length(v: ffi::N_Vector) -> ffi::sunindextype {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { content(v).length }
}

/// z = a x + b y, with the serial implementation's special cases (each a different rounding):
/// axpy when z is y (b = 1) or x (a = 1), x + y, a difference, c v1 + v2, c v1 - v2, c (x + y)
/// and c (x - y). z may be x or y.
unsafe extern "C" fn linear_sum(
    a: f64,
    x: ffi::N_Vector,
    b: f64,
    y: ffi::N_Vector,
    z: ffi::N_Vector,
) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        linear_sum_on(a, x, b, y, z, 0, len(z));
    }
}

/// [`linear_sum`] on the elements `lo..hi` only. The special case is chosen from the vectors
/// (as the serial implementation compares them), not from the range, so any split of 0..n
/// into ranges computes every element as one call on 0..n does.
///
/// # Safety
/// `x`, `y` and `z` are live vectors of this module of equal length n, and `hi <= n`.
unsafe fn linear_sum_on(
    a: f64,
    x: ffi::N_Vector,
    b: f64,
    y: ffi::N_Vector,
    z: ffi::N_Vector,
    lo: usize,
    hi: usize,
) {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let r = Range(lo, hi);
        let (xd, yd, zd) = (data(x), data(y), data(z));
        if b == 1.0 && z == y {
            return axpy(a, xd, yd, r);
        }
        if a == 1.0 && z == x {
            return axpy(b, yd, xd, r);
        }
        if a == 1.0 && b == 1.0 {
            return binary(xd, yd, zd, r, |p, q| p + q);
        }
        if (a == 1.0 && b == -1.0) || (a == -1.0 && b == 1.0) {
            // v2 - v1 with v1 the vector of coefficient -1.
            let (v1, v2) = if a == 1.0 { (yd, xd) } else { (xd, yd) };
            return binary(v2, v1, zd, r, |p, q| p - q);
        }
        if a == 1.0 || b == 1.0 {
            let (c, v1, v2) = if a == 1.0 { (b, yd, xd) } else { (a, xd, yd) };
            return binary(v1, v2, zd, r, |p, q| c * p + q);
        }
        if a == -1.0 || b == -1.0 {
            let (c, v1, v2) = if a == -1.0 { (b, yd, xd) } else { (a, xd, yd) };
            return binary(v1, v2, zd, r, |p, q| c * p - q);
        }
        if a == b {
            return binary(xd, yd, zd, r, |p, q| a * (p + q));
        }
        if a == -b {
            return binary(xd, yd, zd, r, |p, q| a * (p - q));
        }
        binary(xd, yd, zd, r, |p, q| a * p + b * q)
    }
}

/// y <- a x + y. The serial axpy has cases a = 1 (y + x) and a = -1 (y - x); they round as
/// y + a x does (1 x and -1 x are exact), so one loop serves all three.
#[inline]
///
/// # Safety
/// `x` and `y` each point at `r.1` or more reals, `y` writable.
unsafe fn axpy(a: f64, x: *const f64, y: *mut f64, r: Range) {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { binary(y, x, y, r, |q, p| q + a * p) }
}

/// A range `lo..hi` of element indices.
#[derive(Clone, Copy)]
struct Range(usize, usize);

impl Range {
    fn len(self) -> usize {
        self.1.saturating_sub(self.0)
    }
}

/// Whether the `n` reals at `p` and at `q` share no element.
#[inline]
fn disjoint(p: *const f64, q: *const f64, n: usize) -> bool {
    let (p, q) = (p as usize, q as usize);
    let bytes = n * std::mem::size_of::<f64>();
    p + bytes <= q || q + bytes <= p
}

/// z_i = f(x_i) for i in `r` (z may be x).
///
/// The element loop is the same whatever the aliasing; it is only given as slices (in place when
/// z is x, two slices when they share nothing) so that it vectorises without run-time overlap
/// checks, which fail, and fall back to the scalar loop, for a vector updated in place. Vectors
/// that overlap partially (no SUNDIALS module makes them) take the element-by-element loop.
#[inline]
///
/// # Safety
/// `x` and `z` each point at `r.1` or more reals, `z` writable.
unsafe fn unary(x: *const f64, z: *mut f64, r: Range, f: impl Fn(f64) -> f64) {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let n = r.len();
        if n == 0 {
            return;
        }
        let (x, z) = (x.add(r.0), z.add(r.0));
        if std::ptr::eq(x, z) {
            map_in_place(std::slice::from_raw_parts_mut(z, n), f);
        } else if disjoint(x, z, n) {
            map(
                std::slice::from_raw_parts(x, n),
                std::slice::from_raw_parts_mut(z, n),
                f,
            );
        } else {
            for i in 0..n {
                *z.add(i) = f(*x.add(i));
            }
        }
    }
}

/// z_i = f(x_i, y_i) for i in `r` (z may be x or y, or both). Slices as in [`unary`].
#[inline]
///
/// # Safety
/// `x`, `y` and `z` each point at `r.1` or more reals, `z` writable.
unsafe fn binary(x: *const f64, y: *const f64, z: *mut f64, r: Range, f: impl Fn(f64, f64) -> f64) {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let n = r.len();
        if n == 0 {
            return;
        }
        let (x, y, z) = (x.add(r.0), y.add(r.0), z.add(r.0));
        let zc = z as *const f64;
        let part = |p: *const f64| std::slice::from_raw_parts(p, n);
        match (x == zc, y == zc) {
            (false, false) if disjoint(x, zc, n) && disjoint(y, zc, n) => {
                zip_map(part(x), part(y), std::slice::from_raw_parts_mut(z, n), f)
            }
            (true, false) if disjoint(y, zc, n) => {
                zip_map_in_place(std::slice::from_raw_parts_mut(z, n), part(y), f)
            }
            (false, true) if disjoint(x, zc, n) => {
                zip_map_in_place(std::slice::from_raw_parts_mut(z, n), part(x), |q, p| {
                    f(p, q)
                })
            }
            (true, true) => map_in_place(std::slice::from_raw_parts_mut(z, n), |p| f(p, p)),
            _ => {
                for i in 0..n {
                    *z.add(i) = f(*x.add(i), *y.add(i));
                }
            }
        }
    }
}

// The element loops, compiled for AVX2 as well and chosen at run time: the same IEEE
// operations on every element in either form (Rust never contracts a multiply and an add), so
// the results are bit for bit the same.

#[multiversion(targets("x86_64+avx2"))]
fn map_in_place<F: Fn(f64) -> f64>(z: &mut [f64], f: F) {
    for v in z {
        *v = f(*v);
    }
}

#[multiversion(targets("x86_64+avx2"))]
fn map<F: Fn(f64) -> f64>(x: &[f64], z: &mut [f64], f: F) {
    for (v, &p) in z.iter_mut().zip(x) {
        *v = f(p);
    }
}

#[multiversion(targets("x86_64+avx2"))]
fn zip_map<F: Fn(f64, f64) -> f64>(x: &[f64], y: &[f64], z: &mut [f64], f: F) {
    for ((v, &p), &q) in z.iter_mut().zip(x).zip(y) {
        *v = f(p, q);
    }
}

/// z_i = f(z_i, y_i).
#[multiversion(targets("x86_64+avx2"))]
fn zip_map_in_place<F: Fn(f64, f64) -> f64>(z: &mut [f64], y: &[f64], f: F) {
    for (v, &q) in z.iter_mut().zip(y) {
        *v = f(*v, q);
    }
}

/// The element ranges of the fused operations: [`BLOCK`] reals at a time.
fn blocks(n: usize) -> impl Iterator<Item = Range> {
    (0..n)
        .step_by(BLOCK)
        .map(move |lo| Range(lo, (lo + BLOCK).min(n)))
}

/// 512 reals (4 kB): a block of the output and of the few vectors a fused operation reads stays
/// in the 32 kB L1 data cache between its steps.
const BLOCK: usize = 512;

/// The vectors of a SUNDIALS vector array.
///
/// # Safety
/// `v` points to `nvec` live vectors.
unsafe fn array<'a>(nvec: c_int, v: *mut ffi::N_Vector) -> &'a [ffi::N_Vector] {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { std::slice::from_raw_parts(v, nvec.max(0) as usize) }
}

// The fused operations. Each does exactly what SUNDIALS does when the entry is NULL
// (sundials_nvector.c: a sequence of N_VScale and N_VLinearSum calls on whole vectors), in the
// same order, but block by block: every element sees the same operations on the same values (an
// element depends only on the same element of the inputs, so vectors that are the same or share
// no memory give the same result; vectors overlapping at an offset, which no SUNDIALS module
// makes, would not), and the bits are those of the unfused sequence. What changes is the
// memory traffic: a block of the output is read back from L1, not from L2, by the next step.

/// z = sum_i c_i X_i: z = c_0 X_0, then z += c_i X_i.
unsafe extern "C" fn linear_combination(
    nvec: c_int,
    c: *mut f64,
    x: *mut ffi::N_Vector,
    z: ffi::N_Vector,
) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        if nvec < 1 {
            return -1;
        }
        let (c, x) = (std::slice::from_raw_parts(c, nvec as usize), array(nvec, x));
        for r in blocks(len(z)) {
            unary(data(x[0]), data(z), r, |p| c[0] * p);
            for (&ci, &xi) in c.iter().zip(x).skip(1) {
                linear_sum_on(ci, xi, 1.0, z, z, r.0, r.1);
            }
        }
        0
    }
}

/// Z_i = a_i x + Y_i.
unsafe extern "C" fn scale_add_multi(
    nvec: c_int,
    a: *mut f64,
    x: ffi::N_Vector,
    y: *mut ffi::N_Vector,
    z: *mut ffi::N_Vector,
) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        if nvec < 1 {
            return -1;
        }
        let a = std::slice::from_raw_parts(a, nvec as usize);
        let (y, z) = (array(nvec, y), array(nvec, z));
        for r in blocks(len(x)) {
            for ((&ai, &yi), &zi) in a.iter().zip(y).zip(z) {
                linear_sum_on(ai, x, 1.0, yi, zi, r.0, r.1);
            }
        }
        0
    }
}

/// Z_i = a X_i + b Y_i, in the order of i.
unsafe extern "C" fn linear_sum_vector_array(
    nvec: c_int,
    a: f64,
    x: *mut ffi::N_Vector,
    b: f64,
    y: *mut ffi::N_Vector,
    z: *mut ffi::N_Vector,
) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        if nvec < 1 {
            return -1;
        }
        let (x, y, z) = (array(nvec, x), array(nvec, y), array(nvec, z));
        for r in blocks(len(z[0])) {
            for ((&xi, &yi), &zi) in x.iter().zip(y).zip(z) {
                linear_sum_on(a, xi, b, yi, zi, r.0, r.1);
            }
        }
        0
    }
}

unsafe extern "C" fn constant(c: f64, z: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let (n, zd) = (len(z), data(z));
        for i in 0..n {
            *zd.add(i) = c;
        }
    }
}

/// z_i = f(x_i, y_i) on whole vectors.
///
/// # Safety
/// `x`, `y` and `z` are live vectors of this module of equal length.
unsafe fn binary_all(
    x: ffi::N_Vector,
    y: ffi::N_Vector,
    z: ffi::N_Vector,
    f: impl Fn(f64, f64) -> f64,
) {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { binary(data(x), data(y), data(z), Range(0, len(z)), f) }
}

/// z_i = f(x_i) on whole vectors.
///
/// # Safety
/// `x` and `z` are live vectors of this module of equal length.
unsafe fn unary_all(x: ffi::N_Vector, z: ffi::N_Vector, f: impl Fn(f64) -> f64) {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { unary(data(x), data(z), Range(0, len(z)), f) }
}

unsafe extern "C" fn prod(x: ffi::N_Vector, y: ffi::N_Vector, z: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { binary_all(x, y, z, |a, b| a * b) }
}

unsafe extern "C" fn div(x: ffi::N_Vector, y: ffi::N_Vector, z: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { binary_all(x, y, z, |a, b| a / b) }
}

/// z = c x (c = 1 and c = -1, the serial special cases, round the same as c x).
unsafe extern "C" fn scale(c: f64, x: ffi::N_Vector, z: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { unary_all(x, z, |a| c * a) }
}

unsafe extern "C" fn abs(x: ffi::N_Vector, z: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { unary_all(x, z, f64::abs) }
}

unsafe extern "C" fn inv(x: ffi::N_Vector, z: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { unary_all(x, z, |a| 1.0 / a) }
}

unsafe extern "C" fn add_const(x: ffi::N_Vector, b: f64, z: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { unary_all(x, z, |a| a + b) }
}

/// The elements of `x` as a slice.
#[inline]
///
/// # Safety
/// As [`content`], and nothing writes `x` while the slice lives.
unsafe fn values<'a>(x: ffi::N_Vector) -> &'a [f64] {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let n = len(x);
        if n == 0 {
            return &[];
        }
        std::slice::from_raw_parts(data(x), n)
    }
}

/// Sum of f(x_i, y_i) in index order (the serial order: no reassociation).
#[inline]
///
/// # Safety
/// `x` and `y` are live vectors of this module of equal length.
unsafe fn sum_of(x: ffi::N_Vector, y: ffi::N_Vector, f: impl Fn(f64, f64) -> f64) -> f64 {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        values(x)
            .iter()
            .zip(values(y))
            .fold(0.0, |s, (&a, &b)| s + f(a, b))
    }
}

unsafe extern "C" fn dot_prod(x: ffi::N_Vector, y: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { sum_of(x, y, |a, b| a * b) }
}

unsafe extern "C" fn wsqr_sum(x: ffi::N_Vector, w: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        sum_of(x, w, |a, b| {
            let p = a * b;
            p * p
        })
    }
}

unsafe extern "C" fn wsqr_sum_mask(x: ffi::N_Vector, w: ffi::N_Vector, id: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let mut sum = 0.0;
        for ((&a, &b), &m) in values(x).iter().zip(values(w)).zip(values(id)) {
            if m > 0.0 {
                let p = a * b;
                sum += p * p;
            }
        }
        sum
    }
}

unsafe extern "C" fn wrms_norm(x: ffi::N_Vector, w: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { (wsqr_sum(x, w) / content(x).length as f64).sqrt() }
}

unsafe extern "C" fn wrms_norm_mask(x: ffi::N_Vector, w: ffi::N_Vector, id: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { (wsqr_sum_mask(x, w, id) / content(x).length as f64).sqrt() }
}

unsafe extern "C" fn wl2_norm(x: ffi::N_Vector, w: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { wsqr_sum(x, w).sqrt() }
}

unsafe extern "C" fn max_norm(x: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        values(x)
            .iter()
            .fold(0.0, |m, &a| if a.abs() > m { a.abs() } else { m })
    }
}

unsafe extern "C" fn min(x: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let v = values(x);
        match v.first() {
            None => f64::MAX,
            Some(&first) => v[1..].iter().fold(first, |m, &a| if a < m { a } else { m }),
        }
    }
}

unsafe extern "C" fn l1_norm(x: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { values(x).iter().fold(0.0, |s, &a| s + a.abs()) }
}

unsafe extern "C" fn compare(c: f64, x: ffi::N_Vector, z: ffi::N_Vector) {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe { unary_all(x, z, |a| if a.abs() >= c { 1.0 } else { 0.0 }) }
}

/// z = 1/x where x != 0; false if some x_i is 0 (those z_i are left as they were).
unsafe extern "C" fn inv_test(x: ffi::N_Vector, z: ffi::N_Vector) -> std::os::raw::c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let (n, xd, zd) = (len(x), data(x), data(z));
        let mut no_zero = 1;
        for i in 0..n {
            let a = *xd.add(i);
            if a == 0.0 {
                no_zero = 0;
            } else {
                *zd.add(i) = 1.0 / a;
            }
        }
        no_zero
    }
}

/// m_i = 1 where x_i violates the constraint c_i (2: > 0, 1: >= 0, -1: <= 0, -2: < 0), else 0;
/// true when none does.
unsafe extern "C" fn constr_mask(
    c: ffi::N_Vector,
    x: ffi::N_Vector,
    m: ffi::N_Vector,
) -> std::os::raw::c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let (n, cd, xd, md) = (len(x), data(c), data(x), data(m));
        let mut all = 1;
        for i in 0..n {
            *md.add(i) = 0.0;
            let ci = *cd.add(i);
            if ci == 0.0 {
                continue;
            }
            let product = *xd.add(i) * ci;
            let violated = (ci.abs() > 1.5 && product <= 0.0) || (ci.abs() > 0.5 && product < 0.0);
            if violated {
                all = 0;
                *md.add(i) = 1.0;
            }
        }
        all
    }
}

/// min over denom_i != 0 of num_i/denom_i; f64::MAX (SUNDIALS' BIG_REAL) if there is none.
unsafe extern "C" fn min_quotient(num: ffi::N_Vector, denom: ffi::N_Vector) -> f64 {
    // SAFETY: SUNDIALS calls the operations of this table only on live vectors of this module (made
    // by `new_vector` or cloned from one) of equal length, as every N_Vector operation requires;
    // vector arrays hold `nvec` of them.
    unsafe {
        let mut min: Option<f64> = None;
        for (&a, &b) in values(num).iter().zip(values(denom)) {
            if b == 0.0 {
                continue;
            }
            let q = a / b;
            min = Some(match min {
                None => q,
                // SUNMIN(min, q)
                Some(m) => {
                    if m < q {
                        m
                    } else {
                        q
                    }
                }
            });
        }
        min.unwrap_or(f64::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::TestContext as Context;

    /// A vector of `values` made by `make` (this module's or Debian's serial constructor).
    unsafe fn filled(
        make: unsafe fn(usize, ffi::SUNContext) -> ffi::N_Vector,
        ctx: &Context,
        values: &[f64],
    ) -> ffi::N_Vector {
        // SAFETY: the caller (a test of this module) upholds this function's conditions: live
        // handles made here, of the lengths given.
        unsafe {
            let v = make(values.len(), ctx.raw());
            assert!(!v.is_null());
            std::slice::from_raw_parts_mut(ffi::N_VGetArrayPointer(v), values.len())
                .copy_from_slice(values);
            v
        }
    }

    unsafe fn debian(n: usize, ctx: ffi::SUNContext) -> ffi::N_Vector {
        // SAFETY: the caller (a test of this module) upholds this function's conditions: live
        // handles made here, of the lengths given.
        unsafe { ffi::N_VNew_Serial(n as ffi::sunindextype, ctx) }
    }

    unsafe fn read(v: ffi::N_Vector, n: usize) -> Vec<u64> {
        // SAFETY: the caller (a test of this module) upholds this function's conditions: live
        // handles made here, of the lengths given.
        unsafe {
            std::slice::from_raw_parts(ffi::N_VGetArrayPointer(v), n)
                .iter()
                .map(|x| x.to_bits())
                .collect()
        }
    }

    /// Every operation, on both implementations, from the same inputs: outputs and returned
    /// values equal bit for bit (N_VLinearSum in each of its special cases and with z aliasing
    /// x or y).
    #[test]
    fn every_operation_matches_debians_serial_vector_bit_for_bit() {
        let ctx = Context::new();
        let n = 37;
        let x: Vec<f64> = (0..n)
            .map(|i| ((i as f64) * 0.731).sin() * 10f64.powi(i as i32 % 7 - 3))
            .collect();
        let mut y: Vec<f64> = (0..n).map(|i| ((i as f64) * 1.37).cos() + 0.1).collect();
        y[5] = 0.0;
        let c: Vec<f64> = (0..n).map(|i| [0.0, 1.0, 2.0, -1.0, -2.0][i % 5]).collect();
        let coefficients = [1.0, -1.0, 0.5, -0.5, 2.0, 0.0, 3.25];
        // SAFETY: vectors and matrices made here on a live context, of the lengths given, each
        // destroyed once, before the context.
        unsafe {
            type Make = unsafe fn(usize, ffi::SUNContext) -> ffi::N_Vector;
            let run = |make: Make| -> Vec<Vec<u64>> {
                let mut out = Vec::new();
                let (vx, vy, vz) = (
                    filled(make, &ctx, &x),
                    filled(make, &ctx, &y),
                    filled(make, &ctx, &y),
                );
                let vc = filled(make, &ctx, &c);
                for &a in &coefficients {
                    for &b in &coefficients {
                        ffi::N_VLinearSum(a, vx, b, vy, vz);
                        out.push(read(vz, n));
                        // z = y and z = x (the axpy cases).
                        let (ax, ay) = (filled(make, &ctx, &x), filled(make, &ctx, &y));
                        ffi::N_VLinearSum(a, ax, b, ay, ay);
                        out.push(read(ay, n));
                        ffi::N_VLinearSum(a, ax, b, ay, ax);
                        out.push(read(ax, n));
                        ffi::N_VDestroy(ax);
                        ffi::N_VDestroy(ay);
                    }
                }
                let scalars = |v: &[f64]| vec![v.iter().map(|s| s.to_bits()).collect::<Vec<_>>()];
                ffi::N_VConst(0.3, vz);
                out.push(read(vz, n));
                for op in [ffi::N_VProd, ffi::N_VDiv] {
                    op(vx, vy, vz);
                    out.push(read(vz, n));
                }
                for s in [1.0, -1.0, 0.7] {
                    ffi::N_VScale(s, vx, vz);
                    out.push(read(vz, n));
                }
                for op in [ffi::N_VAbs, ffi::N_VInv] {
                    op(vx, vz);
                    out.push(read(vz, n));
                }
                ffi::N_VAddConst(vx, -0.25, vz);
                out.push(read(vz, n));
                ffi::N_VCompare(0.4, vx, vz);
                out.push(read(vz, n));
                ffi::N_VConst(9.0, vz);
                let ok = ffi::N_VInvTest(vy, vz);
                out.push(read(vz, n));
                let ok2 = ffi::N_VConstrMask(vc, vx, vz);
                out.push(read(vz, n));
                out.extend(scalars(&[
                    ffi::N_VDotProd(vx, vy),
                    ffi::N_VMaxNorm(vx),
                    ffi::N_VWrmsNorm(vx, vy),
                    ffi::N_VWrmsNormMask(vx, vy, vc),
                    ffi::N_VMin(vx),
                    ffi::N_VWL2Norm(vx, vy),
                    ffi::N_VL1Norm(vx),
                    ffi::N_VMinQuotient(vx, vy),
                    ffi::N_VWSqrSumLocal(vx, vy),
                    ffi::N_VWSqrSumMaskLocal(vx, vy, vc),
                    f64::from(ok),
                    f64::from(ok2),
                ]));
                let clone = ffi::N_VClone(vx);
                let (mut lrw, mut liw) = (0, 0);
                ffi::N_VSpace(clone, &mut lrw, &mut liw);
                out.push(vec![
                    ffi::N_VGetLength(clone) as u64,
                    ffi::N_VGetVectorID(clone) as u64,
                    lrw as u64,
                    liw as u64,
                ]);
                ffi::N_VDestroy(clone);
                let empty = ffi::N_VCloneEmpty(vx);
                out.push(vec![ffi::N_VGetLength(empty) as u64]);
                ffi::N_VDestroy(empty);
                for v in [vx, vy, vz, vc] {
                    ffi::N_VDestroy(v);
                }
                out
            };
            let ours = run(new_vector);
            let theirs = run(debian);
            assert_eq!(ours.len(), theirs.len());
            for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
                assert_eq!(a, b, "result {k} differs from Debian's serial vector");
            }
        }
    }

    /// The fused operations give, bit for bit, what SUNDIALS' unfused sequence gives on
    /// Debian's serial vector (whose fused entries are NULL), on vectors of several blocks, with
    /// the aliasings IDA and CVODE use (the output among the inputs, the history update's chain
    /// X_j = Z_(j+1)) and others.
    #[test]
    fn fused_operations_match_the_unfused_sequence_bit_for_bit() {
        let ctx = Context::new();
        for n in [1, 37, BLOCK, 1300] {
            let fill = |k: usize| -> Vec<f64> {
                (0..n)
                    .map(|i| {
                        ((i * (k + 3)) as f64 * 0.377).sin() * 10f64.powi((i + k) as i32 % 5 - 2)
                    })
                    .collect()
            };
            let coefficients = [1.0, -1.0, 0.37, -2.5, 0.0, 1.0 / 3.0];
            type Make = unsafe fn(usize, ffi::SUNContext) -> ffi::N_Vector;
            let run = |make: Make| -> Vec<Vec<u64>> {
                // SAFETY: vectors and matrices made here on a live context, of the lengths given, each
                // destroyed once, before the context.
                unsafe {
                    let mut out = Vec::new();
                    let v: Vec<ffi::N_Vector> =
                        (0..6).map(|k| filled(make, &ctx, &fill(k))).collect();
                    let refill = || {
                        for (k, &vk) in v.iter().enumerate() {
                            std::slice::from_raw_parts_mut(ffi::N_VGetArrayPointer(vk), n)
                                .copy_from_slice(&fill(k));
                        }
                    };
                    let mut c = coefficients;
                    // z distinct, z = X_0 and z = X_2.
                    for (nvec, z) in [(5, 5), (5, 0), (4, 2), (1, 5)] {
                        let mut xs = [v[0], v[1], v[2], v[3], v[4]];
                        ffi::N_VLinearCombination(nvec, c.as_mut_ptr(), xs.as_mut_ptr(), v[z]);
                        out.push(read(v[z], n));
                        refill();
                    }
                    // Z_i = a_i x + Y_i: Z = Y, Z distinct, Z_0 = x.
                    for (ys, zs) in [
                        ([1, 2, 3], [1, 2, 3]),
                        ([1, 2, 3], [4, 5, 3]),
                        ([1, 2, 3], [0, 4, 5]),
                    ] {
                        let mut ys = ys.map(|k| v[k]);
                        let mut zs = zs.map(|k| v[k]);
                        ffi::N_VScaleAddMulti(
                            3,
                            c.as_mut_ptr(),
                            v[0],
                            ys.as_mut_ptr(),
                            zs.as_mut_ptr(),
                        );
                        out.extend(zs.iter().map(|&z| read(z, n)));
                        refill();
                    }
                    // IDA's history update: X = [phi3, phi2, phi1], Z = [ee, phi3, phi2], X += Z.
                    for (a, b) in [(1.0, 1.0), (0.5, -1.0), (-2.0, 3.0)] {
                        let mut xs = [v[3], v[2], v[1]];
                        let mut zs = [v[0], v[3], v[2]];
                        ffi::N_VLinearSumVectorArray(
                            3,
                            a,
                            xs.as_mut_ptr(),
                            b,
                            zs.as_mut_ptr(),
                            xs.as_mut_ptr(),
                        );
                        out.extend((0..4).map(|k| read(v[k], n)));
                        refill();
                    }
                    for vk in v {
                        ffi::N_VDestroy(vk);
                    }
                    out
                }
            };
            let (ours, theirs) = (run(new_vector), run(debian));
            assert_eq!(ours.len(), theirs.len());
            for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
                assert_eq!(
                    a, b,
                    "n = {n}: result {k} differs from the unfused sequence"
                );
            }
        }
    }

    /// SUNDIALS' own serial functions in the table (the multiple dot product, the buffers) read
    /// this vector's content as a serial one: the same values, lengths and sums as through this
    /// module's operations.
    #[test]
    fn debians_serial_functions_read_this_content() {
        let ctx = Context::new();
        let n = 29;
        let fill = |k: usize| -> Vec<f64> {
            (0..n)
                .map(|i| ((i * (k + 2)) as f64 * 0.61).cos() * 3.0)
                .collect()
        };
        // SAFETY: vectors and matrices made here on a live context, of the lengths given, each
        // destroyed once, before the context.
        unsafe {
            let x = filled(new_vector, &ctx, &fill(0));
            let mut ys: Vec<ffi::N_Vector> =
                (1..4).map(|k| filled(new_vector, &ctx, &fill(k))).collect();
            let mut dots = [0.0; 3];
            assert_eq!(
                ffi::N_VDotProdMultiLocal(3, x, ys.as_mut_ptr(), dots.as_mut_ptr()),
                0
            );
            for (d, &y) in dots.iter().zip(&ys) {
                assert_eq!(d.to_bits(), ffi::N_VDotProd(x, y).to_bits());
            }
            let mut size: ffi::sunindextype = 0;
            assert_eq!(ffi::N_VBufSize(x, &mut size), 0);
            assert_eq!(size as usize, n * std::mem::size_of::<f64>());
            let mut buf = vec![0.0f64; n];
            assert_eq!(ffi::N_VBufPack(x, buf.as_mut_ptr().cast()), 0);
            assert_eq!(
                read(x, n),
                buf.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
            assert_eq!(ffi::N_VBufUnpack(ys[0], buf.as_mut_ptr().cast()), 0);
            assert_eq!(read(ys[0], n), read(x, n));
            for v in ys.drain(..).chain([x]) {
                ffi::N_VDestroy(v);
            }
        }
    }

    /// N_VSetArrayPointer on a vector that owns its data points it at the caller's memory
    /// without ever freeing that memory: destroying the vector frees only its own allocation,
    /// and the caller's buffer stays the caller's (dropped here by Rust, once). Pointing it back
    /// at its own data makes it owning again.
    #[test]
    fn set_array_pointer_never_frees_memory_it_did_not_allocate() {
        let ctx = Context::new();
        let n = 16;
        // SAFETY: vectors and matrices made here on a live context, of the lengths given, each
        // destroyed once, before the context.
        unsafe {
            let mut foreign: Vec<f64> = (0..n).map(|i| i as f64).collect();
            let v = new_vector(n, ctx.raw());
            let own = ffi::N_VGetArrayPointer(v);
            ffi::N_VSetArrayPointer(foreign.as_mut_ptr(), v);
            assert_eq!(ffi::N_VGetArrayPointer(v), foreign.as_mut_ptr());
            assert_eq!(
                content(v).own_data,
                0,
                "the caller's memory is not the vector's"
            );
            ffi::N_VScale(2.0, v, v);
            // Back and forth: the vector's own data is still allocated and owned.
            ffi::N_VSetArrayPointer(own, v);
            assert_eq!(content(v).own_data, 1);
            ffi::N_VConst(1.5, v);
            ffi::N_VSetArrayPointer(foreign.as_mut_ptr(), v);
            ffi::N_VDestroy(v);
            // The buffer survived the destroy (the old destroy freed it, and this drop then
            // freed it twice).
            assert_eq!(foreign[3], 6.0);
            foreign.push(1.0);
            drop(foreign);
            // A clone-empty vector pointed at the caller's memory frees nothing either.
            let mut other = vec![0.25; n];
            let template = new_vector(n, ctx.raw());
            let e = ffi::N_VCloneEmpty(template);
            ffi::N_VSetArrayPointer(other.as_mut_ptr(), e);
            ffi::N_VConst(3.0, e);
            ffi::N_VDestroy(e);
            ffi::N_VDestroy(template);
            assert!(other.iter().all(|&x| x == 3.0));
        }
    }

    /// SUNDIALS' band linear solver refuses a vector whose ID is not SUNDIALS' serial one (see
    /// [`vector_id`]): this vector must still claim it. When this fails, the linked SUNDIALS no
    /// longer checks the ID, and the vector can report SUNDIALS_NVEC_CUSTOM.
    #[test]
    fn sundials_band_solver_still_requires_the_serial_id() {
        unsafe extern "C" fn custom_id(_v: ffi::N_Vector) -> ffi::N_Vector_ID {
            ffi::N_Vector_ID_SUNDIALS_NVEC_CUSTOM
        }
        let ctx = Context::new();
        let n = 8;
        // SAFETY: vectors and matrices made here on a live context, of the lengths given, each
        // destroyed once, before the context.
        unsafe {
            let a = ffi::SUNBandMatrix(n as ffi::sunindextype, 2, 2, ctx.raw());
            let v = new_vector(n, ctx.raw());
            let serial = ffi::SUNLinSol_Band(v, a, ctx.raw());
            assert!(!serial.is_null(), "the serial ID is accepted");
            ffi::SUNLinSolFree(serial);
            (*(*v).ops).nvgetvectorid = Some(custom_id);
            let custom = ffi::SUNLinSol_Band(v, a, ctx.raw());
            let refused = custom.is_null();
            if !refused {
                ffi::SUNLinSolFree(custom);
            }
            ffi::N_VDestroy(v);
            ffi::SUNMatDestroy(a);
            assert!(
                refused,
                "SUNLinSol_Band accepts a custom vector ID: report SUNDIALS_NVEC_CUSTOM \
                 (vector_id) and update src/kernels/SYNC.md"
            );
        }
    }

    /// The fused entries this module sets, which Debian's serial vector leaves NULL.
    const FUSED: [&str; 3] = [
        "nvlinearcombination",
        "nvscaleaddmulti",
        "nvlinearsumvectorarray",
    ];

    /// The operations table has an entry wherever Debian's serial vector has one, and no other
    /// but the [`FUSED`] ones, so no SUNDIALS module finds an operation missing that it would
    /// find there.
    #[test]
    fn the_operations_table_matches_the_serial_one() {
        let ctx = Context::new();
        // SAFETY: vectors and matrices made here on a live context, of the lengths given, each
        // destroyed once, before the context.
        unsafe {
            let ours = new_vector(4, ctx.raw());
            let theirs = debian(4, ctx.raw());
            let (a, b) = (&*(*ours).ops, &*(*theirs).ops);
            // Every entry of SUNDIALS 6.4's _generic_N_Vector_Ops, as (name, set?).
            macro_rules! presence {
                ($($op:ident),* $(,)?) => {
                    |a: &ffi::_generic_N_Vector_Ops| [$((stringify!($op), a.$op.is_some())),*]
                };
            }
            let presence = presence!(
                nvgetvectorid,
                nvclone,
                nvcloneempty,
                nvdestroy,
                nvspace,
                nvgetarraypointer,
                nvgetdevicearraypointer,
                nvsetarraypointer,
                nvgetcommunicator,
                nvgetlength,
                nvlinearsum,
                nvconst,
                nvprod,
                nvdiv,
                nvscale,
                nvabs,
                nvinv,
                nvaddconst,
                nvdotprod,
                nvmaxnorm,
                nvwrmsnorm,
                nvwrmsnormmask,
                nvmin,
                nvwl2norm,
                nvl1norm,
                nvcompare,
                nvinvtest,
                nvconstrmask,
                nvminquotient,
                nvlinearcombination,
                nvscaleaddmulti,
                nvdotprodmulti,
                nvlinearsumvectorarray,
                nvscalevectorarray,
                nvconstvectorarray,
                nvwrmsnormvectorarray,
                nvwrmsnormmaskvectorarray,
                nvscaleaddmultivectorarray,
                nvlinearcombinationvectorarray,
                nvdotprodlocal,
                nvmaxnormlocal,
                nvminlocal,
                nvl1normlocal,
                nvinvtestlocal,
                nvconstrmasklocal,
                nvminquotientlocal,
                nvwsqrsumlocal,
                nvwsqrsummasklocal,
                nvdotprodmultilocal,
                nvdotprodmultiallreduce,
                nvbufsize,
                nvbufpack,
                nvbufunpack,
                nvprint,
                nvprintfile,
                nvgetlocallength
            );
            for ((name, x), (_, y)) in presence(a).iter().zip(presence(b).iter()) {
                let expected = *y || FUSED.contains(name);
                assert_eq!(*x, expected, "{name}: ours {x}, Debian's {y}");
            }
            ffi::N_VDestroy(ours);
            ffi::N_VDestroy(theirs);
        }
    }
}
