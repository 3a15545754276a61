//! Terminal output that never panics: a closed pipe (`| head -1`) ends the program
//! quietly with exit 141 (128 + SIGPIPE, what the shell reports for a program killed by a
//! broken pipe), any other failure to write (`> /dev/full`) ends it with exit 1 and a message on
//! whichever of stdout and stderr still works.

use std::fmt;
use std::io::{self, Write};

/// The exit code after a closed pipe.
pub const BROKEN_PIPE_EXIT: i32 = 141;

fn fail(stream: &str, e: &io::Error, lost: Option<String>) -> ! {
    if e.kind() == io::ErrorKind::BrokenPipe {
        std::process::exit(BROKEN_PIPE_EXIT);
    }
    let mut msg = format!("error: cannot write to {stream}: {e}\n");
    if let Some(l) = lost {
        msg = format!("{l}\n{msg}");
    }
    // Tell it on the other stream, if that one works.
    if stream == "stdout" {
        let _ = io::stderr().write_all(msg.as_bytes());
    } else {
        let mut o = io::stdout().lock();
        let _ = o.write_all(msg.as_bytes()).and_then(|_| o.flush());
    }
    std::process::exit(1);
}

/// Writes one line to stdout (the `say!` macro).
pub fn out_line(args: fmt::Arguments) {
    let mut o = io::stdout().lock();
    if let Err(e) = writeln!(o, "{args}").and_then(|_| o.flush()) {
        fail("stdout", &e, None);
    }
}

/// Writes text without a newline to stdout.
pub fn out_text(text: &str) {
    let mut o = io::stdout().lock();
    if let Err(e) = o.write_all(text.as_bytes()).and_then(|_| o.flush()) {
        fail("stdout", &e, None);
    }
}

/// Writes one line to stderr (the `warn_line!` macro).
pub fn err_line(args: fmt::Arguments) {
    let mut o = io::stderr().lock();
    if let Err(e) = writeln!(o, "{args}").and_then(|_| o.flush()) {
        fail("stderr", &e, Some(args.to_string()));
    }
}

/// `println!` that never panics: see the module documentation.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => { $crate::cli::console::out_line(format_args!($($arg)*)) };
}

/// `eprintln!` that never panics: see the module documentation.
#[macro_export]
macro_rules! warn_line {
    ($($arg:tt)*) => { $crate::cli::console::err_line(format_args!($($arg)*)) };
}
