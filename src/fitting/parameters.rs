//! The parameters a fit can free, what h(t) can and cannot tell apart, and the transform that
//! keeps every trial inside the model's valid range.
//!
//! # What h(t) depends on
//! In natural units the dynamics depend on phi0, phi_m and the stress length
//! ell^2 = 9 z_max U (1 - e^-U) (l_R/H)^2 / k0^2 only (docs/model.md, "Useful facts"); measured times
//! in seconds add the time scale t_s = H / v_s. So a fit can free phi0, phi_m, ell and v_s. U,
//! z_max, l_R and k0 enter only through ell: freeing one of them (the others fixed) works by the
//! chain rule dh/dq = dh/d(ell) * d(ell)/dq, with
//!
//! ```text
//!     d ln ell / d ln U     = (1 + U e^-U / (1 - e^-U)) / 2 = (1 + U / (e^U - 1)) / 2,
//!     d ln ell / d ln z_max = 1/2,   d ln ell / d ln l_R = 1,   d ln ell / d ln k0 = -1,
//! ```
//!
//! but freeing two of them (or one of them and ell) is refused ([`FreeError::Degenerate`]): h(t)
//! is unchanged along a curve of constant ell, so any split between them would be arbitrary.
//! The sample height H sets the units and is measured: it is never free. a0 enters only the
//! delay-law prediction, not h(t).
//!
//! # Transform
//! The optimiser works on unconstrained x; every x maps into the valid range of
//! [`crate::physics::Params::validate`] and [`crate::physics::scales::check_scales`]:
//! - phi_m = lo + (1 - lo) s(x), lo = phi0 when phi0 is fixed, else 2 [`PHI0_MIN`]; s the logistic
//!   function s(x) = 1 / (1 + e^-x), clamped to [1e-12, 1 - 1e-12];
//! - phi0 = PHI0_MIN + (phi_m - PHI0_MIN) s(x), with the trial's phi_m: phi0 < phi_m always;
//! - ell, v_s, U, z_max, l_R, k0 = (starting value) e^x (all > 0).
//!
//! Ell is not an input of [`Params`]: setting it rescales l_R (ell is proportional to l_R), so
//! every trial is a complete parameter set and runs through the same code as `run`.

use crate::physics::scales::PHI0_MIN;
use crate::physics::{Model, Params};
use std::fmt;

/// A parameter a fit can free or fix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
pub enum FitParameter {
    /// Initial volume fraction phi0 [-].
    Phi0,
    /// Maximum packing fraction phi_m [-].
    PhiM,
    /// Stress length ell \[H\] (docs/model.md, "Useful facts").
    Ell,
    /// Stokes speed of one colloid v_s [m/s]: the time scale t_s = H / v_s.
    StokesSpeed,
    /// Bond strength U [-] (through ell only).
    U,
    /// Bonds per colloid z_max [-] (through ell only).
    ZMax,
    /// REV size l_R \[m\] (through ell only).
    LR,
    /// Permeability constant k0 [-] (through ell only).
    K0,
}

impl FitParameter {
    /// Every parameter, in the order fits list them.
    pub const ALL: [FitParameter; 8] = [
        FitParameter::Phi0,
        FitParameter::PhiM,
        FitParameter::Ell,
        FitParameter::StokesSpeed,
        FitParameter::U,
        FitParameter::ZMax,
        FitParameter::LR,
        FitParameter::K0,
    ];

    /// The name on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            FitParameter::Phi0 => "phi0",
            FitParameter::PhiM => "phi_m",
            FitParameter::Ell => "ell",
            FitParameter::StokesSpeed => "v_s",
            FitParameter::U => "u",
            FitParameter::ZMax => "z_max",
            FitParameter::LR => "l_r",
            FitParameter::K0 => "k0",
        }
    }

    /// Its unit.
    pub fn unit(self) -> &'static str {
        match self {
            FitParameter::Ell => "H",
            FitParameter::StokesSpeed => "m/s",
            FitParameter::LR => "m",
            _ => "-",
        }
    }

    /// The parameter named `name` (`stokes_speed` is accepted for `v_s`).
    pub fn parse(name: &str) -> Result<Self, String> {
        let n = name.trim();
        if n == "stokes_speed" {
            return Ok(FitParameter::StokesSpeed);
        }
        if let Some(p) = Self::ALL.into_iter().find(|p| p.name() == n) {
            return Ok(p);
        }
        let accepted = Self::ALL.map(|p| p.name()).join(", ");
        Err(match n {
            "height" => "`height` is the measured sample height: it sets the units and is \
                         never fitted"
                .to_string(),
            "a0" => "`a0` enters only the delay-law prediction T_d = a0 (1 - phi0/phi_m) tau_d, \
                     not h(t): it cannot be fitted to h(t)"
                .to_string(),
            "cells" | "transport" | "limiter" => {
                format!("`{n}` is a setting of the discretisation, not a model parameter")
            }
            _ => format!("unknown parameter `{n}`: the parameters are {accepted}"),
        })
    }

    /// Whether h(t) sees this parameter only through ell.
    pub fn through_ell(self) -> bool {
        matches!(
            self,
            FitParameter::Ell
                | FitParameter::U
                | FitParameter::ZMax
                | FitParameter::LR
                | FitParameter::K0
        )
    }

    /// Its value in `p` (ell from the model of `p`).
    pub fn value(self, p: &Params) -> f64 {
        match self {
            FitParameter::Phi0 => p.phi0,
            FitParameter::PhiM => p.phi_m,
            FitParameter::Ell => crate::sensitivity::ell(&Model::new(p)),
            FitParameter::StokesSpeed => p.stokes_speed,
            FitParameter::U => p.u,
            FitParameter::ZMax => p.z_max,
            FitParameter::LR => p.l_r,
            FitParameter::K0 => p.k0,
        }
    }

    /// Sets it to `v` in `p`; ell by rescaling l_R (ell is proportional to l_R, docs/model.md).
    pub fn set(self, p: &mut Params, v: f64) {
        match self {
            FitParameter::Phi0 => p.phi0 = v,
            FitParameter::PhiM => p.phi_m = v,
            FitParameter::Ell => {
                let now = FitParameter::Ell.value(p);
                p.l_r *= v / now;
            }
            FitParameter::StokesSpeed => p.stokes_speed = v,
            FitParameter::U => p.u = v,
            FitParameter::ZMax => p.z_max = v,
            FitParameter::LR => p.l_r = v,
            FitParameter::K0 => p.k0 = v,
        }
    }

    /// d ln ell / d ln q at `p` for a parameter that enters through ell (module documentation),
    /// else 0.
    pub fn ell_elasticity(self, p: &Params) -> f64 {
        match self {
            FitParameter::Ell | FitParameter::LR => 1.0,
            FitParameter::ZMax => 0.5,
            FitParameter::K0 => -1.0,
            // U / (e^U - 1) -> 1 as U -> 0: ell^2 ~ U^2 there.
            FitParameter::U => 0.5 * (1.0 + p.u / p.u.exp_m1()),
            _ => 0.0,
        }
    }
}

impl fmt::Display for FitParameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a list of free or fixed parameters is refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FreeError {
    /// Two parameters that h(t) sees only through ell.
    #[error(
        "not identifiable: {0} and {1} cannot both be fitted: U, z_max, l_R and k0 enter h(t) \
         only through the stress length ell, ell^2 = 9 z_max U (1 - e^-U) (l_R/H)^2 / k0^2 \
         (docs/model.md, \"Useful facts\"), so h(t) determines ell alone and any split between them \
         is arbitrary; free `ell` (or one of them, the others fixed)"
    )]
    Degenerate(FitParameter, FitParameter),
    /// Anything else.
    #[error("{0}")]
    Invalid(String),
}

/// Parses `--free`: comma-separated names, none twice, at most one that enters through ell.
pub fn parse_free(list: &str) -> Result<Vec<FitParameter>, FreeError> {
    let mut free = Vec::new();
    for name in list.split(',').filter(|n| !n.trim().is_empty()) {
        let p = FitParameter::parse(name).map_err(FreeError::Invalid)?;
        if free.contains(&p) {
            return Err(FreeError::Invalid(format!(
                "`{p}` is listed twice in --free"
            )));
        }
        if let Some(&q) = free.iter().find(|q: &&FitParameter| q.through_ell()) {
            if p.through_ell() {
                return Err(FreeError::Degenerate(q, p));
            }
        }
        free.push(p);
    }
    if free.is_empty() {
        return Err(FreeError::Invalid(
            "--free names no parameter: give at least one of phi0, phi_m, ell, v_s (or one of \
             u, z_max, l_r, k0)"
                .into(),
        ));
    }
    Ok(free)
}

/// Parses `--fixed NAME=VALUE,...` (values in the units of [`FitParameter::unit`]).
pub fn parse_fixed(list: &str) -> Result<Vec<(FitParameter, f64)>, FreeError> {
    let mut fixed: Vec<(FitParameter, f64)> = Vec::new();
    for item in list.split(',').filter(|n| !n.trim().is_empty()) {
        let Some((name, value)) = item.split_once('=') else {
            return Err(FreeError::Invalid(format!(
                "--fixed takes NAME=VALUE pairs (e.g. u=30,k0=4.24), got '{}'",
                item.trim()
            )));
        };
        let p = FitParameter::parse(name).map_err(FreeError::Invalid)?;
        let v: f64 = value.trim().parse().map_err(|_| {
            FreeError::Invalid(format!("--fixed {p}: '{}' is not a number", value.trim()))
        })?;
        if !(v.is_finite() && v > 0.0) {
            return Err(FreeError::Invalid(format!(
                "--fixed {p} = {v}: must be finite and > 0 [{}]",
                p.unit()
            )));
        }
        if fixed.iter().any(|(q, _)| *q == p) {
            return Err(FreeError::Invalid(format!(
                "`{p}` is listed twice in --fixed"
            )));
        }
        fixed.push((p, v));
    }
    Ok(fixed)
}

/// The logistic function s(x) = 1 / (1 + e^-x), kept inside [1e-12, 1 - 1e-12]: in floating
/// point it rounds to 1 from x = 37 on, which would put phi_m at 1 or phi0 at phi_m.
fn logistic(x: f64) -> f64 {
    (1.0 / (1.0 + (-x).exp())).clamp(1e-12, 1.0 - 1e-12)
}

/// The map between the optimiser's unconstrained x and the free parameters' values (module
/// documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Transform {
    /// The free parameters, in the order of x.
    pub free: Vec<FitParameter>,
    /// The starting case: the fixed parameters' values and the scale of the logarithmic ones.
    pub start: Params,
}

impl Transform {
    /// The transform of `free` around the starting case `start`.
    pub fn new(free: Vec<FitParameter>, start: Params) -> Self {
        Self { free, start }
    }

    fn index(&self, p: FitParameter) -> Option<usize> {
        self.free.iter().position(|&q| q == p)
    }

    /// Lower bound of phi_m.
    fn phi_m_floor(&self) -> f64 {
        if self.index(FitParameter::Phi0).is_some() {
            // Twice phi0's floor: phi0 - PHI0_MIN < phi_m - PHI0_MIN stays resolvable in
            // floating point however close the logistic functions come to their limits.
            2.0 * PHI0_MIN
        } else {
            self.start.phi0
        }
    }

    /// x of the starting case (every logarithmic one is 0).
    pub fn start_x(&self) -> Vec<f64> {
        let logit = |v: f64, lo: f64, hi: f64| {
            let s = ((v - lo) / (hi - lo)).clamp(1e-12, 1.0 - 1e-12);
            (s / (1.0 - s)).ln()
        };
        self.free
            .iter()
            .map(|&p| match p {
                FitParameter::PhiM => logit(self.start.phi_m, self.phi_m_floor(), 1.0),
                FitParameter::Phi0 => logit(self.start.phi0, PHI0_MIN, self.start.phi_m),
                _ => 0.0,
            })
            .collect()
    }

    /// The case at `x`: the starting case with every free parameter set from x.
    pub fn params(&self, x: &[f64]) -> Params {
        let mut p = self.start.clone();
        if let Some(i) = self.index(FitParameter::PhiM) {
            let lo = self.phi_m_floor();
            p.phi_m = lo + (1.0 - lo) * logistic(x[i]);
        }
        if let Some(i) = self.index(FitParameter::Phi0) {
            p.phi0 = PHI0_MIN + (p.phi_m - PHI0_MIN) * logistic(x[i]);
        }
        for (i, &q) in self.free.iter().enumerate() {
            if !matches!(q, FitParameter::Phi0 | FitParameter::PhiM) {
                q.set(&mut p, q.value(&self.start) * x[i].exp());
            }
        }
        p
    }

    /// D_jl = d(value of free parameter j) / d x_l at `x` (k x k, row-major).
    pub fn derivative(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let k = self.free.len();
        let p = self.params(x);
        let mut d = vec![vec![0.0; k]; k];
        let im = self.index(FitParameter::PhiM);
        if let Some(i) = im {
            let s = logistic(x[i]);
            d[i][i] = (1.0 - self.phi_m_floor()) * s * (1.0 - s);
        }
        if let Some(i) = self.index(FitParameter::Phi0) {
            let s = logistic(x[i]);
            d[i][i] = (p.phi_m - PHI0_MIN) * s * (1.0 - s);
            if let Some(m) = im {
                // phi0 = PHI0_MIN + (phi_m - PHI0_MIN) s(x0): d phi0 / d x_m = s(x0) d phi_m/d x_m.
                d[i][m] = s * d[m][m];
            }
        }
        for (i, &q) in self.free.iter().enumerate() {
            if !matches!(q, FitParameter::Phi0 | FitParameter::PhiM) {
                d[i][i] = q.value(&p);
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_parameters_through_ell_are_refused_naming_ell() {
        for list in ["u,k0", "z_max,l_r", "ell,u", "phi0,k0,z_max"] {
            let e = parse_free(list).unwrap_err();
            assert!(matches!(e, FreeError::Degenerate(..)), "{list}: {e}");
            assert!(e.to_string().contains("ell^2 = 9 z_max U"), "{e}");
        }
        assert_eq!(
            parse_free("phi_m, phi0,u").unwrap(),
            [FitParameter::PhiM, FitParameter::Phi0, FitParameter::U]
        );
        assert!(parse_free("a0")
            .unwrap_err()
            .to_string()
            .contains("not h(t)"));
        assert!(parse_free("phi0,phi0").is_err());
        assert!(parse_free("").is_err());
    }

    #[test]
    fn setting_ell_rescales_l_r_and_one_parameter_moves_ell_by_its_elasticity() {
        let p0 = Params::default();
        let mut p = p0.clone();
        FitParameter::Ell.set(&mut p, 2.0 * FitParameter::Ell.value(&p0));
        assert!((p.l_r / p0.l_r - 2.0).abs() < 1e-14);
        for q in [
            FitParameter::U,
            FitParameter::ZMax,
            FitParameter::LR,
            FitParameter::K0,
        ] {
            let e = 1e-6;
            let mut up = p0.clone();
            let mut down = p0.clone();
            q.set(&mut up, q.value(&p0) * (1.0 + e));
            q.set(&mut down, q.value(&p0) * (1.0 - e));
            let fd = (FitParameter::Ell.value(&up) / FitParameter::Ell.value(&down)).ln()
                / ((1.0 + e) / (1.0 - e)).ln();
            assert!((fd - q.ell_elasticity(&p0)).abs() < 1e-8, "{q}: {fd}");
        }
    }

    #[test]
    fn the_transform_keeps_phi0_below_phi_m_and_its_derivative_is_exact() {
        let t = Transform::new(
            vec![FitParameter::PhiM, FitParameter::Phi0, FitParameter::Ell],
            Params::default(),
        );
        let x0 = t.start_x();
        let p = t.params(&x0);
        assert!((p.phi0 - 0.25).abs() < 1e-12 && (p.phi_m - 0.7).abs() < 1e-12);
        assert_eq!(x0[2], 0.0);
        for x in [[40.0, 40.0, 3.0], [-40.0, 40.0, -3.0], [3.0, -50.0, 0.0]] {
            let p = t.params(&x);
            assert!(
                p.phi0 < p.phi_m && p.phi_m < 1.0 && p.phi0 >= PHI0_MIN,
                "{p:?}"
            );
        }
        let x = [0.3, -0.2, 0.1];
        let d = t.derivative(&x);
        for l in 0..3 {
            let e = 1e-6;
            let (mut a, mut b) = (x, x);
            a[l] += e;
            b[l] -= e;
            for (j, &q) in t.free.iter().enumerate() {
                let fd = (q.value(&t.params(&a)) - q.value(&t.params(&b))) / (2.0 * e);
                assert!((fd - d[j][l]).abs() < 1e-8 * fd.abs().max(1e-3), "{j}{l}");
            }
        }
    }
}
