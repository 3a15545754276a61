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
