//! `gelcollapse reproduce`: measures every claim of the paper and writes the claims table.
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::times::parse_values;
use super::CliError;
use crate::discretisation::{Limiter, TransportKind};
use crate::integrators::SolverKind;
use crate::reproduction::{compute_claims, render_markdown, ClaimSettings};
use crate::simulation::SolverSettings;
use clap::Args;
use std::path::PathBuf;

/// Flags of `gelcollapse reproduce`.
#[derive(Debug, Clone, Args)]
#[command(args_override_self = true)]
pub struct ReproduceArgs {
    /// The grids N, coarsest first; the verdicts use the last.
    #[arg(long, default_value = "250,500,1000,2000")]
    pub cells: String,
    /// Transports, one table section each: "upwind", "muscl" or "upwind,muscl".
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "upwind,muscl"
    )]
    pub transports: Vec<TransportKind>,
    /// Also a section on the material grid (`--grid material`, docs/model.md): `--material
    /// false` leaves it out.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub material: bool,
    /// Slope limiter of the MUSCL section.
    #[arg(long, value_enum, default_value = "van-leer")]
    pub limiter: Limiter,
    /// Time integrator of every run.
    #[arg(long, value_enum, default_value = "ida")]
    pub solver: SolverKind,
    /// SUNDIALS relative tolerance.
    #[arg(long, default_value_t = 1e-6, allow_hyphen_values = true)]
    pub rtol: f64,
    /// Where to write the table.
    #[arg(long, default_value = "docs/reproduction.md")]
    pub out: PathBuf,
    /// Runs at once [default: the number of cores].
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// The settings the table's defaults stand for (shared with the test that checks the table).
pub fn settings(
    cells: Vec<usize>,
    transport: (TransportKind, Limiter),
    solver: SolverKind,
    rtol: f64,
    jobs: Option<usize>,
) -> ClaimSettings {
    ClaimSettings {
        cells,
        transport,
        grid: crate::physics::GridKind::Fixed,
        solver: SolverSettings {
            kind: solver,
            rtol,
            ..SolverSettings::default()
        },
        jobs: jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// Runs the command.
pub fn execute(args: &ReproduceArgs) -> Result<(), CliError> {
    // Every bad field at once (only the first was reported).
    let mut errors = Vec::new();
    let cells: Vec<usize> = match parse_values("cells", &args.cells) {
        Ok(values) => values
            .into_iter()
            .filter_map(|x| {
                let max = crate::physics::params::MAX_CELLS as f64;
                if x.fract() == 0.0 && (16.0..=max).contains(&x) {
                    Some(x as usize)
                } else {
                    errors.push(format!(
                        "invalid `cells` = {x}: must be a whole number, 16 <= cells <= {max}"
                    ));
                    None
                }
            })
            .collect(),
        Err(e) => {
            errors.push(e);
            Vec::new()
        }
    };
    super::figures::check_rtol_and_jobs(errors, args.rtol, args.jobs)?;
    // One section per transport on the fixed grid, then the material grid's.
    let mut transports = args.transports.clone();
    transports.dedup();
    let mut all: Vec<ClaimSettings> = transports
        .into_iter()
        .map(|kind| {
            settings(
                cells.clone(),
                (kind, args.limiter),
                args.solver,
                args.rtol,
                args.jobs,
            )
        })
        .collect();
    if args.material {
        let mut s = settings(
            cells.clone(),
            (TransportKind::Upwind, args.limiter),
            args.solver,
            args.rtol,
            args.jobs,
        );
        s.grid = crate::physics::GridKind::Material;
        all.push(s);
    }
    let mut sections = Vec::new();
    for s in all {
        crate::say!("{}:", s.transport_label());
        let claims = compute_claims(&s).map_err(|e| CliError::Failed(e.to_string()))?;
        for c in &claims {
            crate::say!(
                "  {:32} {:40} {}",
                c.id,
                c.verdict,
                c.values.values().cloned().collect::<Vec<_>>().join("  ")
            );
        }
        sections.push((s, claims));
    }
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Failed(format!("cannot create {}: {e}", dir.display())))?;
    }
    crate::io::atomic::write_atomic(&args.out, render_markdown(&sections).as_bytes())
        .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", args.out.display())))?;
    crate::say!("claims table in {}", args.out.display());
    Ok(())
}
