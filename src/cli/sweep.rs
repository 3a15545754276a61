//! `gelcollapse sweep` and `gelcollapse merge`.

use super::args::{CaseArgs, MergeArgs, RunArgs, SweepArgs};
use super::config::{resolve_run_with, ConfigFile};
use super::times::parse_values;
use super::CliError;
use crate::sweep::grid::set_parameter;
use crate::sweep::runner::{SweepError, SweepOptions};
use crate::sweep::{merge, run_sweep, Shard, SweepAxis, SweepGrid};
use std::path::PathBuf;

impl From<SweepError> for CliError {
    fn from(e: SweepError) -> Self {
        match e {
            SweepError::Input(m) => CliError::Input(m),
            SweepError::Io(m) => CliError::Failed(m),
        }
    }
}

/// Axis values from a TOML entry: a number, a list of numbers or a "START:STOP:COUNT" string.
fn axis_from_toml(name: &str, value: &toml::Value) -> Result<Vec<f64>, CliError> {
    let number = |v: &toml::Value| match v {
        toml::Value::Float(x) => Ok(*x),
        toml::Value::Integer(i) => Ok(*i as f64),
        other => Err(CliError::Input(format!(
            "invalid `{name}` in sweep config: {other} is not a number"
        ))),
    };
    match value {
        toml::Value::String(spec) => parse_values(name, spec).map_err(CliError::Input),
        toml::Value::Array(items) => items.iter().map(number).collect(),
        single => Ok(vec![number(single)?]),
    }
}

/// The sweep grid and output folder from flags over the TOML file.
pub fn resolve_sweep(args: &SweepArgs) -> Result<(SweepGrid, PathBuf), CliError> {
    let mut table = match &args.config {
        Some(path) => {
            let text = super::config::read_config_text(path)?;
            toml::from_str::<toml::Table>(&text).map_err(|e| {
                CliError::Input(format!(
                    "invalid config {}: {}",
                    path.display(),
                    e.message()
                ))
            })?
        }
        None => toml::Table::new(),
    };
    let mut axes = Vec::new();
    for (name, flag) in args.physics.axis_flags() {
        let values = match (flag, table.remove(name)) {
            (Some(spec), _) => parse_values(name, spec).map_err(CliError::Input)?,
            (None, Some(v)) => axis_from_toml(name, &v)?,
            (None, None) => continue,
        };
        axes.push(SweepAxis {
            name: name.to_string(),
            values,
        });
    }
    let origin = args
        .config
        .as_ref()
        .map_or("(flags)".to_string(), |p| p.display().to_string());
    let file: ConfigFile = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| {
            CliError::Input(format!("invalid config {origin}: {}", e.message()))
        })?;
    let run_args = RunArgs {
        case: CaseArgs {
            physics: args.physics.fixed(),
            t_end: args.t_end,
            times: args.times.clone(),
        },
        integrator: args.integrator.clone(),
        out: args.out.clone(),
        ..RunArgs::default()
    };
    let (mut base, out) = resolve_run_with(
        &run_args,
        ConfigFile {
            out: file.out.clone().or(Some("results/sweep".into())),
            ..file
        },
    )?;
    // One-valued axes are fixed parameters of the base case.
    let mut varied = Vec::new();
    for axis in axes {
        if axis.values.len() == 1 {
            set_parameter(&mut base, &axis.name, axis.values[0])
                .map_err(|e| CliError::Input(e.to_string()))?;
        } else {
            varied.push(axis);
        }
    }
    Ok((SweepGrid { base, axes: varied }, out))
}

/// Most cases a sweep runs at once (`--jobs 100000` hung starting threads); the jobs
/// are also capped at the number of cases.
pub const MAX_JOBS: usize = 1024;

/// On a signal, says what is kept and how to go on, then exits 128 + signal. Every file is
/// written atomically and a case counts as finished only by its summary.json, so the same
/// command continues with the rest.
fn announce_signals(out: &std::path::Path) {
    let out = out.to_path_buf();
    super::announce_signals(move |name| {
        format!(
            "sweep interrupted by {name}: the cases finished so far are kept in {}; run the \
             same command again to continue with the others",
            out.display()
        )
    });
}

/// Runs `gelcollapse sweep`.
pub fn execute(args: &SweepArgs) -> Result<(), CliError> {
    let (grid, out) = resolve_sweep(args)?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(CliError::Input)?,
        None => Shard::ALL,
    };
    let cases = grid.bounded_len().map_err(CliError::Input)?;
    // The largest case's outputs (the output times are shared; cells may be an axis).
    let mut largest = grid.base.clone();
    if let Some(axis) = grid.axes.iter().find(|a| a.name == "cells") {
        let most = axis.values.iter().copied().fold(0.0, f64::max);
        if most.is_finite() && most >= 1.0 && most <= crate::physics::params::MAX_CELLS as f64 {
            largest.params.cells = most as usize;
        }
    }
    super::config::check_output_size(&largest, false, " (per case)")?;
    let mine = (0..cases).filter(|&k| shard.holds(k)).count().max(1);
    let jobs = match args.jobs {
        Some(j) if (1..=MAX_JOBS).contains(&j) => j,
        Some(j) => {
            return Err(CliError::Input(format!(
                "invalid `jobs` = {j}: must be 1 <= jobs <= {MAX_JOBS}"
            )))
        }
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    }
    .min(mine);
    let _lock = super::folder::lock(&out, "sweep")?;
    announce_signals(&out);
    let axes: Vec<String> = grid
        .axes
        .iter()
        .map(|a| format!("{} ({} values)", a.name, a.values.len()))
        .collect();
    crate::say!(
        "sweep of {} cases over {} on {jobs} cores, solver {}{}",
        cases,
        if axes.is_empty() {
            "no axis".to_string()
        } else {
            axes.join(" x ")
        },
        grid.base.solver.kind.name(),
        if shard == Shard::ALL {
            String::new()
        } else {
            format!(", shard {}/{}", shard.index, shard.count)
        }
    );
    let outcome = run_sweep(
        &grid,
        &SweepOptions {
            out: out.clone(),
            shard,
            jobs,
            progress: true,
        },
    )?;
    crate::say!(
        "{} cases: {} run, {} already finished, {} failed; table {}",
        outcome.cases,
        outcome.ran,
        outcome.skipped,
        outcome.failed,
        outcome.table.display()
    );
    Ok(())
}

/// Runs `gelcollapse merge`.
pub fn execute_merge(args: &MergeArgs) -> Result<(), CliError> {
    let out = args.out.clone().unwrap_or_else(|| args.dirs[0].clone());
    let table = merge(&args.dirs, &out)?;
    crate::say!(
        "merged {} folders into {}",
        args.dirs.len(),
        table.display()
    );
    Ok(())
}
