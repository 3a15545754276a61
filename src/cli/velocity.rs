//! `gelcollapse velocity`: the discrete t = 0 velocity beside the exact solution (paper eq.
//! v_c_init), and its maximum error relative to V_g.

use super::args::VelocityArgs;
use super::config::resolve_params;
use super::CliError;
use crate::discretisation::Column;
use crate::io::{chart, run_plots, tables};
use crate::physics::{exact::initial_velocity, DerivedScales, Model};

/// Runs the command.
pub fn execute(args: &VelocityArgs) -> Result<(), CliError> {
    let file = args.folder.config_file()?;
    let params = resolve_params(&args.physics, &file);
    params.check().map_err(|e| CliError::Input(e.to_string()))?;
    let out = args
        .folder
        .out_or_default(file.out.clone(), "velocity", &params);
    let _lock = super::folder::lock(&out, "velocity")?;
    let claim = super::folder::claim_command(
        &out,
        "velocity",
        &params,
        args.folder.force,
        args.folder.config.as_deref().as_slice(),
    )?;
    let model = Model::new(&params);
    let scales = DerivedScales::new(&model);
    let mut column = Column::new(model, params.cells);
    let phi = column.initial_state();
    let v = column
        .velocity(&phi)
        .map_err(|e| CliError::Failed(e.to_string()))?
        .to_vec();
    let z: Vec<f64> = (0..=params.cells).map(|i| column.grid.face(i)).collect();
    let exact: Vec<f64> = z.iter().map(|&zi| initial_velocity(&scales, zi)).collect();
    let max_err = v
        .iter()
        .zip(&exact)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, |m: f64, e| {
            if e.is_nan() || m.is_nan() {
                f64::NAN
            } else {
                m.max(e)
            }
        });
    let csv = out.join("velocity_t0.csv");
    tables::write_columns(&csv, &["z", "v_c", "v_exact"], &[&z, &v, &exact])
        .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", csv.display())))?;
    let png = out.join("velocity_t0.png");
    chart::render(&run_plots::velocity_chart(&z, &v, &exact), &png)
        .map_err(|e| CliError::Failed(e.to_string()))?;
    let svg = png.with_extension("svg");
    claim.finish(&[csv, png, svg])?;
    crate::say!(
        "t = 0 velocity, N = {}: max |v_c - v_exact| / V_g = {:.3e} (zeta = {:.5} H, V_g = {:.5} v_s)",
        params.cells,
        max_err / scales.V_g,
        scales.zeta,
        scales.V_g
    );
    crate::say!("results in {}", out.display());
    Ok(())
}
