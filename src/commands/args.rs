//! Arguments several subcommands share, and what every command does with its output.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::config::Config;
use crate::error::{InputError, Result};

/// `--config FILE`: the daemon config.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct ConfigArg {
    /// The daemon config (default: $HEXCUE_CONFIG, then /etc/hexcue/hexcue.toml, then
    /// ./config/hexcue.toml).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl ConfigArg {
    pub fn path(&self) -> Result<PathBuf> {
        Ok(crate::config::locate(self.config.as_deref())?)
    }

    pub fn load(&self) -> Result<Config> {
        Ok(Config::load(&self.path()?)?)
    }
}

/// `--prefix NAME`: the iceoryx2 service prefix.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct PrefixArg {
    /// The iceoryx2 service prefix (overrides the config's [service] prefix).
    #[arg(long, value_name = "NAME")]
    pub prefix: Option<String>,
}

impl PrefixArg {
    pub fn resolve(&self, config: &Config) -> String {
        self.prefix.clone().unwrap_or_else(|| config.prefix.clone())
    }
}

/// One line on standard output. A closed pipe (`hexcue ... | head`) ends the output quietly
/// instead of panicking, so the command still returns and drops its shared-memory nodes.
pub fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}").and_then(|_| out.flush());
}

/// Text on standard output without a newline (a status line redrawn in place).
pub fn say_inline(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = write!(out, "{text}").and_then(|_| out.flush());
}

/// A JSON value on standard output, pretty-printed.
pub fn say_json(value: &serde_json::Value) {
    say(&serde_json::to_string_pretty(value).unwrap_or_else(|_| value.to_string()));
}

/// A JSON file another process of the chain wrote (a stand-in's report, a shard's result), if it
/// is there and reads as JSON: a process that was killed may have written none.
pub fn read_json(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// An `--out DIR` must be a directory or not exist yet.
pub fn output_dir(path: &Path, flag: &str) -> Result<(), InputError> {
    if path.exists() && !path.is_dir() {
        return Err(InputError::new("command line", format!("{} exists and is not a directory", path.display())).field(flag));
    }
    Ok(())
}
