//! The `gelcollapse` program: see `gelcollapse --help`.

use clap::Parser;
use gelcollapse::cli::{execute, Cli};

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // --help and --version (exit 0), malformed flags (exit 2); a closed or full stream
            // must not panic.
            let code = e.exit_code();
            let rendered = e.render().to_string();
            if e.use_stderr() {
                gelcollapse::warn_line!("{}", rendered.trim_end());
            } else {
                gelcollapse::say!("{}", rendered.trim_end());
            }
            std::process::exit(code);
        }
    };
    if let Err(e) = execute(cli) {
        gelcollapse::warn_line!("error: {e}");
        std::process::exit(e.exit_code());
    }
}
