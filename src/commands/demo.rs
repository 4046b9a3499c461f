//! `hexcue demo`: the daemon, the stand-in flight model and the stand-in platform as three
//! processes on a private prefix, flying the embedded default scenario, with one live status
//! line, then a summary and plots.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::json;

use crate::algo::platform::geometry::Geometry;
use crate::commands::args::{say, say_inline};
use crate::commands::ctl::ControlClient;
use crate::commands::plots::{self, Panel, Series, AIRCRAFT, PALETTE};
use crate::config::scenario::DEMO_SCENARIO_CSV;
use crate::config::Config;
use crate::error::{io_error, Error};
use crate::runtime::protocol::{read_str, ActuatorCommand, DaemonState, Telemetry};
use crate::runtime::transport;

/// A child process that is stopped with SIGTERM (then SIGKILL) when dropped.
pub struct Supervised {
    pub name: &'static str,
    pub child: Child,
}

impl Supervised {
    pub fn spawn(name: &'static str, exe: &Path, args: &[String], quiet: bool) -> Result<Self, Error> {
        let mut cmd = Command::new(exe);
        cmd.args(args).stdin(Stdio::null());
        if quiet {
            cmd.stdout(Stdio::null()).stderr(Stdio::null());
        }
        let child = cmd.spawn().map_err(|e| Error::runtime(format!("cannot start {name}: {e}")))?;
        Ok(Self { name, child })
    }

    pub fn signal(&self, sig: i32) {
        // SAFETY: kill with a pid we spawned.
        unsafe { libc::kill(self.child.id() as i32, sig) };
    }

    /// SIGTERM, then wait up to `grace` for the exit status.
    pub fn stop(&mut self, grace: Duration) -> Option<std::process::ExitStatus> {
        if let Ok(Some(s)) = self.child.try_wait() {
            return Some(s);
        }
        self.signal(libc::SIGTERM);
        let start = Instant::now();
        while start.elapsed() < grace {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        self.child.wait().ok()
    }

    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            // Time for a daemon to park and drop its nodes: a SIGKILL would leave its files.
            self.stop(Duration::from_secs(20));
        }
    }
}

/// The processes of one chain: the hexcue executable, and the config and prefix they share.
pub struct Chain {
    exe: PathBuf,
    config: String,
    pub prefix: String,
    quiet: bool,
}

impl Chain {
    pub fn new(config: &Path, prefix: String, quiet: bool) -> Result<Chain, Error> {
        // A signal from here on stops the supervisor, and its processes as they are dropped.
        crate::runtime::signals::install_if_managed()?;
        let exe = std::env::current_exe().map_err(|e| Error::runtime(format!("cannot find the hexcue executable: {e}")))?;
        Ok(Chain {
            exe,
            config: config.display().to_string(),
            prefix,
            quiet,
        })
    }

    /// `hexcue SUB --config C --prefix P EXTRA...` as a supervised process.
    pub fn spawn(&self, name: &'static str, sub: &str, extra: &[String]) -> Result<Supervised, Error> {
        let mut args = vec![
            sub.to_string(),
            "--config".into(),
            self.config.clone(),
            "--prefix".into(),
            self.prefix.clone(),
        ];
        args.extend_from_slice(extra);
        Supervised::spawn(name, &self.exe, &args, self.quiet)
    }
}

/// Wait until a daemon answers on `prefix`.
pub fn wait_for_daemon(prefix: &str, timeout: Duration) -> Result<ControlClient, Error> {
    let start = Instant::now();
    let mut client = ControlClient::connect(prefix)?;
    loop {
        if client
            .request(crate::runtime::protocol::command::STATUS, "", Duration::from_millis(300))
            .is_ok()
        {
            return Ok(client);
        }
        if crate::runtime::signals::stop_requested() {
            return Err(crate::runtime::signals::interrupted("waiting for the daemon"));
        }
        if start.elapsed() > timeout {
            return Err(Error::runtime(format!(
                "the daemon did not come up on prefix {prefix} within {} s",
                timeout.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Run the demo; plots and a summary go to `out`.
pub fn run(config_path: &Path, out: &Path, prefix: &str) -> Result<serde_json::Value, Error> {
    let prefix = prefix.to_string();
    let config = Config::load(config_path)?;
    let geometry = crate::config::geometry::load(&config.geometry)?;
    std::fs::create_dir_all(out).map_err(|e| io_error(out, e))?;
    let scenario = out.join("demo-scenario.csv");
    std::fs::write(&scenario, DEMO_SCENARIO_CSV).map_err(|e| io_error(&scenario, e))?;
    let report_path = out.join("platform-report.json");
    let chain = Chain::new(config_path, prefix.clone(), true)?;

    say(&format!(
        "hexcue demo: daemon, flight model and platform stand-ins on prefix {prefix}"
    ));
    say(&format!(
        "flying the embedded scenario (JSBSim B747 severe stall, 30 s) with tuning {}",
        config.default_tuning
    ));
    let mut platform = chain.spawn("platform", "platform", &["--report".into(), report_path.display().to_string()])?;
    let mut daemon = chain.spawn("daemon", "serve", &["--auto-engage".into()])?;
    let _ = wait_for_daemon(&prefix, Duration::from_secs(15))?;

    let node = transport::node("hexcue-demo")?;
    let commands = transport::subscriber(&transport::actuators(&node, &prefix)?)?;
    let telemetry = transport::subscriber(&transport::telemetry(&node, &prefix)?)?;
    let mut flight = chain.spawn(
        "flight model",
        "flight-model",
        &["--scenario".into(), scenario.display().to_string()],
    )?;

    let mut record: Vec<ActuatorCommand> = Vec::with_capacity(8000);
    let mut last_telemetry = Telemetry::default();
    let tty = std::io::stdout().is_terminal();
    let start = Instant::now();
    let mut last_line = Instant::now();
    let mut flight_done_at: Option<Instant> = None;
    loop {
        // Stopped: the supervised processes are stopped as they are dropped (the daemon parks).
        if crate::runtime::signals::stop_requested() {
            return Err(crate::runtime::signals::interrupted("flying the demo"));
        }
        while let Ok(Some(c)) = commands.receive() {
            record.push(*c.payload());
        }
        while let Ok(Some(t)) = telemetry.receive() {
            last_telemetry = *t.payload();
        }
        if flight_done_at.is_none() && flight.child.try_wait().ok().flatten().is_some() {
            flight_done_at = Some(Instant::now());
        }
        // Let the platform wash out for a moment after the flight, then stop: the daemon parks.
        if flight_done_at.is_some_and(|t| t.elapsed() > Duration::from_secs(1)) || start.elapsed() > Duration::from_secs(90) {
            break;
        }
        if last_line.elapsed() > Duration::from_millis(100) {
            last_line = Instant::now();
            let line = status_line(record.last(), &last_telemetry);
            if tty {
                say_inline(&format!("\r{line:<110}"));
            } else if record.len() % 900 < 20 {
                say(&line);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // SIGTERM: the daemon parks the platform, then exits 0. Keep recording while it parks.
    daemon.signal(libc::SIGTERM);
    let park_start = Instant::now();
    let mut daemon_status = None;
    while park_start.elapsed() < Duration::from_secs(15) {
        while let Ok(Some(c)) = commands.receive() {
            record.push(*c.payload());
        }
        if let Ok(Some(st)) = daemon.child.try_wait() {
            daemon_status = Some(st);
            break;
        }
        if tty && last_line.elapsed() > Duration::from_millis(100) {
            last_line = Instant::now();
            say_inline(&format!("\r{:<110}", status_line(record.last(), &last_telemetry)));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if tty {
        say("");
    }
    let daemon_status = daemon_status.or_else(|| daemon.stop(Duration::from_secs(5)));
    // The platform stand-in parks on SIGTERM and writes its report.
    platform.stop(Duration::from_secs(10));
    flight.stop(Duration::from_secs(2));
    let report = crate::commands::read_json(&report_path).unwrap_or(json!({}));
    let summary = summarize(&record, &last_telemetry, &report, &geometry, daemon_status.and_then(|s| s.code()));
    let flown = crate::config::scenario::Scenario::load(&scenario).ok();
    let plots = write_plots(out, &record, &geometry, flown.as_ref())?;
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Error::runtime(e.to_string()))?;
    std::fs::write(out.join("summary.json"), &text).map_err(|e| io_error(&out.join("summary.json"), e))?;
    print_summary(&summary);
    say(&format!(
        "plots: {}",
        plots.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    ));
    Ok(summary)
}

fn status_line(c: Option<&ActuatorCommand>, t: &Telemetry) -> String {
    let Some(c) = c else {
        return "waiting for the daemon...".into();
    };
    let state = DaemonState::from_u32(c.state).map_or("?", |s| s.name());
    let lo = c.length_m.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = c.length_m.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!(
        "[{state:8}] {:12} t={:6.2} s  legs {lo:.3}-{hi:.3} m  pitch {:+5.1} deg  overruns {}  tick in loop p99 {:.1} us  input age {:.1} ms",
        read_str(&c.tuning),
        c.time_s,
        c.pose[4].to_degrees(),
        t.overruns,
        t.compute.p99_ns as f64 / 1e3,
        if c.input_age_s >= 0.0 { c.input_age_s * 1e3 } else { f64::NAN }
    )
}

fn summarize(
    record: &[ActuatorCommand],
    t: &Telemetry,
    platform: &serde_json::Value,
    g: &Geometry,
    daemon_exit: Option<i32>,
) -> serde_json::Value {
    let lo = record.iter().flat_map(|c| c.length_m).fold(f64::INFINITY, f64::min);
    let hi = record.iter().flat_map(|c| c.length_m).fold(f64::NEG_INFINITY, f64::max);
    let flagged = record.iter().filter(|c| c.leg_flags.iter().any(|&f| f != 0)).count();
    let running = record.iter().filter(|c| c.state == DaemonState::Running as u32).count();
    let final_state = record
        .last()
        .map(|c| DaemonState::from_u32(c.state).map_or("?", |s| s.name()))
        .unwrap_or("none");
    json!({
        "commands_seen": record.len(),
        "running_ticks": running,
        "final_state": final_state,
        "daemon_exit_status": daemon_exit,
        "leg_length_m": {"min": lo, "max": hi},
        "leg_limits_m": {"min": g.leg_min_m, "max": g.leg_max_m},
        "limit_flag_ticks": flagged,
        "overruns": t.overruns,
        "tick_compute_us": {"p50": t.compute.p50_ns as f64 / 1e3, "p99": t.compute.p99_ns as f64 / 1e3, "max": t.compute.max_ns as f64 / 1e3},
        "wakeup_lateness_us": {"p50": t.lateness.p50_ns as f64 / 1e3, "p99": t.lateness.p99_ns as f64 / 1e3, "max": t.lateness.max_ns as f64 / 1e3},
        "rejected_inputs": t.rejected_inputs,
        "perception_error_rms": t.perception_error_rms,
        "perception_error_rms_unit": "dimensionless: eq. 5.1 normalises each axis by its perception threshold (0.05 m/s^2, 0.5 deg/s)",
        "platform": platform,
    })
}

fn print_summary(s: &serde_json::Value) {
    say("summary:");
    say(&format!(
        "  commands seen       {} ({} running), final state {}, daemon exit {}",
        s["commands_seen"], s["running_ticks"], s["final_state"], s["daemon_exit_status"]
    ));
    say(&format!(
        "  legs                {:.3} to {:.3} m (limits {} to {} m), {} ticks flagged",
        s["leg_length_m"]["min"].as_f64().unwrap_or(f64::NAN),
        s["leg_length_m"]["max"].as_f64().unwrap_or(f64::NAN),
        s["leg_limits_m"]["min"],
        s["leg_limits_m"]["max"],
        s["limit_flag_ticks"]
    ));
    say(&format!(
        "  tick in the loop    p50 {:.1} us, p99 {:.1} us, max {:.1} us of the frame (the daemon's own clock around one whole tick: control, input, chain, hand-over; `hexcue bench` times the chain alone in a hot loop)",
        s["tick_compute_us"]["p50"].as_f64().unwrap_or(0.0),
        s["tick_compute_us"]["p99"].as_f64().unwrap_or(0.0),
        s["tick_compute_us"]["max"].as_f64().unwrap_or(0.0)
    ));
    say(&format!(
        "  wake-up lateness    p50 {:.1} us, p99 {:.1} us; {} overruns",
        s["wakeup_lateness_us"]["p50"].as_f64().unwrap_or(0.0),
        s["wakeup_lateness_us"]["p99"].as_f64().unwrap_or(0.0),
        s["overruns"]
    ));
    say(&format!(
        "  perception error    E_rms {:.2} (eq. 5.2, dimensionless: each axis over its threshold)",
        s["perception_error_rms"].as_f64().unwrap_or(f64::NAN)
    ));
    let p = &s["platform"];
    say(&format!(
        "  platform stand-in   {} commands, max leg speed {:.3} m/s, max accel {:.2} m/s^2, {} outside limits, {} non-finite, {} watchdog trips",
        p["commands"], p["max_leg_speed_mps"].as_f64().unwrap_or(0.0), p["max_leg_accel_mps2"].as_f64().unwrap_or(0.0), p["commands_outside_limits"], p["nonfinite_commands"], p["watchdog_trips"]
    ));
}

/// The daemon states as the state axis names them (0 parked ... 5 e-stop).
const STATE_NAMES: [&str; 6] = ["parked", "engaging", "running", "parking", "fault", "e-stop"];

fn write_plots(
    out: &Path,
    record: &[ActuatorCommand],
    g: &Geometry,
    flown: Option<&crate::config::scenario::Scenario>,
) -> Result<Vec<PathBuf>, Error> {
    let t0 = record.first().map_or(0.0, |c| c.time_s);
    let col = |f: &dyn Fn(&ActuatorCommand) -> f64| -> Vec<(f64, f64)> { record.iter().map(|c| (c.time_s - t0, f(c))).collect() };
    let mut legs: Vec<Series> = (0..6)
        .map(|i| Series::new(format!("leg {}", i + 1), PALETTE[i], col(&|c| c.length_m[i])))
        .collect();
    legs.push(Series::new("min", AIRCRAFT, col(&|_| g.leg_min_m)).dashed());
    legs.push(Series::new("max", AIRCRAFT, col(&|_| g.leg_max_m)).dashed());
    let state = vec![Series::new("state", PALETTE[1], col(&|c| c.state as f64))];
    let p1 = out.join("demo_legs.png");
    plots::time_history(
        &p1,
        "hexcue demo: actuator commands",
        "daemon time (s)",
        &[
            Panel::new("length (m)", legs),
            Panel::new("daemon state", state).categorical(&STATE_NAMES),
        ],
    )?;
    // The aircraft's attitude beside the platform's (the stand-in flight model numbers its
    // samples from 1, one a scenario row, and each command names the sample it used); the yaw
    // panel shows the aircraft's heading change from the start, the platform has no heading.
    let attitude = |c: &ActuatorCommand, axis: usize| -> f64 {
        let rows = flown.map_or(&[][..], |s| &s.rows[..]);
        let at = |seq: u64| rows.get((seq as usize).wrapping_sub(1)).and_then(|r| r.attitude_deg);
        match (at(c.input_seq), at(1)) {
            (Some(a), Some(first)) if axis == 2 => (a[2] - first[2] + 540.0).rem_euclid(360.0) - 180.0,
            (Some(a), _) => a[axis],
            _ => f64::NAN,
        }
    };
    let has_attitude = flown.is_some_and(|s| s.rows.first().is_some_and(|r| r.attitude_deg.is_some()));
    let names = ["x (m)", "y (m)", "z (m)", "roll (deg)", "pitch (deg)", "yaw (deg)"];
    let panels: Vec<Panel> = (0..6)
        .map(|i| {
            let scale = if i < 3 { 1.0 } else { 1.0 / crate::algo::constants::DEG };
            let mut series = vec![Series::new("platform", PALETTE[0], col(&|c| c.pose[i] * scale))];
            if i >= 3 && has_attitude {
                let label = if i == 5 { "aircraft heading change" } else { "aircraft" };
                series.insert(0, Series::new(label, AIRCRAFT, col(&|c| attitude(c, i - 3))));
            }
            Panel::new(names[i], series)
        })
        .collect();
    let p2 = out.join("demo_pose.png");
    plots::time_history(&p2, "hexcue demo: commanded pose", "daemon time (s)", &panels)?;
    Ok(vec![p1, p2])
}

/// `hexcue demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Where the plots and the summary go.
    #[arg(long, value_name = "DIR", default_value = "hexcue-demo")]
    pub out: PathBuf,
    /// The iceoryx2 prefix of the three processes (default: a private one).
    #[arg(long, value_name = "NAME")]
    pub prefix: Option<String>,
    #[command(flatten)]
    pub config: crate::commands::ConfigArg,
}

pub fn main(a: &Args) -> Result<(), Error> {
    crate::commands::args::output_dir(&a.out, "--out")?;
    // The demo runs anywhere: without a config file of its own it uses the one embedded in the
    // binary, laid out under its output directory.
    let path = match crate::config::locate(a.config.config.as_deref()) {
        Ok(p) => p,
        Err(_) => {
            let dir = a.out.join("config");
            let p = crate::config::embedded::write_to(&dir)?;
            say(&format!(
                "no config file found: using the shipped one, written to {}",
                dir.display()
            ));
            p
        }
    };
    let prefix = a.prefix.clone().unwrap_or_else(|| format!("hexcue-demo-{}", std::process::id()));
    run(&path, &a.out, &prefix).map(|_| ())
}
