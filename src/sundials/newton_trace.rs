//! A diagnostic trace of IDA's Newton iterations, on when `GELCOLLAPSE_IDA_NEWTON_TRACE` names a
//! file (for investigations, not for production runs: the file is rewritten by every IDA set up
//! afterwards on the same thread, which then traces into it).
//!
//! The convergence test of the Newton solver that [`super::Ida`] attaches is wrapped: the
//! wrapper calls IDA's own test unchanged and writes one line per Newton iteration: step count,
//! t_n, h, order, cj, cj at the last linear-solver setup, iteration m, the WRMS norm of the
//! correction IDA tests (after its 2/(1 + cjratio) scaling) with its phi (even unknowns) and v
//! (odd unknowns) parts, the unknown with the largest weighted entry, that entry, the current
//! value of that unknown, and the test's verdict (0 converged, 901 continue, 902 diverged: rate
//! above 0.9). `GELCOLLAPSE_IDA_NEWTON_DUMP=n1,n2,...` also writes, at those step counts, the 25
//! unknowns around the largest entry (value, correction, weight). Convergence failures after 4
//! iterations are the attempts of 4 lines ending in 901.

use super::ffi;
use std::cell::{Cell, RefCell};
use std::io::Write;
use std::os::raw::{c_int, c_long, c_void};

/// Environment variable naming the file the trace is written to.
pub const NEWTON_TRACE_ENV: &str = "GELCOLLAPSE_IDA_NEWTON_TRACE";

/// Environment variable listing the step counts at which the trace dumps unknowns.
pub const NEWTON_DUMP_ENV: &str = "GELCOLLAPSE_IDA_NEWTON_DUMP";

struct State {
    id: u64,
    out: std::io::BufWriter<std::fs::File>,
    ida_mem: *mut c_void,
    setups: c_long,
    cj_setup: f64,
    dump: Vec<c_long>,
}

thread_local! {
    static STATE: RefCell<Option<State>> = const { RefCell::new(None) };
    /// IDA's own convergence test (one function for every IDA), kept after the trace ends so
    /// that a traced solver whose trace was replaced still converges as IDA's would.
    static IDA_TEST: Cell<ffi::SUNNonlinSolConvTestFn> = const { Cell::new(None) };
    static NEXT_ID: Cell<u64> = const { Cell::new(0) };
}

/// Ends the trace (flushes the file) when dropped, unless a later IDA took the trace over.
#[derive(Debug)]
pub(super) struct Trace(u64);

impl Drop for Trace {
    fn drop(&mut self) {
        STATE.with(|s| {
            let mut s = s.borrow_mut();
            if s.as_ref().is_some_and(|st| st.id == self.0) {
                if let Some(mut st) = s.take() {
                    let _ = st.out.flush();
                }
            }
        });
    }
}

/// Wraps the convergence test of `nls` (a SUNNonlinSol_Newton attached to `ida_mem`) if the
/// trace file can be created.
///
/// # Safety
/// `ida_mem` must be live IDA memory with `nls` attached by IDASetNonlinearSolver (so that its
/// convergence test is IDA's); the guard must drop with that IDA (before another IDA can be
/// allocated at the same address).
pub(super) unsafe fn install(ida_mem: *mut c_void, nls: ffi::SUNNonlinearSolver) -> Option<Trace> {
    let path = std::env::var(NEWTON_TRACE_ENV).ok()?;
    let file = std::fs::File::create(path).ok()?;
    let content = (*nls).content as *mut ffi::_SUNNonlinearSolverContent_Newton;
    let ida_test = (*content).CTest;
    ida_test?;
    IDA_TEST.with(|t| t.set(ida_test));
    (*content).CTest = Some(traced_test);
    let mut out = std::io::BufWriter::new(file);
    let _ = writeln!(
        out,
        "nst t h q cj cj_setup m delnrm tol phinrm vnrm jmax wmax ymax ret"
    );
    let dump = std::env::var(NEWTON_DUMP_ENV)
        .unwrap_or_default()
        .split(',')
        .filter_map(|x| x.parse().ok())
        .collect();
    let id = NEXT_ID.with(|n| {
        let id = n.get();
        n.set(id + 1);
        id
    });
    STATE.with(|s| {
        *s.borrow_mut() = Some(State {
            id,
            out,
            ida_mem,
            setups: -1,
            cj_setup: f64::NAN,
            dump,
        })
    });
    Some(Trace(id))
}

/// IDA's convergence test, then one trace line.
unsafe extern "C" fn traced_test(
    nls: ffi::SUNNonlinearSolver,
    ycor: ffi::N_Vector,
    del: ffi::N_Vector,
    tol: ffi::realtype,
    ewt: ffi::N_Vector,
    mem: *mut c_void,
) -> c_int {
    let Some(ida_test) = IDA_TEST.with(Cell::get) else {
        return ffi::SUN_NLS_MEM_NULL as c_int;
    };
    let ret = ida_test(nls, ycor, del, tol, ewt, mem);
    STATE.with(|cell| {
        let mut guard = cell.borrow_mut();
        let Some(s) = guard.as_mut() else {
            return ret;
        };
        // The trace belongs to the IDA whose convergence-test data this is.
        if s.ida_mem != mem {
            return ret;
        }
        let ida = s.ida_mem;
        let (mut nst, mut setups) = (0 as c_long, 0 as c_long);
        let (mut h, mut cj) = (0.0, 0.0);
        let (mut q, mut m): (c_int, c_int) = (0, 0);
        ffi::IDAGetNumSteps(ida, &mut nst);
        ffi::IDAGetNumLinSolvSetups(ida, &mut setups);
        ffi::IDAGetCurrentStep(ida, &mut h);
        ffi::IDAGetCurrentOrder(ida, &mut q);
        ffi::IDAGetCurrentCj(ida, &mut cj);
        ffi::SUNNonlinSolGetCurIter(nls, &mut m);
        if setups != s.setups {
            s.setups = setups;
            s.cj_setup = cj;
        }
        let (mut tn, mut cj_nls) = (0.0, 0.0);
        let mut v: [ffi::N_Vector; 5] = [std::ptr::null_mut(); 5];
        let mut user = std::ptr::null_mut();
        let [yy_pred, yp_pred, yy, yp, res] = &mut v;
        ffi::IDAGetNonlinearSystemData(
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
            s.out,
            "{nst} {tn:.9e} {h:.4e} {q} {cj:.6e} {:.6e} {m} {:.4e} {tol:.3e} {:.4e} {:.4e} {jmax} \
             {:.4e} {:.6e} {ret}",
            s.cj_setup,
            ((sum_phi + sum_v) / nf).sqrt(),
            (sum_phi / nf).sqrt(),
            (sum_v / nf).sqrt(),
            emax.sqrt(),
            y[jmax],
        );
        if s.dump.contains(&nst) {
            for j in jmax.saturating_sub(12)..(jmax + 13).min(n) {
                let _ = writeln!(
                    s.out,
                    "# {j} y {:.10e} del {:.4e} w {:.4e} dw {:.4e}",
                    y[j],
                    d[j],
                    w[j],
                    d[j] * w[j]
                );
            }
        }
        ret
    })
}
