//! Build script: generates the declarations of the thin C-side header in `wrapper/`.
//!
//! - `wrapper/gelcollapse_sundials.h` is read by `bindgen` (the same 0.68 that sundials-sys builds,
//!   so only one bindgen is compiled). Only `CVBandPrec*` (a SUNDIALS 6 header sundials-sys
//!   does not bind) is generated, without their types: the generated file
//!   is included in a module that imports `sundials_sys::*`, so there is one set of SUNDIALS types.
//! - The system headers must be SUNDIALS 6 (Debian's libsundials-dev 6.4): the header itself
//!   `#error`s otherwise, and `src/sundials/mod.rs` asserts at compile time that sundials-sys
//!   bound version 6 too (it silently falls back to a vendored SUNDIALS 7 if bindgen fails).
//! - The integrators are IDAS and CVODES (sundials-sys features `idas`, `cvodes`), supersets of
//!   IDA and CVODE; the two are never linked together (SUNDIALS forbids it).
use std::env;
use std::path::PathBuf;

/// Records the git commit of a checkout build (GELCOLLAPSE_GIT_COMMIT), for summary.json.
fn record_git_commit() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs/heads");
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    let dirty = std::process::Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .is_some_and(|o| !o.stdout.is_empty());
    let value = if commit.is_empty() {
        String::new()
    } else if dirty {
        format!("{commit}-dirty")
    } else {
        commit
    };
    println!("cargo:rustc-env=GELCOLLAPSE_GIT_COMMIT={value}");
}

fn main() {
    record_git_commit();
    println!("cargo:rerun-if-changed=wrapper/gelcollapse_sundials.h");
    println!("cargo:rerun-if-env-changed=SUNDIALS_INCLUDE_DIR");
    let include = env::var("SUNDIALS_INCLUDE_DIR").ok();

    let mut builder = bindgen::Builder::default()
        .header("wrapper/gelcollapse_sundials.h")
        .allowlist_function("CVBandPrec.*")
        .allowlist_recursively(false)
        .layout_tests(false);
    if let Some(dir) = &include {
        builder = builder.clang_arg(format!("-I{dir}"));
    }
    let bindings = builder.generate().unwrap_or_else(|e| {
        panic!(
            "bindgen could not read wrapper/gelcollapse_sundials.h against the SUNDIALS 6 \
             headers (install libsundials-dev 6.x and libclang-dev): {e}"
        )
    });
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    bindings
        .write_to_file(out.join("wrapper_bindings.rs"))
        .expect("write wrapper_bindings.rs");
}
