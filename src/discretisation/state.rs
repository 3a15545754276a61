//! Admissibility of a discrete state: 0 <= phi < phi_m in every cell (docs/model.md, "Limits").

use multiversion::multiversion;

/// Why a state cannot be evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StateError {
    /// A cell at or above maximum packing, where s^(3/2) and 1/s are undefined.
    #[error("phi = {phi} in cell {cell} is at or above phi_m = {phi_m}")]
    AbovePacking {
        /// Cell index (0 = bottom).
        cell: usize,
        /// Its volume fraction.
        phi: f64,
        /// Maximum packing.
        phi_m: f64,
    },
    /// A negative volume fraction.
    #[error("phi = {phi} in cell {cell} is negative")]
    Negative {
        /// Cell index (0 = bottom).
        cell: usize,
        /// Its volume fraction.
        phi: f64,
    },
    /// The velocity solve of an admissible state gave a non-finite velocity: the coefficients
    /// overflowed the elimination (this was reported as "phi = NaN in cell 0" one step
    /// later, though phi was 0.25).
    #[error(
        "the velocity at face {face} is {v} although phi is finite ({below} below, {above} above \
         it): the velocity problem's coefficients overflow floating point there (coupling \
         F Lam/dz^2 = {coupling:e} up, gravity term {gravity:e} v_s); the inputs (l_r, z_max, U, \
         k0, the cells) make the gel's screening length too long for the solve"
    )]
    VelocityNotFinite {
        /// Face index (0 = bottom wall).
        face: usize,
        /// Its velocity \[v_s\].
        v: f64,
        /// phi of the cell below the face.
        below: f64,
        /// phi of the cell above the face.
        above: f64,
        /// C+/dz^2 at the face [-].
        coupling: f64,
        /// G(phi_f) at the face \[v_s\].
        gravity: f64,
    },
    /// Two faces of the material grid met or crossed: a cell of non-positive width
    /// (`super::material`).
    #[error("cell {cell} of the material grid has width {width} H: its faces met or crossed")]
    FacesCrossed {
        /// Cell index (0 = bottom).
        cell: usize,
        /// Its width \[H\].
        width: f64,
    },
    /// NaN or infinity.
    #[error("phi = {phi} in cell {cell} is not finite")]
    NotFinite {
        /// Cell index (0 = bottom).
        cell: usize,
        /// Its volume fraction.
        phi: f64,
    },
}

/// Checks every cell; `allow_negative` admits small negative trial values (implicit solvers
/// clamp them to zero inside the closures).
pub fn check_state(phi: &[f64], phi_m: f64, allow_negative: bool) -> Result<(), StateError> {
    if all_admissible(phi, phi_m, allow_negative) {
        return Ok(());
    }
    for (cell, &p) in phi.iter().enumerate() {
        if !p.is_finite() {
            return Err(StateError::NotFinite { cell, phi: p });
        }
        if p >= phi_m {
            return Err(StateError::AbovePacking {
                cell,
                phi: p,
                phi_m,
            });
        }
        if p < 0.0 && !allow_negative {
            return Err(StateError::Negative { cell, phi: p });
        }
    }
    Ok(())
}

/// Whether every cell passes [`check_state`], as one branch-free pass that vectorises (NaN fails
/// every comparison); the slow loop above runs only to name the first bad cell. Compiled for
/// AVX2 as well, chosen at run time.
#[multiversion(targets("x86_64+avx2"))]
fn all_admissible(phi: &[f64], phi_m: f64, allow_negative: bool) -> bool {
    let lower = if allow_negative { f64::MIN } else { 0.0 };
    phi.iter()
        .fold(true, |ok, &p| ok & (p >= lower) & (p < phi_m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_first_bad_cell() {
        assert!(check_state(&[0.0, 0.3, 0.69], 0.7, false).is_ok());
        assert_eq!(
            check_state(&[0.1, 0.7], 0.7, false),
            Err(StateError::AbovePacking {
                cell: 1,
                phi: 0.7,
                phi_m: 0.7
            })
        );
        assert!(check_state(&[-1e-9, 0.1], 0.7, true).is_ok());
        assert!(matches!(
            check_state(&[-1e-9], 0.7, false),
            Err(StateError::Negative { cell: 0, .. })
        ));
        assert!(matches!(
            check_state(&[f64::NAN], 0.7, true),
            Err(StateError::NotFinite { .. })
        ));
    }
}
