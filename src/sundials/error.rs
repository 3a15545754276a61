//! The one decoder of SUNDIALS return codes.

use super::ffi;
use std::os::raw::{c_char, c_int, c_long};

/// Why a SUNDIALS call failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SundialsError {
    /// A function returned an error flag.
    #[error("{function} failed with {flag_name} ({flag}) at t = {t}{detail}")]
    Flag {
        /// The SUNDIALS function.
        function: &'static str,
        /// Its return flag.
        flag: i32,
        /// The flag's name from SUNDIALS (e.g. `IDA_CONV_FAIL`).
        flag_name: String,
        /// Time reached by the integrator.
        t: f64,
        /// What SUNDIALS' error handler or our callbacks said (starts with "; "), if anything.
        detail: String,
    },
    /// A constructor returned a null handle (out of memory or bad arguments).
    #[error("{function} returned a null handle")]
    Null {
        /// The constructor.
        function: &'static str,
    },
    /// A callback panicked; the panic was caught at the C boundary.
    #[error("a SUNDIALS callback panicked at t = {t}: {message}")]
    CallbackPanic {
        /// The panic message.
        message: String,
        /// Time reached by the integrator.
        t: f64,
    },
}

impl SundialsError {
    /// The time reached (0 for constructor failures).
    pub fn time(&self) -> f64 {
        match self {
            SundialsError::Flag { t, .. } | SundialsError::CallbackPanic { t, .. } => *t,
            SundialsError::Null { .. } => 0.0,
        }
    }
}

/// Which table of flag names a return code belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Module {
    /// IDA's main functions.
    Ida,
    /// IDA's linear-solver interface (IDALS_*).
    IdaLs,
    /// CVODE's main functions.
    Cvode,
    /// CVODE's linear-solver interface (CVLS_*), including the band preconditioner.
    CvodeLs,
}

/// The name SUNDIALS gives `flag` in `module`.
pub(super) fn flag_name(module: Module, flag: c_int) -> String {
    // SAFETY: the *GetReturnFlagName functions return a malloc'ed C string (or null) that the
    // caller frees with free().
    unsafe {
        let p: *mut c_char = match module {
            Module::Ida => ffi::IDAGetReturnFlagName(flag as c_long),
            Module::IdaLs => ffi::IDAGetLinReturnFlagName(flag as c_long),
            Module::Cvode => ffi::CVodeGetReturnFlagName(flag as c_long),
            Module::CvodeLs => ffi::CVodeGetLinReturnFlagName(flag as c_long),
        };
        if p.is_null() {
            return format!("flag {flag}");
        }
        let name = std::ffi::CStr::from_ptr(p).to_string_lossy().into_owned();
        ffi::free(p.cast());
        name
    }
}

/// `Ok` for flag >= 0 (success or an informational return), else the decoded error.
#[inline]
pub(super) fn check(
    flag: c_int,
    module: Module,
    function: &'static str,
    t: f64,
    detail: impl FnOnce() -> String,
) -> Result<c_int, SundialsError> {
    if flag >= 0 {
        Ok(flag)
    } else {
        Err(decode(flag, module, function, t, detail()))
    }
}

#[cold]
fn decode(
    flag: c_int,
    module: Module,
    function: &'static str,
    t: f64,
    detail: String,
) -> SundialsError {
    SundialsError::Flag {
        function,
        flag,
        flag_name: flag_name(module, flag),
        t,
        detail,
    }
}

#[cold]
pub(super) fn null_error(function: &'static str) -> SundialsError {
    SundialsError::Null { function }
}
