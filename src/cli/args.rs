//! Flags of every command, each with its unit.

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
}

/// Physical inputs and the grid (defaults: the paper's simulation section, MODEL.md).
#[derive(Debug, Default, Clone, Args)]
pub struct PhysicsArgs {
    /// Initial colloid volume fraction phi0 [-], 0 < phi0 < phi_m [default: 0.25].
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
    #[arg(long)]
    pub cells: Option<usize>,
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
    /// Time integrator [default: explicit].
    #[arg(long, value_enum)]
    pub solver: Option<SolverKind>,
    /// Explicit solver: CFL number on the largest colloid-carrying speed, 0 < cfl <= 1 [default: 0.5].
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
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Output times [t_s] for profiles: "START:STOP:COUNT" (inclusive) or "T1,T2,..."
    /// [default: 41 times from 0 to t_end].
    #[arg(long)]
    pub times: Option<String>,
    /// Output folder [default: results/<solver>_phi0-<phi0>_U-<U>_N-<cells>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// TOML file with the same keys as the flags (snake_case, e.g. phi_m = 0.7); flags override it.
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
    /// TOML file with the same keys as the flags; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
}
