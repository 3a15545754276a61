//! The command line: the program's flags common to every command and the list of commands,
//! each with the flags of its own module.
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::args::{MergeArgs, ResumeArgs, RunArgs, SweepArgs, ValidateArgs, VelocityArgs};
use clap::{Parser, Subcommand};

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
    /// Size of every figure in inches, "WIDTHxHEIGHT" (e.g. 3.4x2.6 for one journal column);
    /// text and lines keep their size in points [default: each figure's own, 9x6 for most].
    #[arg(long, global = true, value_name = "WxH", value_parser = crate::io::chart::parse_figure_size)]
    pub figure_size: Option<(f64, f64)>,
    /// Resolution of every PNG in dots per inch, 10 to 1200 (300 for print); text and lines
    /// scale with it, the SVG beside it is drawn at the same size [default: 100].
    #[arg(long, global = true)]
    pub dpi: Option<f64>,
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
    /// Judge explicit timestep choices against a SUNDIALS reference (IDA; CVODE for WENO5), and the grid's spatial error
    /// against the extrapolation of N, 2N, 4N: validation.csv/.json/.png.
    Validate(ValidateArgs),
    /// Continue a run from its checkpoint, into the same outputs.
    Resume(ResumeArgs),
    /// Run one case on a grid sequence: observed orders, extrapolated values and GCIs
    /// (Celik et al. 2008) per observable into converge.csv/.json/.png.
    Converge(super::converge::ConvergeArgs),
    /// Forward sensitivities of h(t) to phi0, phi_m and ell (CVODES): p dh/dp into
    /// sensitivity.csv, and what an h(t) curve determines (sensitivity.json).
    Sensitivity(super::sensitivity::SensitivityArgs),
    /// Errors of a solution this program did not compute (h(t), optionally phi(z, t)) against
    /// the converged reference of the same case, with the reference's error bars.
    Compare(super::compare::CompareArgs),
    /// h(t) at given times and T_d to a requested tolerance, with error bars: the grids are
    /// chosen and refined by the program (reference.json/.csv/.png).
    Reference(super::reference::ReferenceArgs),
    /// Fit phi0, phi_m, ell, v_s to a measured h(t) (Levenberg-Marquardt with CVODES
    /// sensitivities): best fit, standard errors, correlations into fit.json/.csv/.png.
    Fit(super::fit::FitArgs),
    /// Write this program's command reference (docs/reference.md): every command and flag.
    Docs(super::args::DocsArgs),
}
