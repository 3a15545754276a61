//! Nothing the user has is lost: a command's inputs are never written, a finished run survives
//! a re-run until the new one is complete, a pipe never hangs a command, and every input the
//! solvers cannot take is refused up front.

use crate::common;
use common::{gelcollapse, Ends};
use gelcollapse::checkpoint::fnv1a;
use std::fs;
use std::path::Path;

fn checksum(p: &Path) -> u64 {
    fnv1a(&fs::read(p).unwrap())
}

/// h(t) of the default case at a few times in natural units, as a user's data or solution.
const H_DATA: &str = "t,h\n0,1\n0.5,0.999\n1,0.99\n2,0.95\n3,0.9\n4,0.85\n";

#[test]
fn an_input_file_that_is_an_output_of_the_command_is_refused_even_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let r1 = d.join("R1");
    fs::create_dir_all(&r1).unwrap();
    let data = r1.join("fit.csv");
    fs::write(&data, H_DATA).unwrap();
    let before = checksum(&data);
    gelcollapse()
        .args([
            "fit",
            "--free",
            "phi0",
            "--cells",
            "32",
            "--data-units",
            "natural",
            "--force",
            "--data",
        ])
        .arg(&data)
        .arg("--out")
        .arg(&r1)
        .assert()
        .exits_saying_all(2, &["the input file", "fit.csv", "never overwritten"]);
    assert_eq!(checksum(&data), before, "fit replaced its own --data");

    // The same file through another spelling of the folder.
    let r2 = d.join("R2");
    fs::create_dir_all(&r2).unwrap();
    let solution = r2.join("compare.csv");
    fs::write(&solution, H_DATA).unwrap();
    let before = checksum(&solution);
    gelcollapse()
        .current_dir(d)
        .args([
            "compare",
            "--no-cache",
            "--force",
            "--solution",
            "R2/../R2/compare.csv",
        ])
        .args(["--out", "R2"])
        .assert()
        .exits_saying_all(2, &["the input file", "compare.csv"]);
    assert_eq!(
        checksum(&solution),
        before,
        "compare replaced its own --solution"
    );

    // A run's configuration file named like one of its outputs.
    let r3 = d.join("R3");
    fs::create_dir_all(&r3).unwrap();
    let config = r3.join("profiles.csv");
    fs::write(&config, "u = 30.0\ncells = 32\nt_end = 0.1\n").unwrap();
    let before = checksum(&config);
    gelcollapse()
        .args(["run", "--no-progress", "--force", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&r3)
        .assert()
        .exits_saying_all(2, &["the input file", "profiles.csv"]);
    assert_eq!(checksum(&config), before, "run replaced its own --config");
}

/// Runs the program with `args` in `dir`: its exit code and stderr, or a failure if it has not
/// ended within a minute (it waits on something that never comes); it is killed then.
fn ends_by_itself(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    use assert_cmd::cargo::CommandCargoExt;
    let mut child = std::process::Command::cargo_bin("gelcollapse")
        .unwrap()
        .args(args)
        .current_dir(dir)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(60) {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("{args:?} hangs");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_fifo_as_any_input_is_refused_without_waiting_for_a_writer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let made = std::process::Command::new("mkfifo")
        .arg(d.join("f"))
        .status()
        .unwrap();
    assert!(made.success());
    fs::write(d.join("h.csv"), H_DATA).unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["fit", "--free", "phi0", "--data", "f", "--out", "o1"],
            "not a regular file",
        ),
        (
            &["compare", "--no-cache", "--solution", "f", "--out", "o2"],
            "not a regular file",
        ),
        (
            &[
                "compare",
                "--no-cache",
                "--solution",
                "h.csv",
                "--profiles",
                "f",
                "--out",
                "o3",
            ],
            "not a regular file",
        ),
        (
            &["run", "--no-progress", "--config", "f", "--out", "o4"],
            "not a regular file",
        ),
        (
            &["converge", "--config", "f", "--out", "o5"],
            "not a regular file",
        ),
        (
            &[
                "run",
                "--no-progress",
                "--cells",
                "32",
                "--t-end",
                "0.1",
                "--checkpoint",
                "f",
            ],
            "not a regular file",
        ),
        (&["resume", "f"], "not a regular file"),
    ];
    for (args, message) in cases {
        let (code, err) = ends_by_itself(d, args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
    }
}

#[test]
fn compare_takes_the_profiles_of_this_programs_own_ida_and_cvode_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for solver in ["ida", "cvode"] {
        gelcollapse()
            .current_dir(d)
            .args(["run", "--no-progress", "--solver", solver, "--cells", "200"])
            .args(["--t-end", "1", "--times", "0:1:11", "--out", solver])
            .assert()
            .success();
        // The case holds what is tested: the solvers' round-off below 0 in the empty cells.
        let profiles = fs::read_to_string(d.join(solver).join("profiles.csv")).unwrap();
        let lowest = profiles
            .lines()
            .skip(1)
            .filter_map(|l| l.split(',').nth(2)?.parse::<f64>().ok())
            .fold(f64::INFINITY, f64::min);
        assert!(lowest < 0.0, "{solver}: no phi below 0 (lowest {lowest})");
        gelcollapse()
            .current_dir(d)
            .args(["compare", "--no-cache", "--reference-cells", "100,200"])
            .args(["--solution", &format!("{solver}/interface.csv")])
            .args(["--profiles", &format!("{solver}/profiles.csv")])
            .args(["--out", &format!("cmp-{solver}")])
            .assert()
            .success();
    }
    // Below the round-off: refused naming the file's line.
    let text = "t,z,phi\n0,0.25,0.2\n0,0.75,-0.001\n";
    fs::write(d.join("p.csv"), text).unwrap();
    gelcollapse()
        .current_dir(d)
        .args(["compare", "--no-cache", "--solution", "ida/interface.csv"])
        .args(["--profiles", "p.csv", "--out", "cmp-bad"])
        .assert()
        .exits_saying_all(2, &["p.csv line 3", "phi = -0.001 lies outside [-1e-6, 1)"]);
}

#[test]
fn times_the_solvers_cannot_step_to_are_refused_up_front_by_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fs::write(d.join("d.csv"), "t,h\n0,1\n1e-200,0.99\n1,0.9\n2,0.8\n").unwrap();
    let small = ["--cells", "32", "--no-progress"];
    let mut cases: Vec<(Vec<&str>, &str)> = Vec::new();
    for solver in ["ida", "cvode", "explicit", "auto"] {
        cases.push((
            vec!["run", "--solver", solver, "--t-end", "1e-300"],
            "invalid `t_end` = 1e-300: must be >= 1e-100",
        ));
        cases.push((
            vec!["run", "--solver", solver, "--t-end", "5e-324"],
            "invalid `t_end` = 5e-324",
        ));
        cases.push((
            vec![
                "run",
                "--solver",
                solver,
                "--t-end",
                "1",
                "--times",
                "0,1e-200,0.5",
            ],
            "invalid `times` = 1e-200",
        ));
    }
    cases.push((
        vec!["converge", "--t-end", "1e-300"],
        "invalid `t_end` = 1e-300",
    ));
    cases.push((
        vec!["validate", "--t-end", "1e-300"],
        "invalid `t_end` = 1e-300",
    ));
    cases.push((
        vec!["sensitivity", "--t-end", "1e-300"],
        "invalid `t_end` = 1e-300",
    ));
    cases.push((
        vec!["sensitivity", "--times", "1e-200,0.5"],
        "the solvers cannot step below",
    ));
    cases.push((
        vec![
            "fit",
            "--free",
            "phi0",
            "--data",
            "d.csv",
            "--data-units",
            "natural",
        ],
        "d.csv line 3: t = 1e-200 t_s is below 1e-100 t_s",
    ));
    for (i, (args, message)) in cases.iter().enumerate() {
        let out = format!("o{i}");
        let mut command = gelcollapse();
        command.current_dir(d).args(args).args(["--out", &out]);
        if args[0] == "run" {
            command.args(small);
        }
        command.assert().exits_saying(2, message);
    }
}
