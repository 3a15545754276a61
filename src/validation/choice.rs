//! One explicit timestep choice of `validate`, its errors against the reference and its result.

use serde::Serialize;

/// One explicit timestep choice.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", content = "value", rename_all = "lowercase")]
pub enum Choice {
    /// A CFL number.
    Cfl(f64),
    /// A fixed step \[t_s\].
    Dt(f64),
    /// A CFL number of the transport-only rule (without the bed's stability bound).
    #[serde(rename = "cfl-transport")]
    TransportCfl(f64),
}

impl Choice {
    /// "cfl" or "dt".
    pub fn kind(self) -> &'static str {
        match self {
            Choice::Cfl(_) => "cfl",
            Choice::Dt(_) => "dt",
            Choice::TransportCfl(_) => "cfl-transport",
        }
    }

    /// The CFL number or step.
    pub fn value(self) -> f64 {
        match self {
            Choice::Cfl(v) | Choice::Dt(v) | Choice::TransportCfl(v) => v,
        }
    }

    /// The value as printed: Rust's shortest round-trip form, in exponent form outside
    /// [1e-3, 1e6) (a `--dt 1e300` prints as 1e300, not as 301 digits).
    pub fn value_text(self) -> String {
        let v = self.value();
        if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
            format!("{v:e}")
        } else {
            v.to_string()
        }
    }

    /// "kind value", e.g. "cfl 0.5" or "dt 1e-3".
    pub fn label(self) -> String {
        format!("{} {}", self.kind(), self.value_text())
    }
}

/// Errors of one run against a reference at the common output times.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Errors {
    /// Output times compared \[t_s\].
    pub times: Vec<f64>,
    /// |h - h_ref| at each output time \[H\].
    pub h: Vec<f64>,
    /// dz sum |phi - phi_ref| at each output time \[H\].
    pub phi_l1: Vec<f64>,
    /// max |phi - phi_ref| at each output time [-].
    pub phi_max: Vec<f64>,
    /// max over the output times of `h`.
    pub max_h: f64,
    /// max over the output times of `phi_l1`.
    pub max_phi_l1: f64,
    /// max over the output times of `phi_max`.
    pub max_phi_max: f64,
    /// |T_d - T_d_ref| \[t_s\] (None when either has no delay).
    pub delay: Option<f64>,
    /// |speed - speed_ref| of the linear collapse [H/t_s] (None when either has none).
    pub linear_speed: Option<f64>,
    /// `linear_speed` / speed_ref.
    pub linear_speed_rel: Option<f64>,
    /// The run reached every output time of the reference.
    pub complete: bool,
}

/// The result of one explicit choice.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChoiceResult {
    /// The choice.
    pub choice: Choice,
    /// t_end / steps \[t_s\].
    pub mean_step: f64,
    /// Accepted steps.
    pub steps: u64,
    /// Wall time of the integration \[s\].
    pub wall_s: f64,
    /// Every step stayed in 0 <= phi < phi_m and the run reached t_end.
    pub admissible: bool,
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
    /// Its errors against the same-grid reference.
    pub errors: Errors,
    /// admissible, no instability detected and max |h - h_ref| <= tol.
    pub within_tol: bool,
    /// What the instability detector found, if it fired.
    pub instability: Option<crate::integrators::instability::Instability>,
    /// Time reached \[t_s\].
    pub t_reached: f64,
}
