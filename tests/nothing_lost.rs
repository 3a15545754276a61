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
/// ended within 300 s (it waits on something that never comes; it ends in milliseconds
/// otherwise); it is killed then.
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
        if start.elapsed() > std::time::Duration::from_secs(300) {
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

/// Starts the program with `args` in `dir`, stdout discarded and stderr piped.
fn spawn_in(dir: &Path, args: &[&str]) -> std::process::Child {
    use assert_cmd::cargo::CommandCargoExt;
    std::process::Command::cargo_bin("gelcollapse")
        .unwrap()
        .args(args)
        .current_dir(dir)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Sends signal `name` (e.g. "HUP") to `child` and waits for it: its exit code and stderr.
fn signal(child: std::process::Child, name: &str) -> (Option<i32>, String) {
    let sent = std::process::Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_home_folder_is_refused_as_an_output_folder() {
    let dir = tempfile::tempdir().unwrap();
    let home = dir.path().join("home");
    fs::create_dir_all(&home).unwrap();
    gelcollapse()
        .env("HOME", &home)
        .args([
            "run",
            "--no-progress",
            "--cells",
            "32",
            "--t-end",
            "0.1",
            "--out",
        ])
        .arg(&home)
        .assert()
        .exits_saying(2, "it is the home folder");
    assert_eq!(
        fs::read_dir(&home).unwrap().count(),
        0,
        "files written into HOME"
    );
    // Through another spelling, for another command.
    gelcollapse()
        .env("HOME", &home)
        .current_dir(&home)
        .args(["velocity", "--cells", "32", "--out", "."])
        .assert()
        .exits_saying(2, "it is the home folder");
    assert_eq!(
        fs::read_dir(&home).unwrap().count(),
        0,
        "files written into HOME"
    );
}

#[test]
fn an_interrupted_fit_says_what_is_kept_and_how_to_go_on() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fs::write(d.join("d.csv"), H_DATA).unwrap();
    let child = spawn_in(
        d,
        &[
            "fit",
            "--free",
            "phi0,phi_m,ell",
            "--cells",
            "4000",
            "--data",
            "d.csv",
            "--data-units",
            "natural",
            "--out",
            "f",
        ],
    );
    let mut child = child;
    // The manifest is written once the folder is claimed, before the fit starts.
    common::wait_for_file(&mut child, &d.join("f/.gelcollapse-fit.json"));
    let (code, err) = signal(child, "INT");
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains("fit interrupted by SIGINT") && err.contains("run the same command again"),
        "{err}"
    );
}

#[test]
fn sighup_stops_a_run_with_its_checkpoint_as_sigterm_does() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let child = spawn_in(
        d,
        &[
            "run",
            "--no-progress",
            "--cells",
            "1000",
            "--t-end",
            "2e3",
            "--pause-after-step",
            "20",
            "--out",
            "r",
        ],
    );
    let (code, err) = common::until_paused(child).signal("HUP");
    assert_eq!(code, Some(129), "{err}");
    assert!(err.contains("interrupted by SIGHUP"), "{err}");
    assert!(d.join("r/checkpoint.gck").is_file(), "{err}");
    let s = common::read_json(&d.join("r/summary.json"));
    assert_eq!(s["results"]["status"], "interrupted");
}

#[test]
fn messages_name_the_input_given_in_the_way_a_person_writes_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fs::write(d.join("d.csv"), H_DATA).unwrap();
    gelcollapse()
        .current_dir(d)
        .args([
            "fit",
            "--free",
            "phi0",
            "--fixed",
            "ell=1e300",
            "--data",
            "d.csv",
        ])
        .args(["--data-units", "natural", "--out", "f"])
        .assert()
        .exits_saying(2, "invalid `ell` = 1e300 (--fixed; ell sets l_r");
    let out = gelcollapse()
        .current_dir(d)
        .args([
            "run", "--solver", "explicit", "--cfl", "1e300", "--out", "r",
        ])
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    assert!(err.contains("invalid `cfl` = 1e300"), "{err}");
    assert!(!err.contains("0000000000"), "{err}");
}

#[test]
fn the_final_mass_error_is_never_above_the_largest() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Cases where the two used to differ by round-off (different summations).
    for (solver, cells) in [
        ("ida", "50"),
        ("ida", "100"),
        ("explicit", "64"),
        ("auto", "100"),
    ] {
        let out = format!("{solver}-{cells}");
        gelcollapse()
            .current_dir(d)
            .args(["run", "--no-progress", "--solver", solver, "--cells", cells])
            .args(["--t-end", "0.5", "--out", &out])
            .assert()
            .success();
        let s = common::read_json(&d.join(&out).join("summary.json"));
        let (last, most) = (
            s["results"]["mass_error"].as_f64().unwrap(),
            s["results"]["max_mass_error"].as_f64().unwrap(),
        );
        assert!(
            last <= most,
            "{out}: mass_error {last} > max_mass_error {most}"
        );
    }
}

/// The checksum of every visible file in `dir`, by name.
fn visible_files(dir: &Path) -> Vec<(String, u64)> {
    let mut files: Vec<(String, u64)> = fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .map(|n| {
            let sum = checksum(&dir.join(&n));
            (n, sum)
        })
        .collect();
    files.sort();
    files
}

/// The inode of the run manifest in `dir` (each claim writes a new one).
fn manifest_inode(dir: &Path) -> Option<u64> {
    use std::os::unix::fs::MetadataExt;
    fs::metadata(dir.join(".gelcollapse-run.json"))
        .ok()
        .map(|m| m.ino())
}

#[test]
fn an_interrupted_rerun_leaves_the_finished_run_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args = [
        "run",
        "--no-progress",
        "--cells",
        "2000",
        "--t-end",
        "2e3",
        "--out",
        "r",
    ];
    // The very same command again, into its own completed run.
    gelcollapse().current_dir(d).args(args).assert().success();
    let before = visible_files(&d.join("r"));
    assert!(before.iter().any(|(n, _)| n == "profiles.png"));
    let inode = manifest_inode(&d.join("r"));
    // Paused after a step (the hidden test flag, not part of the run's inputs): the signal
    // lands mid-run, after the claim.
    let child = spawn_in(d, &[&args[..], &["--pause-after-step", "20"]].concat());
    let paused = common::until_paused(child);
    assert_ne!(manifest_inode(&d.join("r")), inode, "claimed anew");
    let (code, err) = paused.signal("INT");
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains("run's outputs in r are kept as they were"),
        "{err}"
    );
    let after: Vec<(String, u64)> = visible_files(&d.join("r"))
        .into_iter()
        .filter(|(n, _)| n != "checkpoint.gck")
        .collect();
    assert_eq!(after, before, "the completed run's files changed");
    let s = common::read_json(&d.join("r/summary.json"));
    assert_eq!(s["results"]["status"], "completed");
    assert!(d.join("r/checkpoint.gck").is_file(), "{err}");

    // Another run forced into a completed one: the old files stay until the new set is in.
    gelcollapse()
        .current_dir(d)
        .args([
            "run",
            "--no-progress",
            "--cells",
            "64",
            "--t-end",
            "0.5",
            "--out",
            "s",
        ])
        .assert()
        .success();
    let before = visible_files(&d.join("s"));
    let inode = manifest_inode(&d.join("s"));
    let child = spawn_in(
        d,
        &[
            "run",
            "--no-progress",
            "--cells",
            "4000",
            "--t-end",
            "1e5",
            "--u",
            "20",
            "--force",
            "--pause-after-step",
            "20",
            "--out",
            "s",
        ],
    );
    let paused = common::until_paused(child);
    assert_ne!(manifest_inode(&d.join("s")), inode, "claimed anew");
    let (code, err) = paused.signal("TERM");
    assert_eq!(code, Some(143), "{err}");
    let after: Vec<(String, u64)> = visible_files(&d.join("s"))
        .into_iter()
        .filter(|(n, _)| n != "checkpoint.gck")
        .collect();
    assert_eq!(after, before, "the completed run's files changed");
    // The folder now reads as the new run, interrupted: its own command resumes it.
    assert!(d.join("s/checkpoint.gck").is_file());
}

#[test]
fn a_second_signal_during_the_shutdown_is_noted_and_the_writes_finish() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let child = spawn_in(
        d,
        &[
            "run",
            "--no-progress",
            "--cells",
            "4000",
            "--t-end",
            "1e5",
            "--pause-after-step",
            "20",
            "--out",
            "r",
        ],
    );
    let (code, err) = common::until_paused(child).signal_times("INT", 2);
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("interrupted by SIGINT"), "{err}");
    let s = common::read_json(&d.join("r/summary.json"));
    assert_eq!(s["results"]["status"], "interrupted");
    assert!(gelcollapse::cli::folder::is_checkpoint_file(
        &d.join("r/checkpoint.gck")
    ));
    let temporaries: Vec<String> = fs::read_dir(d.join("r"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp") || n.contains(".tmp."))
        .collect();
    assert!(temporaries.is_empty(), "{temporaries:?}");
}

/// A checkpoint of a short IDA run on 64 cells stopped after 20 steps, writing into `out`.
fn small_checkpoint(out: &Path) -> gelcollapse::checkpoint::Checkpoint {
    use gelcollapse::simulation::{run_with, Monitor, RunConfig};
    struct After(u64);
    impl Monitor for After {
        fn stop_requested(&mut self) -> bool {
            self.0 = self.0.saturating_sub(1);
            self.0 == 0
        }
    }
    let mut config = RunConfig {
        t_end: 0.5,
        times: vec![0.0, 0.25, 0.5],
        ..RunConfig::default()
    };
    config.params.cells = 64;
    let r = run_with(&config, None, &mut After(20));
    assert!(r.stopped);
    gelcollapse::checkpoint::Checkpoint::from_record(&r, out).unwrap()
}

/// `gelcollapse ARGS` in `dir` under a 2 GB address-space limit: its exit code and stderr.
fn under_2gb(dir: &Path, args: &str) -> (Option<i32>, String) {
    let bin = assert_cmd::cargo::cargo_bin("gelcollapse");
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 2000000 && exec '{}' {args}",
            bin.display()
        ))
        .current_dir(dir)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn an_oversized_checkpoint_is_refused_from_its_header_without_reading_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let big = 4u64 << 30;
    // Sparse files of 4 GB: the magic bytes and a layout version this program does not read;
    // the magic, version 1 and no header; and a real checkpoint extended.
    let sparse = |name: &str, head: &[u8]| {
        let f = fs::File::create(d.join(name)).unwrap();
        use std::io::Write;
        (&f).write_all(head).unwrap();
        f.set_len(big).unwrap();
    };
    let mut v0 = b"GELCKPT\n".to_vec();
    v0.extend_from_slice(&0u32.to_le_bytes());
    v0.extend_from_slice(&100u64.to_le_bytes());
    sparse("v0.gck", &v0);
    let mut v1 = b"GELCKPT\n".to_vec();
    v1.extend_from_slice(&1u32.to_le_bytes());
    v1.extend_from_slice(&0u64.to_le_bytes());
    sparse("v1.gck", &v1);
    sparse("real.gck", &small_checkpoint(&d.join("r")).to_bytes());
    for (file, message) in [
        ("v0.gck", "layout version 0, this program reads version 1"),
        ("v1.gck", "its header does not parse"),
        (
            "real.gck",
            "truncated or extended: 4294967296 bytes where its header announces",
        ),
    ] {
        let (code, err) = under_2gb(d, &format!("resume {file}"));
        assert_eq!(code, Some(2), "{file}: {err}");
        assert!(err.contains(message), "{file}: {err}");
    }
}

#[test]
fn resume_after_moving_the_folder_continues_where_the_checkpoint_is() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fs::create_dir_all(d.join("R7")).unwrap();
    small_checkpoint(&d.join("R7"))
        .write(&d.join("R7/checkpoint.gck"))
        .unwrap();
    fs::rename(d.join("R7"), d.join("R7moved")).unwrap();
    gelcollapse()
        .current_dir(d)
        .args(["resume", "R7moved/checkpoint.gck", "--no-progress"])
        .assert()
        .succeeds_saying(&["the run's folder was moved: resuming into"]);
    assert!(!d.join("R7").exists(), "resume recreated the old folder");
    let s = common::read_json(&d.join("R7moved/summary.json"));
    assert_eq!(s["results"]["status"], "completed");
    assert!(!d.join("R7moved/checkpoint.gck").exists());
}

#[test]
fn two_runs_sharing_one_checkpoint_file_one_runs_the_other_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = spawn_in(
        d,
        &[
            "run",
            "--no-progress",
            "--cells",
            "4000",
            "--t-end",
            "1e5",
            "--pause-after-step",
            "20",
            "--out",
            "a",
            "--checkpoint",
            "shared.gck",
        ],
    );
    let a = common::until_paused(a);
    gelcollapse()
        .current_dir(d)
        .args([
            "run",
            "--no-progress",
            "--cells",
            "64",
            "--t-end",
            "0.5",
            "--out",
            "b",
        ])
        .args(["--checkpoint", "shared.gck"])
        .assert()
        .exits_saying(
            2,
            "refusing --checkpoint shared.gck: another gelcollapse uses it (pid",
        );
    assert!(!d.join("b").exists(), "the refused run created its folder");
    // The first run keeps its checkpoint to the end: stopped, it is there to resume.
    let (code, err) = a.signal("TERM");
    assert_eq!(code, Some(143), "{err}");
    assert!(gelcollapse::cli::folder::is_checkpoint_file(
        &d.join("shared.gck")
    ));
}

#[test]
fn a_sweep_leaves_an_unrelated_run_in_a_case_folder_alone() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sweep = [
        "sweep", "--phi0", "0.2,0.3", "--cells", "64", "--t-end", "0.5", "--jobs", "1", "--out",
        "s",
    ];
    gelcollapse().current_dir(d).args(sweep).assert().success();
    let cases: Vec<_> = fs::read_dir(d.join("s/cases"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(cases.len(), 2);
    // Another run written into one case's folder (with --force, which that run may use).
    let case = &cases[0];
    gelcollapse()
        .args([
            "run",
            "--no-progress",
            "--cells",
            "64",
            "--t-end",
            "0.5",
            "--u",
            "10",
            "--force",
            "--out",
        ])
        .arg(case)
        .assert()
        .success();
    let before = visible_files(case);
    let out = gelcollapse().current_dir(d).args(sweep).assert();
    let stdout = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
    assert!(stdout.contains("1 failed"), "{stdout}");
    assert_eq!(
        visible_files(case),
        before,
        "the sweep replaced another run's files"
    );
    let table = fs::read_to_string(d.join("s/sweep.csv")).unwrap();
    assert!(table.contains("not this case's run: left alone"), "{table}");
}

#[test]
fn every_field_read_back_from_a_checkpoint_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    type Edit = fn(&mut gelcollapse::checkpoint::Checkpoint);
    // Each edit is written with a valid checksum (to_bytes computes it).
    let edits: Vec<(&str, Edit, &str)> = vec![
        (
            "delay",
            |c| c.trajectory.delay_time = Some(-1.0),
            "its delay time -1 t_s",
        ),
        (
            "snapshot phi",
            |c| c.trajectory.snapshots[0].phi[3] = 2.0,
            "snapshot 0 (t = 0): phi = 2 in cell 3",
        ),
        (
            "interface h",
            |c| c.trajectory.interface[1].1 = 5.0,
            "interface point 1: h = 5 H",
        ),
        (
            "interface order",
            |c| c.trajectory.interface[2].0 = -1.0,
            "interface point 2: t = -1 t_s",
        ),
        (
            "mass error",
            |c| c.trajectory.max_mass_error = f64::NAN,
            "its largest mass error NaN",
        ),
        (
            "phi range",
            |c| c.trajectory.phi_range.1 = 2.0,
            "its phi range",
        ),
        (
            "restart",
            |c| c.stats.resumed_at = vec![1e300],
            "its restart time 1e300",
        ),
        (
            "time",
            |c| c.t = 1e300,
            "time 1e300 t_s is not in [0, t_end = 0.5)",
        ),
    ];
    for (name, edit, message) in edits {
        let out = d.join(name.replace(' ', "-"));
        fs::create_dir_all(&out).unwrap();
        let mut ck = small_checkpoint(&out);
        edit(&mut ck);
        let path = out.join("checkpoint.gck");
        fs::write(&path, ck.to_bytes()).unwrap();
        let e = gelcollapse::checkpoint::Checkpoint::read(&path)
            .unwrap_err()
            .to_string();
        assert!(e.contains(message), "{name}: {e}");
        gelcollapse()
            .args(["resume", "--no-progress"])
            .arg(&path)
            .assert()
            .exits_saying(2, message);
        assert!(!out.join("summary.json").exists(), "{name}");
    }
}
