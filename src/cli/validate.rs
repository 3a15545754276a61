//! `gelcollapse validate`: the explicit solver's timestep choices against a SUNDIALS reference
//! (IDA, or CVODE for WENO5; [`crate::validation`]).

use super::args::{RunArgs, SolverArgs, ToleranceArgs, ValidateArgs};
use super::config::{default_folder, resolve_run};
use super::times::parse_values;
use super::CliError;
use crate::integrators::SolverKind;
use crate::physics::params::{positive, relative_tolerance};
use crate::validation::{report, validate, ValidationConfig};

/// The validated inputs and output folder of a `validate` command line.
pub fn resolve(args: &ValidateArgs) -> Result<(ValidationConfig, std::path::PathBuf), CliError> {
    let run_args = RunArgs {
        case: args.case.clone(),
        integrator: SolverArgs {
            tolerances: ToleranceArgs {
                max_steps: args.tolerances.max_steps,
                ..ToleranceArgs::default()
            },
            // The case's solver is not run (the reference and the explicit runs set their own).
            solver: Some(SolverKind::Cvode),
            ..SolverArgs::default()
        },
        out: args.folder.out.clone(),
        config: args.folder.config.clone(),
        ..RunArgs::default()
    };
    let (case, _) = resolve_run(&run_args)?;
    if case.params.grid == crate::physics::GridKind::Material {
        return Err(CliError::Input(
            "invalid `grid` = material: validate judges the explicit scheme, which runs on the \
             fixed grid, against a reference on that same grid (the time error alone); for the \
             continuum, compare the explicit run with `gelcollapse compare --grid material`"
                .into(),
        ));
    }
    let mut cfg = ValidationConfig::new(case);
    // validation.json records the case: name the backend its reference runs on.
    cfg.case.solver.kind = cfg.reference_solver();
    let list = |name: &str, spec: &Option<String>, lo_excl: f64, hi: f64, unit: &str| {
        spec.as_ref()
            .map(|s| {
                let v = parse_values(name, s).map_err(CliError::Input)?;
                match v.iter().find(|&&x| !(x > lo_excl && x <= hi)) {
                    Some(x) => Err(CliError::Input(format!(
                        "invalid `{name}` = {x}: must be {lo_excl} < {name} <= {hi}{unit}"
                    ))),
                    None => Ok(v),
                }
            })
            .transpose()
    };
    let cfls = list("cfl", &args.cfl, 0.0, 1.0, "")?;
    let dts = list("dt", &args.dt, 0.0, f64::MAX, " [t_s]")?;
    if let Some(t) = list("cfl-transport", &args.cfl_transport, 0.0, 1.0, "")? {
        cfg.transport_cfls = t;
    }
    match (cfls, dts) {
        (Some(c), Some(d)) => {
            cfg.cfls = c;
            cfg.dts = d;
        }
        (Some(c), None) => cfg.cfls = c,
        (None, Some(d)) => {
            cfg.cfls.clear();
            cfg.dts = d;
        }
        (None, None) => {}
    }
    if let Some(r) = args.tolerances.rtol {
        if let Some(e) = relative_tolerance(r) {
            return Err(CliError::Input(e.to_string()));
        }
        cfg.ref_rtol = r;
    }
    if let Some(a) = args.tolerances.atol {
        if let Some(e) = positive("atol", a, "") {
            return Err(CliError::Input(e.to_string()));
        }
        cfg.ref_atol = a;
    }
    if let Some(t) = args.tol {
        if let Some(e) = positive("tol", t, "[H]") {
            return Err(CliError::Input(e.to_string()));
        }
        cfg.tol = t;
    }
    cfg.spatial = !args.no_spatial;
    // Every explicit run must fit the step budget (`validate --cfl 1e-300` hung).
    let choices = cfg
        .cfls
        .iter()
        .map(|&c| crate::validation::Choice::Cfl(c))
        .chain(cfg.dts.iter().map(|&d| crate::validation::Choice::Dt(d)));
    let errors: Vec<String> = choices
        .filter_map(|c| cfg.explicit_config(c).validate().err())
        .map(|e| e.to_string())
        .collect();
    if !errors.is_empty() {
        return Err(CliError::Input(errors.join("\n")));
    }
    let out = args
        .folder
        .out
        .clone()
        .unwrap_or_else(|| default_folder("validate", &cfg.case.params));
    Ok((cfg, out))
}

/// Runs the command.
pub fn execute(args: &ValidateArgs) -> Result<(), CliError> {
    let (cfg, out) = resolve(args)?;
    let _lock = super::folder::lock(&out, "validate")?;
    let claim = super::folder::claim_command(
        &out,
        "validate",
        &cfg,
        args.folder.force,
        args.folder.config.as_deref().as_slice(),
    )?;
    // The explicit step never exceeds the spacing of the output times (it lands on each):
    // say so, rather than let a table name a step that was not used.
    let times = cfg.case.plan();
    let gap = times
        .times()
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(0.0, f64::max);
    for &dt in cfg.dts.iter().filter(|&&dt| dt > gap) {
        let gap = format!("{gap:.4e}");
        crate::warn_line!(
            "warning: --dt {} exceeds the largest spacing of the output times ({gap} t_s): the \
             explicit solver lands on every output time, so the step it takes is at most {gap} \
             t_s, not {}",
            crate::physics::scales::compact(dt),
            crate::physics::scales::compact(dt)
        );
    }
    let p = &cfg.case.params;
    crate::say!(
        "gelcollapse {} validate: phi0 = {}, U = {}, N = {}, t_end = {} t_s, {} explicit runs",
        crate::io::summary::version(),
        p.phi0,
        p.u,
        p.cells,
        cfg.case.t_end,
        cfg.cfls.len() + cfg.dts.len() + cfg.transport_cfls.len()
    );
    let v = validate(&cfg, |line| crate::say!("  {line}"));
    super::console::out_text(&report::table(&v));
    let written = report::write_all(&v, &out).map_err(CliError::Failed)?;
    claim.finish(&written)?;
    crate::say!("results in {} ({} files)", out.display(), written.len());
    if v.reference.failure.is_some() {
        return Err(CliError::Failed(format!(
            "the {} reference failed: {}",
            v.reference.solver.to_uppercase(),
            v.reference.failure.as_deref().unwrap_or("")
        )));
    }
    Ok(())
}
