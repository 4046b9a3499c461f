//! `hexcue flight-model`: a stand-in flight model that publishes a scenario in real time, at the
//! scenario's own timestamps, on `PREFIX/aircraft`.
//!
//! For soak rigs it can inject faults on a schedule: bursts of non-finite and absurd samples and
//! sequence numbers that go backwards (see [`Faults`]).

use std::sync::atomic::{AtomicBool, Ordering};

use serde_json::json;
use tracing::info;

use crate::algo::constants::DEG;
use crate::config::scenario::Scenario;
use crate::error::{Error, InputError};
use crate::runtime::latency::Latency;
use crate::runtime::protocol::AircraftState;
use crate::runtime::rt;
use crate::runtime::transport;

/// Faults to inject, each every so many seconds (0: never).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Faults {
    /// A burst of 20 samples with NaN and infinity in them.
    pub nan_every_s: f64,
    /// A burst of 20 samples with a specific force of 500 m/s^2 and rates of 50 rad/s.
    pub absurd_every_s: f64,
    /// Five samples whose sequence number jumps back by 1000.
    pub seq_back_every_s: f64,
}

impl Faults {
    /// Parse `nan=7,absurd=11,seqback=13` (seconds between injections).
    pub fn parse(spec: &str) -> Result<Faults, InputError> {
        let mut f = Faults::default();
        for part in spec.split(',').filter(|p| !p.trim().is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| InputError::new("--faults", format!("expected KIND=SECONDS, found \"{part}\"")))?;
            let secs: f64 = v
                .trim()
                .parse()
                .map_err(|_| InputError::new("--faults", format!("not a number of seconds: \"{v}\"")).field(k.trim()))?;
            if !(secs.is_finite() && secs > 0.0) {
                return Err(InputError::new("--faults", "the period must be a positive number of seconds").field(k.trim()));
            }
            match k.trim() {
                "nan" => f.nan_every_s = secs,
                "absurd" => f.absurd_every_s = secs,
                "seqback" => f.seq_back_every_s = secs,
                other => {
                    return Err(InputError::new(
                        "--faults",
                        format!("unknown fault kind \"{other}\"; expected nan, absurd or seqback"),
                    ))
                }
            }
        }
        Ok(f)
    }
}

/// What the stand-in did, for the soak report and the loop bench.
#[derive(Debug, Clone, Default)]
pub struct FlightModelStats {
    pub published: u64,
    pub nan_bursts: u64,
    pub absurd_bursts: u64,
    pub seq_back: u64,
    pub laps: u64,
    /// The time between one publish and the next, ns: the stand-in's own regularity, which bounds
    /// the daemon's input age (a sample published late misses the tick it was meant for).
    pub publish_interval: Latency,
}

impl FlightModelStats {
    pub fn to_json(&self) -> serde_json::Value {
        json!({"published": self.published, "nan_bursts": self.nan_bursts, "absurd_bursts": self.absurd_bursts,
               "seq_back": self.seq_back, "laps": self.laps, "publish_interval_us": self.publish_interval.summary_us()})
    }
}

/// The scenario's own sample interval (its first two rows), s.
fn row_interval(s: &Scenario) -> f64 {
    match s.rows.as_slice() {
        [a, b, ..] => b.t_s - a.t_s,
        _ => 1.0 / crate::algo::constants::TICK_RATE_HZ,
    }
}

fn due(t: f64, last: &mut f64, every: f64) -> bool {
    if every > 0.0 && t - *last >= every {
        *last = t;
        true
    } else {
        false
    }
}

/// Publish `scenarios` one after another in real time (looping if asked) until `stop` is set,
/// `seconds` have passed or the last one ends.
/// `stats`: a file rewritten with [`FlightModelStats`] after each injected fault and every second,
/// so that a soak harness that kills this process still knows what it injected.
pub fn run(
    prefix: &str,
    scenarios: &[Scenario],
    looping: bool,
    seconds: Option<f64>,
    faults: Faults,
    stop: &AtomicBool,
    stats_path: Option<&std::path::Path>,
) -> Result<FlightModelStats, Error> {
    if scenarios.is_empty() {
        return Err(Error::runtime("no scenario to fly"));
    }
    let node = transport::node("hexcue-flight-model")?;
    let publisher = transport::publisher(&transport::aircraft(&node, prefix)?)?;
    info!(prefix, scenarios = scenarios.len(), looping, "flight model publishing");
    let mut stats = FlightModelStats::default();
    let start = rt::now_ns();
    let mut seq: u64 = 0;
    let mut lap_offset = 0.0;
    let (mut last_nan, mut last_absurd, mut last_back) = (0.0, 0.0, 0.0);
    let mut burst_nan = 0;
    let mut burst_absurd = 0;
    let mut burst_back = 0;
    let mut last_publish_ns = 0;
    'outer: loop {
        for scenario in scenarios {
            let t0 = scenario.rows[0].t_s;
            for row in &scenario.rows {
                let t = lap_offset + (row.t_s - t0);
                if seconds.is_some_and(|s| t >= s) || stop.load(Ordering::Relaxed) {
                    break 'outer;
                }
                rt::sleep_until(start + (t * 1e9) as u64);
                seq += 1;
                let mut state = AircraftState {
                    seq,
                    time_s: t,
                    specific_force_mps2: row.specific_force.into(),
                    angular_rate_radps: row.body_rates.into(),
                    alpha_rad: row.alpha_deg * DEG,
                    flap_deg: row.flap_deg,
                    publish_monotonic_ns: 0,
                };
                if due(t, &mut last_nan, faults.nan_every_s) {
                    burst_nan = 20;
                    stats.nan_bursts += 1;
                }
                if due(t, &mut last_absurd, faults.absurd_every_s) {
                    burst_absurd = 20;
                    stats.absurd_bursts += 1;
                }
                if due(t, &mut last_back, faults.seq_back_every_s) {
                    burst_back = 5;
                    stats.seq_back += 1;
                }
                if let Some(p) = stats_path {
                    let injected = burst_nan == 20 || burst_absurd == 20 || burst_back == 5;
                    if injected || seq % 180 == 0 {
                        let _ = std::fs::write(p, stats.to_json().to_string());
                    }
                }
                if burst_nan > 0 {
                    burst_nan -= 1;
                    state.specific_force_mps2[(burst_nan % 3) as usize] = if burst_nan % 2 == 0 { f64::NAN } else { f64::INFINITY };
                } else if burst_absurd > 0 {
                    burst_absurd -= 1;
                    state.specific_force_mps2[0] = 500.0;
                    state.angular_rate_radps[2] = 50.0;
                } else if burst_back > 0 {
                    burst_back -= 1;
                    state.seq = seq.saturating_sub(1000);
                }
                state.publish_monotonic_ns = rt::now_ns();
                if transport::send(&publisher, state) {
                    stats.published += 1;
                    if last_publish_ns > 0 {
                        stats.publish_interval.record(state.publish_monotonic_ns - last_publish_ns);
                    }
                    last_publish_ns = state.publish_monotonic_ns;
                }
            }
            // The next lap starts one row interval after this one's last row.
            lap_offset += scenario.duration_s() + row_interval(scenario);
        }
        stats.laps += 1;
        if !looping {
            break;
        }
    }
    Ok(stats)
}

/// `hexcue flight-model`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario CSV (repeatable: flown one after another).
    #[arg(long, value_name = "CSV", required = true)]
    pub scenario: Vec<std::path::PathBuf>,
    /// Start again at the end.
    #[arg(long = "loop")]
    pub looping: bool,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Inject faults for soak rigs: nan=SECONDS,absurd=SECONDS,seqback=SECONDS (seconds between
    /// bursts).
    #[arg(long, value_name = "SPEC", default_value = "")]
    pub faults: String,
    /// Keep a JSON file of what was published and injected up to date.
    #[arg(long, value_name = "JSON")]
    pub stats: Option<std::path::PathBuf>,
    /// Publish from a SCHED_FIFO thread at this priority, memory locked (0: the normal
    /// scheduler). A flight model at normal priority beside the daemon's real-time threads wakes
    /// late now and then, and the sample it publishes late misses its tick (docs/realtime.md).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub realtime_priority: i32,
    #[command(flatten)]
    pub config: crate::commands::ConfigArg,
    #[command(flatten)]
    pub prefix: crate::commands::PrefixArg,
}

pub fn main(a: &Args) -> Result<(), Error> {
    let config = a.config.load()?;
    let faults = Faults::parse(&a.faults)?;
    if let Some(s) = a.seconds {
        if !(s.is_finite() && s > 0.0) {
            return Err(
                InputError::new("command line", format!("must be a positive number of seconds, found {s}"))
                    .field("--seconds")
                    .into(),
            );
        }
    }
    let scenarios = a.scenario.iter().map(|p| Scenario::load(p)).collect::<Result<Vec<_>, _>>()?;
    if !(0..=99).contains(&a.realtime_priority) {
        return Err(
            InputError::new("command line", format!("must be 0-99, found {}", a.realtime_priority))
                .field("--realtime-priority")
                .into(),
        );
    }
    rt::go_realtime("flight model", a.realtime_priority, a.realtime_priority > 0);
    let stop = crate::commands::stop_flag()?;
    let result = run(
        &a.prefix.resolve(&config),
        &scenarios,
        a.looping,
        a.seconds,
        faults,
        &stop,
        a.stats.as_deref(),
    )?;
    if let Some(p) = &a.stats {
        std::fs::write(p, result.to_json().to_string()).map_err(|e| crate::error::io_error(p, e))?;
    }
    crate::commands::say(&result.to_json().to_string());
    Ok(())
}
