//! Flags of every command, each with its unit.

use crate::discretisation::{Limiter, TransportKind};
use crate::integrators::SolverKind;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Gravitational collapse of attractive colloidal gels (Torre & de Graaf's 1D model).
///
/// Natural units throughout: length H (sample height), velocity v_s (Stokes speed of one
/// colloid, the paper's "v_g = 1e-5 m/s"), time t_s = H / v_s.
#[derive(Debug, Parser)]
#[command(name = "gelcollapse", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate one case and write summary.json, CSV tables and plots.
    Run(RunArgs),
    /// Write the t = 0 velocity profile beside the exact solution (paper eq. v_c_init).
    Velocity(VelocityArgs),
    /// Run a grid of cases in parallel: one row per case in sweep.csv, resumable, shardable.
    Sweep(SweepArgs),
    /// Join the outputs of sweep shards (`sweep --shard I/N`) into one sweep.csv.
    Merge(MergeArgs),
    /// Regenerate the paper's Figs. 1-3 (PNG, SVG and the CSV of each plot's data).
    Figures(super::figures::FiguresArgs),
    /// Measure every claim of the paper and write the claims table (docs/reproduction.md).
    Reproduce(super::reproduce::ReproduceArgs),
    /// Judge explicit timestep choices against an IDA reference, and the grid's spatial error
    /// against the extrapolation of N, 2N, 4N: validation.csv/.json/.png.
    Validate(ValidateArgs),
    /// Continue a run from its checkpoint, into the same outputs.
    Resume(ResumeArgs),
    /// Run one case on a grid sequence: observed orders, extrapolated values and GCIs
    /// (Celik et al. 2008) per observable into converge.csv/.json/.png.
    Converge(super::converge::ConvergeArgs),
}

/// A count such as `--max-steps`, written as the help shows it: `100000000` or `1e8`; a whole
/// number >= 1 (issue 14: `--max-steps 1e8`, the default the help shows, was rejected).
pub fn parse_count(s: &str) -> Result<u64, String> {
    let t = s.trim();
    if let Ok(n) = t.parse::<u64>() {
        return Ok(n); // 0 is reported by the validation, with the other inputs
    }
    match t.parse::<f64>() {
        Ok(x) if x.fract() == 0.0 && (0.0..=1e18).contains(&x) => Ok(x as u64),
        Ok(x) => Err(format!("{x} must be a whole number, 1 <= value <= 1e18")),
        Err(_) => Err(format!("'{t}' is not a whole number")),
    }
}

/// `--cells`: a whole number, 16 <= N <= 1e7, checked here so that `-5` gets the range too.
pub fn parse_cells(s: &str) -> Result<usize, String> {
    let n = parse_count(s.trim()).map_err(|_| {
        format!(
            "must be a whole number, 16 <= cells <= 10000000 (got '{}')",
            s.trim()
        )
    })?;
    usize::try_from(n).map_err(|_| "must be <= 10000000".to_string())
}

/// Physical inputs and the grid (defaults: the paper's simulation section, MODEL.md).
#[derive(Debug, Default, Clone, Args)]
pub struct PhysicsArgs {
    /// Initial colloid volume fraction phi0 [-], 1e-4 <= phi0 < phi_m (no gel below 1e-4)
    /// [default: 0.25].
    #[arg(long, allow_hyphen_values = true)]
    pub phi0: Option<f64>,
    /// Bond strength U = eps0/kBT [-], > 0 [default: 30].
    #[arg(long, allow_hyphen_values = true)]
    pub u: Option<f64>,
    /// Maximum packing fraction phi_m [-], phi0 < phi_m < 1 [default: 0.7].
    #[arg(long, allow_hyphen_values = true)]
    pub phi_m: Option<f64>,
    /// Maximum number of bonds per colloid z_max [-] (not given by the paper) [default: 12].
    #[arg(long, allow_hyphen_values = true)]
    pub z_max: Option<f64>,
    /// Permeability constant k0 [-] of K = (1 - phi/phi_m)^3/(k0^2 phi) [default: 3 sqrt 2].
    #[arg(long, allow_hyphen_values = true)]
    pub k0: Option<f64>,
    /// Sample height H [m] [default: 0.05].
    #[arg(long, allow_hyphen_values = true)]
    pub height: Option<f64>,
    /// Stokes settling speed of one colloid v_s [m/s] [default: 1e-5].
    #[arg(long, allow_hyphen_values = true)]
    pub stokes_speed: Option<f64>,
    /// Representative-elementary-volume size l_R [m] [default: 1.3e-4].
    #[arg(long, allow_hyphen_values = true)]
    pub l_r: Option<f64>,
    /// Delay-law constant a0 [-] of T_d = a0 (1 - phi0/phi_m) tau_d [default: 2.5].
    #[arg(long, allow_hyphen_values = true)]
    pub a0: Option<f64>,
    /// Number of cells N [-], >= 16; dz = H/N [default: 1000].
    #[arg(long, value_parser = parse_cells, allow_hyphen_values = true)]
    pub cells: Option<usize>,
    /// Transport of the volume-balance fluxes: `upwind` (the paper's first-order scheme) or
    /// `muscl` (limited second-order reconstruction, docs/transport.md) [default: upwind].
    #[arg(long, value_enum)]
    pub transport: Option<TransportKind>,
    /// Slope limiter of `--transport muscl` [default: van-leer].
    #[arg(long, value_enum)]
    pub limiter: Option<Limiter>,
}

/// Flags of `gelcollapse run` (a repeated flag: the last one wins).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
pub struct RunArgs {
    /// Physical inputs.
    #[command(flatten)]
    pub physics: PhysicsArgs,
    /// End time [t_s], > 0 [default: 4].
    #[arg(long, allow_hyphen_values = true)]
    pub t_end: Option<f64>,
    /// Time integrator; `auto`: explicit while the front moves, IDA once the interface meets
    /// the bed [default: ida].
    #[arg(long, value_enum)]
    pub solver: Option<SolverKind>,
    /// Explicit solver: CFL number, 0 < cfl <= 1, of dt = cfl / R, R bounding the transport and the bed's modes (docs/explicit-stability.md) [default: 0.5].
    #[arg(long, allow_hyphen_values = true)]
    pub cfl: Option<f64>,
    /// Explicit solver: fixed time step [t_s] (overrides --cfl).
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// SUNDIALS: relative tolerance [default: 1e-6].
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// SUNDIALS: absolute tolerance on phi [default: 1e-10].
    #[arg(long, allow_hyphen_values = true)]
    pub atol: Option<f64>,
    /// Step budget [default: 1e8].
    #[arg(long, value_parser = parse_count, allow_hyphen_values = true)]
    pub max_steps: Option<u64>,
    /// Output times [t_s] for profiles: "START:STOP:COUNT" (inclusive) or "T1,T2,..."
    /// [default: 41 times from 0 to t_end].
    #[arg(long)]
    pub times: Option<String>,
    /// Output times spaced logarithmically, 10 per decade from 0.1 t_s (and t = 0), for long
    /// compactions; `--log-times false` turns it off [default: on when t_end > 50 t_s and no
    /// --times]. Long runs also draw interface.png on a log time axis.
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub log_times: Option<bool>,
    /// Write a checkpoint every SECONDS of wall time, 1 <= SECONDS <= 3.2e7, without
    /// restarting the solver (one is always written on SIGINT/SIGTERM); continue with
    /// `gelcollapse resume CHECKPOINT`.
    #[arg(long)]
    pub checkpoint_every: Option<f64>,
    /// Checkpoint file [default: <out>/checkpoint.gck]; its folder must exist, and an existing
    /// file there must be a checkpoint of this run (anything else is refused, never overwritten).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// No progress bar (it is drawn only when stdout is a terminal anyway).
    #[arg(long)]
    pub no_progress: bool,
    /// Overwrite an output folder that holds a different run (its files are removed first).
    #[arg(long)]
    pub force: bool,
    /// Run even if the outputs are estimated above 2 GB (the refusal states the estimate).
    #[arg(long)]
    pub allow_large_output: bool,
    /// Testing the failure path: make IDA's residual fail from this time on [t_s].
    #[arg(long, hide = true)]
    pub inject_fault_at: Option<f64>,
    /// Output folder [default: results/<solver>_phi0-<phi0>_U-<U>_N-<cells>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// TOML file with the same keys as the flags (snake_case, e.g. phi_m = 0.7); flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Flags of `gelcollapse resume`.
#[derive(Debug, Clone, Args)]
pub struct ResumeArgs {
    /// The checkpoint file a run wrote (`--checkpoint-every`, or on SIGINT/SIGTERM).
    pub checkpoint: PathBuf,
    /// Keep writing checkpoints every SECONDS of wall time (into the same file).
    #[arg(long)]
    pub checkpoint_every: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// Flags of `gelcollapse validate` (the case flags are those of `run`).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
pub struct ValidateArgs {
    /// Physical inputs.
    #[command(flatten)]
    pub physics: PhysicsArgs,
    /// End time [t_s], > 0 [default: 4].
    #[arg(long, allow_hyphen_values = true)]
    pub t_end: Option<f64>,
    /// Output times [t_s] at which the runs are compared: "START:STOP:COUNT" or "T1,T2,..."
    /// [default: 41 times from 0 to t_end].
    #[arg(long)]
    pub times: Option<String>,
    /// Explicit CFL numbers to judge, "C1,C2,..." or "START:STOP:COUNT"
    /// [default: 0.1,0.2,0.5,0.9 unless only --dt is given].
    #[arg(long, allow_hyphen_values = true)]
    pub cfl: Option<String>,
    /// Explicit fixed steps [t_s] to judge, "DT1,DT2,...".
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<String>,
    /// CFL numbers of the transport-only step rule (before issue 12, unstable deep in the
    /// compaction) to judge beside the others, "C1,C2,...".
    #[arg(long, allow_hyphen_values = true)]
    pub cfl_transport: Option<String>,
    /// Relative tolerance of the IDA reference [default: 1e-9].
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// Absolute tolerance on phi of the IDA reference [default: 1e-12].
    #[arg(long, allow_hyphen_values = true)]
    pub atol: Option<f64>,
    /// Tolerance on max |h - h_ref| [H] that names the largest acceptable timestep
    /// [default: 1e-3].
    #[arg(long, allow_hyphen_values = true)]
    pub tol: Option<f64>,
    /// Skip the spatial-error references on 2N and 4N cells.
    #[arg(long)]
    pub no_spatial: bool,
    /// Step budget per run [default: 1e8].
    #[arg(long, value_parser = parse_count, allow_hyphen_values = true)]
    pub max_steps: Option<u64>,
    /// Output folder [default: results/validate_phi0-<phi0>_U-<U>_N-<cells>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an output folder that holds another run's or command's outputs, or this
    /// command's outputs of other inputs (only this command's old files are removed).
    #[arg(long)]
    pub force: bool,
    /// TOML file with the keys of `run`; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Flags of `gelcollapse velocity` (a repeated flag: the last one wins).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
pub struct VelocityArgs {
    /// Physical inputs.
    #[command(flatten)]
    pub physics: PhysicsArgs,
    /// Output folder [default: results/velocity_phi0-<phi0>_U-<U>_N-<cells>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an output folder that holds another run's or command's outputs, or this
    /// command's outputs of other inputs (only this command's old files are removed).
    #[arg(long)]
    pub force: bool,
    /// TOML file with the same keys as the flags; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Flags of `gelcollapse sweep`. Each parameter takes one value, a list "V1,V2,..." or a range
/// "START:STOP:COUNT"; parameters with several values are the sweep's axes (first listed outermost:
/// phi0, u, phi_m, z_max, k0, height, stokes_speed, l_r, a0, cells).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
pub struct SweepArgs {
    /// Initial volume fractions phi0 [-], e.g. 0.05:0.55:11.
    #[arg(long, allow_hyphen_values = true)]
    pub phi0: Option<String>,
    /// Bond strengths U [-], e.g. 5,10,20,30,50.
    #[arg(long, allow_hyphen_values = true)]
    pub u: Option<String>,
    /// Maximum packing fractions phi_m [-].
    #[arg(long, allow_hyphen_values = true)]
    pub phi_m: Option<String>,
    /// Bonds per colloid z_max [-].
    #[arg(long, allow_hyphen_values = true)]
    pub z_max: Option<String>,
    /// Permeability constants k0 [-].
    #[arg(long, allow_hyphen_values = true)]
    pub k0: Option<String>,
    /// Sample heights H [m].
    #[arg(long, allow_hyphen_values = true)]
    pub height: Option<String>,
    /// Stokes speeds v_s [m/s].
    #[arg(long, allow_hyphen_values = true)]
    pub stokes_speed: Option<String>,
    /// REV sizes l_R [m].
    #[arg(long, allow_hyphen_values = true)]
    pub l_r: Option<String>,
    /// Delay-law constants a0 [-].
    #[arg(long, allow_hyphen_values = true)]
    pub a0: Option<String>,
    /// Cell counts N [-].
    #[arg(long, allow_hyphen_values = true)]
    pub cells: Option<String>,
    /// End time [t_s] of every case [default: 4].
    #[arg(long, allow_hyphen_values = true)]
    pub t_end: Option<f64>,
    /// Transport of every case: `upwind` or `muscl` [default: upwind].
    #[arg(long, value_enum)]
    pub transport: Option<TransportKind>,
    /// Slope limiter of `--transport muscl` [default: van-leer].
    #[arg(long, value_enum)]
    pub limiter: Option<Limiter>,
    /// Time integrator of every case.
    #[arg(long, value_enum)]
    pub solver: Option<SolverKind>,
    /// Explicit solver: CFL number.
    #[arg(long, allow_hyphen_values = true)]
    pub cfl: Option<f64>,
    /// Explicit solver: fixed time step [t_s].
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// SUNDIALS: relative tolerance.
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// SUNDIALS: absolute tolerance on phi.
    #[arg(long, allow_hyphen_values = true)]
    pub atol: Option<f64>,
    /// Step budget per case.
    #[arg(long, value_parser = parse_count, allow_hyphen_values = true)]
    pub max_steps: Option<u64>,
    /// Output times [t_s] of every case.
    #[arg(long)]
    pub times: Option<String>,
    /// Output folder (sweep.json, sweep.csv, cases/) [default: results/sweep].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only the I-th of N slices of the grid (0 <= I < N), e.g. a SLURM array task.
    #[arg(long)]
    pub shard: Option<String>,
    /// Cases run at once, 1 <= jobs <= 1024, capped at the number of cases
    /// [default: the number of cores].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// TOML file: the keys of `run` plus list- or range-valued parameters; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl SweepArgs {
    /// The axis flags by their TOML names.
    pub fn axis_flags(&self) -> [(&'static str, Option<String>); 10] {
        [
            ("phi0", self.phi0.clone()),
            ("u", self.u.clone()),
            ("phi_m", self.phi_m.clone()),
            ("z_max", self.z_max.clone()),
            ("k0", self.k0.clone()),
            ("height", self.height.clone()),
            ("stokes_speed", self.stokes_speed.clone()),
            ("l_r", self.l_r.clone()),
            ("a0", self.a0.clone()),
            ("cells", self.cells.clone()),
        ]
    }
}

/// Flags of `gelcollapse merge`.
#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// Sweep output folders (shards of one grid).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Folder for the merged sweep.csv [default: the first folder].
    #[arg(long)]
    pub out: Option<PathBuf>,
}
