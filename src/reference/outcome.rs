//! One grid's outcome, as a run makes it and as the cache of reference runs answers it.

use serde::Serialize;

/// One grid's outcome.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GridResult {
    /// Cells N.
    pub cells: usize,
    /// Relative tolerance of its run.
    pub rtol: f64,
    /// h at the request's times \[H\].
    pub h: Vec<f64>,
    /// T_d \[t_s\], if reached.
    pub delay_time: Option<f64>,
    /// Accepted steps.
    pub steps: u64,
    /// Wall time of the run \[s\] (of the original run when read from the cache).
    pub wall_s: f64,
    /// Read from the cache.
    pub cached: bool,
}
