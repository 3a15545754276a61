//! SUNDIALS linear solvers: band LU (SUNDIALS' own, or the fixed-bandwidth [`BandLu`] plugged in
//! as a custom `SUNLinearSolver`) and matrix-free SPGMR.

use super::callbacks::panic_message;
use super::context::Context;
use super::error::{null_error, SundialsError};
use super::ffi;
use super::matrix::{BandMatrix, BandMut};
use super::nvector::NVector;
use crate::linalg::BandLu;
use std::os::raw::{c_int, c_long, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::rc::Rc;

/// Which band LU factors a Newton matrix.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BandFactorisation {
    /// The fixed-bandwidth [`BandLu`] where it covers the bandwidths, else SUNDIALS' own.
    #[default]
    FixedBandwidth,
    /// SUNDIALS' generic band LU (SUNLinSol_Band), for side-by-side benchmarks.
    Sundials,
}

/// Owns one `SUNLinearSolver`.
#[derive(Debug)]
pub struct LinearSolver {
    raw: ffi::SUNLinearSolver,
    /// Whose content it holds.
    kind: Kind,
    _ctx: Rc<Context>,
}

/// Which implementation a [`LinearSolver`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// One of SUNDIALS' own.
    Sundials,
    /// [`CustomBand`] content (which records panics of its own).
    CustomBand,
    /// [`SystemSolve`] content.
    System,
}

/// The system's Newton solve behind a [`LinearSolver::system`]: (user data, cj, b, length) ->
/// 0, a positive (recoverable) or a negative flag.
pub(super) type SystemSolveFn = unsafe fn(*mut c_void, f64, *mut f64, usize) -> c_int;

impl LinearSolver {
    /// The band LU solver for `matrix` (template vector `y`).
    pub fn band(
        ctx: &Rc<Context>,
        y: &NVector,
        matrix: &BandMatrix,
    ) -> Result<Self, SundialsError> {
        // SAFETY: y and matrix are live; the solver keeps no ownership of them.
        let raw = unsafe { ffi::SUNLinSol_Band(y.raw(), matrix.raw(), ctx.raw()) };
        Self::wrap(raw, ctx, "SUNLinSol_Band")
    }

    /// A band LU for `matrix`: with [`BandFactorisation::FixedBandwidth`] the fixed-bandwidth
    /// [`BandLu`] as a custom SUNLinearSolver where it covers the bandwidths ((2, 2), (4, 4) and
    /// (6, 6), the interleaved DAE with upwind, MUSCL and WENO5 fluxes, and (1, 1)), otherwise SUNDIALS' own
    /// [`Self::band`].
    pub fn band_with(
        ctx: &Rc<Context>,
        y: &NVector,
        matrix: &BandMatrix,
        n: usize,
        mu: usize,
        ml: usize,
        choice: BandFactorisation,
    ) -> Result<Self, SundialsError> {
        let lu = match (mu, ml) {
            _ if choice == BandFactorisation::Sundials => None,
            (2, 2) => Some(FixedBand::Penta(BandLu::new(n))),
            (1, 1) => Some(FixedBand::Tri(BandLu::new(n))),
            (4, 4) => Some(FixedBand::Nona(BandLu::new(n))),
            (6, 6) => Some(FixedBand::Trideca(BandLu::new(n))),
            _ => None,
        };
        match lu {
            Some(lu) => Self::custom_band(ctx, lu, mu, ml),
            None => Self::band(ctx, y, matrix),
        }
    }

    fn custom_band(
        ctx: &Rc<Context>,
        lu: FixedBand,
        mu: usize,
        ml: usize,
    ) -> Result<Self, SundialsError> {
        let content = CustomBand {
            lu,
            mu,
            ml,
            last_flag: 0,
            panic: None,
        };
        Self::custom(ctx, Kind::CustomBand, content, |ops| {
            ops.initialize = Some(custom_initialize);
            ops.setup = Some(custom_setup);
            ops.solve = Some(custom_solve);
            ops.lastflag = Some(custom_lastflag);
            ops.space = Some(custom_space);
            ops.free = Some(custom_free);
        })
    }

    /// A direct SUNLinearSolver of our own with `content`: SUNLinSolNewEmpty allocates it with a
    /// zeroed operations table, `ops` fills the table (gettype and getid are set here), and the
    /// `free` operation it sets must drop the boxed content.
    fn custom<T>(
        ctx: &Rc<Context>,
        kind: Kind,
        content: T,
        ops: impl FnOnce(&mut ffi::_generic_SUNLinearSolver_Ops),
    ) -> Result<Self, SundialsError> {
        // SAFETY: a solver fresh from SUNLinSolNewEmpty, its ops table and content ours to set;
        // the content is freed by the `free` operation (called by SUNLinSolFree).
        unsafe {
            let raw = ffi::SUNLinSolNewEmpty(ctx.raw());
            if raw.is_null() {
                return Err(null_error("SUNLinSolNewEmpty"));
            }
            let table = &mut *(*raw).ops;
            table.gettype = Some(custom_gettype);
            table.getid = Some(custom_getid);
            ops(table);
            (*raw).content = Box::into_raw(Box::new(content)).cast();
            let mut solver = Self::wrap(raw, ctx, "SUNLinSolNewEmpty")?;
            solver.kind = kind;
            Ok(solver)
        }
    }

    /// A direct solver that hands each solve to the user problem (`solve` on the user data
    /// `user`), which keeps its own factors: IDA's Jacobian callback is then the problem's setup
    /// (`super::callbacks::ida_newton_setup`), and the matrix IDA's direct-solver interface
    /// requires is a stand-in. Call `Self::attach` with the integrator before the first solve:
    /// the solve reads IDA's current cj (IDAGetCurrentCj).
    pub fn system(
        ctx: &Rc<Context>,
        user: *mut c_void,
        solve: SystemSolveFn,
    ) -> Result<Self, SundialsError> {
        let content = SystemSolve {
            user,
            integrator: std::ptr::null_mut(),
            solve,
            last_flag: 0,
        };
        Self::custom(ctx, Kind::System, content, |ops| {
            ops.setup = Some(system_setup);
            ops.solve = Some(system_solve);
            ops.lastflag = Some(system_lastflag);
            ops.free = Some(system_free);
        })
    }

    /// Tells a [`Self::system`] solver the IDA memory it serves (for IDAGetCurrentCj).
    ///
    /// # Safety
    /// `ida_mem` is a live IDA memory that outlives every solve of this solver.
    pub(super) unsafe fn attach(&mut self, ida_mem: *mut c_void) {
        // SAFETY: the caller upholds this function's `# Safety` conditions.
        unsafe {
            if self.kind == Kind::System {
                (*(*self.raw).content.cast::<SystemSolve>()).integrator = ida_mem;
            }
        }
    }

    /// Scaled preconditioned GMRES with left preconditioning and Krylov dimension `maxl`.
    pub fn spgmr(ctx: &Rc<Context>, y: &NVector, maxl: usize) -> Result<Self, SundialsError> {
        // SAFETY: y is a live template vector.
        let raw = unsafe {
            ffi::SUNLinSol_SPGMR(
                y.raw(),
                ffi::SUN_PREC_LEFT as std::os::raw::c_int,
                maxl as std::os::raw::c_int,
                ctx.raw(),
            )
        };
        Self::wrap(raw, ctx, "SUNLinSol_SPGMR")
    }

    fn wrap(
        raw: ffi::SUNLinearSolver,
        ctx: &Rc<Context>,
        function: &'static str,
    ) -> Result<Self, SundialsError> {
        if raw.is_null() {
            return Err(null_error(function));
        }
        Ok(Self {
            raw,
            kind: Kind::Sundials,
            _ctx: Rc::clone(ctx),
        })
    }

    pub(super) fn raw(&self) -> ffi::SUNLinearSolver {
        self.raw
    }

    /// `Err` with the message of a panic caught inside the custom solver's setup or solve.
    pub(super) fn sound(&self, t: f64) -> Result<(), SundialsError> {
        if self.kind != Kind::CustomBand {
            return Ok(());
        }
        // SAFETY: a custom band solver's content is our CustomBand (its `kind`); it is only
        // touched by C during solver calls, none of which is running while `&self` is held.
        match unsafe { &content(self.raw).panic } {
            Some(message) => Err(SundialsError::CallbackPanic {
                message: format!("in the band LU: {message}"),
                t,
            }),
            None => Ok(()),
        }
    }
}

impl Drop for LinearSolver {
    fn drop(&mut self) {
        // SAFETY: `raw` came from a SUNLinSol constructor and is freed once, here, after the
        // integrator memory that referenced it (field order of the integrators).
        unsafe {
            ffi::SUNLinSolFree(self.raw);
        }
    }
}

/// The fixed-bandwidth factorisations the custom solver holds.
#[derive(Debug)]
enum FixedBand {
    /// mu = ml = 2 (the interleaved DAE Jacobian).
    Penta(BandLu<2, 5>),
    /// mu = ml = 1.
    Tri(BandLu<1, 3>),
    /// mu = ml = 4 (the interleaved DAE Jacobian with MUSCL fluxes).
    Nona(BandLu<4, 9>),
    /// mu = ml = 6 (the interleaved DAE Jacobian with WENO5 fluxes).
    Trideca(BandLu<6, 13>),
}

/// Content of the custom band solver.
#[derive(Debug)]
struct CustomBand {
    lu: FixedBand,
    mu: usize,
    ml: usize,
    last_flag: i64,
    /// The message of a panic caught in setup or solve.
    panic: Option<String>,
}

/// # Safety
/// `s` must be a solver made by `custom_band`.
unsafe fn content<'a>(s: ffi::SUNLinearSolver) -> &'a mut CustomBand {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { &mut *(*s).content.cast::<CustomBand>() }
}

unsafe extern "C" fn custom_gettype(_s: ffi::SUNLinearSolver) -> ffi::SUNLinearSolver_Type {
    ffi::SUNLinearSolver_Type_SUNLINEARSOLVER_DIRECT
}

unsafe extern "C" fn custom_getid(_s: ffi::SUNLinearSolver) -> ffi::SUNLinearSolver_ID {
    ffi::SUNLinearSolver_ID_SUNLINEARSOLVER_CUSTOM
}

unsafe extern "C" fn custom_initialize(s: ffi::SUNLinearSolver) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe {
        content(s).last_flag = 0;
        0
    }
}

/// Factors the band matrix `a` (LU in the solver's own storage; `a` is left as it is).
unsafe extern "C" fn custom_setup(s: ffi::SUNLinearSolver, a: ffi::SUNMatrix) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe {
        let c = content(s);
        let flag = catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: `a` is the live band matrix SUNDIALS hands setup, which nothing else touches
            // while it runs; the view only reads it.
            let band = BandMut::of(a);
            let n = band.order();
            let (mu, ml) = band.bandwidths();
            let order = match &c.lu {
                FixedBand::Penta(lu) => lu.order(),
                FixedBand::Tri(lu) => lu.order(),
                FixedBand::Nona(lu) => lu.order(),
                FixedBand::Trideca(lu) => lu.order(),
            };
            if n != order || mu != c.mu || ml != c.ml {
                return ffi::SUNLS_ILL_INPUT;
            }
            let (data, smu, ldim) = band.storage();
            let result = match &mut c.lu {
                FixedBand::Penta(lu) => lu.factor(data, smu, ldim),
                FixedBand::Tri(lu) => lu.factor(data, smu, ldim),
                FixedBand::Nona(lu) => lu.factor(data, smu, ldim),
                FixedBand::Trideca(lu) => lu.factor(data, smu, ldim),
            };
            match result {
                Ok(()) => 0,
                Err(k) => {
                    c.last_flag = k as i64;
                    ffi::SUNLS_LUFACT_FAIL as c_int
                }
            }
        }))
        .unwrap_or_else(|payload| {
            c.panic = Some(panic_message(payload));
            ffi::SUNLS_PACKAGE_FAIL_UNREC
        });
        if flag <= 0 {
            c.last_flag = flag as i64;
        }
        flag
    }
}

/// Solves A x = b with the factors of the last setup (x and b may be the same vector).
unsafe extern "C" fn custom_solve(
    s: ffi::SUNLinearSolver,
    _a: ffi::SUNMatrix,
    x: ffi::N_Vector,
    b: ffi::N_Vector,
    _tol: ffi::realtype,
) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe {
        let c = content(s);
        let flag = catch_unwind(AssertUnwindSafe(|| {
            let n = ffi::N_VGetLength(x) as usize;
            let xp = ffi::N_VGetArrayPointer(x);
            let bp = ffi::N_VGetArrayPointer(b);
            if xp.is_null() || bp.is_null() {
                return ffi::SUNLS_MEM_NULL;
            }
            if xp != bp {
                std::ptr::copy_nonoverlapping(bp, xp, n);
            }
            let xs = std::slice::from_raw_parts_mut(xp, n);
            match &c.lu {
                FixedBand::Penta(lu) => lu.solve(xs),
                FixedBand::Tri(lu) => lu.solve(xs),
                FixedBand::Nona(lu) => lu.solve(xs),
                FixedBand::Trideca(lu) => lu.solve(xs),
            }
            0
        }))
        .unwrap_or_else(|payload| {
            c.panic = Some(panic_message(payload));
            ffi::SUNLS_PACKAGE_FAIL_UNREC
        });
        c.last_flag = flag as i64;
        flag
    }
}

unsafe extern "C" fn custom_lastflag(s: ffi::SUNLinearSolver) -> ffi::sunindextype {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe { content(s).last_flag }
}

unsafe extern "C" fn custom_space(
    s: ffi::SUNLinearSolver,
    lenrw: *mut c_long,
    leniw: *mut c_long,
) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe {
        let (n, w) = match &content(s).lu {
            FixedBand::Penta(lu) => (lu.order(), 2 + 5),
            FixedBand::Tri(lu) => (lu.order(), 1 + 3),
            FixedBand::Nona(lu) => (lu.order(), 4 + 9),
            FixedBand::Trideca(lu) => (lu.order(), 6 + 13),
        };
        *lenrw = (n * w) as c_long;
        *leniw = n.div_ceil(8) as c_long;
        0
    }
}

/// Frees the content and the solver (SUNLinSolFree calls this).
unsafe extern "C" fn custom_free(s: ffi::SUNLinearSolver) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe {
        if s.is_null() {
            return 0;
        }
        if !(*s).content.is_null() {
            drop(Box::from_raw((*s).content.cast::<CustomBand>()));
            (*s).content = std::ptr::null_mut();
        }
        ffi::SUNLinSolFreeEmpty(s);
        0
    }
}

/// Content of the system-solve solver.
#[derive(Debug)]
struct SystemSolve {
    /// The user data the solve is called on.
    user: *mut c_void,
    /// The IDA memory, for its current cj.
    integrator: *mut c_void,
    solve: SystemSolveFn,
    last_flag: i64,
}

/// # Safety
/// `s` must be a solver made by `LinearSolver::system`.
unsafe fn system_content<'a>(s: ffi::SUNLinearSolver) -> &'a mut SystemSolve {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { &mut *(*s).content.cast::<SystemSolve>() }
}

/// Nothing to do: the problem set itself up in IDA's Jacobian callback, just before.
unsafe extern "C" fn system_setup(_s: ffi::SUNLinearSolver, _a: ffi::SUNMatrix) -> c_int {
    0
}

/// Solves the Newton system with the problem's own solve for IDA's current cj (x and b may be
/// the same vector). No Rust code runs here outside the problem's guarded solve.
unsafe extern "C" fn system_solve(
    s: ffi::SUNLinearSolver,
    _a: ffi::SUNMatrix,
    x: ffi::N_Vector,
    b: ffi::N_Vector,
    _tol: ffi::realtype,
) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe {
        let c = system_content(s);
        let n = ffi::N_VGetLength(x) as usize;
        let xp = ffi::N_VGetArrayPointer(x);
        let bp = ffi::N_VGetArrayPointer(b);
        let mut cj: ffi::realtype = 0.0;
        let flag = if xp.is_null() || bp.is_null() || c.integrator.is_null() {
            ffi::SUNLS_MEM_NULL as c_int
        } else if ffi::IDAGetCurrentCj(c.integrator, &mut cj) != 0 {
            ffi::SUNLS_PACKAGE_FAIL_UNREC
        } else {
            if xp != bp {
                std::ptr::copy_nonoverlapping(bp, xp, n);
            }
            match (c.solve)(c.user, cj, xp, n) {
                0 => 0,
                f if f > 0 => ffi::SUNLS_PACKAGE_FAIL_REC as c_int,
                _ => ffi::SUNLS_PACKAGE_FAIL_UNREC,
            }
        };
        c.last_flag = flag as i64;
        flag
    }
}

unsafe extern "C" fn system_lastflag(s: ffi::SUNLinearSolver) -> ffi::sunindextype {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe { system_content(s).last_flag }
}

/// Frees the content and the solver (SUNLinSolFree calls this).
unsafe extern "C" fn system_free(s: ffi::SUNLinearSolver) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the solver made by
    // `LinearSolver::custom`, whose content is the type this operation reads, with the live matrix
    // and vectors of the integrator it serves.
    unsafe {
        if s.is_null() {
            return 0;
        }
        if !(*s).content.is_null() {
            drop(Box::from_raw((*s).content.cast::<SystemSolve>()));
            (*s).content = std::ptr::null_mut();
        }
        ffi::SUNLinSolFreeEmpty(s);
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The custom solver gives SUNDIALS' band LU's answer bit for bit through the
    /// SUNLinearSolver interface.
    #[test]
    fn custom_band_matches_sundials_band() {
        let ctx = Context::new().expect("context");
        let n = 301;
        for (mu, ml) in [(4, 4), (2, 2), (1, 1)] {
            let m = BandMatrix::new(&ctx, n, mu, ml).expect("matrix");
            {
                // SAFETY: fills the band of a live matrix through the checked view.
                let mut view = unsafe { super::super::matrix::BandMut::of(m.raw()) };
                for j in 0..n {
                    for i in j.saturating_sub(mu)..(j + ml + 1).min(n) {
                        let x =
                            ((i * 7 + j * 13) % 11) as f64 - 5.0 + if i == j { 0.5 } else { 0.0 };
                        view.set(i, j, x);
                    }
                }
            }
            let b0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.1).cos()).collect();
            let y = NVector::from_slice(&ctx, &b0).expect("vector");
            let mut answers = Vec::new();
            for ls in [
                LinearSolver::band(&ctx, &y, &m).expect("band"),
                LinearSolver::custom_band(
                    &ctx,
                    match mu {
                        4 => FixedBand::Nona(BandLu::new(n)),
                        2 => FixedBand::Penta(BandLu::new(n)),
                        _ => FixedBand::Tri(BandLu::new(n)),
                    },
                    mu,
                    ml,
                )
                .expect("custom"),
            ] {
                // Factor a copy: SUNDIALS' band LU factors in place.
                let copy = BandMatrix::new(&ctx, n, mu, ml).expect("matrix");
                let x = NVector::from_slice(&ctx, &vec![0.0; n]).expect("vector");
                let b = NVector::from_slice(&ctx, &b0).expect("vector");
                // SAFETY: live handles of matching sizes.
                unsafe {
                    assert_eq!(ffi::SUNMatCopy(m.raw(), copy.raw()), 0);
                    assert_eq!(ffi::SUNLinSolInitialize(ls.raw()), 0);
                    assert_eq!(ffi::SUNLinSolSetup(ls.raw(), copy.raw()), 0);
                    assert_eq!(
                        ffi::SUNLinSolSolve(ls.raw(), copy.raw(), x.raw(), b.raw(), 0.0),
                        0
                    );
                    assert_eq!(
                        ffi::SUNLinSolGetType(ls.raw()),
                        ffi::SUNLinearSolver_Type_SUNLINEARSOLVER_DIRECT
                    );
                }
                answers.push(x.as_slice().to_vec());
            }
            for (a, b) in answers[0].iter().zip(&answers[1]) {
                assert_eq!(a.to_bits(), b.to_bits(), "({mu}, {ml}): {a} vs {b}");
            }
        }
    }
}
