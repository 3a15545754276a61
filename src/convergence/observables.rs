//! The scalars a convergence study follows, read off one [`RunRecord`] (docs/model.md,
//! "Observables"), and the one with a known exact value.

use crate::discretisation::{Column, Grid};
use crate::physics::{DerivedScales, Model, Params};
use crate::simulation::RunRecord;

/// Time of the debris peak \[t_s\]: t = 1 t_s, the convention of the claims table
/// (`reproduction::claims`, "debris-peak"); t_end for shorter runs.
pub const DEBRIS_TIME: f64 = 1.0;
/// The debris peak is looked for within this many screening lengths zeta below the interface
/// (as in the claims table).
pub const DEBRIS_WINDOW: f64 = 5.0;

/// When the debris peak is read in a run to `t_end` \[t_s\]: [`DEBRIS_TIME`] or t_end if earlier.
pub fn debris_time(t_end: f64) -> f64 {
    DEBRIS_TIME.min(t_end)
}

/// Name of the t = 0 boundary-layer integral of the velocity ([`velocity_layer`]).
pub const VELOCITY_LAYER: &str = "v_layer(0)";

/// The units of the followed scalars.
pub const UNITS: [&str; 5] = ["H", "t_s", "H/t_s", "phi0", "H v_s"];

/// One followed scalar.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Observable {
    /// Its name in outputs, e.g. `h(1)`, `T_d`.
    pub name: String,
    /// Its unit, one of [`UNITS`].
    pub unit: &'static str,
    /// The value on this grid (None: not measured, e.g. no linear regime found).
    pub value: Option<f64>,
    /// The exact value, where one is known.
    pub exact: Option<f64>,
}

/// The unit of [`UNITS`] spelled `s`.
pub fn unit_named(s: &str) -> Option<&'static str> {
    UNITS.iter().find(|u| **u == s).copied()
}

/// The output times whose h is followed: every positive output time of the run (h(0) = 1 on
/// every grid says nothing).
pub fn h_name(t: f64) -> String {
    format!("h({t})")
}

/// The boundary-layer integral of the t = 0 velocity, int_0^H (v_c(z, 0) + V_g) dz [H v_s], by
/// the trapezoid rule over the faces, and its exact value from paper eq. v_c_init:
/// V_g int_0^1 cosh((1/2 - z)/zeta)/cosh(1/(2 zeta)) dz = 2 zeta V_g tanh(1/(2 zeta)).
///
/// Why this scalar for a test of known order: the integrand vanishes in the bulk and lives in the
/// two wall layers of width zeta, so the number is decided where the discrete solve makes its
/// error; the face velocities are second order (centred differences of a smooth solution) and
/// so is the trapezoid rule, with error expansions smooth in dz on any grid. A point value would
/// need the same z on every grid (or an interpolation whose error jumps with the position of z
/// between faces); the bulk value -V_g is exact to round-off.
pub fn velocity_layer(params: &Params, cells: usize) -> (f64, f64) {
    let model = Model::new(params);
    let scales = DerivedScales::new(&model);
    let mut column = Column::new(model, cells);
    let phi = column.initial_state();
    let dz = column.grid.dz;
    let discrete = match column.velocity(&phi) {
        Ok(v) => {
            let g: Vec<f64> = v.iter().map(|x| x + scales.V_g).collect();
            let inner: f64 = g[1..g.len() - 1].iter().sum();
            dz * (inner + 0.5 * (g[0] + g[g.len() - 1]))
        }
        Err(_) => f64::NAN,
    };
    let z = scales.zeta;
    let exact = 2.0 * z * scales.V_g * (0.5 / z).tanh();
    (discrete, exact)
}

/// Largest phi/phi0 within [`DEBRIS_WINDOW`] zeta below the interface at `t` (the debris
/// maximum on top of the settling bulk, paper Fig. 2a), from the snapshot at `t`: its material
/// cells (centres in the window) on the material grid, else its cells.
pub fn debris_peak(record: &RunRecord, t: f64) -> Option<f64> {
    let s = record
        .trajectory
        .snapshots
        .iter()
        .find(|s| (s.t - t).abs() <= 1e-12 * t.max(1.0))?;
    let phi0 = record.model.phi0;
    let h = s.interface_height(phi0);
    let lo = h - DEBRIS_WINDOW * record.derived.zeta;
    if let Some(m) = &s.material {
        return m
            .faces
            .windows(2)
            .zip(&m.phi)
            .filter(|(f, _)| (lo..=h).contains(&(0.5 * (f[0] + f[1]))))
            .map(|(_, &p)| p / phi0)
            .reduce(f64::max);
    }
    let n = s.phi.len();
    let grid = Grid::new(n);
    (0..n)
        .filter(|&k| {
            let z = grid.centre(k);
            z <= h && z >= lo
        })
        .map(|k| s.phi[k] / phi0)
        .reduce(f64::max)
}

/// Every followed scalar of one run, in a fixed order: h at the positive output times, T_d, the
/// linear-collapse speed and end, h(t_end), the debris peak at [`debris_time`], and the t = 0
/// velocity layer. A run that failed gives no values (a partial run's h(t) may be fine, but its
/// regimes are not, and a study must not mix them): the grid is reported as failed instead.
pub fn measure(record: &RunRecord) -> Vec<Observable> {
    let ok = record.failure.is_none() && !record.stopped;
    let keep = |v: Option<f64>| v.filter(|_| ok);
    let phi0 = record.model.phi0;
    let mut out = Vec::new();
    for t in record.config.plan().times() {
        if *t <= 0.0 {
            continue;
        }
        let h = record
            .trajectory
            .snapshots
            .iter()
            .find(|s| (s.t - t).abs() <= 1e-12 * t.max(1.0))
            .map(|s| s.interface_height(phi0));
        out.push(Observable {
            name: h_name(*t),
            unit: "H",
            value: keep(h),
            exact: None,
        });
    }
    let linear = record.linear;
    let scalar = |name: &str, unit, value| Observable {
        name: name.to_string(),
        unit,
        value: keep(value),
        exact: None,
    };
    out.push(scalar("T_d", "t_s", record.trajectory.delay_time));
    out.push(scalar("linear_speed", "H/t_s", linear.map(|l| l.speed)));
    out.push(scalar("linear_end", "t_s", linear.map(|l| l.end)));
    out.push(scalar(
        "h(t_end)",
        "H",
        (record.trajectory.t_last() >= record.config.t_end).then(|| record.trajectory.h_last()),
    ));
    let t_debris = debris_time(record.config.t_end);
    out.push(scalar(
        &format!("debris_peak({t_debris})"),
        "phi0",
        debris_peak(record, t_debris),
    ));
    let (v, exact) = velocity_layer(&record.config.params, record.config.params.cells);
    out.push(Observable {
        name: VELOCITY_LAYER.to_string(),
        unit: "H v_s",
        value: Some(v).filter(|x| x.is_finite()),
        exact: Some(exact),
    });
    out
}
