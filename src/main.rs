//! The `hexcue` command line: one binary, one subcommand per job (see docs and the contract).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use hexcue::config::{default_config_path, Config};
use hexcue::error::{Error, Result};
use hexcue::scenario::Scenario;
use hexcue::tuning::Tuning;

#[derive(Parser)]
#[command(
    name = "hexcue",
    version,
    about = "Motion-platform server: the UTIAS adaptive washout on a hexapod, over iceoryx2"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct ConfigArg {
    /// The daemon config (default config/hexcue.toml).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

impl ConfigArg {
    fn load(&self) -> Result<Config> {
        let path = self.config.clone().unwrap_or_else(default_config_path);
        Ok(Config::load(&path)?)
    }
}

#[derive(Subcommand)]
enum Command {
    /// Offline desktop simulation of a scenario, as fast as it can run.
    Replay {
        /// A tuning name (a stem in the tuning directory) or a path to a tuning file.
        #[arg(long, value_name = "NAME_OR_FILE")]
        tuning: String,
        /// The scenario CSV.
        #[arg(long, value_name = "CSV")]
        input: PathBuf,
        /// Output directory: motion.csv, summary.json, plots/.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Override one tuning parameter, SECTION.KEY=VALUE (repeatable).
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
        /// Skip the PNG plots.
        #[arg(long)]
        no_plots: bool,
        #[command(flatten)]
        config: ConfigArg,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Replay {
            tuning,
            input,
            out,
            set,
            no_plots,
            config,
        } => {
            let config = config.load()?;
            let tuning = Tuning::load(&tuning, &config.tuning_dir, &set)?;
            let scenario = Scenario::load(&input)?;
            let run = hexcue::replay::run(&tuning, &config, &scenario, true);
            hexcue::replay::write_outputs(&out, &run, !no_plots)?;
            println!(
                "{}",
                serde_json::to_string_pretty(&run.summary).map_err(|e| Error::runtime(e.to_string()))?
            );
            Ok(())
        }
    }
}

fn main() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("HEXCUE_LOG").unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("hexcue: {e}");
        std::process::exit(e.exit_code());
    }
}
