/*
 * The thin C-side layer of gelcollapse's SUNDIALS wrapper (read by bindgen from build.rs).
 *
 * What is here and why:
 *  - cvodes/cvodes_bandpre.h: CVODE's band preconditioner (CVBandPrecInit and its counters) is a
 *    real SUNDIALS 6 function, but sundials-sys 0.6 does not include this header in its bindings.
 *    The program links CVODES (sundials-sys feature `cvodes`, issue 16), never CVODE beside it, so
 *    the declarations come from CVODES' header (the same functions, in libsundials_cvodes).
 *    build.rs generates declarations for these functions only (allowlist, no recursion), so the
 *    types they use (sunindextype, long) come from sundials_sys: one set of SUNDIALS types.
 *
 * What was here: a flush-to-zero switch of the FP environment for the duration of a solve. It
 * went (issue 15): changing MXCSR under compiled Rust is undefined behaviour. Subnormals are kept
 * out by the model's own floor instead (src/discretisation/volume_balance.rs, PHI_CARRIED).
 *
 * What is not here and why: shims for the accessor macros NV_Ith_S, NV_DATA_S, SM_ELEMENT_B,
 * SM_COLUMN_B. Their function equivalents (N_VGetArrayPointer, N_VGetLength,
 * SUNBandMatrix_Data, SUNBandMatrix_LDim, SUNBandMatrix_StoredUpperBandwidth) are exported by
 * SUNDIALS 6 and bound by sundials-sys, and the safe layer builds bounds-checked Rust slices on
 * them once per callback, so a per-element C call would only add overhead.
 */
#ifndef GELCOLLAPSE_SUNDIALS_H
#define GELCOLLAPSE_SUNDIALS_H

#include <sundials/sundials_config.h>
#include <cvodes/cvodes_bandpre.h>

#if SUNDIALS_VERSION_MAJOR != 6
#error "gelcollapse is written against SUNDIALS 6 (Debian libsundials-dev 6.4)"
#endif

#endif
