//! Derived scales of a homogeneous sample (paper section "Homogeneous Colloid Distribution").

use super::closures::{bond_factor, Model};
use super::params::{ParamError, ParamErrors, Params};
use serde::Serialize;

/// The scales that organise the collapse, all in natural units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[allow(non_snake_case)]
pub struct DerivedScales {
    /// Stress screening length zeta = sqrt(F(phi0) Lam(phi0)) \[H\].
    pub zeta: f64,
    /// Settling speed without gel stress V_g = (1 - phi0)(1 - phi0/phi_m)^3 \[v_s\].
    pub V_g: f64,
    /// tau_d = zeta / V_g \[t_s\].
    pub tau_d: f64,
    /// Predicted delay T_d = a0 (1 - phi0/phi_m) tau_d (paper eq. theory_delayt) \[t_s\].
    pub T_d_theory: f64,
    /// Final interface height h_inf = phi0 / phi_m \[H\].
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

/// Smallest initial volume fraction accepted [-]: below it no colloidal gel percolates (the
/// model describes a space-spanning network), and towards 1e-300 its stress and Darcy terms
/// underflow or overflow (phi0 = 5e-324 "completed" with all its mass gone).
pub const PHI0_MIN: f64 = 1e-4;

/// Largest (zeta/dz)^2 accepted, the velocity system's coefficient F Lam / dz^2 at phi0 [-].
///
/// Measured at N = 100: the velocity solve's elimination multiplies couplings and
/// continuants (rescaled at 2^600), so it overflows long before a coupling does. The t = 0
/// velocity was finite for (zeta/dz)^2 = 1.8e128 (l_r = 1e60 m) and NaN for 1.8e138 (l_r =
/// 1e65 m), which the former bound 1e200 admitted (the run then blamed a NaN phi); an emptying
/// front and a packed bed under a supernatant held up to 1e128-1e130. 1e100 leaves a margin of
/// 1e28 (a screening length of 1e50 cells is no physical case). A coupling also grows like 1/s^2
/// next to a cell within rounding of phi_m: cells at phi_m - 1 ulp between empty ones overflowed
/// from (zeta/dz)^2 = 10 on (no run reaches such a state; `Column::velocity_fault` then names
/// the face).
pub const MAX_STIFFNESS: f64 = 1e100;

/// The number format of every message (defined with the messages' error type).
pub use super::params::compact;

impl Params {
    /// Everything a case must pass before it runs: every input ([`Self::validate`], all
    /// violations at once), then, when those hold, the derived scales
    /// ([`check_scales`], naming the parameter behind a non-finite one).
    pub fn check(&self) -> Result<(), ParamErrors> {
        self.validate().and_then(|()| check_scales(self))
    }
}

/// Checks what [`Params::validate`] cannot see alone: phi0 >= [`PHI0_MIN`] and
/// every derived scale (zeta, V_g, tau_d, T_d, F and Lam at phi0) finite and > 0. A scale that is
/// not is reported with the inputs that cause it: those whose default value makes it finite.
/// Call it on parameters that passed `validate`.
pub fn check_scales(p: &Params) -> Result<(), ParamErrors> {
    if p.phi0 < PHI0_MIN {
        return Err(ParamErrors(vec![ParamError::new(
            "phi0",
            compact(p.phi0),
            format!(">= {PHI0_MIN} (the physically meaningful minimum: no gel below it)"),
        )]));
    }
    let bad = |p: &Params| -> Vec<(&'static str, f64)> {
        let m = Model::new(p);
        let d = DerivedScales::new(&m);
        let scales = [
            ("zeta", d.zeta),
            ("V_g", d.V_g),
            ("tau_d", d.tau_d),
            ("T_d", d.T_d_theory),
            ("F(phi0)", m.darcy_factor(p.phi0)),
            ("Lam(phi0)", m.stress_coefficient(p.phi0)),
        ];
        // The velocity system's coefficients are F Lam / dz^2 = (zeta N)^2; their products in
        // the band solve overflow long before f64::MAX (z_max = 1e300 gave NaN velocities).
        let stiffness = (d.zeta * p.cells as f64).powi(2);
        scales
            .into_iter()
            .filter(|&(_, x)| !(x.is_finite() && x > 0.0))
            .chain(
                (stiffness.is_nan() || stiffness > MAX_STIFFNESS)
                    .then_some(("(zeta/dz)^2", stiffness)),
            )
            .collect()
    };
    let wrong = bad(p);
    if wrong.is_empty() {
        return Ok(());
    }
    let d = Params::default();
    type Setter = fn(&mut Params, f64);
    let inputs: [(&'static str, f64, Setter); 9] = [
        ("phi0", p.phi0, |q, x| q.phi0 = x),
        ("u", p.u, |q, x| q.u = x),
        ("phi_m", p.phi_m, |q, x| q.phi_m = x),
        ("z_max", p.z_max, |q, x| q.z_max = x),
        ("k0", p.k0, |q, x| q.k0 = x),
        ("height", p.height, |q, x| q.height = x),
        ("stokes_speed", p.stokes_speed, |q, x| q.stokes_speed = x),
        ("l_r", p.l_r, |q, x| q.l_r = x),
        ("a0", p.a0, |q, x| q.a0 = x),
    ];
    let defaults = [
        d.phi0,
        d.u,
        d.phi_m,
        d.z_max,
        d.k0,
        d.height,
        d.stokes_speed,
        d.l_r,
        d.a0,
    ];
    let mut culprits: Vec<(&'static str, f64)> = inputs
        .iter()
        .zip(defaults)
        .filter(|((_, value, set), default)| {
            let mut q = p.clone();
            set(&mut q, *default);
            *value != *default && q.validate().is_ok() && bad(&q).is_empty()
        })
        .map(|((name, value, _), _)| (*name, *value))
        .collect();
    if culprits.is_empty() {
        culprits = inputs
            .iter()
            .zip(defaults)
            .filter(|((_, value, _), default)| value != default)
            .map(|((name, value, _), _)| (*name, *value))
            .collect();
    }
    let what = wrong
        .iter()
        .map(|(n, x)| format!("{n} = {}", compact(*x)))
        .collect::<Vec<_>>()
        .join(", ");
    Err(ParamErrors(
        culprits
            .into_iter()
            .map(|(name, value)| {
                ParamError::new(
                    name,
                    compact(value),
                    format!(
                        "such that every derived scale is finite and > 0 and (zeta/dz)^2 <= \
                         {MAX_STIFFNESS:e}; with it {what}: the model cannot be solved in \
                         floating point"
                    ),
                )
            })
            .collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At the largest admitted stiffness the velocity solve stays finite on the states of a
    /// run (uniform, an emptying front, a packed bed under a supernatant); beyond it the column
    /// names the face whose velocity overflowed.
    #[test]
    fn the_velocity_is_finite_up_to_the_largest_admitted_stiffness() {
        let cells = 100;
        let base = crate::physics::Params {
            cells,
            ..Default::default()
        };
        let zeta0 = DerivedScales::new(&Model::new(&base)).zeta;
        // (zeta N)^2 is proportional to l_r^2: put it just inside the bound.
        let l_r = base.l_r * (0.99 * MAX_STIFFNESS).sqrt() / (zeta0 * cells as f64);
        let p = crate::physics::Params { l_r, ..base };
        assert!(check_scales(&p).is_ok());
        let too_stiff = crate::physics::Params {
            l_r: 1.1 * l_r,
            ..p
        };
        assert!(check_scales(&too_stiff).is_err());
        let mut column = crate::discretisation::Column::new(Model::new(&p), cells);
        let packed = p.phi_m * (1.0 - 1e-6);
        let states: Vec<Vec<f64>> = vec![
            vec![p.phi0; cells],
            (0..cells).map(|k| if k < 60 { 0.3 } else { 0.0 }).collect(),
            (0..cells)
                .map(|k| {
                    if k < 30 {
                        packed
                    } else if k < 31 {
                        1e-300
                    } else {
                        0.0
                    }
                })
                .collect(),
        ];
        for (i, phi) in states.iter().enumerate() {
            let v = column
                .velocity(phi)
                .unwrap_or_else(|e| panic!("state {i}: {e}"));
            assert!(v.iter().all(|x| x.is_finite()), "state {i}");
        }
        // Beyond the bound the solve overflows, and the column names the face, not a NaN phi.
        let p = crate::physics::Params { l_r: 1e65, ..p };
        let mut column = crate::discretisation::Column::new(Model::new(&p), cells);
        let e = column
            .velocity(&vec![p.phi0; cells])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("the velocity at face 1 is NaN") && e.contains("0.25 below"),
            "{e}"
        );
    }
    use crate::physics::Params;

    #[test]
    fn extreme_inputs_are_named_by_the_scale_they_break() {
        assert!(check_scales(&Params::default()).is_ok());
        let e = check_scales(&Params {
            u: 1e308,
            ..Params::default()
        })
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("invalid `u` = 1e308") && e.contains("zeta"),
            "{e}"
        );
        let e = check_scales(&Params {
            phi0: 5e-324,
            ..Params::default()
        })
        .unwrap_err()
        .to_string();
        assert!(e.contains("must be >= 0.0001"), "{e}");
    }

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
