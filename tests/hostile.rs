//! The program as a hostile user tries it: every abuse is a case of these tables,
//! with its exit code, the message naming the culprit, and the state of the files afterwards
//! (which exist, and unchanged checksums of the user's own files).

use assert_cmd::cargo::CommandCargoExt;
use gelcollapse::checkpoint::{fnv1a, Checkpoint};
use gelcollapse::simulation::{run_with, Monitor, RunConfig, SolverSettings};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::common;

fn bin() -> Command {
    Command::cargo_bin("gelcollapse").unwrap()
}

/// Small, fast case flags.
const SMALL: &[&str] = &["--cells", "64", "--t-end", "0.5", "--no-progress"];

fn checksum(p: &Path) -> Option<u64> {
    fs::read(p).ok().map(|b| fnv1a(&b))
}

/// A checkpoint of a short IDA run stopped after 20 steps, that writes into `out`.
fn checkpoint_of(out: &Path, u: f64) -> Checkpoint {
    struct After(u64);
    impl Monitor for After {
        fn stop_requested(&mut self) -> bool {
            self.0 = self.0.saturating_sub(1);
            self.0 == 0
        }
    }
    let mut config = RunConfig {
        t_end: 0.5,
        solver: SolverSettings::default(),
        ..RunConfig::default()
    };
    config.params.cells = 64;
    config.params.u = u;
    config.times = vec![0.0, 0.25, 0.5];
    let r = run_with(&config, None, &mut After(20));
    assert!(r.stopped);
    Checkpoint::from_record(&r, out).unwrap()
}

/// One command line of a table and what it must leave behind.
struct Case {
    /// What it tries.
    name: &'static str,
    /// Arguments; `{d}` is replaced by the case's own folder.
    args: Vec<String>,
    /// Exit code.
    code: i32,
    /// Text the error (stderr) must hold, naming the culprit.
    message: &'static str,
    /// Files (relative to `{d}`) that must exist afterwards.
    exist: Vec<&'static str>,
    /// Files that must not exist afterwards.
    absent: Vec<&'static str>,
}

fn case(
    name: &'static str,
    args: &[&str],
    code: i32,
    message: &'static str,
    exist: &[&'static str],
    absent: &[&'static str],
) -> Case {
    Case {
        name,
        args: args.iter().map(|s| s.to_string()).collect(),
        code,
        message,
        exist: exist.to_vec(),
        absent: absent.to_vec(),
    }
}

/// Runs each case in a fresh folder prepared by `setup`; every file `setup` wrote (the user's
/// files and earlier runs) must keep its checksum unless the case lists it as changed by name
/// in `absent`.
fn check(cases: Vec<Case>, setup: impl Fn(&Path)) {
    for c in cases {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        setup(d);
        let before: Vec<(PathBuf, Option<u64>)> = walk(d)
            .into_iter()
            .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
            .map(|p| {
                let sum = checksum(&p);
                (p, sum)
            })
            .collect();
        let args: Vec<String> = c
            .args
            .iter()
            .map(|a| a.replace("{d}", d.to_str().unwrap()))
            .collect();
        let out = bin()
            .args(&args)
            .current_dir(d)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(c.code),
            "{}: {args:?}\nstderr: {err}",
            c.name
        );
        assert!(
            err.contains(c.message),
            "{}: stderr lacks {:?}:\n{err}",
            c.name,
            c.message
        );
        assert!(!err.contains("panicked"), "{}: {err}", c.name);
        for f in &c.exist {
            assert!(d.join(f).exists(), "{}: {f} missing", c.name);
        }
        for f in &c.absent {
            assert!(!d.join(f).exists(), "{}: {f} exists", c.name);
        }
        if c.code != 0 {
            for (p, sum) in &before {
                assert_eq!(
                    checksum(p),
                    *sum,
                    "{}: {} was changed by a refused command",
                    c.name,
                    p.display()
                );
            }
        }
        scan_finite(d);
    }
}

fn walk(d: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in fs::read_dir(d).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// No CSV under `d` holds NaN or inf.
fn scan_finite(d: &Path) {
    for p in walk(d) {
        // validation.csv leaves a missing value (no T_d, no linear regime) empty.
        if p.extension().is_some_and(|e| e == "csv") {
            let text = fs::read_to_string(&p).unwrap();
            for l in text.lines().skip(1) {
                for f in l.split(',') {
                    let lower = f.trim().to_ascii_lowercase();
                    assert!(
                        !(lower.contains("nan") || lower.contains("inf")),
                        "{}: {l}",
                        p.display()
                    );
                }
            }
        }
    }
}

fn small_run(d: &Path, out: &str, extra: &[&str]) {
    let st = bin()
        .arg("run")
        .args(SMALL)
        .args(extra)
        .args(["--out", out])
        .current_dir(d)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success(), "setup run {out} {extra:?}");
}

fn run_args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["run"];
    v.extend_from_slice(SMALL);
    v.extend_from_slice(extra);
    v
}

#[test]
fn data_loss_cases_leave_every_user_file_as_it_was() {
    let setup = |d: &Path| {
        fs::create_dir_all(d.join("o")).unwrap();
        fs::write(d.join("o/precious.txt"), "my notes").unwrap();
        fs::write(d.join("c.toml"), "u = 30.0\n").unwrap();
        small_run(d, "o/a", &[]);
        // An interrupted run: its checkpoint, no summary.
        let ck = checkpoint_of(&d.join("o/int"), 30.0);
        fs::create_dir_all(d.join("o/int")).unwrap();
        ck.write(&d.join("o/int/checkpoint.gck")).unwrap();
        // A checkpoint of one run kept outside its folder, whose folder another run took.
        checkpoint_of(&d.join("o/taken"), 20.0)
            .write(&d.join("o/elsewhere.gck"))
            .unwrap();
        small_run(d, "o/taken", &["--u", "10"]);
        // Files a user keeps in a folder: not a run's.
        fs::create_dir_all(d.join("o/user")).unwrap();
        fs::write(d.join("o/user/profiles.csv"), "t,z,phi\n0,0,0.1\n").unwrap();
    };
    let cases = vec![
        case(
            "--checkpoint on a user's file",
            &run_args(&["--out", "o/b", "--checkpoint", "o/precious.txt"]),
            2,
            "refusing --checkpoint o/precious.txt: the file exists and is not a gelcollapse checkpoint",
            &["o/precious.txt"],
            &["o/b/summary.json"],
        ),
        case(
            "--checkpoint on the run's own summary.json",
            &run_args(&["--out", "o/a", "--checkpoint", "o/a/summary.json"]),
            2,
            "it is summary.json, an output of this run",
            &["o/a/summary.json"],
            &[],
        ),
        case(
            "--checkpoint on the run's own profiles.csv through another spelling",
            &run_args(&["--out", "o/a", "--checkpoint", "o/../o/a/profiles.csv"]),
            2,
            "it is profiles.csv, an output of this run",
            &["o/a/profiles.csv"],
            &[],
        ),
        case(
            "--checkpoint on the config file",
            &["run", "--config", "c.toml", "--cells", "64", "--t-end", "0.5", "--out", "o/b", "--checkpoint", "c.toml"],
            2,
            "it is the configuration file",
            &["c.toml"],
            &["o/b/summary.json"],
        ),
        case(
            "--checkpoint in a folder that does not exist",
            &run_args(&["--out", "o/b", "--checkpoint", "nowhere/x.gck"]),
            2,
            "its folder nowhere does not exist",
            &[],
            &["o/b/summary.json"],
        ),
        case(
            "--checkpoint on another run's checkpoint",
            &run_args(&["--out", "o/b", "--checkpoint", "o/int/checkpoint.gck"]),
            2,
            "it holds the checkpoint of another run",
            &["o/int/checkpoint.gck"],
            &["o/b/summary.json"],
        ),
        case(
            "a run with --checkpoint that never checkpoints leaves no file and deletes nothing",
            &run_args(&["--out", "o/b", "--checkpoint", "o/new.gck"]),
            0,
            "",
            &["o/b/summary.json", "o/precious.txt"],
            &["o/new.gck"],
        ),
        case(
            "a different run into a folder holding an interrupted run",
            &run_args(&["--out", "o/int", "--u", "10"]),
            2,
            "holds an interrupted run",
            &["o/int/checkpoint.gck"],
            &["o/int/summary.json"],
        ),
        case(
            "resume into a folder that now holds a different run",
            &["resume", "o/elsewhere.gck", "--no-progress"],
            2,
            "holds a completed run with other inputs",
            &["o/taken/summary.json", "o/elsewhere.gck"],
            &[],
        ),
        case(
            "a run differing only in --times",
            &run_args(&["--out", "o/a", "--times", "0,0.5"]),
            2,
            "holds a completed run with other inputs",
            &["o/a/summary.json"],
            &[],
        ),
        case(
            "a run into a folder of user files named like a run's",
            &run_args(&["--out", "o/user"]),
            2,
            "holds files of an unidentified run (profiles.csv)",
            &["o/user/profiles.csv"],
            &["o/user/summary.json"],
        ),
        case(
            "a fresh start of the interrupted run itself is told to resume",
            &["run", "--cells", "64", "--t-end", "0.5", "--times", "0,0.25,0.5", "--out", "o/int"],
            2,
            "it holds this run's own checkpoint",
            &["o/int/checkpoint.gck"],
            &["o/int/summary.json"],
        ),
        case(
            "resume of the interrupted run continues it",
            &["resume", "o/int/checkpoint.gck", "--no-progress"],
            0,
            "",
            &["o/int/summary.json"],
            &["o/int/checkpoint.gck"],
        ),
    ];
    check(cases, setup);
}

#[test]
fn velocity_validate_figures_and_converge_check_the_folder_identity_as_run_does() {
    let velocity = |out: &str, cells: &str| -> Vec<String> {
        ["velocity", "--cells", cells, "--out", out]
            .iter()
            .map(|s| s.to_string())
            .collect()
    };
    let setup = |d: &Path| {
        small_run(d, "o/a", &[]);
        let st = bin()
            .args(velocity("o/v", "64"))
            .current_dir(d)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(st.success());
        fs::write(d.join("o/v/notes.txt"), "mine").unwrap();
        // A user's file named like velocity's output, of no identified inputs.
        fs::create_dir_all(d.join("o/u")).unwrap();
        fs::write(d.join("o/u/velocity_t0.csv"), "z,v\n0,0\n").unwrap();
    };
    let v = |extra: &[&'static str]| {
        let mut a = vec!["velocity", "--cells", "64"];
        a.extend_from_slice(extra);
        a
    };
    let cases = vec![
        case(
            "velocity into a run's folder",
            &v(&["--out", "o/a"]),
            2,
            "output folder o/a holds a completed run",
            &["o/a/summary.json"],
            &["o/a/velocity_t0.csv"],
        ),
        case(
            "velocity rerun with identical inputs",
            &v(&["--out", "o/v"]),
            0,
            "",
            &["o/v/velocity_t0.csv", "o/v/notes.txt"],
            &[],
        ),
        case(
            "velocity with other inputs into velocity's folder",
            &["velocity", "--cells", "128", "--out", "o/v"],
            2,
            "holds `gelcollapse velocity` outputs of other inputs",
            &["o/v/velocity_t0.csv"],
            &[],
        ),
        case(
            "velocity with other inputs and --force keeps the user's file",
            &["velocity", "--cells", "128", "--out", "o/v", "--force"],
            0,
            "",
            &["o/v/velocity_t0.csv", "o/v/notes.txt"],
            &[],
        ),
        case(
            "velocity --force into a run's folder removes none of the run's files",
            &v(&["--out", "o/a", "--force"]),
            0,
            "",
            &[
                "o/a/summary.json",
                "o/a/profiles.csv",
                "o/a/velocity_t0.csv",
            ],
            &[],
        ),
        case(
            "velocity over a user's file named like its output",
            &v(&["--out", "o/u"]),
            2,
            "holds `gelcollapse velocity` outputs of unidentified inputs",
            &["o/u/velocity_t0.csv"],
            &[],
        ),
        case(
            "validate into velocity's folder",
            &[
                "validate", "--cells", "64", "--t-end", "0.5", "--out", "o/v",
            ],
            2,
            "output folder o/v holds the outputs of `gelcollapse velocity`",
            &[],
            &["o/v/validation.csv"],
        ),
        case(
            "converge into a run's folder",
            &["converge", "--t-end", "0.5", "--out", "o/a"],
            2,
            "output folder o/a holds a completed run",
            &[],
            &["o/a/converge.csv"],
        ),
        case(
            "figures into velocity's folder",
            &["figures", "--quick", "--cells", "64", "--out", "o/v"],
            2,
            "output folder o/v holds the outputs of `gelcollapse velocity`",
            &[],
            &[],
        ),
        case(
            "a run into velocity's folder",
            &run_args(&["--out", "o/v"]),
            2,
            "output folder o/v holds the outputs of `gelcollapse velocity`",
            &["o/v/velocity_t0.csv"],
            &["o/v/summary.json"],
        ),
    ];
    check(cases, setup);
}

#[test]
fn force_replaces_the_old_run_entirely_and_keeps_other_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    small_run(d, "a", &[]);
    fs::write(d.join("a/interface.svg"), "<svg>old</svg>").unwrap();
    fs::write(d.join("a/notes.txt"), "mine").unwrap();
    fs::write(d.join("a/.interface.csv.999999999.tmp"), "stale").unwrap();
    small_run(d, "a", &["--u", "10", "--force"]);
    // Every run writes interface.svg now: the old one is replaced, not kept.
    let svg = fs::read_to_string(d.join("a/interface.svg")).unwrap();
    assert!(svg.contains("U = 10"), "stale file of the old run");
    assert!(!d.join("a/.interface.csv.999999999.tmp").exists());
    assert_eq!(fs::read_to_string(d.join("a/notes.txt")).unwrap(), "mine");
    let s = common::read_json(&d.join("a/summary.json"));
    assert_eq!(s["params"]["u"], 10.0);
    let m = common::read_json(&d.join("a/.gelcollapse-run.json"));
    assert_eq!(m["run_id"], s["run"]["id"]);
}

fn crafted_checkpoint(d: &Path) -> PathBuf {
    // The snapshot count near 2^60, the checksum recomputed.
    let ck = checkpoint_of(&d.join("x"), 30.0);
    let bytes = ck.to_bytes();
    let hlen = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[20..20 + hlen]).unwrap();
    let edited = header.replace("snapshots = 1\n", "snapshots = 1152921504606846976\n");
    assert_ne!(edited, header);
    let mut b = bytes[..12].to_vec();
    b.extend_from_slice(&(edited.len() as u64).to_le_bytes());
    b.extend_from_slice(edited.as_bytes());
    b.extend_from_slice(&bytes[20 + hlen..bytes.len() - 8]);
    let sum = fnv1a(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    let p = d.join("crafted.gck");
    fs::write(&p, b).unwrap();
    p
}

#[test]
fn panics_hangs_and_wrong_answers_are_refused_with_exit_2_naming_the_culprit() {
    let setup = |d: &Path| {
        crafted_checkpoint(d);
    };
    let cases = vec![
        // Panics and aborts.
        case(
            "--checkpoint-every 1e300",
            &run_args(&["--out", "o", "--checkpoint-every", "1e300"]),
            2,
            "invalid `checkpoint_every` = 1e300: must be 1 <= checkpoint_every",
            &[],
            &["o/summary.json"],
        ),
        case(
            "resume --checkpoint-every 1e300",
            &["resume", "crafted.gck", "--checkpoint-every", "1e300"],
            2,
            "invalid `checkpoint_every` = 1e300",
            &[],
            &[],
        ),
        case(
            "a sweep of 1e10 cases",
            &[
                "sweep",
                "--phi0",
                "0.1:0.5:100000",
                "--u",
                "1:50:100000",
                "--out",
                "s",
            ],
            2,
            "the grid has 10000000000 cases",
            &[],
            &["s/sweep.json"],
        ),
        case(
            "a crafted checkpoint with 2^60 snapshots",
            &["resume", "crafted.gck"],
            2,
            "its header announces more data than any file holds",
            &[],
            &[],
        ),
        case(
            "outputs of a terabyte",
            &run_args(&[
                "--cells",
                "100000",
                "--times",
                "0:1e-6:100000",
                "--out",
                "o",
            ]),
            2,
            "the outputs would take about 1020.0 GB",
            &[],
            &["o"],
        ),
        // Hangs.
        case(
            "--config /dev/zero",
            &["run", "--config", "/dev/zero", "--out", "o"],
            2,
            "cannot read config /dev/zero: not a regular file",
            &[],
            &["o"],
        ),
        case(
            "resume /dev/zero",
            &["resume", "/dev/zero"],
            2,
            "cannot read checkpoint /dev/zero: not a regular file",
            &[],
            &[],
        ),
        case(
            "--checkpoint-every 1e-4",
            &run_args(&["--out", "o", "--checkpoint-every", "1e-4"]),
            2,
            "invalid `checkpoint_every` = 0.0001: must be 1 <=",
            &[],
            &["o"],
        ),
        case(
            "--cfl 1e-300",
            &run_args(&["--solver", "explicit", "--cfl", "1e-300", "--out", "o"]),
            2,
            "invalid `cfl` = 1e-300: must be large enough that the run fits its step budget",
            &[],
            &["o"],
        ),
        case(
            "--cfl 5e-324",
            &run_args(&["--solver", "explicit", "--cfl", "5e-324", "--out", "o"]),
            2,
            "invalid `cfl` = 5e-324",
            &[],
            &["o"],
        ),
        case(
            "--dt 1e-300",
            &run_args(&["--solver", "explicit", "--dt", "1e-300", "--out", "o"]),
            2,
            "invalid `dt` = 1e-300: must be large enough",
            &[],
            &["o"],
        ),
        case(
            "validate --cfl 1e-300",
            &[
                "validate", "--cells", "64", "--t-end", "0.5", "--cfl", "1e-300", "--out", "o",
            ],
            2,
            "invalid `cfl` = 1e-300",
            &[],
            &["o"],
        ),
        case(
            "--max-steps 1e8 as the help shows",
            &run_args(&["--max-steps", "1e8", "--out", "o"]),
            0,
            "",
            &["o/summary.json"],
            &[],
        ),
        case(
            "a sweep whose largest case writes a terabyte",
            &["sweep", "--phi0", "0.2,0.3", "--cells", "64,100000", "--times", "0:1e-6:100000", "--out", "s"],
            2,
            "the outputs would take about 1020.0 GB",
            &[],
            &["s"],
        ),
        case(
            "sweep --jobs 100000",
            &[
                "sweep", "--phi0", "0.2,0.3", "--cells", "64", "--t-end", "0.2", "--jobs",
                "100000", "--out", "s",
            ],
            2,
            "invalid `jobs` = 100000: must be 1 <= jobs <= 1024",
            &[],
            &["s/sweep.json"],
        ),
        // Wrong answers with exit 0.
        case(
            "run --phi0 5e-324",
            &run_args(&["--phi0", "5e-324", "--out", "o"]),
            2,
            "invalid `phi0` = 5e-324: must be >= 0.0001",
            &[],
            &["o"],
        ),
        case(
            "velocity --u 1e308",
            &["velocity", "--u", "1e308", "--out", "o"],
            2,
            "invalid `u` = 1e308",
            &[],
            &["o"],
        ),
        case(
            "velocity --z-max 1e300",
            &["velocity", "--z-max", "1e300", "--out", "o"],
            2,
            "invalid `z_max` = 1e300",
            &[],
            &["o"],
        ),
        case(
            "velocity --k0 1e-300",
            &["velocity", "--k0", "1e-300", "--out", "o"],
            2,
            "invalid `k0` = 1e-300",
            &[],
            &["o"],
        ),
        case(
            "velocity --height 1e-300",
            &["velocity", "--height", "1e-300", "--out", "o"],
            2,
            "invalid `height` = 1e-300",
            &[],
            &["o"],
        ),
        case(
            "velocity --l-r 1e300",
            &["velocity", "--l-r", "1e300", "--out", "o"],
            2,
            "invalid `l_r` = 1e300",
            &[],
            &["o"],
        ),
        // l_r = 1e65 m would pass a bound of (zeta/dz)^2 <= 1e200, overflow the velocity solve
        // and end as "phi = NaN"; the bound (zeta/dz)^2 <= 1e100 refuses it by name.
        case(
            "run --l-r 1e65: the coefficients would overflow the velocity solve",
            &["run", "--l-r", "1e65", "--cells", "100", "--t-end", "0.05", "--solver", "cvode", "--out", "o"],
            2,
            "invalid `l_r` = 1e65: must be such that every derived scale is finite and > 0 and (zeta/dz)^2 <= 1e100",
            &[],
            &["o"],
        ),
        case(
            "explicit --l-r 1e65 likewise",
            &["run", "--l-r", "1e65", "--cells", "100", "--t-end", "0.05", "--solver", "explicit", "--out", "o"],
            2,
            "(zeta/dz)^2 = 1.8340179620073",
            &[],
            &["o"],
        ),
        case(
            "a large l_r inside the bound runs with finite outputs (CVODE)",
            &["run", "--l-r", "1e45", "--cells", "100", "--t-end", "0.05", "--solver", "cvode", "--no-progress", "--out", "o"],
            0,
            "",
            &["o/summary.json", "o/velocity.csv"],
            &[],
        ),
        case(
            "explicit with a large l_r: the bed's modes make the step count prohibitive (it hung)",
            &["run", "--l-r", "1e45", "--cells", "100", "--t-end", "0.05", "--solver", "explicit", "--no-progress", "--out", "o"],
            2,
            "more than max_steps = 100000000",
            &[],
            &["o/summary.json"],
        ),
        // Smaller.
        case(
            "a bad --times does not hide the other bad flags",
            &run_args(&["--times", "2:1:5", "--phi0", "0", "--u", "-1", "--out", "o"]),
            2,
            "invalid `phi0` = 0",
            &[],
            &["o"],
        ),
        case(
            "--cells -5 gets the range",
            &["run", "--cells", "-5"],
            2,
            "16 <= cells <= 10000000",
            &[],
            &[],
        ),
        case(
            "figures reports every bad field",
            &["figures", "--cells", "8", "--rtol", "2", "--out", "f"],
            2,
            "invalid `cells` = 8: must be 16 <= cells <= 10000000\ninvalid `rtol` = 2",
            &[],
            &["f"],
        ),
        case(
            "reproduce reports every bad field",
            &["reproduce", "--cells", "8,500", "--rtol", "-1", "--out", "r.md"],
            2,
            "invalid `cells` = 8: must be a whole number, 16 <= cells <= 10000000\ninvalid `rtol` = -1",
            &[],
            &["r.md"],
        ),
        case(
            "validate --dt 1e300 says the step used is capped",
            &["validate", "--cells", "64", "--t-end", "0.5", "--dt", "1e300", "--no-spatial", "--out", "o"],
            0,
            "warning: --dt 1e300 exceeds the largest spacing of the output times (1.2500e-2 t_s)",
            &["o/validation.json"],
            &[],
        ),
        case(
            "--dt with IDA is warned about",
            &run_args(&["--dt", "0.1", "--out", "o"]),
            0,
            "warning: --dt is ignored by --solver ida",
            &["o/summary.json"],
            &[],
        ),
        case(
            "--log-times with --times is warned about",
            &run_args(&["--log-times", "true", "--times", "0,0.5", "--out", "o"]),
            0,
            "warning: --log-times is ignored",
            &["o/summary.json"],
            &[],
        ),
    ];
    check(cases, setup);
}

#[test]
fn a_closed_or_full_stdout_never_panics() {
    let (_dir, out) = common::temp_out("o");
    // `| head -0`: the reading end closed before the program writes.
    let run: Vec<&str> = [&["run"], SMALL].concat();
    let mut child = spawn_into(&out, &run, Stdio::piped());
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(141), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // A full stream: exit 1 with the reason on the other stream, no panic. `> /dev/full`; `2>
    // /dev/full` with a bad flag (the message goes to stdout); --help into a full stdout.
    let run: Vec<&str> = [&["run"], SMALL, &["--out", out.to_str().unwrap()]].concat();
    let cases: [(&[&str], bool, &str); 3] = [
        (&run, true, "cannot write to stdout"),
        (&["run", "--phi0", "2"], false, "cannot write to stderr"),
        (&["--help"], true, ""),
    ];
    for (args, full_stdout, message) in cases {
        let mut cmd = bin();
        cmd.args(args);
        let full = fs::File::create("/dev/full").unwrap();
        if full_stdout {
            cmd.stdout(full);
        } else {
            cmd.stderr(full);
        }
        let o = cmd.output().unwrap();
        let other = String::from_utf8_lossy(if full_stdout { &o.stderr } else { &o.stdout });
        assert_eq!(o.status.code(), Some(1), "{args:?}: {other}");
        assert!(other.contains(message), "{args:?}: {other}");
        assert!(!other.contains("panicked"), "{args:?}: {other}");
    }
}

/// Starts `gelcollapse ARGS --out OUT` with `stdout` and a piped stderr.
fn spawn_into(out: &Path, args: &[&str], stdout: Stdio) -> std::process::Child {
    bin()
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Starts a run into `out` that takes a few seconds, with the flags `extra`.
fn slow_run(out: &Path, u: &str, extra: &[&str]) -> std::process::Child {
    let args = [
        &[
            "run",
            "--cells",
            "1000",
            "--t-end",
            "2e3",
            "--u",
            u,
            "--no-progress",
        ],
        extra,
    ]
    .concat();
    spawn_into(out, &args, Stdio::null())
}

#[test]
fn two_runs_into_one_folder_at_once_one_runs_the_other_exits_2() {
    let (_dir, out) = common::temp_out("o");
    let a = slow_run(&out, "30", &[]);
    let b = slow_run(&out, "20", &[]);
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let codes = [a.status.code(), b.status.code()];
    let loser = if codes[0] == Some(0) { &b } else { &a };
    assert!(
        codes.contains(&Some(0)) && codes.contains(&Some(2)),
        "exit codes {codes:?}: {}",
        String::from_utf8_lossy(&loser.stderr)
    );
    let err = String::from_utf8_lossy(&loser.stderr);
    assert!(
        err.contains("is in use by another gelcollapse (pid") || err.contains("with other inputs"),
        "{err}"
    );
    // One run's files: the summary, the manifest and the profiles agree.
    let s = common::read_json(&out.join("summary.json"));
    let u = if codes[0] == Some(0) { 30.0 } else { 20.0 };
    assert_eq!(s["params"]["u"], u);
    let m = common::read_json(&out.join(".gelcollapse-run.json"));
    assert_eq!(m["run_id"], s["run"]["id"]);
    let temporaries: Vec<_> = fs::read_dir(&out)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(temporaries.is_empty(), "{temporaries:?}");
}

#[test]
fn a_run_killed_during_a_forced_overwrite_leaves_a_folder_that_reads_incomplete() {
    let (dir, out) = common::temp_out("o");
    small_run(dir.path(), out.to_str().unwrap(), &["--cells", "1000"]);
    let old = checksum(&out.join("summary.json"));
    let old_id = common::read_json(&out.join(".gelcollapse-run.json"))["run_id"].clone();
    // Killed mid-run: paused after step 20 (the hidden test flag), once the overwrite has
    // begun (the manifest names the new run).
    let b = common::until_paused(slow_run(
        &out,
        "20",
        &["--force", "--pause-after-step", "20"],
    ));
    let manifest = common::read_json(&out.join(".gelcollapse-run.json"));
    assert_ne!(manifest["run_id"], old_id);
    b.kill(); // SIGKILL
              // The old run's files are as they were; its summary names another run than the manifest.
    assert_eq!(checksum(&out.join("summary.json")), old);
    // The folder reads as an incomplete run of the killed inputs: the old inputs are refused.
    let o = bin()
        .arg("run")
        .args(SMALL)
        .args(["--cells", "1000", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("holds an incomplete run"), "{err}");
}

#[test]
fn a_sweep_stopped_by_sigterm_says_so() {
    let (_dir, out) = common::temp_out("s");
    let args = [
        "sweep",
        "--phi0",
        "0.2,0.3,0.35,0.4",
        "--cells",
        "1000",
        "--t-end",
        "1e4",
        "--jobs",
        "2",
    ];
    // Signalled once it says it has started (its signals are taken from before that line on),
    // with four cases of seconds each still to run: on the program's own word, not a clock.
    let mut child = spawn_into(&out, &args, Stdio::piped());
    let mut first = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.as_mut().unwrap()),
        &mut first,
    )
    .unwrap();
    assert!(first.starts_with("sweep of 4 cases"), "{first}");
    let (code, err) = common::terminate(child);
    assert_eq!(code, Some(143), "{err}");
    assert!(
        err.contains("sweep interrupted by SIGTERM") && err.contains("run the same command again"),
        "{err}"
    );
}
