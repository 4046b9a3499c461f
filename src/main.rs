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
        /// Replay once per value, SECTION.KEY=V1,V2,..., each into DIR/KEY=V/, and overlay them in
        /// DIR/sweep.png (Figures 6.2 and 6.3: --sweep surge.W0=0.01,0.05,0.10).
        #[arg(long, value_name = "SECTION.KEY=V1,V2,...")]
        sweep: Option<String>,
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
    /// The real-time daemon.
    Serve {
        #[command(flatten)]
        config: ConfigArg,
        #[command(flatten)]
        prefix: PrefixArg,
        /// Engage on the first valid input.
        #[arg(long)]
        auto_engage: bool,
    },
    /// Talk to a running daemon: engage, park, tuning NAME, reload, status.
    Ctl {
        #[command(subcommand)]
        action: CtlAction,
        /// Print the response as JSON.
        #[arg(long, global = true)]
        json: bool,
        /// The daemon config (default config/hexcue.toml).
        #[arg(long, value_name = "FILE", global = true)]
        config: Option<PathBuf>,
        /// The iceoryx2 service prefix (overrides the config's).
        #[arg(long, value_name = "NAME", global = true)]
        prefix: Option<String>,
    },
    /// Stand-in flight model: publishes a scenario in real time.
    FlightModel {
        /// The scenario CSV (repeatable: flown one after another).
        #[arg(long, value_name = "CSV", required = true)]
        scenario: Vec<PathBuf>,
        /// Start again at the end.
        #[arg(long = "loop")]
        looping: bool,
        /// Stop after this many seconds.
        #[arg(long, value_name = "S")]
        seconds: Option<f64>,
        /// Inject faults for soak rigs: nan=SECONDS,absurd=SECONDS,seqback=SECONDS.
        #[arg(long, value_name = "SPEC", default_value = "")]
        faults: String,
        /// Keep a JSON file of what was published and injected up to date.
        #[arg(long, value_name = "JSON")]
        stats: Option<PathBuf>,
        #[command(flatten)]
        config: ConfigArg,
        #[command(flatten)]
        prefix: PrefixArg,
    },
    /// Software stand-in for the motion platform hardware.
    Platform {
        /// Write the JSON report of what it received here on exit.
        #[arg(long, value_name = "JSON")]
        report: Option<PathBuf>,
        /// Stop after this many seconds (else at SIGINT or SIGTERM).
        #[arg(long, value_name = "S")]
        seconds: Option<f64>,
        #[command(flatten)]
        config: ConfigArg,
        #[command(flatten)]
        prefix: PrefixArg,
    },
    /// The daemon, a stand-in flight model and a stand-in platform together, on the embedded
    /// default scenario.
    Demo {
        /// Where the plots and the summary go.
        #[arg(long, value_name = "DIR", default_value = "hexcue-demo")]
        out: PathBuf,
        /// The iceoryx2 prefix of the three processes (default: a private one).
        #[arg(long, value_name = "NAME")]
        prefix: Option<String>,
        #[command(flatten)]
        config: ConfigArg,
    },
    /// Paired-comparison experiments (Chapter 7).
    Experiment {
        #[command(subcommand)]
        action: ExperimentAction,
    },
    /// Frequency-domain fidelity of a tuning: gain and phase at 1 rad/s, the false lateral cue,
    /// and the region of every channel (Chapter 4, Section 7.1.3).
    Fidelity {
        #[arg(long, value_name = "NAME_OR_FILE")]
        tuning: String,
        #[arg(long)]
        json: bool,
        /// Judge the most liberal parameters a replay reached while adapting (its motion.csv).
        #[arg(long, value_name = "DIR")]
        adapted_from: Option<PathBuf>,
        /// Region boundaries to use instead of the shipped ones (config/fidelity/*.toml form).
        #[arg(long, value_name = "FILE")]
        criteria: Option<PathBuf>,
        /// Draw the Sinacori and 3-D diagrams to this PNG.
        #[arg(long, value_name = "PNG")]
        plot: Option<PathBuf>,
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
        #[command(flatten)]
        config: ConfigArg,
    },
    /// One HTML page comparing tunings on a scenario: fidelity, perception error, excursions.
    Report {
        #[arg(long, value_name = "CSV")]
        scenario: PathBuf,
        /// Tunings to compare (default: the F, Omega, C and N of the scenario, from its file name sN-...).
        #[arg(long, value_name = "NAME", num_args = 1..)]
        tunings: Vec<String>,
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        #[command(flatten)]
        config: ConfigArg,
    },
    /// The whole chain under load and injected faults, with a verdict (exit 1 on a fail).
    Soak {
        #[arg(long, value_name = "N")]
        seconds: f64,
        /// The iceoryx2 prefix of the chain (default: a private one).
        #[arg(long, value_name = "NAME")]
        prefix: Option<String>,
        #[arg(long, value_name = "JSON")]
        report: PathBuf,
        /// Tunings to switch among (default: the F, Omega, C and N of scenario 1).
        #[arg(long, value_name = "NAME", num_args = 1..)]
        tunings: Vec<String>,
        /// Where the stand-ins' reports go (default: next to the report).
        #[arg(long, value_name = "DIR")]
        work_dir: Option<PathBuf>,
        /// Scenarios the flight model loops (repeatable; default: the six shipped upsets).
        #[arg(long, value_name = "CSV")]
        scenario: Vec<PathBuf>,
        #[command(flatten)]
        config: ConfigArg,
    },
    /// The cost of one tick of each algorithm variant, measured in-process.
    Bench {
        /// Print the contract's JSON.
        #[arg(long)]
        json: bool,
        /// Ticks timed per variant.
        #[arg(long, default_value_t = 50_000)]
        ticks: usize,
        /// Instead, run the daemon beside the stand-ins for S seconds and report its wake-up
        /// lateness and tick cost.
        #[arg(long, value_name = "S")]
        loop_seconds: Option<f64>,
        /// With --loop-seconds: this many busy threads compete for the CPUs.
        #[arg(long, value_name = "N", default_value_t = 0)]
        load: usize,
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

#[derive(clap::Args, Clone)]
struct PrefixArg {
    /// The iceoryx2 service prefix (overrides the config's).
    #[arg(long, value_name = "NAME")]
    prefix: Option<String>,
}

impl PrefixArg {
    fn resolve(&self, config: &Config) -> String {
        self.prefix.clone().unwrap_or_else(|| config.prefix.clone())
    }
}

#[derive(Subcommand)]
enum CtlAction {
    /// Move from park to neutral and start cueing.
    Engage,
    /// Wash out and park.
    Park,
    /// Switch to the tuning NAME (blended while running).
    Tuning { name: String },
    /// Re-read and validate the tuning directory.
    Reload,
    /// State, tuning, ticks, overruns.
    Status,
}

#[derive(Subcommand)]
enum ExperimentAction {
    /// Fly a plan with a pilot: tunings set through the control service, verdicts recorded.
    Run {
        #[arg(long, value_name = "FILE")]
        plan: PathBuf,
        #[arg(long, value_name = "ID")]
        pilot: String,
        #[arg(long, value_name = "CSV")]
        results: PathBuf,
        #[command(flatten)]
        config: ConfigArg,
        #[command(flatten)]
        prefix: PrefixArg,
    },
    /// The Section 7.2 analysis of recorded verdicts.
    Analyze {
        #[arg(long, value_name = "CSV")]
        results: PathBuf,
        #[arg(long)]
        json: bool,
        /// Draw the scores (like Figure 7.18) to this PNG.
        #[arg(long, value_name = "PNG")]
        plot: Option<PathBuf>,
    },
}

fn stop_flag() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, std::sync::atomic::Ordering::SeqCst))
        .map_err(|e| Error::runtime(format!("cannot install the signal handler: {e}")))?;
    Ok(stop)
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Replay {
            tuning,
            input,
            out,
            set,
            sweep,
            no_plots,
            config,
        } => {
            let config = config.load()?;
            let scenario = Scenario::load(&input)?;
            let geometry = Geometry::load(&config.geometry)?;
            if let Some(sweep) = sweep {
                let (key, values) = sweep
                    .split_once('=')
                    .ok_or_else(|| hexcue::error::InputError::new("--sweep", "expected SECTION.KEY=V1,V2,..."))?;
                let mut runs = Vec::new();
                for v in values.split(',') {
                    let mut overrides = set.clone();
                    overrides.push(format!("{key}={v}"));
                    let t = Tuning::load(&tuning, &config.tuning_dir, &overrides)?;
                    let run = hexcue::replay::run(&t, &config, &geometry, &scenario, true);
                    hexcue::replay::write_outputs(&out.join(format!("{key}={v}")), &run, !no_plots)?;
                    runs.push((format!("{key} = {v}"), run));
                }
                let plot = hexcue::replay::write_sweep_plot(&out.join("sweep.png"), &tuning, &runs)?;
                let summaries: serde_json::Map<String, serde_json::Value> =
                    runs.iter().map(|(l, r)| (l.clone(), r.summary.clone())).collect();
                println!(
                    "{}",
                    serde_json::to_string_pretty(&summaries).map_err(|e| Error::runtime(e.to_string()))?
                );
                eprintln!("overlay: {}", plot.display());
                return Ok(());
            }
            let tuning = Tuning::load(&tuning, &config.tuning_dir, &set)?;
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
        Command::Serve {
            config,
            prefix,
            auto_engage,
        } => {
            let config = config.load()?;
            let options = hexcue::daemon::ServeOptions {
                prefix: prefix.resolve(&config),
                auto_engage,
            };
            hexcue::daemon::serve(&config, &options)
        }
        Command::Ctl {
            action,
            json,
            config,
            prefix,
        } => {
            let config = ConfigArg { config }.load()?;
            let mut client = hexcue::ctl::ControlClient::connect(&PrefixArg { prefix }.resolve(&config))?;
            let response = match action {
                CtlAction::Engage => client.engage()?,
                CtlAction::Park => client.park()?,
                CtlAction::Tuning { name } => client.set_tuning(&name)?,
                CtlAction::Reload => client.reload()?,
                CtlAction::Status => client.status()?,
            };
            if json {
                println!("{}", hexcue::ctl::response_json(&response));
            } else {
                println!("{}", hexcue::ctl::response_text(&response));
            }
            if response.accepted == 1 {
                Ok(())
            } else {
                std::process::exit(3);
            }
        }
        Command::FlightModel {
            scenario,
            looping,
            seconds,
            faults,
            stats,
            config,
            prefix,
        } => {
            let config = config.load()?;
            let faults = hexcue::standin::flight_model::Faults::parse(&faults)?;
            let scenarios = scenario
                .iter()
                .map(|p| Scenario::load(p))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let stop = stop_flag()?;
            let result = hexcue::standin::flight_model::run(
                &prefix.resolve(&config),
                &scenarios,
                looping,
                seconds,
                faults,
                &stop,
                stats.as_deref(),
            )?;
            if let Some(p) = &stats {
                std::fs::write(p, result.to_json().to_string()).map_err(|e| hexcue::error::io_error(p, e))?;
            }
            println!("{}", result.to_json());
            Ok(())
        }
        Command::Platform {
            report,
            seconds,
            config,
            prefix,
        } => {
            let config = config.load()?;
            let geometry = Geometry::load(&config.geometry)?;
            let stop = stop_flag()?;
            let r = hexcue::standin::platform::run(&prefix.resolve(&config), &geometry, seconds, &stop)?;
            let text = serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?;
            match report {
                Some(path) => std::fs::write(&path, text + "\n").map_err(|e| hexcue::error::io_error(&path, e))?,
                None => println!("{text}"),
            }
            Ok(())
        }
        Command::Demo { out, prefix, config } => {
            let path = config.config.clone().unwrap_or_else(default_config_path);
            let prefix = prefix.unwrap_or_else(|| format!("hexcue-demo-{}", std::process::id()));
            hexcue::demo::run(&path, &out, &prefix).map(|_| ())
        }
        Command::Experiment { action } => match action {
            ExperimentAction::Analyze { results, json, plot } => {
                let report = hexcue::experiment::analyze_file(&results)?;
                if json {
                    println!("{}", report.to_json());
                } else {
                    print!("{}", report.to_text());
                }
                if let Some(png) = plot {
                    hexcue::experiment::plot_scores(&report, &png)?;
                }
                Ok(())
            }
            ExperimentAction::Run {
                plan,
                pilot,
                results,
                config,
                prefix,
            } => {
                let config = config.load()?;
                let plan = hexcue::experiment::Plan::load(&plan)?;
                let mut control = hexcue::ctl::ControlClient::connect(&prefix.resolve(&config))?;
                let stdin = std::io::stdin();
                let mut input = stdin.lock();
                let mut output = std::io::stdout();
                let mut operator = hexcue::experiment::Operator::new(&mut input, &mut output);
                let summary = hexcue::experiment::run_plan(&plan, &pilot, &results, &mut control, &mut operator)?;
                eprintln!("{summary:?}");
                Ok(())
            }
        },
        Command::Fidelity {
            tuning,
            json,
            adapted_from,
            criteria,
            plot,
            set,
            config,
        } => {
            let config = config.load()?;
            let tuning = Tuning::load(&tuning, &config.tuning_dir, &set)?;
            let criteria = match &criteria {
                Some(p) => hexcue::fidelity::Criteria::load(p)?,
                None => hexcue::fidelity::Criteria::builtin(),
            };
            let report = match &adapted_from {
                Some(dir) => hexcue::fidelity::evaluate_adapted_with(&tuning, dir, &criteria)?,
                None => hexcue::fidelity::evaluate_with(&tuning, &criteria),
            };
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&report.to_json()).map_err(|e| Error::runtime(e.to_string()))?
                );
            } else {
                print!("{}", report.to_text());
            }
            if let Some(png) = plot {
                hexcue::fidelity::plot_fidelity(
                    &png,
                    &format!("Fidelity of {}", tuning.name),
                    &[(tuning.name.as_str(), &report)],
                    &criteria,
                )?;
            }
            Ok(())
        }
        Command::Report {
            scenario,
            tunings,
            out,
            config,
        } => {
            let config = config.load()?;
            let names = if tunings.is_empty() {
                default_report_tunings(&scenario)?
            } else {
                tunings
            };
            let loaded = names
                .iter()
                .map(|n| Tuning::load(n, &config.tuning_dir, &[]))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let page = hexcue::report::write_report(&scenario, &loaded, &config, &out)?;
            println!("{}", page.display());
            Ok(())
        }
        Command::Soak {
            seconds,
            prefix,
            report,
            tunings,
            work_dir,
            scenario,
            config,
        } => {
            let path = config.config.clone().unwrap_or_else(default_config_path);
            let loaded = Config::load(&path)?;
            if !(seconds.is_finite() && seconds >= 20.0) {
                return Err(hexcue::error::InputError::new("command line", "a soak needs at least 20 s")
                    .field("--seconds")
                    .into());
            }
            let tunings = if tunings.is_empty() {
                hexcue::report::scenario_tunings(1)
            } else {
                tunings
            };
            for t in &tunings {
                Tuning::load(t, &loaded.tuning_dir, &[])?;
            }
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
            let scenarios = if scenario.is_empty() {
                hexcue::scenario::UPSETS.iter().map(|n| root.join(format!("{n}.csv"))).collect()
            } else {
                for s in &scenario {
                    Scenario::load(s)?;
                }
                scenario
            };
            let work_dir = work_dir.unwrap_or_else(|| report.with_extension("d"));
            let prefix = prefix.unwrap_or_else(|| format!("hexcue-soak-{}", std::process::id()));
            let options = hexcue::soak::SoakOptions {
                seconds,
                config: path,
                tunings,
                scenarios,
                work_dir,
                prefix,
            };
            let r = hexcue::soak::run(&options, &report)?;
            println!(
                "soak {} s: {} ticks, faults {}, {} outside limits, {} non-finite, {} speed / {} accel breaches, {} watchdog trips ({} unexplained), rss growth {} KiB: {}",
                r["seconds"], r["ticks"], r["faults_injected"], r["commands_outside_limits"], r["nonfinite_commands"], r["speed_breaches"], r["accel_breaches"],
                r["watchdog_trips"], r["watchdog_trips_unexplained"], r["rss_growth_kib"], r["verdict"]
            );
            if r["verdict"] == "pass" {
                Ok(())
            } else {
                Err(Error::runtime(format!("soak verdict: fail: {}", r["reasons"])))
            }
        }
        Command::Bench {
            json,
            ticks,
            loop_seconds,
            load,
            config,
        } => {
            if let Some(seconds) = loop_seconds {
                let path = config.config.clone().unwrap_or_else(default_config_path);
                let r = hexcue::bench::loop_lateness(&path, seconds, load)?;
                println!("{}", serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?);
                return Ok(());
            }
            let config = config.load()?;
            let geometry = Geometry::load(&config.geometry)?;
            let r = hexcue::bench::run(&config, &geometry, ticks)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r).map_err(|e| Error::runtime(e.to_string()))?);
            } else {
                println!("one tick of the whole pipeline (budget {} ns):", r["budget_ns"]);
                for (name, v) in r["tick_ns"].as_object().into_iter().flatten() {
                    println!("  {name:11} p50 {:>6} ns  p99 {:>6} ns  max {:>8} ns", v["p50"], v["p99"], v["max"]);
                }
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

/// The F, Omega, C and N tunings of a thesis scenario file (`sN-...csv`).
fn default_report_tunings(scenario: &std::path::Path) -> Result<Vec<String>> {
    let stem = scenario.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let k = stem
        .strip_prefix('s')
        .and_then(|r| r.chars().next())
        .and_then(|c| c.to_digit(10))
        .filter(|k| (1..=6).contains(k));
    match k {
        Some(k) => Ok(hexcue::report::scenario_tunings(k as u8)),
        None => Err(hexcue::error::InputError::new(
            "command line",
            format!("{stem} is not a thesis scenario (s1-... to s6-...): name the tunings"),
        )
        .field("--tunings")
        .into()),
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
