//! The `gelcollapse` program: see `gelcollapse --help`.

use clap::Parser;
use gelcollapse::cli::{execute, Cli};

fn main() {
    let cli = Cli::parse(); // clap exits with code 2 on malformed flags
    if let Err(e) = execute(cli) {
        eprintln!("error: {e}");
        std::process::exit(e.exit_code());
    }
}
