//! `hexcue soak --seconds N --report JSON`: the whole chain under load and injected faults, with a
//! verdict.
//!
//! The daemon, the stand-in flight model (looping the shipped upset scenarios) and the stand-in
//! platform run as separate processes on a private prefix, and faults are injected on a schedule:
//! the flight model killed and restarted (sometimes long enough for the platform to park), bursts
//! of non-finite and absurd samples and backwards sequence numbers (by the flight model), tuning
//! switches among F, Omega, C and N, storms of control requests, the daemon stopped (SIGSTOP) for
//! 300 ms and resumed, and the daemon killed and restarted. Daemon kills happen in the first 40%
//! of the run, so that the last daemon runs long enough to measure its memory after warm-up.
//!
//! A pass: no command outside the limits, no non-finite command, no speed or acceleration breach
//! (all counted by the platform stand-in from what it received), watchdog trips only while the
//! daemon was stopped or dead, and daemon memory growth under 1 MiB after warm-up.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::json;
use tracing::info;

use crate::ctl::ControlClient;
use crate::demo::{wait_for_daemon, Chain};
use crate::error::{io_error, Error};
use crate::protocol::Telemetry;
use crate::rt;
use crate::transport;

/// What to soak.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    pub seconds: f64,
    pub config: PathBuf,
    /// Tunings to cycle through (F, Omega, C, N of scenario 1 by default).
    pub tunings: Vec<String>,
    /// Scenarios the flight model loops.
    pub scenarios: Vec<PathBuf>,
    /// Where the processes' reports and logs go.
    pub work_dir: PathBuf,
    /// The iceoryx2 prefix of the chain.
    pub prefix: String,
}

/// Memory growth allowed after warm-up, KiB.
pub const RSS_GROWTH_LIMIT_KIB: i64 = 1024;
/// Seconds a new daemon runs before its memory is first measured.
pub const WARM_UP_S: f64 = 8.0;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    KillFlightModel { down_s: f64 },
    StopDaemon { for_s: f64 },
    KillDaemon { down_s: f64 },
    SwitchTuning,
    Storm { for_s: f64 },
}

/// The schedule of a soak of `t` seconds: (time, event), sorted.
fn schedule(t: f64) -> Vec<(f64, Event)> {
    let mut e = Vec::new();
    let spread = |n: usize, from: f64, to: f64| -> Vec<f64> { (0..n).map(|i| from + (to - from) * (i as f64 + 0.5) / n as f64).collect() };
    let n_fm = ((t / 15.0) as usize).max(2);
    for (i, at) in spread(n_fm, 0.12 * t, 0.92 * t).into_iter().enumerate() {
        // Alternate a short loss (stale: the MDA washes out) and a long one (the platform parks).
        e.push((
            at,
            Event::KillFlightModel {
                down_s: if i % 2 == 0 { 0.8 } else { 2.8 },
            },
        ));
    }
    for at in spread(((t / 25.0) as usize).max(2), 0.1 * t, 0.9 * t) {
        e.push((at, Event::StopDaemon { for_s: 0.3 }));
    }
    for at in spread(((0.3 * t / 30.0) as usize).max(2), 0.1 * t, 0.4 * t) {
        e.push((at, Event::KillDaemon { down_s: 0.6 }));
    }
    let mut at = 6.0;
    while at < t - 2.0 {
        e.push((at, Event::SwitchTuning));
        at += 4.0;
    }
    let mut at = 9.0;
    while at < t - 2.0 {
        e.push((at, Event::Storm { for_s: 1.0 }));
        at += 12.0;
    }
    e.sort_by(|a, b| a.0.total_cmp(&b.0));
    e
}

/// The daemon's last telemetry and memory, per instance.
#[derive(Debug, Clone, Default)]
struct Instance {
    pid: u32,
    started: Option<Instant>,
    last: Option<Telemetry>,
    rss_after_warm_up_kib: Option<u64>,
    rss_last_kib: Option<u64>,
}

/// Run the soak; the report (also written to `report`).
pub fn run(options: &SoakOptions, report: &Path) -> Result<serde_json::Value, Error> {
    std::fs::create_dir_all(&options.work_dir).map_err(|e| io_error(&options.work_dir, e))?;
    let prefix = options.prefix.clone();
    let chain = Chain::new(&options.config, prefix.clone(), std::env::var_os("HEXCUE_SOAK_VERBOSE").is_none())?;
    let platform_report = options.work_dir.join("platform-report.json");
    let daemon_args = ["--auto-engage".to_string()];
    let fm_run = |n: usize| -> Vec<String> {
        let mut a: Vec<String> = ["--loop", "--faults", "nan=5,absurd=7,seqback=6"]
            .iter()
            .map(|v| v.to_string())
            .collect();
        for sc in &options.scenarios {
            a.extend(["--scenario".to_string(), sc.display().to_string()]);
        }
        a.extend([
            "--stats".to_string(),
            options.work_dir.join(format!("fm-{n}.json")).display().to_string(),
        ]);
        a
    };
    let mut platform = chain.spawn("platform", "platform", &["--report".into(), platform_report.display().to_string()])?;
    let mut daemon = chain.spawn("daemon", "serve", &daemon_args)?;
    let mut control = wait_for_daemon(&prefix, Duration::from_secs(20))?;
    let mut fm_runs = 0;
    let mut flight = Some(chain.spawn("flight model", "flight-model", &fm_run(fm_runs))?);

    let node = transport::node("hexcue-soak")?;
    let telemetry = transport::subscriber(&transport::telemetry(&node, &prefix)?)?;
    let mut instances = vec![Instance {
        pid: daemon.child.id(),
        started: Some(Instant::now()),
        ..Default::default()
    }];
    // Windows of time (CLOCK_MONOTONIC ns) in which the daemon was stopped or dead.
    let mut outages: Vec<(u64, u64)> = Vec::new();
    let mut injected = std::collections::BTreeMap::<&str, u64>::new();
    let events = schedule(options.seconds);
    let start = Instant::now();
    let mut next = 0;
    let mut tuning_index = 0;
    let storm_stop = Arc::new(AtomicBool::new(false));
    let mut storm: Option<(Instant, std::thread::JoinHandle<u64>)> = None;
    let mut storm_requests = 0u64;
    let mut fm_down_until: Option<Instant> = None;
    info!(seconds = options.seconds, events = events.len(), prefix = %prefix, "soak started");

    while start.elapsed().as_secs_f64() < options.seconds {
        let t = start.elapsed().as_secs_f64();
        while let Ok(Some(sample)) = telemetry.receive() {
            if let Some(i) = instances.last_mut() {
                i.last = Some(*sample.payload());
            }
        }
        if let Some(i) = instances.last_mut() {
            if let Some(started) = i.started {
                if started.elapsed().as_secs_f64() > WARM_UP_S {
                    let rss = rt::rss_kib(i.pid);
                    if i.rss_after_warm_up_kib.is_none() {
                        i.rss_after_warm_up_kib = rss;
                    }
                    if rss.is_some() {
                        i.rss_last_kib = rss;
                    }
                }
            }
        }
        if fm_down_until.is_some_and(|u| Instant::now() >= u) {
            fm_runs += 1;
            flight = Some(chain.spawn("flight model", "flight-model", &fm_run(fm_runs))?);
            fm_down_until = None;
        }
        if let Some((began, _)) = &storm {
            if began.elapsed() > Duration::from_secs(1) {
                storm_stop.store(true, Ordering::SeqCst);
                let (_, h) = storm.take().expect("storm is running");
                storm_requests += h.join().unwrap_or(0);
            }
        }
        while next < events.len() && events[next].0 <= t {
            match events[next].1 {
                Event::KillFlightModel { down_s } => {
                    if let Some(mut f) = flight.take() {
                        f.signal(libc::SIGKILL);
                        let _ = f.child.wait();
                        *injected.entry("flight_model_kill").or_default() += 1;
                        fm_down_until = Some(Instant::now() + Duration::from_secs_f64(down_s));
                    }
                }
                Event::StopDaemon { for_s } => {
                    let from = rt::now_ns();
                    daemon.signal(libc::SIGSTOP);
                    std::thread::sleep(Duration::from_secs_f64(for_s));
                    daemon.signal(libc::SIGCONT);
                    outages.push((from, rt::now_ns()));
                    *injected.entry("daemon_stop").or_default() += 1;
                }
                Event::KillDaemon { down_s } => {
                    let from = rt::now_ns();
                    daemon.signal(libc::SIGKILL);
                    let _ = daemon.child.wait();
                    if let Some(i) = instances.last_mut() {
                        i.started = None;
                    }
                    std::thread::sleep(Duration::from_secs_f64(down_s));
                    daemon = chain.spawn("daemon", "serve", &daemon_args)?;
                    control = wait_for_daemon(&prefix, Duration::from_secs(20))?;
                    outages.push((from, rt::now_ns()));
                    instances.push(Instance {
                        pid: daemon.child.id(),
                        started: Some(Instant::now()),
                        ..Default::default()
                    });
                    *injected.entry("daemon_kill").or_default() += 1;
                }
                Event::SwitchTuning => {
                    tuning_index = (tuning_index + 1) % options.tunings.len();
                    // A switch during a blend is refused by design; the next one will do.
                    if control.set_tuning(&options.tunings[tuning_index]).is_ok() {
                        *injected.entry("tuning_switch").or_default() += 1;
                    }
                }
                Event::Storm { .. } => {
                    if storm.is_none() {
                        storm_stop.store(false, Ordering::SeqCst);
                        let (stop, prefix) = (storm_stop.clone(), prefix.clone());
                        let h = std::thread::spawn(move || {
                            let Ok(mut c) = ControlClient::connect(&prefix) else { return 0 };
                            let mut n = 0;
                            while !stop.load(Ordering::Relaxed) {
                                if c.request(crate::protocol::command::STATUS, "", Duration::from_millis(200)).is_ok() {
                                    n += 1;
                                }
                            }
                            n
                        });
                        storm = Some((Instant::now(), h));
                        *injected.entry("control_storm").or_default() += 1;
                    }
                }
            }
            next += 1;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    if let Some((_, h)) = storm.take() {
        storm_stop.store(true, Ordering::SeqCst);
        storm_requests += h.join().unwrap_or(0);
    }

    // SIGTERM parks the platform; then stop the others and read their reports.
    let daemon_exit = daemon.stop(Duration::from_secs(20)).and_then(|s| s.code());
    while let Ok(Some(sample)) = telemetry.receive() {
        if let Some(i) = instances.last_mut() {
            i.last = Some(*sample.payload());
        }
    }
    if let Some(mut f) = flight.take() {
        f.stop(Duration::from_secs(2));
    }
    platform.stop(Duration::from_secs(5));

    let p: serde_json::Value = std::fs::read_to_string(&platform_report)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .ok_or_else(|| Error::runtime(format!("the platform stand-in wrote no report to {}", platform_report.display())))?;
    for n in 0..=fm_runs {
        let path = options.work_dir.join(format!("fm-{n}.json"));
        if let Some(v) = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        {
            for (key, name) in [
                ("nan_bursts", "nan_burst"),
                ("absurd_bursts", "absurd_burst"),
                ("seq_back", "seq_backwards"),
            ] {
                *injected.entry(name).or_default() += v[key].as_u64().unwrap_or(0);
            }
        }
    }
    for k in [
        "flight_model_kill",
        "nan_burst",
        "absurd_burst",
        "seq_backwards",
        "tuning_switch",
        "control_storm",
        "daemon_stop",
        "daemon_kill",
    ] {
        injected.entry(k).or_default();
    }

    // Watchdog trips are legitimate only inside an outage (allow the 100 ms watchdog plus 0.4 s).
    let trips: Vec<u64> = p["watchdog_trip_monotonic_ns"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_u64()).collect())
        .unwrap_or_default();
    let unexplained: Vec<u64> = trips
        .iter()
        .copied()
        .filter(|&t| !outages.iter().any(|&(a, b)| t >= a && t <= b + 400_000_000))
        .collect();
    let ticks: u64 = instances.iter().filter_map(|i| i.last.map(|t| t.tick_count)).sum();
    let overruns: u64 = instances.iter().filter_map(|i| i.last.map(|t| t.overruns)).sum();
    let rejected: u64 = instances.iter().filter_map(|i| i.last.map(|t| t.rejected_inputs)).sum();
    let stale: u64 = instances.iter().filter_map(|i| i.last.map(|t| t.stale_ticks)).sum();
    let dropped: u64 = instances.iter().filter_map(|i| i.last.map(|t| t.commands_dropped)).sum();
    let last = instances.iter().rev().find_map(|i| i.last).unwrap_or_default();
    let lateness_max = instances
        .iter()
        .filter_map(|i| i.last.map(|t| t.lateness.max_ns))
        .max()
        .unwrap_or(0);
    let rss_growth = instances
        .iter()
        .filter_map(|i| Some(i.rss_last_kib? as i64 - i.rss_after_warm_up_kib? as i64))
        .max();
    let measured_for = instances
        .last()
        .and_then(|i| i.started)
        .map_or(0.0, |s| s.elapsed().as_secs_f64() - WARM_UP_S);
    let count = |k: &str| p[k].as_u64().unwrap_or(u64::MAX);
    let mut reasons = Vec::new();
    for (k, what) in [
        ("commands_outside_limits", "commands outside the leg limits"),
        ("nonfinite_commands", "non-finite commands"),
        ("speed_breaches", "leg speed breaches"),
        ("accel_breaches", "leg acceleration breaches"),
        ("missing_seq", "commands that never arrived"),
    ] {
        if count(k) != 0 {
            reasons.push(format!("{} {what}", count(k)));
        }
    }
    if dropped != 0 {
        reasons.push(format!("{dropped} commands computed but never published"));
    }
    if !unexplained.is_empty() {
        reasons.push(format!("{} watchdog trips outside a daemon stop or kill", unexplained.len()));
    }
    match rss_growth {
        Some(g) if g >= RSS_GROWTH_LIMIT_KIB => reasons.push(format!("daemon memory grew {g} KiB after warm-up")),
        None => reasons.push("the daemon's memory could not be measured (run too short?)".to_string()),
        _ => {}
    }
    if daemon_exit != Some(0) {
        reasons.push(format!("the daemon exited with {daemon_exit:?} on SIGTERM"));
    }
    let verdict = if reasons.is_empty() { "pass" } else { "fail" };
    let report_json = json!({
        "seconds": options.seconds,
        "ticks": ticks,
        "faults_injected": injected,
        "faults_seen": {"rejected_inputs": rejected, "stale_ticks": stale, "daemon_restarts_seen_by_platform": p["daemon_restarts"],
                        "control_requests_in_storms": storm_requests},
        "commands_outside_limits": p["commands_outside_limits"],
        "nonfinite_commands": p["nonfinite_commands"],
        "speed_breaches": p["speed_breaches"],
        "accel_breaches": p["accel_breaches"],
        "watchdog_trips": p["watchdog_trips"],
        "watchdog_trips_unexplained": unexplained.len(),
        "commands_dropped": dropped,
        "overruns": overruns,
        "wakeup_lateness_us": {"p50": last.lateness.p50_ns as f64 / 1e3, "p99": last.lateness.p99_ns as f64 / 1e3, "max": lateness_max as f64 / 1e3},
        "tick_compute_us": {"p50": last.compute.p50_ns as f64 / 1e3, "p99": last.compute.p99_ns as f64 / 1e3, "max": last.compute.max_ns as f64 / 1e3},
        "rss_growth_kib": rss_growth,
        "rss_measured_for_s": measured_for,
        "daemon_exit_status": daemon_exit,
        "platform": p,
        "verdict": verdict,
        "reasons": reasons,
    });
    let text = serde_json::to_string_pretty(&report_json).map_err(|e| Error::runtime(e.to_string()))?;
    std::fs::write(report, text + "\n").map_err(|e| io_error(report, e))?;
    Ok(report_json)
}
