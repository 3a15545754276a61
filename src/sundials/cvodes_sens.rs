//! CVODES forward sensitivities on top of [`Cvode`]: ds_i/dt = (df/dy) s_i + df/dp_(plist_i),
//! s_i(t0) given, for Ns parameters of an ODE y' = f(t, y; p).
//!
//! The sensitivity right-hand sides come from the problem ([`SensRhs::Analytic`]: CVodeSensInit
//! with fS, which calls [`ParametricOdeSystem::linearise_for_sensitivities`] once and then
//! [`ParametricOdeSystem::sensitivity_rhs`] per sensitivity), or from SUNDIALS' own difference
//! quotients (fS = NULL, CVodeSetSensParams with p, pbar and plist): CVODES perturbs `p[plist_i]` in
//! an array of reals it holds a pointer to, calls f, and restores it. So the parameters must live
//! where f reads them. Here they live in a `ParamArray` owned by [`CvodesSens`] (freed after
//! the integrator memory, so CVODES' pointer never dangles), and every callback of the user
//! problem ([`ParametricOdeSystem`]) receives them as a slice, read from that array at the time
//! of the call: the problem never keeps its own copy, so it cannot miss a perturbation.
//!
//! CVODES 6.4 returns from its difference quotient (`cvSensRhs1InternalDQ`) without restoring
//! the perturbed parameter when f fails; the next quotient would then take the perturbed value
//! as its nominal one. The adapter here puts the nominal values back whenever f fails with the
//! array perturbed, so a recoverable failure inside a difference quotient (the retry with a
//! smaller step) cannot shift a parameter.
//!
//! Tolerances of the sensitivities: CVodeSensEEtolerances (rtol of the state, atol_i =
//! atol / |pbar_i|), and optionally their inclusion in the local error test (CVodeSetSensErrCon).

use super::callbacks::{cvodes_sens_rhs, CallbackError, CallbackResult, OdeSystem};
use super::cvode::{Cvode, CvodeConfig};
use super::error::{Module, SundialsError};
use super::ffi;
use super::matrix::BandMut;
use super::nvector::NVector;
use super::solver_memory::StepOutcome;
use super::Counters;
use std::os::raw::c_int;

/// An ODE y' = f(t, y; p) whose parameters p are read from the array CVODES perturbs.
///
/// `p` is the whole parameter array (length [`SensConfig::p`]), at the values CVODES has in it
/// for this call: the nominal ones, or one of them perturbed inside a sensitivity difference
/// quotient. The callbacks must use these values, not a copy of their own.
pub trait ParametricOdeSystem {
    /// Writes f(t, y; p) into `ydot`.
    fn rhs(&mut self, t: f64, y: &[f64], p: &[f64], ydot: &mut [f64]) -> CallbackResult;
    /// Writes (an approximation of) df/dy at (t, y; p), f = `fy`, into `jac` (zeroed on entry);
    /// only called with [`super::CvodeLinearSolver::BandUser`]. The Newton matrix of the state
    /// serves the sensitivities too, so an approximation costs iterations, not accuracy.
    fn jacobian(
        &mut self,
        _t: f64,
        _y: &[f64],
        _p: &[f64],
        _fy: &[f64],
        _jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        Err(CallbackError::Fatal("this system has no Jacobian".into()))
    }
    /// Root functions g(t, y; p).
    fn roots(&mut self, _t: f64, _y: &[f64], _p: &[f64], _g: &mut [f64]) -> CallbackResult {
        Ok(())
    }
    /// The state's error weights at y (with [`CvodesSens::use_error_weights`]; nominal p).
    fn error_weights(&mut self, _y: &[f64], _p: &[f64], _ewt: &mut [f64]) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no error weights".into(),
        ))
    }
    /// With [`SensRhs::Analytic`]: prepares the sensitivity right-hand sides at (t, y; p),
    /// f = `ydot` (once per CVODES evaluation of all of them).
    fn linearise_for_sensitivities(
        &mut self,
        _t: f64,
        _y: &[f64],
        _p: &[f64],
        _ydot: &[f64],
    ) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no sensitivity right-hand side".into(),
        ))
    }
    /// With [`SensRhs::Analytic`]: writes (df/dy) s + df/dp_j, j = `parameter` (an index into
    /// p), at the last linearisation point into `sdot`.
    fn sensitivity_rhs(
        &mut self,
        _parameter: usize,
        _s: &[f64],
        _sdot: &mut [f64],
    ) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no sensitivity right-hand side".into(),
        ))
    }
}

/// Where CVODES' sensitivity right-hand sides come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SensRhs {
    /// SUNDIALS' centred difference quotients of f in y and p together (fS = NULL; 2 f per
    /// sensitivity).
    #[default]
    DifferenceQuotients,
    /// Forward difference quotients (CVodeSetSensDQMethod, CV_FORWARD with rhomax 0): one f per
    /// sensitivity instead of two, first-order accurate.
    ForwardDifferenceQuotients,
    /// The system's own [`ParametricOdeSystem::sensitivity_rhs`] (CVodeSensInit with fS).
    Analytic,
}

/// How CVODES corrects the sensitivities (CVodeSensInit's `ism`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SensMethod {
    /// CV_SIMULTANEOUS: one Newton iteration on the state and all sensitivities together.
    #[default]
    Simultaneous,
    /// CV_STAGGERED: the state's corrector first, then all sensitivities' (linear) corrector.
    Staggered,
}

impl SensMethod {
    fn raw(self) -> c_int {
        match self {
            SensMethod::Simultaneous => ffi::CV_SIMULTANEOUS,
            SensMethod::Staggered => ffi::CV_STAGGERED,
        }
    }
}

/// The sensitivity problem handed to CVODES.
#[derive(Clone, Debug, PartialEq)]
pub struct SensConfig {
    /// Corrector of the sensitivities.
    pub method: SensMethod,
    /// All parameter values (the array the right-hand side reads and CVODES perturbs).
    pub p: Vec<f64>,
    /// Indices into `p` of the Ns parameters the sensitivities are taken with respect to.
    pub plist: Vec<usize>,
    /// Magnitude per sensitivity (Ns, nonzero): the scale of the difference quotients'
    /// perturbation of p and of the tolerances atol/|pbar_i| (usually |p_(plist_i)|).
    pub pbar: Vec<f64>,
    /// Tolerances of the sensitivities.
    pub tolerances: SensTolerances,
    /// Initial sensitivities s_i(t0) = dy(t0)/dp_(plist_i) (Ns vectors of the state's length).
    pub initial: Vec<Vec<f64>>,
    /// Include the sensitivities in the local error test (CVodeSetSensErrCon).
    pub error_control: bool,
    /// Largest number of corrector iterations of the sensitivities per step
    /// (CVodeSetSensMaxNonlinIters); None: SUNDIALS' default, 3.
    pub max_nonlin_iters: Option<usize>,
    /// Where the sensitivity right-hand sides come from.
    pub rhs: SensRhs,
}

/// The tolerances of the sensitivities.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum SensTolerances {
    /// CVodeSensEEtolerances: the state's rtol, and atol / |pbar_i| (per component) for s_i.
    #[default]
    Estimated,
    /// CVodeSensSStolerances: one relative tolerance, and one absolute tolerance per sensitivity.
    Scalar {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance of each sensitivity (Ns).
        atol: Vec<f64>,
    },
}

/// Counters of the sensitivity part of one CVODES integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SensCounters {
    /// Sensitivity right-hand-side evaluations (CVodeGetSensNumRhsEvals).
    pub sens_rhs_evals: u64,
    /// Evaluations of f made for the sensitivities, i.e. by the difference quotients
    /// (CVodeGetNumRhsEvalsSens).
    pub rhs_evals_for_sens: u64,
    /// Local error-test failures of the sensitivities.
    pub err_test_fails: u64,
    /// Linear-solver setups of the staggered sensitivity corrector.
    pub lin_setups: u64,
    /// Nonlinear iterations of the staggered sensitivity corrector.
    pub nonlin_iters: u64,
    /// Nonlinear convergence failures of the staggered sensitivity corrector.
    pub nonlin_conv_fails: u64,
}

/// The parameter array whose address CVODES keeps: a boxed slice, freed in `Drop`.
#[derive(Debug)]
struct ParamArray {
    ptr: *mut f64,
    len: usize,
}

impl ParamArray {
    fn new(values: &[f64]) -> Self {
        let boxed: Box<[f64]> = values.into();
        let len = boxed.len();
        Self {
            ptr: Box::into_raw(boxed).cast::<f64>(),
            len,
        }
    }
}

impl Drop for ParamArray {
    fn drop(&mut self) {
        // SAFETY: from Box::into_raw of a boxed slice of `len` reals, freed once, after the
        // integrator memory that pointed to it (field order of CvodesSens).
        unsafe {
            drop(Box::from_raw(std::ptr::slice_from_raw_parts_mut(
                self.ptr, self.len,
            )))
        }
    }
}

/// The [`OdeSystem`] that CVODE sees: the user problem with the parameter array's current values.
#[derive(Debug)]
struct Parametric<S> {
    system: S,
    p: *mut f64,
    /// The nominal values, to restore the array after a failed difference quotient.
    nominal: Vec<f64>,
    /// Index into p of each sensitivity (CVodeSetSensParams' plist).
    plist: Vec<usize>,
}

impl<S> Parametric<S> {
    fn params(&self) -> &[f64] {
        // SAFETY: `p` points to the live ParamArray of `nominal.len()` reals (it outlives the
        // integrator whose callbacks call this); CVODES writes to it only between calls of f,
        // on this thread, so nothing writes while the slice lives.
        unsafe { std::slice::from_raw_parts(self.p, self.nominal.len()) }
    }

    /// After a failed callback: if CVODES left a parameter perturbed, put the nominal values back.
    fn restore_after(&mut self, result: CallbackResult) -> CallbackResult {
        if result.is_err() && self.params() != self.nominal.as_slice() {
            // SAFETY: as in `params`; no slice of the array is alive here.
            let p = unsafe { std::slice::from_raw_parts_mut(self.p, self.nominal.len()) };
            p.copy_from_slice(&self.nominal);
        }
        result
    }
}

impl<S: ParametricOdeSystem> OdeSystem for Parametric<S> {
    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> CallbackResult {
        // SAFETY: as in `params` (a slice not tied to `self`, so `system` can be borrowed).
        let p = unsafe { std::slice::from_raw_parts(self.p, self.nominal.len()) };
        let result = self.system.rhs(t, y, p, ydot);
        self.restore_after(result)
    }

    fn jacobian(&mut self, t: f64, y: &[f64], fy: &[f64], jac: &mut BandMut<'_>) -> CallbackResult {
        // SAFETY: as in `rhs`.
        let p = unsafe { std::slice::from_raw_parts(self.p, self.nominal.len()) };
        let result = self.system.jacobian(t, y, p, fy, jac);
        self.restore_after(result)
    }

    fn roots(&mut self, t: f64, y: &[f64], g: &mut [f64]) -> CallbackResult {
        // SAFETY: as in `rhs`.
        let p = unsafe { std::slice::from_raw_parts(self.p, self.nominal.len()) };
        self.system.roots(t, y, p, g)
    }

    fn error_weights(&mut self, y: &[f64], ewt: &mut [f64]) -> CallbackResult {
        // SAFETY: as in `rhs`.
        let p = unsafe { std::slice::from_raw_parts(self.p, self.nominal.len()) };
        self.system.error_weights(y, p, ewt)
    }

    fn linearise_for_sensitivities(&mut self, t: f64, y: &[f64], ydot: &[f64]) -> CallbackResult {
        // SAFETY: as in `rhs`.
        let p = unsafe { std::slice::from_raw_parts(self.p, self.nominal.len()) };
        self.system.linearise_for_sensitivities(t, y, p, ydot)
    }

    fn sensitivity_rhs(&mut self, i: usize, s: &[f64], sdot: &mut [f64]) -> CallbackResult {
        self.system.sensitivity_rhs(self.plist[i], s, sdot)
    }
}

/// CVODES with forward sensitivities of a [`ParametricOdeSystem`]. Fields drop in declaration
/// order: the integrator (its memory, with the sensitivity memory, first), the output vectors,
/// then the parameter array CVODES pointed to.
#[derive(Debug)]
pub struct CvodesSens<S: ParametricOdeSystem> {
    cvode: Cvode<Parametric<S>>,
    sens: Vec<NVector>,
    sens_raw: Vec<ffi::N_Vector>,
    sens_time: f64,
    params: ParamArray,
}

impl<S: ParametricOdeSystem> CvodesSens<S> {
    /// Sets up CVODE for `system` from (t0, y0) as [`Cvode::new`] does, then CVODES'
    /// sensitivities of `sens`.
    ///
    /// # Panics
    /// If `sens` is inconsistent: `plist`, `pbar` and `initial` of different lengths, an index
    /// outside `p`, a zero or non-finite `pbar`, or an initial vector not of y0's length.
    pub fn new(
        system: S,
        t0: f64,
        y0: &[f64],
        cfg: &CvodeConfig,
        sens: &SensConfig,
    ) -> Result<Self, SundialsError> {
        let ns = sens.plist.len();
        assert!(ns > 0, "at least one sensitivity");
        assert_eq!(sens.pbar.len(), ns, "one pbar per sensitivity");
        assert_eq!(sens.initial.len(), ns, "one initial vector per sensitivity");
        assert!(
            sens.plist.iter().all(|&i| i < sens.p.len()),
            "plist inside p"
        );
        assert!(
            sens.pbar.iter().all(|b| b.is_finite() && *b != 0.0),
            "pbar finite and nonzero"
        );
        assert!(sens.initial.iter().all(|s| s.len() == y0.len()));
        if let SensTolerances::Scalar { atol, .. } = &sens.tolerances {
            assert_eq!(atol.len(), ns, "one absolute tolerance per sensitivity");
        }
        let params = ParamArray::new(&sens.p);
        let adapter = Parametric {
            system,
            p: params.ptr,
            nominal: sens.p.clone(),
            plist: sens.plist.clone(),
        };
        let mut cvode = Cvode::new(adapter, t0, y0, cfg)?;
        let ctx = cvode.context().clone();
        let sens_vecs = sens
            .initial
            .iter()
            .map(|s| NVector::from_slice(&ctx, s))
            .collect::<Result<Vec<_>, _>>()?;
        let mut sens_raw: Vec<ffi::N_Vector> = sens_vecs.iter().map(|v| v.raw()).collect();
        let mut pbar = sens.pbar.clone();
        let mut plist: Vec<c_int> = sens.plist.iter().map(|&i| i as c_int).collect();
        let raw = cvode.raw_mem();
        // SAFETY: live CVODE memory; yS0 is an array of Ns live serial vectors of y0's length,
        // which CVodeSensInit copies; p is the ParamArray that outlives the memory; pbar and
        // plist are copied by CVodeSetSensParams.
        unsafe {
            let f = ffi::CVodeSensInit(
                raw,
                ns as c_int,
                sens.method.raw(),
                match sens.rhs {
                    SensRhs::Analytic => Some(cvodes_sens_rhs::<Parametric<S>>),
                    _ => None,
                },
                sens_raw.as_mut_ptr(),
            );
            cvode.decode(f, Module::Cvode, "CVodeSensInit")?;
            let f = ffi::CVodeSetSensParams(raw, params.ptr, pbar.as_mut_ptr(), plist.as_mut_ptr());
            cvode.decode(f, Module::Cvode, "CVodeSetSensParams")?;
            match &sens.tolerances {
                SensTolerances::Estimated => {
                    let f = ffi::CVodeSensEEtolerances(raw);
                    cvode.decode(f, Module::Cvode, "CVodeSensEEtolerances")?;
                }
                SensTolerances::Scalar { rtol, atol } => {
                    let mut atol = atol.clone();
                    let f = ffi::CVodeSensSStolerances(raw, *rtol, atol.as_mut_ptr());
                    cvode.decode(f, Module::Cvode, "CVodeSensSStolerances")?;
                }
            }
            let f = ffi::CVodeSetSensErrCon(raw, c_int::from(sens.error_control));
            cvode.decode(f, Module::Cvode, "CVodeSetSensErrCon")?;
            let dq = if sens.rhs == SensRhs::ForwardDifferenceQuotients {
                ffi::CV_FORWARD
            } else {
                ffi::CV_CENTERED
            };
            let f = ffi::CVodeSetSensDQMethod(raw, dq, 0.0);
            cvode.decode(f, Module::Cvode, "CVodeSetSensDQMethod")?;
            if let Some(m) = sens.max_nonlin_iters {
                let f = ffi::CVodeSetSensMaxNonlinIters(raw, m as c_int);
                cvode.decode(f, Module::Cvode, "CVodeSetSensMaxNonlinIters")?;
            }
        }
        Ok(Self {
            cvode,
            sens: sens_vecs,
            sens_raw,
            sens_time: t0,
            params,
        })
    }

    /// The state's tolerances replaced by the system's error weights
    /// ([`ParametricOdeSystem::error_weights`], as [`Cvode::use_error_weights`]); the
    /// sensitivities keep their own tolerances.
    pub fn use_error_weights(&mut self) -> Result<(), SundialsError> {
        self.cvode.use_error_weights()
    }

    /// Takes one internal step towards `stop_time` without passing it ([`Cvode::step`]); the
    /// state is then in [`Self::y`]; the sensitivities at that time follow from
    /// [`Self::load_sensitivities`].
    pub fn step(&mut self, stop_time: f64) -> Result<(f64, StepOutcome), SundialsError> {
        self.cvode.step(stop_time)
    }

    /// Steps to `t_out` exactly (one-step mode with the stop time there), then loads the
    /// sensitivities at `t_out`.
    pub fn advance_to(&mut self, t_out: f64) -> Result<(), SundialsError> {
        while self.cvode.current_time() < t_out {
            let (_, outcome) = self.cvode.step(t_out)?;
            if outcome == StepOutcome::StopTime {
                break;
            }
        }
        self.load_sensitivities()
    }

    /// Fetches the sensitivities at the time of the last step (CVodeGetSens) into
    /// [`Self::sensitivity`].
    pub fn load_sensitivities(&mut self) -> Result<(), SundialsError> {
        let mut t = 0.0;
        // SAFETY: live memory; an array of Ns live vectors of the state's length.
        let f =
            unsafe { ffi::CVodeGetSens(self.cvode.raw_mem(), &mut t, self.sens_raw.as_mut_ptr()) };
        self.cvode.decode(f, Module::Cvode, "CVodeGetSens")?;
        self.sens_time = t;
        Ok(())
    }

    /// Interpolates the sensitivities (k = 0) or their k-th time derivatives at `t` within the
    /// last step (CVodeGetSensDky) into [`Self::sensitivity`].
    pub fn load_sensitivities_at(&mut self, t: f64, k: usize) -> Result<(), SundialsError> {
        // SAFETY: as in `load_sensitivities`.
        let f = unsafe {
            ffi::CVodeGetSensDky(
                self.cvode.raw_mem(),
                t,
                k as c_int,
                self.sens_raw.as_mut_ptr(),
            )
        };
        self.cvode.decode(f, Module::Cvode, "CVodeGetSensDky")?;
        self.sens_time = t;
        Ok(())
    }

    /// The number of sensitivities Ns.
    pub fn count(&self) -> usize {
        self.sens.len()
    }

    /// Sensitivity `i` (< Ns) as last loaded, at [`Self::sensitivity_time`].
    pub fn sensitivity(&self, i: usize) -> &[f64] {
        self.sens[i].as_slice()
    }

    /// The time of the loaded sensitivities.
    pub fn sensitivity_time(&self) -> f64 {
        self.sens_time
    }

    /// The current state.
    pub fn y(&self) -> &[f64] {
        self.cvode.y()
    }

    /// The parameter array as CVODES holds it between calls (the nominal values).
    pub fn parameters(&self) -> &[f64] {
        // SAFETY: C writes the array only inside solver calls, which take `&mut self`.
        unsafe { std::slice::from_raw_parts(self.params.ptr, self.params.len) }
    }

    /// The user problem; an error once one of its callbacks panicked.
    pub fn system(&mut self) -> Result<&mut S, SundialsError> {
        Ok(&mut self.cvode.system()?.system)
    }

    /// The integrator's current internal time.
    pub fn current_time(&self) -> f64 {
        self.cvode.current_time()
    }

    /// CVODE's statistics of the state ([`Cvode::counters`]; `fn_evals` excludes the
    /// evaluations of the difference quotients, in [`SensCounters::rhs_evals_for_sens`]).
    pub fn counters(&self) -> Counters {
        self.cvode.counters()
    }

    /// The statistics of the sensitivities.
    pub fn sens_counters(&self) -> SensCounters {
        let m = self.cvode.raw_mem();
        let long = |q: unsafe extern "C" fn(
            *mut std::os::raw::c_void,
            *mut std::os::raw::c_long,
        ) -> c_int| {
            let mut v: std::os::raw::c_long = 0;
            // SAFETY: a CVODES query on live memory with sensitivities initialised.
            unsafe { q(m, &mut v) };
            v.max(0) as u64
        };
        SensCounters {
            sens_rhs_evals: long(ffi::CVodeGetSensNumRhsEvals),
            rhs_evals_for_sens: long(ffi::CVodeGetNumRhsEvalsSens),
            err_test_fails: long(ffi::CVodeGetSensNumErrTestFails),
            lin_setups: long(ffi::CVodeGetSensNumLinSolvSetups),
            nonlin_iters: long(ffi::CVodeGetSensNumNonlinSolvIters),
            nonlin_conv_fails: long(ffi::CVodeGetSensNumNonlinSolvConvFails),
        }
    }
}
