//! Exact solutions used as references (paper eq. v_c_init).

use super::scales::DerivedScales;

/// Exact colloid velocity at t = 0 for uniform phi0 (paper eq. v_c_init) \[v_s\], z in [0, 1] \[H\]:
/// `v_c(z, 0) = V_g [cosh((1/2 - z)/zeta) / cosh(1/(2 zeta)) - 1]`.
///
/// The ratio of cosines is evaluated as exponentials so that it does not overflow when zeta << H.
pub fn initial_velocity(scales: &DerivedScales, z: f64) -> f64 {
    let a = ((0.5 - z) / scales.zeta).abs();
    let b = 0.5 / scales.zeta;
    let ratio = (a - b).exp() * (1.0 + (-2.0 * a).exp()) / (1.0 + (-2.0 * b).exp());
    scales.V_g * (ratio - 1.0)
}

/// Second derivative of [`initial_velocity`] at the walls, V_g / zeta^2 [v_s/H^2]: the paper's
/// wall condition written with the right units (docs/model.md, "Derived scales").
pub fn initial_wall_curvature(scales: &DerivedScales) -> f64 {
    scales.V_g / (scales.zeta * scales.zeta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{Model, Params};

    fn scales() -> DerivedScales {
        DerivedScales::new(&Model::new(&Params::default()))
    }

    #[test]
    fn initial_velocity_vanishes_at_walls_and_is_minus_vg_in_bulk() {
        let d = scales();
        assert!(initial_velocity(&d, 0.0).abs() < 1e-15);
        assert!(initial_velocity(&d, 1.0).abs() < 1e-15);
        assert!((initial_velocity(&d, 0.5) + d.V_g).abs() < 1e-12);
    }

    #[test]
    fn wall_curvature_is_vg_over_zeta_squared() {
        let d = scales();
        let h = 1e-5;
        let v = |z| initial_velocity(&d, z);
        let curv = (v(0.0) - 2.0 * v(h) + v(2.0 * h)) / (h * h); // one-sided, O(h)
        let expect = initial_wall_curvature(&d);
        assert!((curv / expect - 1.0).abs() < 2e-3, "{curv} vs {expect}");
    }

    #[test]
    fn no_overflow_for_tiny_screening_length() {
        let mut d = scales();
        d.zeta = 1e-5;
        let v = initial_velocity(&d, 0.3);
        assert!((v + d.V_g).abs() < 1e-12);
    }
}
