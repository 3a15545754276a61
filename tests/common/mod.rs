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

/// Waits up to 60 s for `file` to appear while `child` is still running (a child that ends
/// first fails the test: it finished before writing `file`).
pub fn wait_for_file(child: &mut std::process::Child, file: &std::path::Path) {
    let start = std::time::Instant::now();
    while !file.exists() {
        assert!(
            start.elapsed() < std::time::Duration::from_secs(60),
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

/// The program under test.
pub fn gelcollapse() -> assert_cmd::Command {
    assert_cmd::Command::cargo_bin("gelcollapse").unwrap()
}

/// A temporary folder and the path `name` inside it (created by the program under test).
pub fn temp_out(name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join(name);
    (dir, out)
}
