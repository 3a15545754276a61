//! TOML configuration files and their merge with the flags (flags win).

use super::args::{FolderArgs, PhysicsArgs, RunArgs};
use super::times::parse_times;
use super::CliError;
use crate::integrators::{OutputPlan, SolverKind};
use crate::physics::Params;
use crate::simulation::{RunConfig, SolverSettings};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Output times in a file: a specification string or a list of numbers \[t_s\].
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum TimesEntry {
    /// "START:STOP:COUNT" or "T1,T2,...".
    Spec(String),
    /// An explicit list.
    List(Vec<f64>),
}

/// Builds [`ConfigFile`] and [`resolve_params`] from
/// [`crate::physics::params::physics_parameters`].
macro_rules! config_file {
    ({ $($extra:tt)* }
     reals { $($r:ident: $rh:literal, $rs:literal;)* }
     count { $c:ident: $ch:literal, $cs:literal; }
     choices { $($k:ident: $kt:ty, $kh:literal;)* }) => {
        /// Every key a configuration file may hold: the flags' names in snake_case. Unknown keys
        /// are errors, not silently ignored.
        #[derive(Debug, Default, Clone, Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(missing_docs)]
        pub struct ConfigFile {
            $(pub $r: Option<f64>,)*
            pub $c: Option<usize>,
            $(pub $k: Option<$kt>,)*
            $($extra)*
        }

        /// The parameters from flags over file over defaults.
        pub fn resolve_params(flags: &PhysicsArgs, file: &ConfigFile) -> Params {
            let d = Params::default();
            Params {
                $($r: flags.$r.or(file.$r).unwrap_or(d.$r),)*
                $c: flags.$c.or(file.$c).unwrap_or(d.$c),
                $($k: flags.$k.or(file.$k).unwrap_or(d.$k),)*
            }
        }

        impl ConfigFile {
            /// The configuration that runs `config` again: every parameter, the end time, the
            /// output times and the solver settings set from it.
            pub fn from_run_config(config: &RunConfig) -> Self {
                let p = &config.params;
                let s = &config.solver;
                ConfigFile {
                    $($r: Some(p.$r),)*
                    $c: Some(p.$c),
                    $($k: Some(p.$k.clone()),)*
                    t_end: Some(config.t_end),
                    times: Some(TimesEntry::List(config.times.clone())),
                    solver: Some(s.kind),
                    cfl: Some(s.cfl),
                    dt: s.dt,
                    rtol: Some(s.rtol),
                    atol: Some(s.atol),
                    max_steps: Some(s.max_steps),
                    ..ConfigFile::default()
                }
            }
        }
    };
}
crate::physics::params::physics_parameters!(config_file! {
    pub t_end: Option<f64>,
    pub solver: Option<SolverKind>,
    pub cfl: Option<f64>,
    pub dt: Option<f64>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    pub max_steps: Option<u64>,
    pub times: Option<TimesEntry>,
    pub log_times: Option<bool>,
    pub out: Option<PathBuf>,
});

impl ConfigFile {
    /// Parses a configuration from TOML text; `origin` names it in errors. Every unknown key is
    /// named at once (the parser stops at the first), each with its line.
    ///
    /// A run's own record is a configuration too: summary.json as written (its `run.config`),
    /// or that record alone (the keys `params`, `t_end`, `times`, `solver`), in JSON or TOML;
    /// it runs the recorded case again, with the recorded end time, output times and solver
    /// settings ([`ConfigFile::from_run_config`]).
    pub fn parse(text: &str, origin: &str) -> Result<Self, CliError> {
        if let Some(record) = Self::record(text, origin)? {
            return Ok(record);
        }
        let unknown = Self::unknown_keys(text);
        if unknown.len() > 1 {
            let listed: Vec<String> = unknown
                .iter()
                .map(|k| {
                    let line = text
                        .lines()
                        .position(|l| l.split_once('=').is_some_and(|(a, _)| a.trim() == k))
                        .map_or(String::new(), |i| format!(" (line {})", i + 1));
                    format!("unknown field `{k}`{line}")
                })
                .collect();
            return Err(CliError::Input(format!(
                "invalid config {origin}: {} unknown keys: {}; the keys are those of `gelcollapse \
                 run --help`, spelled with underscores",
                unknown.len(),
                listed.join(", ")
            )));
        }
        Self::parse_one(text, origin)
    }

    /// The configuration of a run's record ([`ConfigFile::parse`]), or None when `text` is no
    /// record (an ordinary configuration, or no TOML at all: the TOML parser reports it).
    fn record(text: &str, origin: &str) -> Result<Option<Self>, CliError> {
        let value: serde_json::Value = match serde_json::from_str(text) {
            Ok(v) => v,
            Err(_) => match text.parse::<toml::Table>() {
                Ok(table) => serde_json::to_value(table).unwrap_or_default(),
                Err(_) => return Ok(None),
            },
        };
        let json = text.trim_start().starts_with('{');
        let record = match (value.pointer("/run/config"), value.get("params")) {
            (Some(r), _) => r.clone(),
            (None, Some(serde_json::Value::Object(_))) => value.clone(),
            (None, _) if json => {
                return Err(CliError::Input(format!(
                    "invalid config {origin}: a JSON file holding no run record (`run.config`                      of a summary.json); a configuration is TOML, or a run's summary.json"
                )))
            }
            (None, _) => return Ok(None),
        };
        let config: RunConfig = serde_json::from_value(record).map_err(|e| {
            CliError::Input(format!(
                "invalid config {origin}: not a run's record (`run.config` of a summary.json                  holds params, t_end, times and solver): {e}"
            ))
        })?;
        Ok(Some(Self::from_run_config(&config)))
    }

    /// The top-level keys of `text` this configuration does not know, found by removing each
    /// unknown key the parser reports and parsing again (empty when the text is no TOML table).
    fn unknown_keys(text: &str) -> Vec<String> {
        let Ok(mut table) = text.parse::<toml::Table>() else {
            return Vec::new();
        };
        let mut unknown = Vec::new();
        while unknown.len() < 1000 {
            let Err(e) = Self::deserialize(table.clone()) else {
                break;
            };
            let msg = e.message().to_string();
            let Some(key) = msg
                .strip_prefix("unknown field `")
                .and_then(|r| r.split_once('`'))
                .map(|(k, _)| k.to_string())
            else {
                break;
            };
            if table.remove(&key).is_none() {
                break;
            }
            unknown.push(key);
        }
        unknown
    }

    fn parse_one(text: &str, origin: &str) -> Result<Self, CliError> {
        toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            let location = e
                .span()
                .map(|s| {
                    let start = s.start.min(text.len());
                    let line = text[..start].matches('\n').count() + 1;
                    // The key of that line, when the fault is its value (a bad choice, a
                    // wrong type), so that the message names the field.
                    let key = text
                        .lines()
                        .nth(line - 1)
                        .and_then(|l| l.split_once('='))
                        .map(|(k, _)| k.trim())
                        .filter(|k| {
                            !k.is_empty()
                                && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                        });
                    match key {
                        Some(k) => format!(" (line {line}, `{k}`)"),
                        None => format!(" (line {line})"),
                    }
                })
                .unwrap_or_default();
            CliError::Input(format!("invalid config {origin}{location}: {msg}"))
        })
    }

    /// Reads and parses a configuration file.
    pub fn load(path: &Path) -> Result<Self, CliError> {
        let text = read_config_text(path)?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The file at `path` parsed, or the empty configuration without one.
    pub fn load_optional(path: Option<&PathBuf>) -> Result<Self, CliError> {
        path.map_or_else(|| Ok(Self::default()), |p| Self::load(p))
    }
}

/// The text of a configuration file: a regular file of at most
/// [`crate::io::read::CONFIG_CAP`] bytes (`--config /dev/zero` filled memory).
pub fn read_config_text(path: &Path) -> Result<String, CliError> {
    crate::io::read::read_text_capped(path, crate::io::read::CONFIG_CAP)
        .map_err(|e| CliError::Input(format!("cannot read config {}: {e}", path.display())))
}

/// A run longer than this \[t_s\] is "long": its outputs default to logarithmic times and its
/// interface.png gets a log time axis. 50 t_s is 25 times the end of the linear
/// collapse of the default case (about 2 t_s, docs/model.md), where uniform outputs would leave the
/// whole collapse between two snapshots.
pub const LONG_RUN: f64 = 50.0;
/// First logarithmic output time \[t_s\]: of the order of the linear collapse's start.
pub const LOG_TIMES_FIRST: f64 = 0.1;
/// Logarithmic output times per decade.
pub const LOG_TIMES_PER_DECADE: usize = 10;

/// Whether a run to `t_end` \[t_s\] is long ([`LONG_RUN`]).
pub fn is_long(t_end: f64) -> bool {
    t_end > LONG_RUN
}

/// The validated run configuration and output folder of `gelcollapse run`.
pub fn resolve_run(args: &RunArgs) -> Result<(RunConfig, PathBuf), CliError> {
    let file = ConfigFile::load_optional(args.config.as_ref())?;
    resolve_run_with(args, file)
}

/// Like [`resolve_run`], with the configuration file already read.
pub fn resolve_run_with(
    args: &RunArgs,
    file: ConfigFile,
) -> Result<(RunConfig, PathBuf), CliError> {
    let params = resolve_params(&args.case.physics, &file);
    let defaults = RunConfig::default();
    let d = SolverSettings::default();
    let t_end = args.case.t_end.or(file.t_end).unwrap_or(defaults.t_end);
    let (s, tol) = (&args.integrator, &args.integrator.tolerances);
    let solver = SolverSettings {
        kind: s.solver.or(file.solver).unwrap_or(d.kind),
        cfl: s.cfl.or(file.cfl).unwrap_or(d.cfl),
        dt: s.dt.or(file.dt).or(d.dt),
        // Long runs too: IDA's weights keep each cell's error a fraction of its gap to phi_m
        // (src/integrators/packing_gap.rs); without them rtol 1e-6 let IDA's accepted states
        // step over phi_m past 1e3 t_s (docs/performance.md, "Near full packing").
        rtol: tol.rtol.or(file.rtol).unwrap_or(d.rtol),
        atol: tol.atol.or(file.atol).unwrap_or(d.atol),
        max_steps: tol.max_steps.or(file.max_steps).unwrap_or(d.max_steps),
        transport_only: false,
        fault_at: args.inject_fault_at,
    };
    // A bad --times is reported together with every other bad input.
    let mut times_error = None;
    let times = match (&args.case.times, &file.times) {
        (Some(spec), _) | (None, Some(TimesEntry::Spec(spec))) => {
            parse_times(spec).unwrap_or_else(|e| {
                times_error = Some(e);
                Vec::new()
            })
        }
        (None, Some(TimesEntry::List(list))) => list.clone(),
        (None, None) if t_end.is_finite() && t_end > 0.0 => {
            if args.log_times.or(file.log_times).unwrap_or(is_long(t_end)) {
                OutputPlan::logarithmic(t_end, LOG_TIMES_FIRST, LOG_TIMES_PER_DECADE)
                    .times()
                    .to_vec()
            } else {
                OutputPlan::uniform(t_end, 41).times().to_vec()
            }
        }
        (None, None) => Vec::new(),
    };
    let config = RunConfig {
        params,
        t_end,
        times,
        solver,
    };
    let errors: Vec<String> = times_error
        .into_iter()
        .chain(config.validate().err().map(|e| e.to_string()))
        .collect();
    if !errors.is_empty() {
        return Err(CliError::Input(errors.join("\n")));
    }
    if let Some(&late) = config.times.iter().find(|&&t| t > t_end) {
        return Err(CliError::Input(format!(
            "invalid `times`: {late} lies beyond t_end = {t_end} [t_s]"
        )));
    }
    let out = args.out.clone().or(file.out).unwrap_or_else(|| {
        let grid = match config.params.grid {
            crate::physics::GridKind::Material => "_material",
            crate::physics::GridKind::Fixed => "",
        };
        let prefix = format!("{}{grid}", config.solver.kind.name());
        default_folder(&prefix, &config.params)
    });
    Ok((config, out))
}

/// Largest estimated output of one run \[bytes\] accepted without `--allow-large-output`.
pub const MAX_OUTPUT_BYTES: f64 = 2e9;

/// Estimated bytes of a run's profiles.csv and velocity.csv (about 51 bytes a row, one row per
/// cell or face and output time), also about what its snapshots take in memory.
pub fn estimated_output_bytes(config: &RunConfig) -> f64 {
    let snapshots = config.plan().times().len() as f64;
    let n = config.params.cells as f64;
    snapshots * (2.0 * n + 1.0) * 51.0
}

/// Refuses (exit 2) a run whose outputs are estimated above [`MAX_OUTPUT_BYTES`] unless
/// `allow` (`--cells 100000 --times 0:1e-6:100000` aborted on memory).
pub fn check_output_size(config: &RunConfig, allow: bool, hint: &str) -> Result<(), CliError> {
    let bytes = estimated_output_bytes(config);
    if bytes > MAX_OUTPUT_BYTES && !allow {
        return Err(CliError::Input(format!(
            "the outputs would take about {:.1} GB ({} output times x {} cells in profiles.csv \
             and velocity.csv, as much again in memory), more than the {:.0} GB limit: use \
             fewer --times or --cells{hint}",
            bytes / 1e9,
            config.plan().times().len(),
            config.params.cells,
            MAX_OUTPUT_BYTES / 1e9
        )));
    }
    Ok(())
}

/// The default output folder of a case, e.g. `results/explicit_phi0-0.25_U-30_N-1000`.
pub fn default_folder(prefix: &str, p: &Params) -> PathBuf {
    // Compact numbers (phi0 = 1e-300 made a name too long for the file system).
    let c = crate::physics::scales::compact;
    PathBuf::from("results").join(format!(
        "{prefix}_phi0-{}_U-{}_N-{}",
        c(p.phi0),
        c(p.u),
        p.cells
    ))
}

impl FolderArgs {
    /// The configuration file `--config` names, or an empty one.
    pub fn config_file(&self) -> Result<ConfigFile, CliError> {
        match &self.config {
            Some(p) => ConfigFile::load(p),
            None => Ok(ConfigFile::default()),
        }
    }

    /// `--out`, else the configuration file's `out`, else `results/<command>_<case>`.
    pub fn out_or_default(
        &self,
        file_out: Option<PathBuf>,
        command: &str,
        params: &crate::physics::Params,
    ) -> PathBuf {
        self.out
            .clone()
            .or(file_out)
            .unwrap_or_else(|| super::config::default_folder(command, params))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_override_file_which_overrides_defaults() {
        let file = ConfigFile::parse(
            "phi0 = 0.3\nu = 10.0\ncells = 200\nsolver = \"explicit\"",
            "t",
        )
        .unwrap();
        let flags = PhysicsArgs {
            u: Some(20.0),
            ..Default::default()
        };
        let p = resolve_params(&flags, &file);
        assert_eq!((p.phi0, p.u, p.cells, p.phi_m), (0.3, 20.0, 200, 0.7));
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_errors_with_a_line() {
        let e = ConfigFile::parse("phi0 = 0.3\nphi_zero = 0.2\n", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown field `phi_zero`") && e.contains("line 2"),
            "{e}"
        );
        // Every unknown key at once, each with its line.
        let e = ConfigFile::parse("phi_zero = 0.2\ncells = 100\nu_value = 3\n", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("2 unknown keys")
                && e.contains("unknown field `phi_zero` (line 1)")
                && e.contains("unknown field `u_value` (line 3)"),
            "{e}"
        );
        let e = ConfigFile::parse("cells = \"many\"\n", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("invalid type"), "{e}");
    }
}
