//! `summary.json`: what produced a run (version, every resolved input) and what it measured.

use super::atomic::write_atomic;
use crate::observables::scaled_height;
use crate::physics::units::{Units, UNIT_SYSTEM};
use crate::physics::DelayConvention;
use crate::simulation::RunRecord;
use serde_json::{json, Value};
use std::io;
use std::path::Path;

/// The delay-time convention printed with every T_d read from the top cell (the default on
/// the fixed grid, every transport).
pub const DELAY_CONVENTION: &str = "T_d (convention top-cell): first time the top cell's phi falls to phi0/2 (h < H), located as a root inside the step";

/// The delay-time convention printed with every T_d read from the wall extrapolation.
pub const DELAY_CONVENTION_WALL: &str = "T_d (convention wall): first time the wall value of phi, extrapolated linearly from the two top cells, falls to phi0/2, located as a root inside the step";

/// The delay-time convention of a fixed-grid run in `convention`
/// ([`crate::discretisation::column::delay_indicator`]), the same for every transport.
pub fn delay_convention(convention: DelayConvention) -> &'static str {
    match convention {
        DelayConvention::TopCell => DELAY_CONVENTION,
        DelayConvention::Wall => DELAY_CONVENTION_WALL,
    }
}

/// The delay-time convention of the material grid ([`crate::discretisation::material`]): its
/// top cell is the lid's layer, so T_d is the wall value whichever convention is named.
pub const DELAY_CONVENTION_MATERIAL: &str = "T_d (convention wall, material grid): first time the top material cell (a layer of about 0.09 N^-2 H at the lid: phi at the lid) falls to phi0/2, located as a root inside the step";

/// The delay-time convention of a run with parameters `p`: the material grid's, or the fixed
/// grid's `delay_convention`.
pub fn delay_convention_of(p: &crate::physics::Params) -> &'static str {
    match p.grid {
        crate::physics::GridKind::Material => DELAY_CONVENTION_MATERIAL,
        crate::physics::GridKind::Fixed => delay_convention(p.delay_convention),
    }
}

/// The short name of the delay convention of a run with parameters `p`, for legends and
/// tables: `top-cell`, `wall`, or `wall (material grid)`.
pub fn delay_convention_name(p: &crate::physics::Params) -> &'static str {
    match (p.grid, p.delay_convention) {
        (crate::physics::GridKind::Material, _) => "wall (material grid)",
        (crate::physics::GridKind::Fixed, c) => c.name(),
    }
}

/// The grid of a run with parameters `p`, as summary.json states it.
pub fn grid_description(p: &crate::physics::Params) -> Value {
    use crate::discretisation::material::{graded_faces, DEFAULT_GRADING, LID_LAYER};
    match p.grid {
        crate::physics::GridKind::Fixed => json!({
            "kind": "fixed",
            "cells": p.cells,
            "dz": 1.0 / p.cells as f64,
            "transport": p.transport_scheme().label(),
        }),
        crate::physics::GridKind::Material => {
            let z = graded_faces(p.cells, DEFAULT_GRADING);
            json!({
                "kind": "material",
                "cells": p.cells,
                "initial_faces": format!(
                    "z_i = 1 - sigma^{} (sigma + {LID_LAYER})/(1 + {LID_LAYER}), sigma = 1 - i/N [H]",
                    DEFAULT_GRADING - 1.0
                ),
                "initial_top_cell": z[p.cells] - z[p.cells - 1],
                "initial_bottom_cell": z[1],
                "outputs": "profiles.csv and velocity.csv resampled conservatively to N uniform cells; the material cells themselves in material_cells.csv",
            })
        }
    }
}

/// The program's version string.
pub fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// The git commit of a checkout build ("-dirty" with uncommitted changes), if known.
pub fn git_commit() -> Option<&'static str> {
    Some(env!("GELCOLLAPSE_GIT_COMMIT")).filter(|c| !c.is_empty())
}

/// The identity of a run: a hash of every resolved input (parameters, grid, end time, output
/// times, solver settings), written into summary.json, the folder's manifest and compared
/// before a folder is reused (a run differing only in `--times` is another run).
pub fn run_id(config: &crate::simulation::RunConfig) -> String {
    let text = serde_json::to_string(config).unwrap_or_default();
    format!("{:016x}", fnv1a(text.as_bytes()))
}

/// FNV-1a, 64 bit: the run id here, the checksum of a checkpoint.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h = Fnv1a::new();
    h.update(bytes);
    h.finish()
}

/// [`fnv1a`] of bytes given in pieces (a file streamed rather than read whole).
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a(u64);

impl Fnv1a {
    /// The hash of nothing yet.
    pub fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    /// Adds `bytes`.
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The hash of everything added.
    pub fn finish(self) -> u64 {
        self.0
    }
}

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

/// `fields` (a JSON object) with the provenance every JSON output of a case on `params` starts
/// with: the program, its version and commit, the SUNDIALS version and the unit system.
pub fn with_provenance(params: &crate::physics::Params, mut fields: Value) -> Value {
    let provenance = json!({
        "program": "gelcollapse",
        "version": version(),
        "git_commit": git_commit(),
        "sundials_version": crate::sundials::version::version(),
        "unit_system": UNIT_SYSTEM,
        "units_si": Units::new(params.height, params.stokes_speed),
    });
    if let (Some(fields), Value::Object(provenance)) = (fields.as_object_mut(), provenance) {
        fields.extend(provenance);
    }
    fields
}

/// The summary of a run as JSON (natural units; the unit system is stated in the file).
pub fn summary(record: &RunRecord) -> Value {
    let p = &record.config.params;
    let d = &record.derived;
    let t = &record.trajectory;
    let h_final = t.h_last();
    let linear = record.linear.map(|l| {
        json!({
            "speed": l.speed,
            "speed_over_V_g": l.speed / d.V_g,
            "start": l.start,
            "end": l.end,
            "max_residual": l.max_residual,
            "tolerance": crate::simulation::LINEAR_REGIME_TOLERANCE,
        })
    });
    with_provenance(
        p,
        json!({
            "params": p,
            "grid": grid_description(p),
            "run": {
                "id": run_id(&record.config),
                "config": &record.config,
                "t_end": record.config.t_end,
                "output_times": t.snapshots.iter().map(|s| s.t).collect::<Vec<_>>(),
                "solver_settings": &record.config.solver,
            },
            "derived": d,
            "results": {
                "status": if record.failure.is_some() {
                    "failed"
                } else if record.stopped {
                    "interrupted"
                } else {
                    "completed"
                },
                "error": record.failure.as_ref().map(|f| f.to_string()),
                "t_reached": t.t_last(),
                "T_d": t.delay_time,
                "T_d_convention": delay_convention_of(p),
                "T_d_over_theory": t.delay_time.map(|td| td / d.T_d_theory),
                "h_final": h_final,
                // h at run.output_times [H] (every step's h is in interface.csv).
                "h_at_output_times": t
                    .snapshots
                    .iter()
                    .map(|s| s.interface_height(p.phi0))
                    .collect::<Vec<_>>(),
                "h_final_scaled": scaled_height(h_final, d.h_inf),
                "mass_error": record.mass_error,
                "max_mass_error": t.max_mass_error,
                "phi_min": t.phi_range.0,
                "phi_max": t.phi_range.1,
                "linear_speed": record.linear.map(|l| l.speed),
                "linear_regime": linear,
                "regimes": {
                    "delay": {"end": t.delay_time},
                    "linear_collapse": linear_summary(record),
                    "compaction": record.compaction,
                },
            },
            "solver": &record.stats,
        }),
    )
}

fn linear_summary(record: &RunRecord) -> Value {
    match record.linear {
        Some(l) => json!({"start": l.start, "end": l.end, "speed": l.speed}),
        None => Value::Null,
    }
}

/// Writes `summary.json` atomically.
pub fn write_summary(record: &RunRecord, path: &Path) -> io::Result<()> {
    write_summary_value(&summary(record), path)
}

/// Writes a summary (e.g. [`summary`] with fields added) atomically.
pub fn write_summary_value(value: &Value, path: &Path) -> io::Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(io::Error::other)?;
    write_atomic(path, format!("{text}\n").as_bytes())
}
