//! Physical and grid inputs in SI, with docs/model.md's defaults, and their validation.

use super::scheme::{DelayConvention, GridKind, Limiter, TransportKind};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Every input of one simulation case. Lengths in metres, speeds in m/s, the rest dimensionless.
///
/// Defaults are the paper's simulation section (docs/model.md, "Units and the paper's numbers"); the
/// paper never states `z_max`, so 12 (the kissing number) is our choice.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Initial colloid volume fraction phi0 [-], 0 < phi0 < phi_m.
    pub phi0: f64,
    /// Bond strength U = eps0 / kBT [-], > 0.
    pub u: f64,
    /// Maximum packing fraction phi_m [-], phi0 < phi_m < 1.
    pub phi_m: f64,
    /// Maximum number of bonds per colloid z_max [-], > 0 (not stated by the paper; default 12).
    pub z_max: f64,
    /// Permeability constant k0 [-] of K(phi) = (1 - phi/phi_m)^3 / (k0^2 phi), > 0.
    pub k0: f64,
    /// Sample height H \[m\].
    pub height: f64,
    /// Stokes settling speed of one colloid v_s [m/s] (the paper's "v_g = 1e-5 m/s").
    pub stokes_speed: f64,
    /// Size of the representative elementary volume l_R \[m\].
    pub l_r: f64,
    /// Fit constant a0 [-] of the delay-time law T_d = a0 (1 - phi0/phi_m) tau_d (paper eq. theory_delayt).
    pub a0: f64,
    /// Number of finite-volume cells N [-], >= 16; dz = H / N.
    pub cells: usize,
    /// Transport scheme of the volume-balance fluxes (docs/transport.md).
    pub transport: TransportKind,
    /// Slope limiter of the MUSCL transport (ignored for upwind).
    pub limiter: Limiter,
    /// The grid: fixed cells with a transport scheme, or material cells that move with the gel.
    pub grid: GridKind,
    /// Where T_d is read on the fixed grid: the top cell's phi or the wall value (docs/model.md,
    /// "Observables"); the material grid's top cell is the lid's layer either way. Written out
    /// only when not the default (results.T_d_convention names it in every summary), so that
    /// a record of the default convention reads as before.
    #[serde(skip_serializing_if = "DelayConvention::is_default")]
    pub delay_convention: DelayConvention,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            phi0: 0.25,
            u: 30.0,
            phi_m: 0.7,
            z_max: 12.0,
            k0: 3.0 * std::f64::consts::SQRT_2,
            height: 5e-2,
            stokes_speed: 1e-5,
            l_r: 1.3e-4,
            a0: 2.5,
            cells: 1000,
            transport: TransportKind::default(),
            limiter: Limiter::default(),
            grid: GridKind::default(),
            delay_convention: DelayConvention::default(),
        }
    }
}

/// The physical inputs as the interface names them, declared once (axis order, first
/// outermost): the field, the help of its flag and TOML key, and for a number the help of its
/// sweep flag. `physics_parameters!(m!)` hands the list to `m`, which builds the flags, the
/// configuration keys, the merge and the sweep axes from it; the merge names every field of
/// [`Params`], so a field added there and not here does not compile.
macro_rules! physics_parameters {
    ($m:ident ! $($extra:tt)*) => {
        $m! {
            $($extra)*
            reals {
                phi0: "Initial colloid volume fraction phi0 [-], 1e-4 <= phi0 < phi_m (no gel below 1e-4) [default: 0.25].",
                    "Initial volume fractions phi0 [-], e.g. 0.05:0.55:11.";
                u: "Bond strength U = eps0/kBT [-], > 0 [default: 30].",
                    "Bond strengths U [-], e.g. 5,10,20,30,50.";
                phi_m: "Maximum packing fraction phi_m [-], phi0 < phi_m < 1 [default: 0.7].",
                    "Maximum packing fractions phi_m [-].";
                z_max: "Maximum number of bonds per colloid z_max [-] (not given by the paper) [default: 12].",
                    "Bonds per colloid z_max [-].";
                k0: "Permeability constant k0 [-] of K = (1 - phi/phi_m)^3/(k0^2 phi) [default: 3 sqrt 2].",
                    "Permeability constants k0 [-].";
                height: "Sample height H [m] [default: 0.05].",
                    "Sample heights H [m].";
                stokes_speed: "Stokes settling speed of one colloid v_s [m/s] [default: 1e-5].",
                    "Stokes speeds v_s [m/s].";
                l_r: "Representative-elementary-volume size l_R [m] [default: 1.3e-4].",
                    "REV sizes l_R [m].";
                a0: "Delay-law constant a0 [-] of T_d = a0 (1 - phi0/phi_m) tau_d [default: 2.5].",
                    "Delay-law constants a0 [-].";
            }
            count {
                cells: "Number of cells N [-], >= 16; dz = H/N [default: 1000].",
                    "Cell counts N [-].";
            }
            choices {
                transport: $crate::physics::TransportKind,
                    "Transport of the volume-balance fluxes: `upwind` (the paper's first-order scheme) or `muscl` (limited second-order reconstruction) or `weno5` (fifth-order WENO, the one that converges fastest), docs/transport.md [default: upwind].";
                limiter: $crate::physics::Limiter,
                    "Slope limiter of `--transport muscl` [default: van-leer].";
                grid: $crate::physics::GridKind,
                    "Grid: `fixed` (cells fixed in space, fluxes by `--transport`: the paper's scheme) or `material` (cells of fixed colloid volume whose faces move with the gel, graded toward the lid: no smearing of the interface; IDA and CVODE only), docs/model.md [default: `run` and `fit` take material where it resolves the screening length (N >= 6/zeta) and no explicit solver or transport is named, else fixed; the other commands fixed].";
                delay_convention: $crate::physics::DelayConvention,
                    "Where T_d is read on the fixed grid, for every transport: `top-cell` (the first time the top cell's phi falls to phi0/2, the paper's reading) or `wall` (the wall value extrapolated from the two top cells, phi_top + (phi_top - phi_below)/2); both converge at first order to the same value. On the material grid the top cell is a layer of 0.09 N^-2 H at the lid, so T_d is the wall value under either name, docs/model.md [default: top-cell].";
            }
        }
    };
}
pub(crate) use physics_parameters;

/// One invalid input: its name (as on the command line), its value and what is allowed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("invalid `{name}` = {value}: must be {allowed}")]
pub struct ParamError {
    /// Parameter name, spelled as the TOML key.
    pub name: &'static str,
    /// The rejected value, as given.
    pub value: String,
    /// The allowed range in words.
    pub allowed: String,
}

impl ParamError {
    /// A violation of `name` = `value`, which must be `allowed`. A number is printed as a
    /// person writes it (`1e300`, not 300 digits: [`compact`]).
    pub fn new(name: &'static str, value: impl fmt::Display, allowed: impl Into<String>) -> Self {
        let value = value.to_string();
        let value = match value.parse::<f64>() {
            Ok(x) if value.len() > 12 && !value.contains(['e', 'E']) => compact(x),
            _ => value,
        };
        Self {
            name,
            value,
            allowed: allowed.into(),
        }
    }
}

/// A number as a person writes it: `0.25`, `1e308`, `5e-324` (not 300 digits).
pub fn compact(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e7).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Every violation found in one parameter set (never empty).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct ParamErrors(pub Vec<ParamError>);

impl fmt::Display for ParamErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

/// Smallest grid: below this the top and bottom layers cannot be told apart from the bulk.
pub const MIN_CELLS: usize = 16;

/// Largest grid (about 1 GB of solver workspace): a typo must not exhaust the machine's memory.
pub const MAX_CELLS: usize = 10_000_000;

/// Checks that `value` is finite and strictly positive.
pub(crate) fn check_positive(
    errors: &mut Vec<ParamError>,
    name: &'static str,
    value: f64,
    unit: &str,
) {
    errors.extend(positive(name, value, unit));
}

/// The violation, if `value` is not finite and strictly positive (`unit` after the range).
pub(crate) fn positive(name: &'static str, value: f64, unit: &str) -> Option<ParamError> {
    (!(value.is_finite() && value > 0.0)).then(|| {
        ParamError::new(
            name,
            value,
            format!("finite and > 0 {unit}").trim_end().to_string(),
        )
    })
}

/// The violation, if the relative tolerance `rtol` is not finite with 0 < rtol < 1.
pub(crate) fn relative_tolerance(rtol: f64) -> Option<ParamError> {
    (!(rtol.is_finite() && rtol > 0.0 && rtol < 1.0))
        .then(|| ParamError::new("rtol", rtol, "finite, 0 < rtol < 1"))
}

impl Params {
    /// Checks every input; returns all violations at once.
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut errors = Vec::new();
        if !(self.phi_m.is_finite() && self.phi_m > 0.0 && self.phi_m < 1.0) {
            errors.push(ParamError::new(
                "phi_m",
                self.phi_m,
                "finite, 0 < phi_m < 1",
            ));
        }
        let phi_m_ok = self.phi_m.is_finite() && self.phi_m > 0.0 && self.phi_m < 1.0;
        let upper = if phi_m_ok { self.phi_m } else { 1.0 };
        if !(self.phi0.is_finite() && self.phi0 > 0.0 && self.phi0 < upper) {
            errors.push(ParamError::new(
                "phi0",
                self.phi0,
                format!("finite, 0 < phi0 < phi_m = {upper}"),
            ));
        }
        check_positive(&mut errors, "u", self.u, "");
        check_positive(&mut errors, "z_max", self.z_max, "");
        check_positive(&mut errors, "k0", self.k0, "");
        check_positive(&mut errors, "height", self.height, "[m]");
        check_positive(&mut errors, "stokes_speed", self.stokes_speed, "[m/s]");
        check_positive(&mut errors, "l_r", self.l_r, "[m]");
        check_positive(&mut errors, "a0", self.a0, "");
        if self.cells < MIN_CELLS {
            errors.push(ParamError::new(
                "cells",
                self.cells,
                format!(">= {MIN_CELLS}"),
            ));
        } else if self.cells > MAX_CELLS {
            errors.push(ParamError::new(
                "cells",
                self.cells,
                format!("<= {MAX_CELLS}"),
            ));
        }
        if errors.is_empty() {
            Ok(())
        } else {
            Err(ParamErrors(errors))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_and_valid() {
        let p = Params::default();
        assert!(p.validate().is_ok());
        assert_eq!(p.cells, 1000);
        assert!((p.k0 - 4.242640687119285).abs() < 1e-14);
    }

    #[test]
    fn every_violation_is_named_with_its_value_and_range() {
        let p = Params {
            phi0: 0.8,
            u: f64::NAN,
            k0: -1.0,
            height: f64::INFINITY,
            cells: 4,
            ..Params::default()
        };
        let errs = p.validate().unwrap_err().0;
        let names: Vec<_> = errs.iter().map(|e| e.name).collect();
        assert_eq!(names, ["phi0", "u", "k0", "height", "cells"]);
        assert_eq!(
            errs[0].to_string(),
            "invalid `phi0` = 0.8: must be finite, 0 < phi0 < phi_m = 0.7"
        );
        assert_eq!(errs[1].value, "NaN");
        assert_eq!(
            errs[3].to_string(),
            "invalid `height` = inf: must be finite and > 0 [m]"
        );
    }

    #[test]
    fn grids_too_large_for_memory_and_phi_m_at_one_are_refused() {
        let cases = [
            (
                Params {
                    cells: 20_000_000,
                    ..Params::default()
                },
                "invalid `cells` = 20000000: must be <= 10000000",
            ),
            (
                Params {
                    phi_m: 1.0,
                    ..Params::default()
                },
                "invalid `phi_m` = 1: must be finite, 0 < phi_m < 1",
            ),
        ];
        for (p, message) in cases {
            assert_eq!(p.validate().unwrap_err().0[0].to_string(), message);
        }
    }
}
