//! A diagnostic trace of IDA's Newton iterations (cargo feature `newton-trace`; set
//! `IdaSolver::options.newton_trace` / [`super::NewtonOptions::trace`] to a file). For investigations,
//! not production runs.
//!
//! The Newton solver of [`super::newton`] hands its inner solver [`traced_test`] in place of
//! IDA's convergence test; it calls IDA's test unchanged and writes one line per iteration: step
//! count, t_n, h, order, cj, cj at the last linear-solver setup, iteration m, the WRMS norm of
//! the correction IDA tests (after its 2/(1 + cjratio) scaling) with its phi (even unknowns) and
//! v (odd unknowns) parts, the unknown with the largest weighted entry, that entry, the current
//! value of that unknown, and the test's verdict (0 converged, 901 continue, 902 diverged: rate
//! above 0.9). Convergence failures after 4 iterations are the attempts of 4 lines ending in 901.

use super::ffi;
use std::io::Write;
use std::os::raw::{c_int, c_long, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The trace file and IDA's own convergence test.
pub(super) struct Trace {
    out: std::io::BufWriter<std::fs::File>,
    test: ffi::SUNNonlinSolConvTestFn,
    /// IDA's test data: the IDA memory, which the trace queries.
    ida_mem: *mut c_void,
    setups: c_long,
    cj_setup: f64,
}

impl Trace {
    /// Creates (truncates) the trace file and writes its header.
    pub fn create(path: &std::path::Path) -> std::io::Result<Self> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(
            out,
            "nst t h q cj cj_setup m delnrm tol phinrm vnrm jmax wmax ymax ret"
        )?;
        Ok(Self {
            out,
            test: None,
            ida_mem: std::ptr::null_mut(),
            setups: -1,
            cj_setup: f64::NAN,
        })
    }

    /// Keeps the integrator's test (and its data, the IDA memory).
    pub fn set_test(&mut self, test: ffi::SUNNonlinSolConvTestFn, data: *mut c_void) {
        self.test = test;
        self.ida_mem = data;
    }

    /// One trace line for the iteration just tested.
    ///
    /// # Safety
    /// `self.ida_mem` is live IDA memory inside its nonlinear solve; `del` and `ewt` are live
    /// vectors of the same length.
    unsafe fn line(
        &mut self,
        nls: ffi::SUNNonlinearSolver,
        del: ffi::N_Vector,
        tol: f64,
        ewt: ffi::N_Vector,
        ret: c_int,
    ) {
        // SAFETY: the caller upholds this function's `# Safety` conditions.
        unsafe {
            let ida = self.ida_mem;
            let (mut nst, mut setups) = (0 as c_long, 0 as c_long);
            let (mut h, mut cj) = (0.0, 0.0);
            let (mut q, mut m): (c_int, c_int) = (0, 0);
            ffi::IDAGetNumSteps(ida, &mut nst);
            ffi::IDAGetNumLinSolvSetups(ida, &mut setups);
            ffi::IDAGetCurrentStep(ida, &mut h);
            ffi::IDAGetCurrentOrder(ida, &mut q);
            ffi::IDAGetCurrentCj(ida, &mut cj);
            ffi::SUNNonlinSolGetCurIter(nls, &mut m);
            if setups != self.setups {
                self.setups = setups;
                self.cj_setup = cj;
            }
            let (mut tn, mut cj_nls) = (0.0, 0.0);
            let mut v: [ffi::N_Vector; 5] = [std::ptr::null_mut(); 5];
            let mut user = std::ptr::null_mut();
            let [yy_pred, yp_pred, yy, yp, res] = &mut v;
            let flag = ffi::IDAGetNonlinearSystemData(
                ida,
                &mut tn,
                yy_pred,
                yp_pred,
                yy,
                yp,
                res,
                &mut cj_nls,
                &mut user,
            );
            if flag != 0 || yy.is_null() || del.is_null() || ewt.is_null() {
                let _ = writeln!(self.out, "# IDAGetNonlinearSystemData returned {flag}");
                return;
            }
            let n = ffi::N_VGetLength(del) as usize;
            let d = std::slice::from_raw_parts(ffi::N_VGetArrayPointer(del), n);
            let w = std::slice::from_raw_parts(ffi::N_VGetArrayPointer(ewt), n);
            let y = std::slice::from_raw_parts(ffi::N_VGetArrayPointer(*yy), n);
            let (mut sum_phi, mut sum_v, mut emax, mut jmax) = (0.0, 0.0, 0.0f64, 0usize);
            for j in 0..n {
                let e = (d[j] * w[j]).powi(2);
                if j % 2 == 0 {
                    sum_phi += e;
                } else {
                    sum_v += e;
                }
                if e > emax {
                    emax = e;
                    jmax = j;
                }
            }
            let nf = n as f64;
            let _ = writeln!(
                self.out,
                "{nst} {tn:.9e} {h:.4e} {q} {cj:.6e} {:.6e} {m} {:.4e} {tol:.3e} {:.4e} {:.4e} {jmax} \
                 {:.4e} {:.6e} {ret}",
                self.cj_setup,
                ((sum_phi + sum_v) / nf).sqrt(),
                (sum_phi / nf).sqrt(),
                (sum_v / nf).sqrt(),
                emax.sqrt(),
                y[jmax],
            );
        }
    }
}

impl Drop for Trace {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}

/// IDA's convergence test, then one trace line. `data` is the [`Trace`] (set by the wrapper's
/// `setctestfn`). A panic while tracing is caught: it loses that line, never the solve.
pub(super) unsafe extern "C" fn traced_test(
    nls: ffi::SUNNonlinearSolver,
    ycor: ffi::N_Vector,
    del: ffi::N_Vector,
    tol: ffi::realtype,
    ewt: ffi::N_Vector,
    data: *mut c_void,
) -> c_int {
    // SAFETY: the wrapper's `setctestfn` passes a live `Trace` as `data`, and IDA calls the test
    // inside its nonlinear solve with live vectors of the state's length.
    unsafe {
        let trace = &mut *data.cast::<Trace>();
        let Some(test) = trace.test else {
            return ffi::SUN_NLS_MEM_NULL as c_int;
        };
        let ret = test(nls, ycor, del, tol, ewt, trace.ida_mem);
        let _ = catch_unwind(AssertUnwindSafe(|| trace.line(nls, del, tol, ewt, ret)));
        ret
    }
}
