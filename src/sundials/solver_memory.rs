//! What IDA and CVODE share in this layer: the owner of the integrator memory, the boxed user
//! data whose address C keeps (poisoned once a callback panicked), the outcome of one step, and
//! the decoding of a return flag together with what the callbacks said.

use super::callbacks::UserData;
use super::error::{check, null_error, Module, SundialsError};
use super::ffi;
use std::os::raw::{c_int, c_long, c_void};

/// What one call of `step` reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepOutcome {
    /// One internal step was taken.
    Step,
    /// The stop time was reached exactly.
    StopTime,
    /// A root was located (the state is interpolated at the root time).
    Root,
}

/// A SUNDIALS `*Get*` query of one counter.
pub(super) type LongQuery = unsafe extern "C" fn(*mut c_void, *mut c_long) -> c_int;
/// A SUNDIALS `*Get*` query of one real.
pub(super) type RealQuery = unsafe extern "C" fn(*mut c_void, *mut ffi::realtype) -> c_int;

/// Owns integrator memory (IDACreate or CVodeCreate) and frees it with its `*Free`.
///
/// The integrators create it after every handle it will point to, so that it is dropped first
/// both in a finished integrator (field order) and on an early `?` in a constructor (locals
/// drop in reverse order).
#[derive(Debug)]
pub(super) struct SolverMem {
    raw: *mut c_void,
    free: unsafe extern "C" fn(*mut *mut c_void),
}

impl SolverMem {
    /// Takes ownership of `raw`, the result of `function`.
    ///
    /// # Safety
    /// `raw` is null or fresh memory of the integrator that `free` frees.
    pub unsafe fn new(
        raw: *mut c_void,
        free: unsafe extern "C" fn(*mut *mut c_void),
        function: &'static str,
    ) -> Result<Self, SundialsError> {
        if raw.is_null() {
            return Err(null_error(function));
        }
        Ok(Self { raw, free })
    }

    pub fn raw(&self) -> *mut c_void {
        self.raw
    }

    /// A counter (negative answers, which SUNDIALS never gives on live memory, as 0).
    pub fn long(&self, query: LongQuery) -> u64 {
        let mut v: c_long = 0;
        // SAFETY: a query of the matching integrator on live memory.
        unsafe { query(self.raw, &mut v) };
        v.max(0) as u64
    }

    /// A real-valued query (NaN if it fails).
    pub fn real(&self, query: RealQuery) -> f64 {
        let mut v = f64::NAN;
        // SAFETY: as in `long`.
        unsafe { query(self.raw, &mut v) };
        v
    }
}

impl Drop for SolverMem {
    fn drop(&mut self) {
        // SAFETY: created by the matching *Create, freed once, before the handles it uses.
        unsafe { (self.free)(&mut self.raw) }
    }
}

/// Owns the boxed user data whose address IDA or CVODE keeps.
#[derive(Debug)]
pub(super) struct UserBox<S>(*mut UserData<S>);

impl<S> UserBox<S> {
    pub fn new(system: S, roots: usize) -> Self {
        let mut data = UserData::new(system);
        data.roots = roots;
        Self(Box::into_raw(Box::new(data)))
    }
    pub fn ptr(&self) -> *mut c_void {
        self.0.cast()
    }
    pub fn get(&self) -> &UserData<S> {
        // SAFETY: the box is alive until drop and C only touches it during solver calls, which
        // take `&mut self` on the integrator, so no Rust reference overlaps them.
        unsafe { &*self.0 }
    }
    pub fn get_mut(&mut self) -> &mut UserData<S> {
        // SAFETY: as in `get`, exclusive through `&mut self`.
        unsafe { &mut *self.0 }
    }

    /// The user problem, unless a callback panicked inside it: its state is then unknown (the
    /// panic was caught under `AssertUnwindSafe`), so the solver is poisoned and every later
    /// access is the panic's error.
    pub fn system(&mut self, t: f64) -> Result<&mut S, SundialsError> {
        self.sound(t)?;
        Ok(&mut self.get_mut().system)
    }

    /// `Err` with the panic's message once a callback has panicked.
    pub fn sound(&self, t: f64) -> Result<(), SundialsError> {
        match &self.get().panic {
            Some(message) => Err(SundialsError::CallbackPanic {
                message: message.clone(),
                t,
            }),
            None => Ok(()),
        }
    }

    /// Maps a return flag through the decoder; a caught panic takes precedence.
    pub fn decode(
        &self,
        flag: c_int,
        module: Module,
        function: &'static str,
        t: f64,
    ) -> Result<c_int, SundialsError> {
        if flag < 0 {
            self.sound(t)?;
        }
        check(flag, module, function, t, || self.get().detail())
    }
}

impl<S> Drop for UserBox<S> {
    fn drop(&mut self) {
        // SAFETY: from Box::into_raw, freed once after the integrator memory that pointed to it.
        unsafe { drop(Box::from_raw(self.0)) }
    }
}
