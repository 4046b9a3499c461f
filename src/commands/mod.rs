//! One module per subcommand of the `hexcue` binary, on top of the chain and the runtime. Each
//! has its `Args` (the command line it takes) and its `main`.

pub mod args;
pub mod bench;
pub mod bridge;
pub mod buffet;
pub mod ctl;
pub mod demo;
pub mod driver;
pub mod experiment;
pub mod fidelity;
pub mod flight_model;
pub mod geometry;
pub mod install;
pub mod monitor;
pub mod omct;
pub mod platform;
pub mod plots;
pub mod record;
pub mod replay;
pub mod report;
pub mod report_vestibular;
pub mod serve;
pub mod soak;
pub mod sweep;
pub mod tune;

pub use args::{read_json, say, say_json, ConfigArg, PrefixArg};

/// Print a command's failure on standard error, with the chain of causes.
pub fn report_error(e: &crate::error::Error) {
    use std::error::Error as _;
    let mut text = format!("hexcue: {e}");
    // Input errors carry their whole story in their own message; others may have a cause worth
    // naming when it adds something.
    if !matches!(e, crate::error::Error::Input(_) | crate::error::Error::Io { .. }) {
        let mut source = e.source();
        while let Some(s) = source {
            let line = s.to_string();
            if !text.contains(&line) {
                text += &format!(": {line}");
            }
            source = s.source();
        }
    }
    eprintln!("{text}");
}

/// A SIGINT/SIGTERM flag for commands that run until stopped (`runtime::signals`).
pub fn stop_flag() -> crate::error::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s = stop.clone();
    crate::runtime::signals::on_stop(move || s.store(true, std::sync::atomic::Ordering::SeqCst))?;
    Ok(stop)
}
