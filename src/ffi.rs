//! The raw SUNDIALS bindings: sundials-sys for SUNDIALS itself, plus the declarations bindgen
//! generated from `wrapper/gelcollapse_sundials.h` (the band preconditioner of CVODE), which use
//! sundials-sys's types. Declarations only (no `unsafe` code); private to the crate, read by
//! `kernels` and [`crate::sundials`] alone.

#![allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code
)]

pub use sundials_sys::*;
include!(concat!(env!("OUT_DIR"), "/wrapper_bindings.rs"));

// sundials-sys silently builds a vendored SUNDIALS 7 when bindgen cannot read the system headers;
// this crate is written against (and must link) Debian's SUNDIALS 6.
const _: () = assert!(
    sundials_sys::SUNDIALS_VERSION_MAJOR == 6,
    "sundials-sys did not bind the system SUNDIALS 6 (libsundials-dev): is libclang-dev installed?"
);
// realtype must be f64 and sunindextype i64 (slices of f64, bandwidths as i64).
const _: () = {
    let _: fn(realtype) -> f64 = |x| x;
    let _: fn(sunindextype) -> i64 = |x| x;
};
