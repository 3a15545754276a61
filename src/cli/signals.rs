//! The signals that stop a command, and how a command whose outputs come at its end
//! announces one.

/// The signals that stop a command: SIGINT (Ctrl-C), SIGTERM, and SIGHUP (the terminal was
/// closed), each treated as a request to stop with what is kept.
pub const STOP_SIGNALS: [i32; 3] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
];

/// The name of one of [`STOP_SIGNALS`].
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGHUP => "SIGHUP",
        _ => "SIGTERM",
    }
}

/// For a command whose outputs are written at its end (fit, sweep): on the first of
/// [`STOP_SIGNALS`], prints `what(signal name)` (what is kept and how to go on) and exits
/// 128 + signal. Every file is written atomically, so nothing half-written is left behind.
pub fn announce_signals(what: impl Fn(&str) -> String + Send + 'static) {
    let Ok(mut signals) = signal_hook::iterator::Signals::new(STOP_SIGNALS) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            crate::warn_line!("{}", what(signal_name(sig)));
            std::process::exit(128 + sig);
        }
    });
}
