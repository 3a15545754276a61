//! Atomic writes (`gelcollapse::io::atomic`): the target is replaced whole or kept.

use gelcollapse::io::atomic::{write_atomic, write_atomic_with};
use std::fs;
use std::io;

use crate::common;

#[test]
fn replaces_the_target_and_leaves_no_temporary() {
    let (dir, p) = common::temp_out("a.csv");
    write_atomic(&p, b"old").unwrap();
    write_atomic(&p, b"new").unwrap();
    assert_eq!(fs::read(&p).unwrap(), b"new");
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_csv_with_a_non_finite_field_is_refused_and_the_old_file_kept() {
    let (dir, p) = common::temp_out("t.csv");
    write_atomic(&p, b"t,h\n0,1\n").unwrap();
    for bad in [
        "t,h\n0,NaN\n",
        "t,h\n0,inf\n",
        "t,h\n-inf,1",
        "a\n1\n nan \n",
    ] {
        let err = write_atomic(&p, bad.as_bytes()).unwrap_err();
        assert!(err.to_string().contains("refusing to write"), "{err}");
        assert_eq!(fs::read(&p).unwrap(), b"t,h\n0,1\n");
    }
    // Text that merely contains the letters, and other files, pass.
    write_atomic(&p, b"status,error\nfailed,phi = NaN in cell 0\ninfo,x\n").unwrap();
    write_atomic(&dir.path().join("s.json"), b"NaN").unwrap();
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn a_failed_fill_keeps_the_old_file() {
    let (dir, p) = common::temp_out("a.csv");
    write_atomic(&p, b"old").unwrap();
    let err = write_atomic_with(&p, |_| Err(io::Error::other("disk full")));
    assert!(err.is_err());
    assert_eq!(fs::read(&p).unwrap(), b"old");
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
}
