//! docs/reference.md is what `gelcollapse docs` writes today: a flag added, renamed or
//! reworded without regenerating the reference fails here.

use std::path::Path;

use crate::common;

const REGENERATE: &str =
    "regenerate it with `make docs` (or `gelcollapse docs --out docs/reference.md`) and commit it";

#[test]
fn the_committed_reference_is_current() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(gelcollapse::cli::docs::REFERENCE_PATH);
    let committed = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; {REGENERATE}", path.display()));
    let current = gelcollapse::cli::docs::reference_markdown();
    if committed != current {
        let (line, ours, theirs) = committed
            .lines()
            .zip(current.lines())
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .map(|(i, (a, b))| (i + 1, a.to_string(), b.to_string()))
            .unwrap_or_else(|| {
                let n = committed.lines().count().min(current.lines().count());
                (n + 1, "(end)".to_string(), "(end)".to_string())
            });
        panic!(
            "{} is stale: {REGENERATE}.\nFirst difference, line {line}:\n  committed: {ours}\n  \
             the program: {theirs}",
            path.display()
        );
    }
}

#[test]
fn the_reference_lists_every_command_and_flag() {
    use clap::CommandFactory;
    let text = gelcollapse::cli::docs::reference_markdown();
    let cli = gelcollapse::cli::Cli::command();
    for c in cli.get_subcommands().filter(|c| !c.is_hide_set()) {
        let heading = format!("\n## gelcollapse {}\n", c.get_name());
        let start = text
            .find(&heading)
            .unwrap_or_else(|| panic!("no section for {}", c.get_name()));
        let end = text[start + 1..]
            .find("\n## ")
            .map_or(text.len(), |i| start + 1 + i);
        let section = &text[start..end];
        for a in c.get_arguments().filter(|a| !a.is_hide_set()) {
            if let Some(long) = a.get_long().filter(|l| *l != "help") {
                assert!(
                    section.contains(&format!("| `--{long}` |")),
                    "--{long} of {} missing from its section",
                    c.get_name()
                );
            }
        }
    }
    // Hidden flags stay out; the exit codes are the program's.
    for hidden in [
        "inject-fault-at",
        "checkpoint-every-steps",
        "pause-after-step",
    ] {
        assert!(!text.contains(hidden), "{hidden}");
    }
    assert!(text.contains("| 2 | bad input"), "{text}");
    assert!(text.contains("130 (SIGINT)"), "{text}");
}

#[test]
fn the_docs_command_writes_the_reference() {
    let (_dir, out) = common::temp_out("reference.md");
    common::gelcollapse()
        .args(["docs", "--out"])
        .arg(&out)
        .assert()
        .success();
    let written = std::fs::read_to_string(&out).unwrap();
    assert_eq!(written, gelcollapse::cli::docs::reference_markdown());
    let stdout = common::gelcollapse().arg("docs").output().unwrap();
    assert!(stdout.status.success());
    assert!(String::from_utf8_lossy(&stdout.stdout).starts_with("# Command reference"));
}
