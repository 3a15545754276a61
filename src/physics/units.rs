//! Natural units (docs/model.md, "Units and the paper's numbers") and their conversion to SI.
//!
//! The paper's "v_g = 1e-5 m/s" is read as the Stokes speed `v_s` of a single colloid, and time is
//! measured in `t_s = H / v_s`: the reading under which the paper's figure text holds.

use serde::Serialize;

/// The unit system every output file states.
pub const UNIT_SYSTEM: &str = "natural units: length H (sample height), velocity v_s (Stokes \
settling speed of one colloid; the paper's 'v_g = 1e-5 m/s'), time t_s = H / v_s";

/// Scales that turn natural units into SI.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Units {
    /// Sample height H \[m\].
    pub length_m: f64,
    /// Stokes speed v_s [m/s].
    pub speed_m_per_s: f64,
    /// t_s = H / v_s \[s\].
    pub time_s: f64,
}

impl Units {
    /// Units for a sample of height `height` \[m\] and Stokes speed `stokes_speed` [m/s].
    pub fn new(height: f64, stokes_speed: f64) -> Self {
        Self {
            length_m: height,
            speed_m_per_s: stokes_speed,
            time_s: height / stokes_speed,
        }
    }

    /// A time in t_s expressed in seconds.
    pub fn seconds(&self, t: f64) -> f64 {
        t * self.time_s
    }

    /// A length in H expressed in metres.
    pub fn metres(&self, z: f64) -> f64 {
        z * self.length_m
    }

    /// A speed in v_s expressed in m/s.
    pub fn metres_per_second(&self, v: f64) -> f64 {
        v * self.speed_m_per_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_sample_settles_in_5000_seconds() {
        // H = 5e-2 m, v_s = 1e-5 m/s: t_s = 5000 s.
        let u = Units::new(5e-2, 1e-5);
        assert!((u.time_s - 5000.0).abs() < 1e-9);
        assert!((u.seconds(2.0) - 10_000.0).abs() < 1e-9);
        assert!((u.metres(0.5) - 0.025).abs() < 1e-15);
        assert!((u.metres_per_second(0.2) - 2e-6).abs() < 1e-18);
    }
}
