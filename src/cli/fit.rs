//! `gelcollapse fit`: fits the model to a measured interface height h(t) by
//! Levenberg-Marquardt with CVODES sensitivities (src/fitting/). This file only reads the
//! flags, refuses bad input (exit 2) and prints the report.
//!
//! Freeing two parameters that enter h(t) only through the stress length ell (two of U, z_max,
//! l_R, k0, or one of them with ell) is refused with exit 2 before any run, naming ell: no
//! arbitrary split between them is ever printed.
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::args::{FolderArgs, PhysicsArgs};
use super::config::{resolve_params, ConfigFile};
use super::CliError;
use crate::fitting::{self, output::DataSource, DataUnits, FitError, FitSettings};
use crate::physics::params::relative_tolerance;
use clap::Args;
use std::path::PathBuf;

/// Flags of `gelcollapse fit`.
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
#[command(mut_arg("out", |a| a.help("Output folder [default: results/fit_phi0-<phi0>_U-<U>_N-<cells>]")))]
pub struct FitArgs {
    /// Physical inputs: the fixed parameters' values and the free ones' starting values.
    #[command(flatten)]
    pub physics: PhysicsArgs,
    /// CSV with a header naming the columns t and h, optionally sigma (other columns ignored).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Units of the data: `si` (t [s], h and sigma [m]) or `natural` (t [t_s], h [H])
    /// [default: si].
    #[arg(long, value_enum)]
    pub data_units: Option<DataUnits>,
    /// Parameters to fit, comma-separated: phi0, phi_m, ell [H], v_s [m/s], or one of u,
    /// z_max, l_r [m], k0 in place of ell (they enter h(t) only through ell).
    #[arg(long)]
    pub free: Option<String>,
    /// Parameters held at given values, NAME=VALUE,... (units as in --free; e.g. ell=0.03).
    #[arg(long)]
    pub fixed: Option<String>,
    /// CVODES relative tolerance of each model run [default: 1e-7].
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// Most model runs per (free parameter + 1) [default: 10].
    #[arg(long)]
    pub patience: Option<usize>,
    /// Output folder, overwrite and configuration file.
    #[command(flatten)]
    pub folder: FolderArgs,
}

/// A fit request with every flag checked (not yet its data): what [`execute`] runs, and the
/// Python bindings' `fit()`.
#[derive(Clone, Debug)]
pub struct FitRequest {
    /// The case: fixed values and the free parameters' starting values.
    pub params: crate::physics::Params,
    /// The parameters to fit.
    pub free: Vec<fitting::FitParameter>,
    /// Tolerances and patience.
    pub settings: FitSettings,
    /// The data's units.
    pub units: DataUnits,
}

/// Checks every flag but `--data`, naming every problem at once; `file` is the `--config`
/// file's content.
pub fn resolve(args: &FitArgs, file: &ConfigFile) -> Result<FitRequest, Vec<String>> {
    let mut params = resolve_params(&args.physics, file);
    params.grid = super::default_grid::choose(&args.physics, file, None).grid;
    let mut errors: Vec<String> = Vec::new();
    let free = match args.free.as_deref() {
        None => {
            errors.push(
                "--free is required: the parameters to fit, e.g. --free phi0,phi_m,ell".into(),
            );
            Vec::new()
        }
        Some(list) => fitting::parse_free(list).unwrap_or_else(|e| {
            errors.push(e.to_string());
            Vec::new()
        }),
    };
    let fixed = fitting::parse_fixed(args.fixed.as_deref().unwrap_or("")).unwrap_or_else(|e| {
        errors.push(e.to_string());
        Vec::new()
    });
    for (q, _) in &fixed {
        if free.contains(q) {
            errors.push(format!("`{q}` is both free and fixed"));
        }
    }
    // A free U, z_max, l_R or k0 moves ell: ell cannot be held fixed beside it.
    if let Some(q) = free.iter().find(|q| q.through_ell()) {
        if fixed.iter().any(|(p, _)| *p == fitting::FitParameter::Ell) {
            errors.push(format!(
                "`ell` cannot be fixed while `{q}` is free: {q} enters h(t) only through ell \
                 (docs/model.md), so fitting it moves ell"
            ));
        }
    }
    // ell is set last: it rescales l_R with the other inputs as fixed.
    let mut ordered = fixed.clone();
    ordered.sort_by_key(|(q, _)| *q == fitting::FitParameter::Ell);
    for (q, v) in ordered {
        q.set(&mut params, v);
    }
    if let Err(e) = params.check() {
        // A fixed ell sets l_R: its errors are the fixed ell's (unless l_R is fixed too).
        let ell = fixed.iter().find(|(q, _)| *q == fitting::FitParameter::Ell);
        let l_r_fixed = fixed.iter().any(|(q, _)| *q == fitting::FitParameter::LR);
        for pe in e.0 {
            match ell {
                Some((_, v)) if pe.name == "l_r" && !l_r_fixed => errors.push(format!(
                    "invalid `ell` = {} (--fixed; ell sets l_r, here to {}): must be {}",
                    crate::physics::scales::compact(*v),
                    pe.value,
                    pe.allowed
                )),
                _ => errors.push(pe.to_string()),
            }
        }
    }
    let rtol = args.rtol.unwrap_or(FitSettings::default().rtol);
    errors.extend(relative_tolerance(rtol).map(|e| e.to_string()));
    let patience = args.patience.unwrap_or(FitSettings::default().patience);
    if patience == 0 {
        errors.push("invalid `patience` = 0: must be >= 1".into());
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    Ok(FitRequest {
        params,
        free,
        settings: FitSettings {
            rtol,
            patience,
            ..FitSettings::default()
        },
        units: args.data_units.unwrap_or_default(),
    })
}

/// The exit a failed fit ends with: bad input 2, anything else 1.
pub fn fit_error(e: FitError) -> CliError {
    match e {
        FitError::Invalid(m) => CliError::Input(m),
        FitError::Start(m) => CliError::Failed(format!("fit failed: {m}")),
        FitError::Cancelled => CliError::Failed("fit cancelled".into()),
    }
}

/// Runs the command.
pub fn execute(args: &FitArgs) -> Result<(), CliError> {
    let file = args.folder.config_file()?;
    let request = resolve(args, &file);
    let Some(path) = &args.data else {
        let mut errors = request.err().unwrap_or_default();
        errors.push("--data is required: a CSV with columns t and h (optionally sigma)".into());
        return Err(CliError::Input(errors.join("\n")));
    };
    let FitRequest {
        params,
        free,
        settings,
        units,
    } = request.map_err(|e| CliError::Input(e.join("\n")))?;
    let case_units = crate::physics::Units::new(params.height, params.stokes_speed);
    let data = fitting::data::load(path, units, &case_units)
        .map_err(|e| CliError::Input(e.to_string()))?;
    if data.len() <= free.len() {
        return Err(CliError::Input(format!(
            "invalid data {}: {} data points for {} free parameters: a fit needs more points \
             than free parameters",
            path.display(),
            data.len(),
            free.len()
        )));
    }
    let out = args.folder.out_or_default(file.out.clone(), "fit", &params);
    let _lock = super::folder::lock(&out, "fit")?;
    let folder = out.clone();
    super::announce_signals(move |name| {
        format!(
            "fit interrupted by {name}: nothing of it was written to {} (a fit writes its \
             outputs when it ends); run the same command again to fit from the start",
            folder.display()
        )
    });
    let data_text = crate::io::read::read_text_capped(path, fitting::data::DATA_CAP)
        .map_err(|e| CliError::Input(format!("cannot read {}: {e}", path.display())))?;
    let data_hash = crate::checkpoint::fnv1a(data_text.as_bytes());
    let inputs = (&params, &free, units, &settings, data_hash);
    let claim = super::folder::claim_command(
        &out,
        "fit",
        &inputs,
        args.folder.force,
        &[Some(path.as_path()), args.folder.config.as_deref()]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>(),
    )?;
    if let Some(warning) = crate::sensitivity::unchecked_scheme_warning(&params) {
        crate::warn_line!("{warning}");
    }
    let mut result = fitting::fit(&params, &free, &data, &settings).map_err(fit_error)?;
    let source = DataSource {
        file: path.display().to_string(),
        units,
    };
    let grid = fitting::grid_error::grid_error(&result, &data, &settings, None).map_err(|e| {
        CliError::Failed(format!("the grid-error study of the best fit failed: {e}"))
    })?;
    if let Some(g) = &grid {
        g.add_to(&mut result.warnings);
    }
    let written = fitting::output::write(&result, &data, &source, &settings, grid.as_ref(), &out)
        .map_err(CliError::Failed)?;
    claim.finish(&written)?;
    let summary = fitting::output::json(&result, &data, &source, &settings, grid.as_ref());
    for line in fitting::output::report(&summary, false).lines() {
        crate::say!("{line}");
    }
    for w in &result.warnings {
        crate::warn_line!("warning: {w}");
    }
    crate::say!("results in {}", out.display());
    Ok(())
}
