//! Sweeps: the table, resumption, sharding and merging, failed cases.

use predicates::prelude::*;
use std::fs;
use std::path::Path;

use crate::common;
use common::Ends;

const GRID: &[&str] = &[
    "sweep",
    "--phi0",
    "0.1,0.25,0.4",
    "--u",
    "10,30",
    "--cells",
    "64",
    "--t-end",
    "0.5",
    "--solver",
    "explicit",
    "--jobs",
    "2",
];

fn sweep_into(dir: &Path, extra: &[&str]) -> assert_cmd::assert::Assert {
    common::gelcollapse()
        .args(GRID)
        .args(extra)
        .args(["--out", dir.to_str().unwrap()])
        .assert()
}

#[test]
fn one_row_per_case_in_grid_order() {
    let dir = tempfile::tempdir().unwrap();
    sweep_into(dir.path(), &[])
        .success()
        .stdout(predicate::str::contains("6 cases: 6 run"));
    let table = fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 7);
    assert!(rows[0].starts_with("case,status,phi0,u,"));
    for (k, row) in rows[1..].iter().enumerate() {
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(f[0], k.to_string());
        assert_eq!(f[1], "completed");
        let (phi0, u): (f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap());
        assert_eq!((phi0, u), ([0.1, 0.25, 0.4][k / 2], [10.0, 30.0][k % 2]));
    }
}

#[test]
fn rerun_skips_finished_cases_and_shards_merge_to_the_same_table() {
    let whole = tempfile::tempdir().unwrap();
    sweep_into(whole.path(), &[]).success();
    sweep_into(whole.path(), &[])
        .success()
        .stdout(predicate::str::contains("0 run, 6 already finished"));
    let shards = tempfile::tempdir().unwrap();
    let dirs: Vec<_> = (0..3)
        .map(|i| shards.path().join(format!("shard-{i}")))
        .collect();
    for (i, d) in dirs.iter().enumerate() {
        sweep_into(d, &["--shard", &format!("{i}/3")])
            .success()
            .stdout(predicate::str::contains("2 cases: 2 run"));
    }
    let merged = shards.path().join("merged");
    common::gelcollapse()
        .arg("merge")
        .args(dirs.iter().map(|d| d.to_str().unwrap()))
        .args(["--out", merged.to_str().unwrap()])
        .assert()
        .success();
    assert_eq!(
        fs::read_to_string(merged.join("sweep.csv")).unwrap(),
        fs::read_to_string(whole.path().join("sweep.csv")).unwrap()
    );
    // A missing shard is named, not silently merged.
    common::gelcollapse()
        .args([
            "merge",
            dirs[0].to_str().unwrap(),
            dirs[1].to_str().unwrap(),
        ])
        .assert()
        .exits_saying(2, "2 of 6 cases have no summary.json");
}

#[test]
fn a_failing_case_is_recorded_and_the_others_finish() {
    let dir = tempfile::tempdir().unwrap();
    // A fixed step 10x beyond the CFL limit fails at the coarse grid's finer cells only.
    common::gelcollapse()
        .args([
            "sweep", "--cells", "16,256", "--t-end", "0.3", "--solver", "explicit", "--dt", "0.02",
        ])
        .args(["--out", dir.path().to_str().unwrap()])
        .assert()
        .success()
        .stdout(predicate::str::contains("1 failed"));
    let table = fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    let rows: Vec<&str> = table.lines().skip(1).collect();
    assert!(rows[0].starts_with("0,completed"), "{}", rows[0]);
    assert!(
        rows[1].starts_with("1,failed") && rows[1].contains("is negative"),
        "{}",
        rows[1]
    );
}

#[test]
fn bad_grids_are_refused_before_anything_runs() {
    let (dir, out) = common::temp_out("s");
    common::gelcollapse()
        .args(["sweep", "--phi0", "0.3,0.8", "--out", out.to_str().unwrap()])
        .assert()
        .exits_saying(2, "case 1: invalid `phi0` = 0.8");
    assert!(!out.join("sweep.json").exists());
    common::gelcollapse()
        .args(["sweep", "--u", "5:1:3"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("invalid `u`").and(predicate::str::contains("reversed")));
    common::gelcollapse()
        .args(["sweep", "--shard", "2/2"])
        .assert()
        .exits_saying(2, "invalid `shard`");
    let cfg = dir.path().join("s.toml");
    fs::write(&cfg, "phi0 = [0.1, 0.2]\nu_value = 3\n").unwrap();
    common::gelcollapse()
        .args(["sweep", "--config", cfg.to_str().unwrap()])
        .assert()
        .exits_saying(2, "unknown field `u_value`");
    // A folder holding a different sweep is not mixed with this one.
    sweep_into(&out, &[]).success();
    common::gelcollapse()
        .args([
            "sweep",
            "--phi0",
            "0.2,0.3",
            "--cells",
            "64",
            "--t-end",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ])
        .assert()
        .exits_saying(2, "holds a different sweep");
}

#[test]
fn a_toml_sweep_takes_lists_and_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("s.toml");
    fs::write(
        &cfg,
        "phi0 = \"0.1:0.3:3\"\nu = [10, 20]\ncells = 64\nt_end = 0.2\nsolver = \"explicit\"\n",
    )
    .unwrap();
    common::gelcollapse()
        .args([
            "sweep",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            dir.path().join("o").to_str().unwrap(),
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains(
            "sweep of 6 cases over phi0 (3 values) x u (2 values)",
        ));
}
