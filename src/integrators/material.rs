//! IDA and CVODE on the material grid ([`crate::discretisation::material`], docs/model.md, "The
//! material grid"): the interior face positions z_i move with the colloid velocity.
//!
//! - IDA: the DAE of the design card, face positions differential and face velocities
//!   algebraic, r_z,i = z'_i - v_i and r_v,i the velocity equation on the moving grid,
//!   interleaved (z_1, v_1, z_2, ...) so that its analytic Jacobian is a band of half-widths
//!   (2, 3): the Newton matrix is exact.
//! - CVODE: the reduced ODE dz/dt = v(z), its Newton matrix the exact band of dv/dz over two
//!   faces each side (the rest of the dense dv/dz dropped).
//!
//! Error weights: a face's tolerance is rtol times the narrower of its two cells' widths
//! (so phi = m/w of every cell is held to about rtol relative, however thin the cell), capped
//! at a fraction of the width's gap to maximum packing, w - m/phi_m = w (1 - phi/phi_m), as the
//! fixed grid caps phi's ([`super::packing_gap`]), plus [`POSITION_ATOL`] against round-off.
//! The velocities (IDA) get 1/(rtol |v| + tol_i) with their face's position tolerance tol_i
//! \[H\] read per t_s (a velocity error held over a step of up to 1 t_s moves the face by no
//! more than its own tolerance; an absolute velocity tolerance would swamp the thin cells at
//! the lid, whose faces move by far less than any fixed atol), and stay out of the error test.
//!
//! The observers see the state as cell averages on the run's uniform grid (conservative, so
//! the mass check holds to round-off), the velocities interpolated onto its faces, and the
//! interface height measured on the material cells themselves
//! ([`super::Observer::on_step_measured`]). T_d is the root of phi_top - phi0/2 of the top
//! material cell, a layer of about 0.09 N^-2 H at the lid: the continuum's phi at the lid.

use super::driver::{self, Progress, Stepper};
use super::ida::{fill_stats, recoverable, solve_error, sundials_advance};
use super::packing_gap::DEFAULT_GAP_FRACTION;
use super::{Failure, Integrator, SolveError, SolverStats, Span};
use crate::discretisation::material::{
    dae_layout, MaterialColumn, MaterialScratch, DAE_BANDWIDTHS, DEFAULT_GRADING, POSITION_FLOOR,
};
use crate::discretisation::{Column, Grid, StateError};
use crate::sundials::{
    BandMut, CallbackResult, Counters, Cvode, CvodeConfig, CvodeLinearSolver, DaeSystem, Ida,
    IdaConfig, IdaOptions, OdeSystem, OneStep,
};

/// The absolute part of a face position's tolerance \[H\]: about 100 rounding units of a
/// position near the lid, below which the width of a thin cell is not resolved anyway.
pub const POSITION_ATOL: f64 = POSITION_FLOOR;

/// Half-width of CVODE's band of dv/dz ([`MaterialColumn::ode_jacobian`]).
pub const CVODE_HALFWIDTH: usize = 2;

/// Which SUNDIALS integrator steps the material grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MaterialBackend {
    /// IDA on the DAE of positions and velocities.
    Ida,
    /// CVODE on dz/dt = v(z).
    Cvode,
}

/// IDA or CVODE on the material grid.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialSolver {
    /// The integrator.
    pub backend: MaterialBackend,
    /// Relative tolerance [-] (of each cell's width, so of its phi).
    pub rtol: f64,
    /// Step budget.
    pub max_steps: u64,
    /// Grading exponent p of the initial faces z_i = 1 - (1 - i/N)^p.
    pub grading: f64,
    /// Cap of each face's tolerance as a fraction of its cells' gaps to maximum packing.
    pub packing_gap_fraction: f64,
    /// The faces z_0..z_N \[H\] a continued run starts from (at the span's t0 > 0); None
    /// starts from the graded faces at t = 0.
    pub start_faces: Option<Vec<f64>>,
}

impl MaterialSolver {
    /// The defaults with relative tolerance `rtol` on `backend`.
    pub fn new(backend: MaterialBackend, rtol: f64) -> Self {
        Self {
            backend,
            rtol,
            max_steps: 10_000_000,
            grading: DEFAULT_GRADING,
            packing_gap_fraction: DEFAULT_GAP_FRACTION,
            start_faces: None,
        }
    }
}

/// The error weights of the faces ([`MaterialSolver`]'s rule) from the widths and phi of the
/// state set last on `column`: `ewt` holds one weight per interior face at `stride` apart.
pub(crate) fn face_weights(
    column: &MaterialColumn,
    rtol: f64,
    fraction: f64,
    ewt: &mut [f64],
    stride: usize,
) {
    let (w, phi) = (column.widths(), column.phi());
    let inv_phi_m = 1.0 / column.model.phi_m;
    let cell_tol = |k: usize| w[k] * rtol.min(fraction * (1.0 - phi[k] * inv_phi_m));
    for i in 1..column.cells() {
        let tol = cell_tol(i - 1).min(cell_tol(i)) + POSITION_ATOL;
        ewt[(i - 1) * stride] = 1.0 / tol;
    }
}

/// The material column as CVODE's ODE.
#[derive(Debug)]
pub struct MaterialOde {
    column: MaterialColumn,
    scratch: MaterialScratch,
    rtol: f64,
    fraction: f64,
    rejected: u64,
}

impl OdeSystem for MaterialOde {
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) -> CallbackResult {
        self.column.rate(y, ydot).map_err(|e| {
            self.rejected += 1;
            recoverable(e)
        })
    }

    fn jacobian(
        &mut self,
        _t: f64,
        y: &[f64],
        _fy: &[f64],
        jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        self.column
            .ode_jacobian(y, CVODE_HALFWIDTH, &mut self.scratch, jac)
            .map_err(|e| {
                self.rejected += 1;
                recoverable(e)
            })
    }

    fn roots(&mut self, _t: f64, y: &[f64], g: &mut [f64]) -> CallbackResult {
        self.column.set_state(y).map_err(recoverable)?;
        g[0] = self.column.delay_indicator();
        Ok(())
    }

    fn error_weights(&mut self, y: &[f64], ewt: &mut [f64]) -> CallbackResult {
        self.column.set_state(y).map_err(recoverable)?;
        face_weights(&self.column, self.rtol, self.fraction, ewt, 1);
        Ok(())
    }
}

/// The material column as IDA's DAE (layout [`dae_layout`]).
#[derive(Debug)]
pub struct MaterialDae {
    column: MaterialColumn,
    scratch: MaterialScratch,
    z: Vec<f64>,
    v: Vec<f64>,
    rv: Vec<f64>,
    rtol: f64,
    fraction: f64,
    rejected: u64,
}

impl MaterialDae {
    fn split(&mut self, y: &[f64]) {
        for (i, pair) in y.chunks_exact(2).enumerate() {
            self.z[i] = pair[0];
            self.v[i] = pair[1];
        }
    }
}

impl DaeSystem for MaterialDae {
    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], r: &mut [f64]) -> CallbackResult {
        self.split(y);
        if let Err(e) = self
            .column
            .velocity_residual(&self.z, &self.v, &mut self.rv)
        {
            self.rejected += 1;
            return Err(recoverable(e));
        }
        for i in 0..self.z.len() {
            r[2 * i] = yp[2 * i] - self.v[i];
            r[2 * i + 1] = self.rv[i];
        }
        Ok(())
    }

    fn jacobian(
        &mut self,
        _t: f64,
        cj: f64,
        y: &[f64],
        _yp: &[f64],
        jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        self.column
            .dae_jacobian(cj, y, &mut self.scratch, jac)
            .map_err(|e| {
                self.rejected += 1;
                recoverable(e)
            })
    }

    fn roots(&mut self, _t: f64, y: &[f64], _yp: &[f64], g: &mut [f64]) -> CallbackResult {
        self.split(y);
        self.column.set_state(&self.z).map_err(recoverable)?;
        g[0] = self.column.delay_indicator();
        Ok(())
    }

    fn error_weights(&mut self, y: &[f64], ewt: &mut [f64]) -> CallbackResult {
        self.split(y);
        self.column.set_state(&self.z).map_err(recoverable)?;
        face_weights(&self.column, self.rtol, self.fraction, ewt, 2);
        for (i, &v) in self.v.iter().enumerate() {
            let position_tol = 1.0 / ewt[2 * i];
            ewt[2 * i + 1] = 1.0 / (self.rtol * v.abs() + position_tol);
        }
        Ok(())
    }
}

/// What the stepper needs of either integrator: its face positions.
trait MaterialIntegrator: OneStep {
    /// The interior face positions of the current state into `z`.
    fn positions(&self, z: &mut [f64]);
    fn counters(&self) -> Counters;
    fn rejected(&mut self) -> u64;
}

impl MaterialIntegrator for Cvode<MaterialOde> {
    fn positions(&self, z: &mut [f64]) {
        z.copy_from_slice(self.y());
    }
    fn counters(&self) -> Counters {
        Cvode::counters(self)
    }
    fn rejected(&mut self) -> u64 {
        self.system().map_or(0, |s| s.rejected)
    }
}

impl MaterialIntegrator for Ida<MaterialDae> {
    fn positions(&self, z: &mut [f64]) {
        for (zi, pair) in z.iter_mut().zip(self.y().chunks_exact(2)) {
            *zi = pair[0];
        }
    }
    fn counters(&self) -> Counters {
        Ida::counters(self)
    }
    fn rejected(&mut self) -> u64 {
        self.system().map_or(0, |s| s.rejected)
    }
}

/// A SUNDIALS integrator of the material grid under the time loop, with its state as the
/// uniform grid's cell averages.
struct MaterialStepper<I> {
    solver: I,
    /// A column of its own for the observables (the integrator's is inside SUNDIALS).
    column: MaterialColumn,
    grid: Grid,
    z: Vec<f64>,
    phi: Vec<f64>,
    v: Vec<f64>,
    height: f64,
}

impl<I: MaterialIntegrator> MaterialStepper<I> {
    fn new(solver: I, column: MaterialColumn, grid: Grid) -> Result<Self, SolveError> {
        let m = column.cells() - 1;
        let mut s = Self {
            solver,
            column,
            grid,
            z: vec![0.0; m],
            phi: vec![0.0; grid.cells],
            v: vec![0.0; grid.faces()],
            height: 1.0,
        };
        s.gather()?;
        Ok(s)
    }

    /// Reads the integrator's state and measures it.
    fn gather(&mut self) -> Result<(), SolveError> {
        self.solver.positions(&mut self.z);
        let t = self.solver.current_time();
        self.column
            .set_state(&self.z)
            .map_err(|source| inadmissible(t, source))?;
        self.column.resample(&self.grid, &mut self.phi);
        self.height = self.column.interface_height();
        Ok(())
    }

    fn finish(mut self, stats: &mut SolverStats) {
        fill_stats(stats, &self.solver.counters(), false);
        stats.rejected_trials = Some(self.solver.rejected());
    }
}

fn inadmissible(t: f64, source: StateError) -> SolveError {
    SolveError::InadmissibleStep {
        t,
        step: 0,
        dt: 0.0,
        source,
    }
}

impl<I: MaterialIntegrator> Stepper for MaterialStepper<I> {
    fn phi(&self) -> &[f64] {
        &self.phi
    }
    fn interface(&self) -> Option<f64> {
        Some(self.height)
    }
    fn material_cells(&self) -> Option<(&[f64], &[f64])> {
        Some((self.column.faces(), self.column.phi()))
    }
    fn velocity(&mut self) -> Result<&[f64], SolveError> {
        let t = self.solver.current_time();
        let v = self
            .column
            .velocity(&self.z)
            .map_err(|source| inadmissible(t, source))?
            .to_vec();
        self.column.resample_velocity(&v, &self.grid, &mut self.v);
        Ok(&self.v)
    }
    fn delay_passed(&mut self) -> Result<bool, SolveError> {
        let passed = self.column.delay_indicator() <= 0.0;
        if passed {
            self.solver.disable_roots().map_err(solve_error)?;
        }
        Ok(passed)
    }
    fn stats_so_far(&self, stats: &SolverStats) -> SolverStats {
        let mut now = stats.clone();
        fill_stats(&mut now, &self.solver.counters(), false);
        now
    }
    fn advance(
        &mut self,
        _t: f64,
        t_out: f64,
        _: &mut SolverStats,
    ) -> Result<Progress, SolveError> {
        let progress = sundials_advance(&mut self.solver, t_out)?;
        if let Progress::Step { .. } = progress {
            self.gather()?;
        }
        Ok(progress)
    }
}

impl Integrator for MaterialSolver {
    fn name(&self) -> &'static str {
        match self.backend {
            MaterialBackend::Ida => "ida",
            MaterialBackend::Cvode => "cvode",
        }
    }

    fn run(&mut self, column: &mut Column, span: Span<'_>) -> Result<SolverStats, Box<Failure>> {
        let cells = column.grid.cells;
        let material = MaterialColumn::new(column.model, cells, self.grading);
        // A continued run starts from its faces (IDA at order 1, CVODE at order 1: neither
        // keeps its history through the public API); a fresh one from the graded faces.
        let t0 = span.t0;
        let z0 = match &self.start_faces {
            Some(f) if f.len() == cells + 1 => f[1..cells].to_vec(),
            None if t0 == 0.0 => material.initial_faces(),
            _ => {
                return Err(span.failed_at_start(SolveError::Unsupported {
                    message: format!(
                        "a run on the material grid continues from its {} faces only: it \
                         cannot be continued from a state on the fixed grid",
                        cells + 1
                    ),
                    t: t0,
                }))
            }
        };
        let observed = material.clone();
        let grid = column.grid;
        match self.backend {
            MaterialBackend::Cvode => {
                let cvode = self
                    .cvode(material, t0, &z0)
                    .map_err(|e| span.failed_at_start(e))?;
                let stepper = MaterialStepper::new(cvode, observed, grid)
                    .map_err(|e| span.failed_at_start(e))?;
                driver::integrate(stepper, span, self.max_steps, MaterialStepper::finish)
            }
            MaterialBackend::Ida => {
                let ida = self
                    .ida(material, t0, &z0)
                    .map_err(|e| span.failed_at_start(e))?;
                let stepper = MaterialStepper::new(ida, observed, grid)
                    .map_err(|e| span.failed_at_start(e))?;
                driver::integrate(stepper, span, self.max_steps, MaterialStepper::finish)
            }
        }
    }
}

impl MaterialSolver {
    fn cvode(
        &self,
        column: MaterialColumn,
        t0: f64,
        z0: &[f64],
    ) -> Result<Cvode<MaterialOde>, SolveError> {
        let cells = column.cells();
        let cfg = CvodeConfig {
            rtol: self.rtol,
            atol: vec![POSITION_ATOL; cells - 1],
            linear: CvodeLinearSolver::BandUser {
                mu: CVODE_HALFWIDTH,
                ml: CVODE_HALFWIDTH,
            },
            band_lu: Default::default(),
            roots: 1,
            root_direction: Some(vec![-1]),
            max_step: None,
            nonlin_conv_coef: None,
        };
        let system = MaterialOde {
            column,
            scratch: MaterialScratch::new(cells),
            rtol: self.rtol,
            fraction: self.packing_gap_fraction,
            rejected: 0,
        };
        let mut cvode = Cvode::new(system, t0, z0, &cfg).map_err(solve_error)?;
        cvode.use_error_weights().map_err(solve_error)?;
        Ok(cvode)
    }

    fn ida(
        &self,
        mut column: MaterialColumn,
        t0: f64,
        z0: &[f64],
    ) -> Result<Ida<MaterialDae>, SolveError> {
        let cells = column.cells();
        let m = dae_layout(cells);
        let v = column
            .velocity(z0)
            .map_err(|source| inadmissible(t0, source))?
            .to_vec();
        let (mut y0, mut yp0) = (vec![0.0; m], vec![0.0; m]);
        for i in 0..cells - 1 {
            y0[2 * i] = z0[i];
            y0[2 * i + 1] = v[i + 1];
            yp0[2 * i] = v[i + 1];
        }
        let cfg = IdaConfig {
            rtol: self.rtol,
            // Replaced by the error weights at once; IDA needs a valid pair to start.
            atol: vec![POSITION_ATOL; m],
            id: (0..m).map(|j| if j % 2 == 0 { 1.0 } else { 0.0 }).collect(),
            constraints: None,
            bandwidths: DAE_BANDWIDTHS,
            roots: 1,
            root_direction: Some(vec![-1]),
            options: IdaOptions {
                suppress_alg: true,
                ..IdaOptions::default()
            },
        };
        let system = MaterialDae {
            column,
            scratch: MaterialScratch::new(cells),
            z: vec![0.0; cells - 1],
            v: vec![0.0; cells - 1],
            rv: vec![0.0; cells - 1],
            rtol: self.rtol,
            fraction: self.packing_gap_fraction,
            rejected: 0,
        };
        let mut ida = Ida::new(system, t0, &y0, &yp0, &cfg).map_err(solve_error)?;
        ida.use_error_weights().map_err(solve_error)?;
        Ok(ida)
    }
}
