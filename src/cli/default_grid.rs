//! The grid of a `run` (or `fit`) that names none: the material grid where it is measured to be
//! better (docs/model.md, "The material grid": second order, the default case within 6e-6 H on
//! 400 cells in about a third of the fixed grid's wall), the fixed grid where the material grid
//! does not apply or is not resolved.
//!
//! The fixed grid is taken when the command names the explicit scheme (the paper's, on fixed
//! cells) or a transport or limiter (fixed-grid fluxes), and when the material grid's coarsest
//! cells would not resolve the screening length (N < 6/zeta: weak gels and coarse grids, where
//! a material cell can be packed to phi_m and stop the run). `--grid` (or `grid` in the
//! configuration file) always decides.

use super::args::PhysicsArgs;
use super::config::{resolve_params, ConfigFile};
use crate::integrators::SolverKind;
use crate::physics::{DerivedScales, GridKind, Model};

/// Material cells per screening length needed for the material grid to be the default
/// (defined with the material grid).
pub use crate::discretisation::material::CELLS_PER_ZETA;

/// The grid a command runs on, and in words why when the choice was the program's.
#[derive(Clone, Debug, PartialEq)]
pub struct GridChoice {
    /// The grid.
    pub grid: GridKind,
    /// Why it was chosen (None: the user named it).
    pub reason: Option<String>,
}

/// The grid of a command with physics flags `flags`, configuration `file` and solver `solver`
/// (flag or file), by the rule of the module doc.
pub fn choose(flags: &PhysicsArgs, file: &ConfigFile, solver: Option<SolverKind>) -> GridChoice {
    if let Some(grid) = flags.grid.or(file.grid) {
        return GridChoice { grid, reason: None };
    }
    let fixed = |why: String| GridChoice {
        grid: GridKind::Fixed,
        reason: Some(why),
    };
    if solver == Some(SolverKind::Explicit) {
        return fixed("the explicit scheme runs on the fixed grid".into());
    }
    if flags.transport.or(file.transport).is_some() || flags.limiter.or(file.limiter).is_some() {
        return fixed("a transport scheme was named: fixed-grid fluxes".into());
    }
    let params = resolve_params(flags, file);
    if params.check().is_err() {
        // Validation names the problem; the grid does not matter then.
        return GridChoice {
            grid: GridKind::Material,
            reason: Some("the default".into()),
        };
    }
    let zeta = DerivedScales::new(&Model::new(&params)).zeta;
    let needed = (CELLS_PER_ZETA / zeta).ceil();
    if (params.cells as f64) < needed {
        return fixed(format!(
            "the material grid needs N >= 6/zeta = {needed:.0} cells here (zeta = {zeta:.3e} H); \
             pass --grid material --cells {needed:.0} for it"
        ));
    }
    GridChoice {
        grid: GridKind::Material,
        reason: Some(
            "the default: cells that move with the gel; --grid fixed for the paper's scheme".into(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(f: impl FnOnce(&mut PhysicsArgs)) -> PhysicsArgs {
        let mut a = PhysicsArgs::default();
        f(&mut a);
        a
    }

    #[test]
    fn the_material_grid_is_the_default_where_it_resolves_the_screening_length() {
        let file = ConfigFile::default();
        let c = choose(&PhysicsArgs::default(), &file, None);
        assert_eq!(c.grid, GridKind::Material);
        // Default case: zeta = 0.0176 H, so 341 cells at least.
        let coarse = choose(&with(|a| a.cells = Some(300)), &file, None);
        assert_eq!(coarse.grid, GridKind::Fixed);
        assert!(coarse.reason.unwrap().contains("341"));
        assert_eq!(
            choose(&with(|a| a.cells = Some(400)), &file, None).grid,
            GridKind::Material
        );
        // A weak gel: zeta far below any default grid.
        let weak = choose(&with(|a| a.u = Some(0.01)), &file, None);
        assert_eq!(weak.grid, GridKind::Fixed);
    }

    #[test]
    fn the_explicit_scheme_a_transport_or_a_named_grid_decide_the_grid() {
        let file = ConfigFile::default();
        let explicit = choose(&PhysicsArgs::default(), &file, Some(SolverKind::Explicit));
        assert_eq!(explicit.grid, GridKind::Fixed);
        let weno = with(|a| a.transport = Some(crate::physics::TransportKind::Weno5));
        assert_eq!(choose(&weno, &file, None).grid, GridKind::Fixed);
        let named = with(|a| a.grid = Some(GridKind::Fixed));
        assert_eq!(choose(&named, &file, None).reason, None);
        let file = ConfigFile {
            grid: Some(GridKind::Fixed),
            ..ConfigFile::default()
        };
        assert_eq!(
            choose(&PhysicsArgs::default(), &file, None).grid,
            GridKind::Fixed
        );
    }
}
