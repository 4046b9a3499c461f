//! The `hexcue` command line: one binary, one subcommand per job (see docs and the contract).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use hexcue::config::{default_config_path, Config};
use hexcue::error::{Error, Result};
use hexcue::platform::fit::{fit_geometry, FitOptions};
use hexcue::platform::geometry::{geometry_report, Geometry};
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
    /// The platform's single-degree-of-freedom capabilities, or a new fit of the geometry.
    Geometry {
        /// Print the contract's JSON report.
        #[arg(long)]
        json: bool,
        /// Fit a symmetric hexapod to the capabilities of the config (Table A.6) and print the
        /// geometry file it gives (write it to config/geometry.toml to use it).
        #[arg(long)]
        fit: bool,
        #[command(flatten)]
        config: ConfigArg,
    },
    /// The stall-buffet signal alone (Section 7.1.2), as CSV t_s, az_mps2, scale.
    Buffet {
        #[arg(long, value_name = "A", allow_hyphen_values = true)]
        alpha_deg: f64,
        #[arg(long, value_name = "F")]
        flap_deg: f64,
        #[arg(long, value_name = "S")]
        seconds: f64,
        #[arg(long, value_name = "N", default_value_t = 1)]
        seed: u64,
        #[arg(long, value_name = "CSV")]
        out: PathBuf,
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
            let geometry = Geometry::load(&config.geometry)?;
            let run = hexcue::replay::run(&tuning, &config, &geometry, &scenario, true);
            hexcue::replay::write_outputs(&out, &run, !no_plots)?;
            println!(
                "{}",
                serde_json::to_string_pretty(&run.summary).map_err(|e| Error::runtime(e.to_string()))?
            );
            Ok(())
        }
        Command::Geometry { json, fit, config } => {
            let config = config.load()?;
            if fit {
                let c = &config.capabilities;
                let options = FitOptions {
                    excursion: [c.surge_m, c.sway_m, c.heave_m, c.roll_rad, c.pitch_rad, c.yaw_rad],
                    speed: [c.surge_mps, c.sway_mps, c.heave_mps, c.roll_radps, c.pitch_radps, c.yaw_radps],
                    ..FitOptions::default()
                };
                print!("{}", fit_geometry(&options).toml());
                return Ok(());
            }
            let geometry = Geometry::load(&config.geometry)?;
            let report = geometry_report(&geometry);
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&report).map_err(|e| Error::runtime(e.to_string()))?
                );
            } else {
                print_geometry(&report);
            }
            Ok(())
        }
        Command::Buffet {
            alpha_deg,
            flap_deg,
            seconds,
            seed,
            out,
        } => hexcue::buffet::write_csv(&out, alpha_deg, flap_deg, seconds, seed),
    }
}

fn print_geometry(r: &serde_json::Value) {
    let d = &r["single_dof"];
    let v = &r["single_dof_speed"];
    println!("single-degree-of-freedom capabilities (excursion, speed):");
    for (axis, unit, vunit) in [
        ("surge", "m", "mps"),
        ("sway", "m", "mps"),
        ("heave", "m", "mps"),
        ("roll", "deg", "deg_s"),
        ("pitch", "deg", "deg_s"),
        ("yaw", "deg", "deg_s"),
    ] {
        println!(
            "  {axis:6} {:8.3} {unit:3}  {:8.3} {}",
            d[format!("{axis}_{unit}")].as_f64().unwrap_or(f64::NAN),
            v[format!("{axis}_{vunit}")].as_f64().unwrap_or(f64::NAN),
            vunit.replace("mps", "m/s").replace("deg_s", "deg/s")
        );
    }
    let l = &r["leg"];
    println!(
        "legs: {} to {} m (neutral {} m), {} m/s, {} m/s^2",
        l["min_m"], l["max_m"], l["neutral_m"], l["max_speed_mps"], l["max_accel_mps2"]
    );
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
