//! The continuum model of Torre & de Graaf in one set of units.
//!
//! Inputs arrive in SI ([`params::Params`]); everything below works in the natural units of
//! docs/model.md ("Units and the paper's numbers"): length `H`, velocity `v_s` (the Stokes speed of
//! one colloid) and time `t_s = H / v_s`. [`units::Units`] is the one place that converts.

pub mod closures;
pub mod exact;
pub mod params;
pub mod scales;
pub mod scheme;
pub mod units;

pub use closures::Model;
pub use params::{ParamError, Params};
pub use scales::DerivedScales;
pub use scheme::{DelayConvention, GridKind, Limiter, TransportKind};
pub use units::Units;
