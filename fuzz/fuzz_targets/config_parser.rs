//! Fuzzes the TOML configuration path of `gelcollapse run`: parsing, merging with (empty) flags,
//! output-time specifications and validation must never panic, whatever the bytes.
#![no_main]

use gelcollapse::cli::args::RunArgs;
use gelcollapse::cli::config::{resolve_run_with, ConfigFile};
use gelcollapse::cli::times::parse_times;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let _ = parse_times(text);
    if let Ok(file) = ConfigFile::parse(text, "fuzz") {
        let _ = resolve_run_with(&RunArgs::default(), file);
    }
});
