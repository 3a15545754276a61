//! Shared cases for the integration tests.
#![allow(dead_code)]

pub mod states;

use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::Params;
use gelcollapse::simulation::{run, RunConfig, RunRecord, SolverSettings};

/// The default case (phi0 = 0.25, U = 30) on `cells` cells to `t_end` with the explicit solver.
pub fn explicit_case(cells: usize, t_end: f64, cfl: f64, times: Vec<f64>) -> RunConfig {
    RunConfig {
        params: Params {
            cells,
            ..Params::default()
        },
        t_end,
        times,
        solver: SolverSettings {
            kind: SolverKind::Explicit,
            cfl,
            ..SolverSettings::default()
        },
    }
}

/// Runs and asserts completion.
pub fn completed(config: &RunConfig) -> RunRecord {
    let r = run(config);
    if let Some(f) = &r.failure {
        panic!("run failed: {f}");
    }
    r
}

/// h at output time t from the record's interface trace.
pub fn h_at(r: &RunRecord, t: f64) -> f64 {
    r.trajectory
        .interface
        .iter()
        .find(|&&(ti, _)| ti == t)
        .unwrap_or_else(|| panic!("no step landed on t = {t}"))
        .1
}

/// Waits for `file` to appear while `child` is still running (a child that ends first fails
/// the test: it finished before writing `file`); the bound of 300 s only ends a hung test.
pub fn wait_for_file(child: &mut std::process::Child, file: &std::path::Path) {
    let start = std::time::Instant::now();
    while !file.exists() {
        assert!(
            start.elapsed() < std::time::Duration::from_secs(300),
            "no {} written",
            file.display()
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before writing {}",
            file.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// The start of the line a run given the hidden `--pause-after-step K` prints on stderr once it
/// has taken K steps (and written any checkpoint due there); it then waits for a stop signal.
pub const PAUSED: &str = "paused after step";

/// A running program, paused by `--pause-after-step`: the tests of signals send theirs on the
/// program's own word, so that where it stops is a step count, never the machine's speed.
pub struct Paused {
    /// The program.
    pub child: std::process::Child,
    stderr: std::io::BufReader<std::process::ChildStderr>,
    /// Its stderr up to and including the line that says it paused.
    pub before: String,
}

/// Reads `child`'s stderr (piped) until it says it paused; a program that ends first fails the
/// test with what it wrote. (No clock: a program that neither pauses nor ends hangs the test,
/// as any hung program does.)
pub fn until_paused(mut child: std::process::Child) -> Paused {
    use std::io::BufRead;
    let mut stderr = std::io::BufReader::new(child.stderr.take().expect("a piped stderr"));
    let mut before = String::new();
    loop {
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap() == 0 {
            let status = child.wait().unwrap();
            panic!("ended ({status}) before it paused: {before}");
        }
        before.push_str(&line);
        if line.starts_with(PAUSED) {
            return Paused {
                child,
                stderr,
                before,
            };
        }
    }
}

impl Paused {
    /// Sends signal `name` (e.g. "TERM") `times` times, then waits for the program: its exit
    /// code and its whole stderr.
    pub fn signal_times(mut self, name: &str, times: usize) -> (Option<i32>, String) {
        use std::io::Read;
        for _ in 0..times {
            let sent = std::process::Command::new("kill")
                .args([&format!("-{name}"), &self.child.id().to_string()])
                .status()
                .unwrap();
            assert!(sent.success());
        }
        let mut err = self.before;
        self.stderr.read_to_string(&mut err).unwrap();
        let status = self.child.wait().unwrap();
        (status.code(), err)
    }

    /// Sends signal `name` (e.g. "TERM") once: [`Self::signal_times`].
    pub fn signal(self, name: &str) -> (Option<i32>, String) {
        self.signal_times(name, 1)
    }

    /// Kills the program (SIGKILL) and waits for it.
    pub fn kill(mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }
}

/// Sends SIGTERM to `child` and waits for it: its exit code and stderr.
pub fn terminate(child: std::process::Child) -> (Option<i32>, String) {
    let status = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Asserts that each of `files` is a file in `dir`.
pub fn assert_files(dir: &std::path::Path, files: &[&str]) {
    for f in files {
        assert!(dir.join(f).is_file(), "{f}");
    }
}

/// How a command of the program under test ends.
pub trait Ends {
    /// Asserts the exit `code` and that stderr contains `message`.
    fn exits_saying(self, code: i32, message: &str);
    /// Asserts the exit `code` and that stderr contains each of `messages`.
    fn exits_saying_all(self, code: i32, messages: &[&str]);
    /// Asserts success and that stdout contains each of `messages`.
    fn succeeds_saying(self, messages: &[&str]);
}

impl Ends for assert_cmd::assert::Assert {
    fn exits_saying(self, code: i32, message: &str) {
        self.exits_saying_all(code, &[message]);
    }
    fn exits_saying_all(self, code: i32, messages: &[&str]) {
        let stderr = String::from_utf8_lossy(&self.get_output().stderr).into_owned();
        let assert = self.code(code);
        for m in messages {
            assert!(stderr.contains(m), "no {m:?} in stderr: {stderr}");
        }
        drop(assert);
    }
    fn succeeds_saying(self, messages: &[&str]) {
        let stdout = String::from_utf8_lossy(&self.get_output().stdout).into_owned();
        let assert = self.success();
        for m in messages {
            assert!(stdout.contains(m), "no {m:?} in stdout: {stdout}");
        }
        drop(assert);
    }
}

/// `gelcollapse ARGS --out OUT`, run.
pub fn into(out: &std::path::Path, args: &[&str]) -> assert_cmd::assert::Assert {
    gelcollapse().args(args).arg("--out").arg(out).assert()
}

/// Asserts that a command wrote `<stem>.csv`, `.json`, `.png` and `.svg` into `dir`.
pub fn assert_outputs(dir: &std::path::Path, stem: &str) {
    for ext in ["csv", "json", "png", "svg"] {
        let f = dir.join(format!("{stem}.{ext}"));
        assert!(f.is_file(), "{}", f.display());
    }
}

/// The program under test, with a user cache folder of this test process's own (the caches
/// of `compare`, `converge` and `reference` never read a developer's, nor leave files there).
pub fn gelcollapse() -> assert_cmd::Command {
    static CACHE: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    let cache = CACHE.get_or_init(|| tempfile::tempdir().unwrap());
    let mut c = assert_cmd::Command::cargo_bin("gelcollapse").unwrap();
    c.env("XDG_CACHE_HOME", cache.path());
    c
}

/// A temporary folder and the path `name` inside it (created by the program under test).
pub fn temp_out(name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join(name);
    (dir, out)
}

/// The JSON file at `path` (a summary, manifest or report the program under test wrote).
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}
