//! `gelcollapse docs`: the command reference (docs/reference.md) written from the command-line
//! definitions themselves, so that it lists every command and flag as the program parses them.
//!
//! Derived from the program: every command, its about text, usage line and flags (from the
//! clap definitions of [`super::Cli`]), the exit codes (from [`super::CliError::exit_code`] and
//! clap's usage error), the configuration keys (from [`super::config::ConfigFile`]) and the
//! output files of each command ([`super::folder::RUN_FILES`], [`super::folder::COMMANDS`]).
//! The few sentences that cannot be derived are marked as such (the outputs of `sweep`,
//! `merge`, `figures`, `reproduce`).
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::config::ConfigFile;
use super::{Cli, CliError};
use clap::{ArgAction, CommandFactory};
use std::fmt::Write as _;

/// The file the reference is committed as, relative to the repository's root.
pub const REFERENCE_PATH: &str = "docs/reference.md";

pub use super::args::DocsArgs;

/// Runs the command.
pub fn execute(args: &DocsArgs) -> Result<(), CliError> {
    let text = reference_markdown();
    match &args.out {
        Some(path) => crate::io::atomic::write_atomic(path, text.as_bytes())
            .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", path.display()))),
        None => {
            crate::say!("{}", text.trim_end());
            Ok(())
        }
    }
}

/// The whole reference, in Markdown.
pub fn reference_markdown() -> String {
    let mut root = Cli::command();
    root.build();
    let mut md = String::new();
    let _ = writeln!(md, "# Command reference\n");
    let _ = writeln!(md, "`gelcollapse`: {}\n", escape(&about(&root)));
    let _ = writeln!(
        md,
        "Written by `gelcollapse docs --out {REFERENCE_PATH}` (`make docs`) from the program's \
         command-line definitions: do not edit by hand; a test fails when this file and the \
         program disagree. `gelcollapse COMMAND --help` prints the same text. The user guide, one \
         page per task (docs/guide/README.md), explains when to use what; docs/model.md states \
         the equations.\n"
    );
    let _ = writeln!(
        md,
        "Units: natural throughout (length H, velocity v_s, time t_s = H / v_s) unless a flag \
         names another. Every command also takes `-h`/`--help`; `gelcollapse --version` prints \
         the version.\n"
    );
    // clap's own `help` command is left out (every command takes `--help`).
    let commands: Vec<&clap::Command> = root
        .get_subcommands()
        .filter(|c| !c.is_hide_set() && c.get_name() != "help")
        .collect();
    let _ = writeln!(md, "Commands:\n");
    for c in &commands {
        let _ = writeln!(
            md,
            "- [`{}`](#gelcollapse-{}): {}",
            c.get_name(),
            c.get_name(),
            escape(&about(c))
        );
    }
    md.push('\n');
    exit_codes(&mut md);
    config_keys(&mut md);
    for c in commands {
        command_section(&mut md, c);
    }
    md
}

/// The about text of a command (its long form if it has one).
fn about(c: &clap::Command) -> String {
    c.get_long_about()
        .or(c.get_about())
        .map(|s| s.to_string())
        .unwrap_or_default()
}

fn exit_codes(md: &mut String) {
    let usage = usage_exit_code();
    let _ = writeln!(md, "## Exit codes\n");
    let _ = writeln!(md, "| code | meaning |\n|---|---|");
    let _ = writeln!(md, "| 0 | success (also `--help` and `--version`) |");
    let rows = [
        (
            CliError::Failed(String::new()).exit_code(),
            "a run that could not finish, or outputs that could not be written (the outputs up \
             to the failure are written)",
        ),
        (
            CliError::Input(String::new()).exit_code(),
            "bad input: a flag's value, a configuration or data file, a refused output folder or \
             checkpoint, a folder locked by another run",
        ),
    ];
    let malformed =
        "a malformed command line (unknown flag, missing value), reported with the usage";
    for (code, meaning) in rows {
        if code == usage {
            let _ = writeln!(md, "| {code} | {meaning}; {malformed} |");
        } else {
            let _ = writeln!(md, "| {code} | {meaning} |");
        }
    }
    if usage != CliError::Input(String::new()).exit_code() {
        let _ = writeln!(md, "| {usage} | {malformed} |");
    }
    let signals: Vec<String> = super::STOP_SIGNALS
        .iter()
        .map(|&s| {
            let code = CliError::Interrupted {
                signal: s,
                message: String::new(),
            }
            .exit_code();
            format!("{code} ({})", super::signal_name(s))
        })
        .collect();
    let _ = writeln!(
        md,
        "| 128 + signal: {} | stopped by the signal; a run or resume writes its checkpoint \
         first, and prints how to continue |\n",
        signals.join(", ")
    );
}

fn config_keys(md: &mut String) {
    let keys = configuration_keys();
    let _ = writeln!(md, "## Configuration files (`--config`)\n");
    let _ = writeln!(
        md,
        "A TOML file of `key = value` lines; flags given on the command line override it, and \
         an unknown key is an error. The keys are the flags' names in snake_case \
         (`--phi-m` is `phi_m`); `times` also takes a list of numbers. `sweep`'s file also takes \
         a list (`[0.2, 0.3]`) or a range string (`\"START:STOP:COUNT\"`) for each \
         parameter. The keys:\n"
    );
    let listed: Vec<String> = keys.iter().map(|k| format!("`{k}`")).collect();
    let _ = writeln!(md, "{}\n", listed.join(", "));
}

fn command_section(md: &mut String, c: &clap::Command) {
    let name = c.get_name();
    let _ = writeln!(md, "## gelcollapse {name}\n");
    let _ = writeln!(md, "{}\n", escape(&about(c)));
    let mut c = c.clone();
    let usage = c.render_usage().to_string();
    let usage = usage.trim().trim_start_matches("Usage:").trim();
    let _ = writeln!(md, "```text\n{usage}\n```\n");
    let args: Vec<&clap::Arg> = c
        .get_arguments()
        .filter(|a| !a.is_hide_set())
        .filter(|a| !matches!(a.get_action(), ArgAction::Help | ArgAction::Version))
        .collect();
    if !args.is_empty() {
        let _ = writeln!(
            md,
            "| flag | value | default | meaning |\n|---|---|---|---|"
        );
        for a in args {
            let (help, default) = help_and_default(a);
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} |",
                flag_name(a),
                value(a),
                default,
                escape(&help)
            );
        }
        md.push('\n');
    }
    if let Some(files) = output_files(name) {
        let _ = writeln!(md, "Outputs: {files}\n");
    }
}

/// `--name`, `-s, --name`, or `NAME` for a positional.
fn flag_name(a: &clap::Arg) -> String {
    match (a.get_short(), a.get_long()) {
        (Some(s), Some(l)) => format!("`-{s}`, `--{l}`"),
        (None, Some(l)) => format!("`--{l}`"),
        (Some(s), None) => format!("`-{s}`"),
        (None, None) => {
            let v = value_names(a);
            let req = if a.is_required_set() {
                ", required"
            } else {
                ""
            };
            let many = if takes_many(a) { "..." } else { "" };
            format!("`{v}{many}` (positional{req})")
        }
    }
}

fn value_names(a: &clap::Arg) -> String {
    a.get_value_names()
        .map(|v| {
            v.iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .unwrap_or_else(|| a.get_id().as_str().to_uppercase())
}

fn takes_many(a: &clap::Arg) -> bool {
    matches!(a.get_action(), ArgAction::Append)
        || a.get_num_args().is_some_and(|n| n.max_values() > 1)
}

/// The value a flag takes: its choices, `<NAME>`, `[<NAME>]` when optional, or nothing for a
/// switch.
fn value(a: &clap::Arg) -> String {
    if !a.get_action().takes_values() {
        return String::new();
    }
    if a.get_long().is_none() && a.get_short().is_none() {
        return String::new(); // a positional: its name is the value
    }
    let choices: Vec<String> = a
        .get_possible_values()
        .iter()
        .filter(|p| !p.is_hide_set())
        .map(|p| p.get_name().to_string())
        .collect();
    let mut v = if choices.is_empty() {
        format!("<{}>", value_names(a))
    } else {
        choices.join(" \\| ")
    };
    if let Some(d) = a.get_value_delimiter() {
        let _ = write!(v, "[{d}...]"); // a list
    }
    let optional = a.get_num_args().is_some_and(|n| n.min_values() == 0);
    if optional {
        format!("`[{v}]`")
    } else {
        format!("`{v}`")
    }
}

/// The help text without its `[default: ...]`, and the default: clap's, else the one the help
/// text states (most flags are optional in the parser and resolved later, flags over the
/// configuration file over the defaults, so their help states the default).
fn help_and_default(a: &clap::Arg) -> (String, String) {
    let help = a
        .get_long_help()
        .or(a.get_help())
        .map(|s| s.to_string())
        .unwrap_or_default();
    let help = help.split_whitespace().collect::<Vec<_>>().join(" ");
    let defaults: Vec<String> = a
        .get_default_values()
        .iter()
        .map(|v| v.to_string_lossy().into_owned())
        .collect();
    let (help, stated) = split_default(&help);
    let default = if !defaults.is_empty() && a.get_action().takes_values() {
        format!("`{}`", defaults.join(","))
    } else if let Some(s) = stated {
        if s.contains('`') {
            escape(&s)
        } else {
            format!("`{s}`")
        }
    } else {
        String::new()
    };
    (help, default)
}

/// Splits `text [default: X] more` into (`text more`, Some(X)); brackets inside X are matched.
pub fn split_default(text: &str) -> (String, Option<String>) {
    let Some(start) = text.find("[default: ") else {
        return (text.to_string(), None);
    };
    let inner = start + "[default: ".len();
    let mut depth = 1usize;
    for (i, ch) in text[inner..].char_indices() {
        match ch {
            '[' => depth += 1,
            ']' => {
                depth -= 1;
                if depth == 0 {
                    let value = text[inner..inner + i].trim().to_string();
                    let before = text[..start].trim_end();
                    let after = text[inner + i + 1..].trim_start();
                    let joined = match (before.is_empty(), after.is_empty()) {
                        (_, true) => before.to_string(),
                        (true, false) => after.to_string(),
                        (false, false) if after.starts_with(['.', ',', ';']) => {
                            format!("{before}{after}")
                        }
                        (false, false) => format!("{before} {after}"),
                    };
                    return (joined, Some(value));
                }
            }
            _ => {}
        }
    }
    (text.to_string(), None)
}

/// Markdown-safe text: `|` escaped (tables), and outside `code spans` the characters a renderer
/// would read as HTML or emphasis (`<`, `>`, `*`).
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut code = false;
    for ch in text.chars() {
        match ch {
            '`' => {
                code = !code;
                out.push(ch);
            }
            '|' => out.push_str("\\|"),
            '<' if !code => out.push_str("&lt;"),
            '>' if !code => out.push_str("&gt;"),
            '*' if !code => out.push_str("\\*"),
            _ => out.push(ch),
        }
    }
    out
}

/// The files a command writes into its output folder: from the lists the folder's ownership
/// checks use ([`super::folder::RUN_FILES`], [`super::folder::COMMANDS`]); the commands that
/// write elsewhere are described by hand (marked below).
fn output_files(command: &str) -> Option<String> {
    let list = |files: &[&str]| {
        files
            .iter()
            .filter(|f| !f.starts_with('.'))
            .map(|f| format!("`{f}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let run_files = list(super::folder::RUN_FILES);
    let derived = match command {
        "run" | "resume" => Some(format!(
            "{run_files} in `--out` (the checkpoint only while the run is unfinished; \
             `material_cells.csv` on the material grid only)"
        )),
        _ => super::folder::COMMANDS
            .iter()
            .find(|(c, files)| *c == command && !files.is_empty())
            .map(|(_, files)| format!("{} in `--out`", list(files))),
    };
    // Written by hand: the commands whose outputs are not one fixed list of names.
    derived.or(match command {
        "sweep" => Some(
            "`sweep.json` (the grid), `sweep.csv` (one row per case) and `cases/<case>/` (each \
             case's outputs, those of `run`) in `--out`"
                .to_string(),
        ),
        "merge" => Some("`sweep.csv` in `--out` (default: the first folder)".to_string()),
        "figures" => Some(
            "`fig1`, `fig2a`, `fig2b`, `fig3` as `.png` and `.svg`; their data `fig1.csv`, \
             `fig2a.csv`, `fig2b_flux.csv`, `fig2b_phi.csv`, `fig3.csv` and `fig3_fit.json`; in \
             `--out`"
                .to_string(),
        ),
        "reproduce" => Some("the claims table, a Markdown file, at `--out`".to_string()),
        "docs" => Some("this reference, at `--out` or on standard output".to_string()),
        _ => None,
    })
}

/// clap's exit code for a malformed command line, without exiting.
fn usage_exit_code() -> i32 {
    use clap::Parser;
    Cli::try_parse_from(["gelcollapse", "--no-such-flag"]).map_or_else(|e| e.exit_code(), |_| 0)
}

/// Every key a configuration file may hold, as its parser names them (the list serde gives
/// with an unknown key).
pub fn configuration_keys() -> Vec<String> {
    let Err(e) = toml::from_str::<ConfigFile>("zz_not_a_key = 0\n") else {
        return Vec::new();
    };
    let msg = e.message().to_string();
    let Some((_, list)) = msg.split_once("expected one of ") else {
        return Vec::new();
    };
    list.split(", ")
        .map(|k| k.trim().trim_matches('`').to_string())
        .filter(|k| !k.is_empty())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_split_from_the_help() {
        assert_eq!(
            split_default("End time [t_s], > 0 [default: 4]."),
            ("End time [t_s], > 0.".to_string(), Some("4".to_string()))
        );
        assert_eq!(
            split_default("Folder [default: results/<a>_[b]] here"),
            (
                "Folder here".to_string(),
                Some("results/<a>_[b]".to_string())
            )
        );
        assert_eq!(
            split_default("No default"),
            ("No default".to_string(), None)
        );
    }

    #[test]
    fn markdown_is_escaped_outside_code() {
        assert_eq!(escape("a|b <x> `<y>` F*L"), "a\\|b &lt;x&gt; `<y>` F\\*L");
    }

    #[test]
    fn the_configuration_keys_are_the_parsers() {
        let keys = configuration_keys();
        for k in [
            "phi0",
            "phi_m",
            "cells",
            "t_end",
            "times",
            "out",
            "max_steps",
        ] {
            assert!(keys.iter().any(|x| x == k), "{k} missing from {keys:?}");
        }
    }
}
