//! Flags of every command, each with its unit.
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use crate::fitting::DataUnits;
use crate::integrators::SolverKind;
use crate::physics::{DelayConvention, GridKind, Limiter, TransportKind};
use clap::builder::PossibleValue;
use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// The command line's values of a choice that a lower layer defines (so that clap stays in
/// this one): each variant's name and help text, in the order `--help` lists them. The match is
/// exhaustive, so a variant added below fails to compile here until it has a name.
macro_rules! value_enum {
    ($t:ident { $($v:ident => $name:literal, $help:literal;)* }) => {
        impl ValueEnum for $t {
            fn value_variants<'a>() -> &'a [Self] {
                &[$($t::$v),*]
            }

            fn to_possible_value(&self) -> Option<PossibleValue> {
                Some(match self {
                    $($t::$v => PossibleValue::new($name).help($help),)*
                })
            }
        }
    };
}

value_enum!(TransportKind {
    Upwind => "upwind", "The paper's first-order upwind scheme";
    Muscl => "muscl", "Limited second-order reconstruction (MUSCL)";
    Weno5 => "weno5", "Fifth-order weighted essentially non-oscillatory reconstruction \
        (WENO5-JS), kept in [0, 2 phi_upwind]; in the bed a local maximum carries its own value";
});

value_enum!(Limiter {
    Minmod => "minmod", "minmod(a, b): the most diffusive TVD limiter";
    VanLeer => "van-leer", "van Leer's harmonic mean 2ab/(a + b)";
    Mc => "mc", "Monotonized central: minmod(2a, (a + b)/2, 2b)";
    Superbee => "superbee", "Roe's superbee: the most compressive TVD limiter";
    VanAlbada => "van-albada",
        "van Albada's ab(a + b)/(a^2 + b^2) (TVD form): smooth away from extrema";
});

value_enum!(GridKind {
    Fixed => "fixed", "N cells of width H/N, fixed in space; the fluxes follow `--transport`";
    Material => "material", "N cells of fixed colloid volume whose faces move with the colloid \
        velocity, graded toward the lid; no transport flux (`--transport` does not apply). IDA \
        or CVODE only";
});

value_enum!(DelayConvention {
    TopCell => "top-cell", "The top cell's average (the paper's reading), for every transport";
    Wall => "wall", "The wall value extrapolated linearly from the two top cells, phi_top + \
        (phi_top - phi_below)/2 (half the error constant of the top cell's)";
});

value_enum!(SolverKind {
    Ida => "ida", "SUNDIALS IDA on the DAE of phi and the face velocities, its Newton systems \
        solved with the velocities eliminated (the default backend)";
    Cvode => "cvode", "SUNDIALS CVODE on the reduced ODE d(phi)/dt = f(phi)";
    Explicit => "explicit",
        "Forward Euler with upwind fluxes: the paper's scheme (appendix, corrected)";
    Auto => "auto",
        "The explicit solver while the front moves, IDA for the compaction ([`AutoSolver`])";
});

value_enum!(DataUnits {
    Si => "si", "t in s, h and sigma in m";
    Natural => "natural", "t in t_s = H / v_s, h and sigma in H (the case's own scales)";
});

/// A count such as `--max-steps`, written as the help shows it: `100000000` or `1e8`; a whole
/// number >= 1 (`--max-steps 1e8`, the default the help shows, was rejected).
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

/// Builds the physics flags of every command from [`crate::physics::params::physics_parameters`].
macro_rules! physics_flags {
    (reals { $($r:ident: $rh:literal, $rs:literal;)* }
     count { $c:ident: $ch:literal, $cs:literal; }
     choices { $($k:ident: $kt:ty, $kh:literal;)* }) => {
        /// Physical inputs and the grid (defaults: the paper's simulation section, docs/model.md).
        #[derive(Debug, Default, Clone, Args)]
        pub struct PhysicsArgs {
            $(#[doc = $rh] #[arg(long, allow_hyphen_values = true)] pub $r: Option<f64>,)*
            #[doc = $ch]
            #[arg(long, value_parser = parse_cells, allow_hyphen_values = true)]
            pub $c: Option<usize>,
            $(#[doc = $kh] #[arg(long, value_enum)] pub $k: Option<$kt>,)*
        }

        impl PhysicsArgs {
            /// Every flag set to `p`'s value: the command line of a case built elsewhere (the
            /// Python package), so that it resolves exactly as those flags would.
            pub fn from_params(p: &crate::physics::Params) -> Self {
                Self { $($r: Some(p.$r),)* $c: Some(p.$c), $($k: Some(p.$k),)* }
            }
        }

        /// The physics flags of `sweep`: each number takes one value, a list "V1,V2,..." or a
        /// range "START:STOP:COUNT"; the choices hold for every case.
        #[derive(Debug, Default, Clone, Args)]
        pub struct SweepPhysicsArgs {
            $(#[doc = $rs] #[arg(long, allow_hyphen_values = true)] pub $r: Option<String>,)*
            #[doc = $cs]
            #[arg(long, allow_hyphen_values = true)]
            pub $c: Option<String>,
            $(#[doc = $kh] #[arg(long, value_enum)] pub $k: Option<$kt>,)*
        }

        impl SweepPhysicsArgs {
            /// The axis flags by their TOML names, in axis order.
            pub fn axis_flags(&self) -> Vec<(&'static str, Option<&str>)> {
                vec![$((stringify!($r), self.$r.as_deref()),)* (stringify!($c), self.$c.as_deref())]
            }

            /// The flags whose one value holds for every case.
            pub fn fixed(&self) -> PhysicsArgs {
                PhysicsArgs { $($k: self.$k,)* ..PhysicsArgs::default() }
            }
        }
    };
}
crate::physics::params::physics_parameters!(physics_flags!);

/// The time integrator's flags of `run` and `sweep`.
#[derive(Debug, Default, Clone, Args)]
pub struct SolverArgs {
    /// Time integrator; `auto`: explicit while the front moves, IDA once the interface meets
    /// the bed [default: ida].
    #[arg(long, value_enum)]
    pub solver: Option<SolverKind>,
    /// Explicit solver: CFL number, 0 < cfl <= 1, of dt = cfl / R, R bounding the transport and the bed's modes (docs/explicit-stability.md): this program's step rule, not a transport CFL number (dt = C dz / max|v| is a --dt) [default: 0.5].
    #[arg(long, allow_hyphen_values = true)]
    pub cfl: Option<f64>,
    /// Explicit solver: fixed time step [t_s] (overrides --cfl).
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// Tolerances and step budget.
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
}

/// The tolerances and step budget of `run`, `sweep` and `validate`.
#[derive(Debug, Default, Clone, Args)]
pub struct ToleranceArgs {
    /// SUNDIALS: relative tolerance [default: 1e-6].
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// SUNDIALS: absolute tolerance on phi [default: 1e-10].
    #[arg(long, allow_hyphen_values = true)]
    pub atol: Option<f64>,
    /// Step budget [default: 1e8].
    #[arg(long, value_parser = parse_count, allow_hyphen_values = true)]
    pub max_steps: Option<u64>,
}

/// The case of `run`, `validate`, `converge` and `sensitivity`: the physical inputs, the end
/// time and the output times (each command words the times' help for its own use).
#[derive(Debug, Default, Clone, Args)]
pub struct CaseArgs {
    /// Physical inputs.
    #[command(flatten)]
    pub physics: PhysicsArgs,
    /// End time [t_s], > 0 [default: 4].
    #[arg(long, allow_hyphen_values = true)]
    pub t_end: Option<f64>,
    /// Output times [t_s] for profiles: "START:STOP:COUNT" (inclusive) or "T1,T2,..."
    /// [default: 41 times from 0 to t_end].
    #[arg(long)]
    pub times: Option<String>,
}

/// Flags of `gelcollapse run` (a repeated flag: the last one wins).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
pub struct RunArgs {
    /// Physical inputs, end time and output times.
    #[command(flatten)]
    pub case: CaseArgs,
    /// Time integrator.
    #[command(flatten)]
    pub integrator: SolverArgs,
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
    /// Overwrite an output folder that holds a different run (its files stay until this run's
    /// outputs replace them).
    #[arg(long)]
    pub force: bool,
    /// Run even if the outputs are estimated above 2 GB (the refusal states the estimate).
    #[arg(long)]
    pub allow_large_output: bool,
    /// Testing the failure path: make every solver fail from this time on [t_s].
    #[arg(long, hide = true)]
    pub inject_fault_at: Option<f64>,
    /// Test-only: a periodic checkpoint every K accepted steps (instead of on wall time), so
    /// that a test sees checkpoints on a step count, whatever the machine's speed.
    #[arg(long, hide = true, value_name = "K", value_parser = clap::value_parser!(u64).range(1..))]
    pub checkpoint_every_steps: Option<u64>,
    /// Test-only: after the K-th accepted step (and any checkpoint due there), print
    /// "paused after step K" on stderr and wait for SIGINT, SIGTERM or SIGHUP, which stops the
    /// run there; a test sends its signal on that line, not after some wall time.
    #[arg(long, hide = true, value_name = "K")]
    pub pause_after_step: Option<u64>,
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
#[command(mut_arg("rtol", |a| a.help("Relative tolerance of the SUNDIALS reference [default: 1e-9]")))]
#[command(mut_arg("atol", |a| a.help("Absolute tolerance on phi of the SUNDIALS reference [default: 1e-12]")))]
#[command(mut_arg("max_steps", |a| a.help("Step budget per run [default: 1e8]")))]
#[command(mut_arg("out", |a| a.help("Output folder [default: results/validate_phi0-<phi0>_U-<U>_N-<cells>]")))]
#[command(mut_arg("times", |a| a.help("Output times [t_s] at which the runs are compared: \"START:STOP:COUNT\" or \"T1,T2,...\" [default: 41 times from 0 to t_end]")))]
pub struct ValidateArgs {
    /// Physical inputs, end time and the output times at which the runs are compared.
    #[command(flatten)]
    pub case: CaseArgs,
    /// This program's explicit step rule to judge, "C1,C2,..." or "START:STOP:COUNT": dt = cfl
    /// / R with R the bound on the rates of the transport and of the bed's modes
    /// (docs/explicit-stability.md), not the CFL number of another code (judge that with --dt)
    /// [default: 0.1,0.2,0.5,0.9 unless only --dt is given].
    #[arg(long, allow_hyphen_values = true)]
    pub cfl: Option<String>,
    /// Fixed steps [t_s] to judge, "DT1,DT2,...": the way to judge the step of your own code.
    /// From a transport CFL number C: dt = C dz / max|v| = C / (N max|v|) t_s (dz = H/N, v in
    /// v_s, t_s = H/v_s; validate prints max|v| at t = 0).
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<String>,
    /// CFL numbers of the transport-only step rule (the CFL of the fluxes alone, without the
    /// bed's stability bound: unstable deep in the compaction) to judge beside the others,
    /// "C1,C2,...".
    #[arg(long, allow_hyphen_values = true)]
    pub cfl_transport: Option<String>,
    /// Tolerances of the SUNDIALS reference and the step budget per run.
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
    /// Tolerance on max |h - h_ref| [H] that names the largest acceptable timestep
    /// [default: 1e-3].
    #[arg(long, allow_hyphen_values = true)]
    pub tol: Option<f64>,
    /// Skip the spatial-error references on 2N and 4N cells.
    #[arg(long)]
    pub no_spatial: bool,
    /// Output folder, overwrite and configuration file.
    #[command(flatten)]
    pub folder: FolderArgs,
}

/// Flags of `gelcollapse velocity` (a repeated flag: the last one wins).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
#[command(mut_arg("out", |a| a.help("Output folder [default: results/velocity_phi0-<phi0>_U-<U>_N-<cells>]")))]
#[command(mut_arg("config", |a| a.help("TOML file with the same keys as the flags; flags override it")))]
pub struct VelocityArgs {
    /// Physical inputs.
    #[command(flatten)]
    pub physics: PhysicsArgs,
    /// Output folder, overwrite and configuration file.
    #[command(flatten)]
    pub folder: FolderArgs,
}

/// The output folder, its overwrite and the configuration file of `validate`, `velocity` and
/// `converge` (each names its default folder).
#[derive(Debug, Default, Clone, Args)]
pub struct FolderArgs {
    /// Output folder [default: results/<command>_phi0-<phi0>_U-<U>_N-<cells>].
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

/// Flags of `gelcollapse sweep`. Each parameter takes one value, a list "V1,V2,..." or a range
/// "START:STOP:COUNT"; parameters with several values are the sweep's axes (first listed outermost:
/// phi0, u, phi_m, z_max, k0, height, stokes_speed, l_r, a0, cells).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
#[command(mut_arg("max_steps", |a| a.help("Step budget per case [default: 1e8]")))]
pub struct SweepArgs {
    /// Physical inputs: the axes and the transport of every case.
    #[command(flatten)]
    pub physics: SweepPhysicsArgs,
    /// End time [t_s] of every case [default: 4].
    #[arg(long, allow_hyphen_values = true)]
    pub t_end: Option<f64>,
    /// Time integrator of every case.
    #[command(flatten)]
    pub integrator: SolverArgs,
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

/// Flags of `gelcollapse docs`.
#[derive(Debug, Clone, Args)]
pub struct DocsArgs {
    /// Write the reference into this file (e.g. docs/reference.md) [default: standard output].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each choice's command-line value is the name its outputs give it.
    #[test]
    fn the_values_of_lower_layers_choices_are_their_names() {
        fn names<T: ValueEnum>() -> Vec<String> {
            T::value_variants()
                .iter()
                .map(|v| v.to_possible_value().unwrap().get_name().to_string())
                .collect()
        }
        let transports = [
            TransportKind::Upwind,
            TransportKind::Muscl,
            TransportKind::Weno5,
        ];
        assert_eq!(names::<TransportKind>(), transports.map(|v| v.name()));
        assert_eq!(names::<Limiter>(), Limiter::ALL.map(|v| v.name()));
        let grids = [GridKind::Fixed, GridKind::Material];
        assert_eq!(names::<GridKind>(), grids.map(|v| v.name()));
        let conventions = [DelayConvention::TopCell, DelayConvention::Wall];
        assert_eq!(names::<DelayConvention>(), conventions.map(|v| v.name()));
        let solvers = [
            SolverKind::Ida,
            SolverKind::Cvode,
            SolverKind::Explicit,
            SolverKind::Auto,
        ];
        assert_eq!(names::<SolverKind>(), solvers.map(|v| v.name()));
        // DataUnits are spelled as in fit.json (serde's snake_case).
        let units = [DataUnits::Si, DataUnits::Natural].map(|u| {
            serde_json::to_value(u)
                .unwrap()
                .as_str()
                .unwrap()
                .to_string()
        });
        assert_eq!(names::<DataUnits>(), units);
    }
}
