//! What `validate` compares: the case, the explicit choices, the reference's tolerances and
//! the spatial error's settings.

use super::Choice;
use crate::discretisation::Transport;
use crate::integrators::SolverKind;
use crate::physics::Params;
use crate::simulation::{RunConfig, SolverSettings};
use serde::Serialize;

/// The tolerance of the continuum grid N is judged against [H, t_s]: a hundredth of
/// `validate`'s default tol, so a spatial error of 1e-3 H is measured to 1 %; on the default
/// case (41 output times) 7 material grids to 1980 cells, where 1e-6 takes 11 to 5600 cells
/// and three times as long.
pub const CONTINUUM_TOL: f64 = 1e-5;

/// What `validate` compares.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ValidationConfig {
    /// The case: parameters, grid, end time, output times (the solver settings are ignored).
    pub case: RunConfig,
    /// CFL numbers of the explicit runs.
    pub cfls: Vec<f64>,
    /// Fixed steps of the explicit runs \[t_s\].
    pub dts: Vec<f64>,
    /// CFL numbers of the transport-only rule (without the bed's stability bound), for comparison.
    pub transport_cfls: Vec<f64>,
    /// Relative tolerance of the SUNDIALS reference.
    pub ref_rtol: f64,
    /// Absolute tolerance on phi of the SUNDIALS reference.
    pub ref_atol: f64,
    /// Tolerance on max |h - h_ref| \[H\] that defines the largest acceptable timestep.
    pub tol: f64,
    /// Also run the references on 2N and 4N cells to measure the spatial error.
    pub spatial: bool,
    /// Formal order in space of the transport, for the asymptotic check of the three-grid
    /// spatial estimate ([`super::spatial`]): 1 for the paper's first-order upwind scheme, and kept at
    /// 1 for MUSCL too, whose T_d (and h near the end of the linear collapse) converge at first
    /// order on the default case (docs/transport.md): the conservative choice for every
    /// observable at once.
    pub spatial_formal_order: f64,
    /// With `spatial`: the tolerance of the continuum that grid N is also judged against
    /// ([`super::spatial::continuum_error`], the reference `gelcollapse reference` gives).
    pub continuum_tol: f64,
    /// Folder of that reference's cache of runs (None: no cache).
    pub continuum_cache: Option<std::path::PathBuf>,
}

impl ValidationConfig {
    /// The defaults for `case`: CFL 0.1, 0.2, 0.5, 0.9, reference rtol 1e-9, atol 1e-12,
    /// tol 1e-3, spatial error on.
    pub fn new(case: RunConfig) -> Self {
        Self {
            case,
            cfls: vec![0.1, 0.2, 0.5, 0.9],
            dts: Vec::new(),
            transport_cfls: Vec::new(),
            ref_rtol: 1e-9,
            ref_atol: 1e-12,
            tol: 1e-3,
            spatial: true,
            spatial_formal_order: 1.0,
            continuum_tol: CONTINUUM_TOL,
            continuum_cache: crate::reference::cache::default_folder(),
        }
    }

    /// The reference's backend: IDA, or CVODE for WENO5, whose (6, 6) interleaved band makes
    /// IDA about 5x slower than CVODE (docs/transport.md); both solve the explicit solver's
    /// semi-discrete system and agree to the time error (tests/transport_convergence.rs).
    pub fn reference_solver(&self) -> SolverKind {
        if self.case.params.transport_scheme() == Transport::Weno5 {
            SolverKind::Cvode
        } else {
            SolverKind::Ida
        }
    }

    /// The reference configuration on `cells` cells.
    pub fn reference_config(&self, cells: usize) -> RunConfig {
        RunConfig {
            params: Params {
                cells,
                ..self.case.params.clone()
            },
            solver: SolverSettings {
                kind: self.reference_solver(),
                rtol: self.ref_rtol,
                atol: self.ref_atol,
                ..self.case.solver.clone()
            },
            ..self.case.clone()
        }
    }

    /// The explicit configuration of one choice.
    pub fn explicit_config(&self, choice: Choice) -> RunConfig {
        let (cfl, dt) = match choice {
            Choice::Cfl(c) | Choice::TransportCfl(c) => (c, None),
            Choice::Dt(dt) => (self.case.solver.cfl, Some(dt)),
        };
        RunConfig {
            solver: SolverSettings {
                kind: SolverKind::Explicit,
                cfl,
                dt,
                transport_only: matches!(choice, Choice::TransportCfl(_)),
                ..self.case.solver.clone()
            },
            ..self.case.clone()
        }
    }
}
