//! Derived scales of a homogeneous sample (paper section "Homogeneous Colloid Distribution").

use super::closures::{bond_factor, Model};
use serde::Serialize;

/// The scales that organise the collapse, all in natural units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct DerivedScales {
    /// Stress screening length zeta = sqrt(F(phi0) Lam(phi0)) [H].
    pub zeta: f64,
    /// Settling speed without gel stress V_g = (1 - phi0)(1 - phi0/phi_m)^3 [v_s].
    pub V_g: f64,
    /// tau_d = zeta / V_g [t_s].
    pub tau_d: f64,
    /// Predicted delay T_d = a0 (1 - phi0/phi_m) tau_d (paper eq. theory_delayt) [t_s].
    pub T_d_theory: f64,
    /// Final interface height h_inf = phi0 / phi_m [H].
    pub h_inf: f64,
    /// Data-collapse factor c(U) = sqrt(U (1 - e^-U)) (paper Fig. 3) [-].
    pub c_U: f64,
    /// Interface speed of the linear regime in the scaled coordinate of Fig. 1,
    /// (1 - phi0/phi_m)^-1 V_g [(H - h_inf)/t_s].
    pub scaled_linear_speed: f64,
}

impl DerivedScales {
    /// Scales of `model` at its initial volume fraction.
    pub fn new(model: &Model) -> Self {
        let phi0 = model.phi0;
        let zeta = model.face_coupling(phi0, phi0).sqrt();
        let v_g = model.settling_speed(phi0);
        let tau_d = zeta / v_g;
        let s0 = model.s(phi0);
        Self {
            zeta,
            V_g: v_g,
            tau_d,
            T_d_theory: model.a0 * s0 * tau_d,
            h_inf: phi0 / model.phi_m,
            c_U: bond_factor(model.u).sqrt(),
            scaled_linear_speed: v_g / s0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::Params;

    #[test]
    fn default_case_scales_by_hand() {
        // phi0 = 0.25, phi_m = 0.7, U = 30, z_max = 12, l_R/H = 2.6e-3 (worked by hand).
        let m = Model::new(&Params::default());
        let d = DerivedScales::new(&m);
        let s0: f64 = 1.0 - 0.25 / 0.7;
        assert!((d.V_g - 0.75 * s0.powi(3)).abs() < 1e-15);
        let b = 9.0 * 12.0 * 30.0 * (1.0 - (-30.0f64).exp()) * 2.6e-3f64.powi(2);
        let lam = b * 0.0625 / ((0.5 + s0.powf(1.5) / 10.0).powi(2) * s0);
        let f = 0.75 * s0.powi(3) / (18.0 * 0.25);
        assert!((d.zeta - (f * lam).sqrt()).abs() < 1e-15);
        assert!((d.zeta - 0.01762).abs() < 1e-4, "zeta = {}", d.zeta);
        assert!((d.T_d_theory - 2.5 * s0 * d.zeta / d.V_g).abs() < 1e-15);
        assert!((d.h_inf - 0.25 / 0.7).abs() < 1e-15);
        assert!((d.c_U - 30f64.sqrt()).abs() < 1e-9);
    }
}
