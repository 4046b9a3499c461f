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

pub mod trips;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::json;
use tracing::info;

use crate::commands::ctl::ControlClient;
use crate::commands::demo::{wait_for_daemon, Chain};
use crate::error::{io_error, Error};
use crate::runtime::protocol::Telemetry;
use crate::runtime::rt;
use crate::runtime::transport;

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

/// A wake of the machine watcher later than this is kept with its time, ns.
pub const MACHINE_STALL_NS: u64 = 20_000_000;

/// What one watcher thread saw: its lateness, and its wakes later than [`MACHINE_STALL_NS`].
type Watched = (crate::runtime::latency::Latency, Vec<crate::commands::bench::LateWake>);

/// The soak's machine watcher: on every CPU, a thread sleeping to deadlines at the loop's period
/// and at a SCHED_FIFO priority above every hexcue thread (the cyclictest method, as `bench`'s
/// baseline), keeping each wake later than [`MACHINE_STALL_NS`]. A gap the watcher was itself kept
/// from running over is the machine's, not hexcue's (`trips::TripClass::MachineStall`).
struct MachineWatcher {
    stop: Arc<AtomicBool>,
    priority: i32,
    threads: Vec<(usize, std::thread::JoinHandle<Watched>)>,
}

impl MachineWatcher {
    fn start(config: &Path) -> Result<Self, Error> {
        let config = crate::config::Config::load(config)?;
        let period = (1e9 / config.loop_.rate_hz).round() as u64;
        // Above the loop (and so above the wire, the input and the drivers, which run at or below it).
        let priority = if config.loop_.realtime_priority > 0 {
            (config.loop_.realtime_priority + 1).min(99)
        } else {
            0
        };
        let stop = Arc::new(AtomicBool::new(false));
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut threads = Vec::new();
        for cpu in 0..cpus {
            let stop = stop.clone();
            let h = std::thread::Builder::new()
                .name(format!("hexcue-watch{cpu}"))
                .spawn(move || crate::commands::bench::watch_wakes(period, priority, &[cpu], &stop, None, Some(MACHINE_STALL_NS)))
                .map_err(|e| Error::runtime(format!("cannot start the machine watcher: {e}")))?;
            threads.push((cpu, h));
        }
        Ok(Self { stop, priority, threads })
    }

    /// Stop; every stall, and the report's summary (times relative to `start_ns`).
    fn stop(self, start_ns: u64) -> (Vec<trips::MachineStall>, serde_json::Value) {
        self.stop.store(true, Ordering::SeqCst);
        let mut stalls = Vec::new();
        let mut per_cpu = Vec::new();
        for (cpu, h) in self.threads {
            let Ok((lateness, late)) = h.join() else { continue };
            per_cpu.push(json!({"cpu": cpu, "wakeup_lateness_us": lateness.summary_us(), "stalls_over_20ms": late.len()}));
            stalls.extend(late.into_iter().map(|w| trips::MachineStall {
                cpu,
                woke_ns: w.woke_ns,
                late_ns: w.late_ns,
            }));
        }
        stalls.sort_by_key(|m| m.woke_ns);
        let listed: Vec<serde_json::Value> = stalls
            .iter()
            .map(|m| json!({"cpu": m.cpu, "woke_s": m.woke_ns.saturating_sub(start_ns) as f64 * 1e-9, "late_ms": m.late_ns as f64 / 1e6}))
            .collect();
        let summary = json!({
            "priority": self.priority,
            "note": "a thread per CPU sleeping to deadlines at the loop's period, SCHED_FIFO above every hexcue thread; stalls are its wakes more than 20 ms late",
            "cpus": per_cpu,
            "stalls": listed,
        });
        (stalls, summary)
    }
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

/// What the trip table needs of one telemetry sample.
fn view_of(received_ns: u64, t: &Telemetry) -> trips::DaemonView {
    trips::DaemonView {
        received_ns,
        state: t.state,
        tick_count: t.tick_count,
        overruns: t.overruns,
        lateness_max_ns: t.lateness.max_ns,
        publish_gaps: t.publish_gaps,
        last_gap_ns: t.last_gap_ns,
        last_gap_cause: t.last_gap_cause,
    }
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
    let daemon_args = |n: usize| -> Vec<String> {
        vec![
            "--auto-engage".to_string(),
            "--report".to_string(),
            options.work_dir.join(format!("daemon-{n}.json")).display().to_string(),
        ]
    };
    let mut daemon_runs = 0;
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
    let mut daemon = chain.spawn("daemon", "serve", &daemon_args(daemon_runs))?;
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
    // Every fault injected, with its window (CLOCK_MONOTONIC ns), and everything the daemon's
    // telemetry said, for the trip table.
    let mut timeline: Vec<trips::Injected> = Vec::new();
    let mut views: Vec<trips::DaemonView> = Vec::new();
    let soak_start_ns = rt::now_ns();
    let watcher = MachineWatcher::start(&options.config)?;
    let mut fm_killed_at = 0u64;
    let mut storm_began_ns = 0u64;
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
        // Stopped: the supervised processes are stopped as they are dropped (the daemon parks).
        if crate::runtime::signals::stop_requested() {
            storm_stop.store(true, Ordering::SeqCst);
            if let Some((_, h)) = storm.take() {
                let _ = h.join();
            }
            return Err(crate::runtime::signals::interrupted("soaking"));
        }
        let t = start.elapsed().as_secs_f64();
        while let Ok(Some(sample)) = telemetry.receive() {
            let t = *sample.payload();
            views.push(view_of(rt::now_ns(), &t));
            if let Some(i) = instances.last_mut() {
                i.last = Some(t);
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
            timeline.push(trips::Injected {
                kind: "flight_model_kill",
                start_ns: fm_killed_at,
                end_ns: rt::now_ns(),
            });
        }
        if let Some((began, _)) = &storm {
            if began.elapsed() > Duration::from_secs(1) {
                storm_stop.store(true, Ordering::SeqCst);
                let (_, h) = storm.take().expect("storm is running");
                storm_requests += h.join().unwrap_or(0);
                timeline.push(trips::Injected {
                    kind: "control_storm",
                    start_ns: storm_began_ns,
                    end_ns: rt::now_ns(),
                });
            }
        }
        while next < events.len() && events[next].0 <= t {
            match events[next].1 {
                Event::KillFlightModel { down_s } => {
                    if let Some(mut f) = flight.take() {
                        f.signal(libc::SIGKILL);
                        let _ = f.child.wait();
                        *injected.entry("flight_model_kill").or_default() += 1;
                        fm_killed_at = rt::now_ns();
                        fm_down_until = Some(Instant::now() + Duration::from_secs_f64(down_s));
                    }
                }
                Event::StopDaemon { for_s } => {
                    let from = rt::now_ns();
                    daemon.signal(libc::SIGSTOP);
                    std::thread::sleep(Duration::from_secs_f64(for_s));
                    daemon.signal(libc::SIGCONT);
                    timeline.push(trips::Injected {
                        kind: "daemon_stop",
                        start_ns: from,
                        end_ns: rt::now_ns(),
                    });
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
                    daemon_runs += 1;
                    daemon = chain.spawn("daemon", "serve", &daemon_args(daemon_runs))?;
                    control = wait_for_daemon(&prefix, Duration::from_secs(20))?;
                    timeline.push(trips::Injected {
                        kind: "daemon_kill",
                        start_ns: from,
                        end_ns: rt::now_ns(),
                    });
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
                    let at = rt::now_ns();
                    if control.set_tuning(&options.tunings[tuning_index]).is_ok() {
                        *injected.entry("tuning_switch").or_default() += 1;
                        timeline.push(trips::Injected {
                            kind: "tuning_switch",
                            start_ns: at,
                            end_ns: rt::now_ns(),
                        });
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
                                if c.request(crate::runtime::protocol::command::STATUS, "", Duration::from_millis(200))
                                    .is_ok()
                                {
                                    n += 1;
                                }
                            }
                            n
                        });
                        storm = Some((Instant::now(), h));
                        storm_began_ns = rt::now_ns();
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

    let (stalls, watcher_summary) = watcher.stop(soak_start_ns);

    // SIGTERM parks the platform; then stop the others and read their reports.
    let daemon_exit = daemon.stop(Duration::from_secs(20)).and_then(|s| s.code());
    while let Ok(Some(sample)) = telemetry.receive() {
        let t = *sample.payload();
        views.push(view_of(rt::now_ns(), &t));
        if let Some(i) = instances.last_mut() {
            i.last = Some(t);
        }
    }
    if let Some(mut f) = flight.take() {
        f.stop(Duration::from_secs(2));
    }
    platform.stop(Duration::from_secs(5));

    let p = crate::commands::read_json(&platform_report)
        .ok_or_else(|| Error::runtime(format!("the platform stand-in wrote no report to {}", platform_report.display())))?;
    for n in 0..=fm_runs {
        let path = options.work_dir.join(format!("fm-{n}.json"));
        if let Some(v) = crate::commands::read_json(&path) {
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

    // Every watchdog trip, classified against what was injected and what the daemon said.
    let nums = |key: &str| -> Vec<Option<f64>> {
        p[key]
            .as_array()
            .map(|a| a.iter().map(|v| v.as_f64()).collect())
            .unwrap_or_default()
    };
    let (gaps, publish_gaps) = (nums("watchdog_trip_gaps_s"), nums("watchdog_trip_publish_gaps_s"));
    let gap_starts: Vec<Option<u64>> = p["watchdog_trip_gap_start_ns"]
        .as_array()
        .map(|a| a.iter().map(|v| v.as_u64()).collect())
        .unwrap_or_default();
    let trip_list: Vec<trips::Trip> = p["watchdog_trip_monotonic_ns"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_u64()).collect::<Vec<_>>())
        .unwrap_or_default()
        .into_iter()
        .enumerate()
        .map(|(k, time_ns)| trips::Trip {
            time_ns,
            gap_s: gaps.get(k).copied().flatten(),
            gap_start_ns: gap_starts.get(k).copied().flatten(),
            publish_gap_s: publish_gaps.get(k).copied().flatten(),
        })
        .collect();
    let trip_table = trips::table(&trip_list, &timeline, &views, &stalls, soak_start_ns);
    let machine_trips = trip_table.iter().filter(|r| r["class"] == "machine_stall").count();
    let unexplained: Vec<&serde_json::Value> = trip_table.iter().filter(|r| r["unexplained"] == true).collect();
    // The last daemon's own figures (it exits on SIGTERM and writes them; killed ones cannot).
    let daemon_report = crate::commands::read_json(&options.work_dir.join(format!("daemon-{daemon_runs}.json"))).unwrap_or(json!({}));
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
        let list: Vec<String> = unexplained
            .iter()
            .map(|r| {
                format!(
                    "{:.1} s ({}, gap {} s)",
                    r["time_s"].as_f64().unwrap_or(f64::NAN),
                    r["class"].as_str().unwrap_or("?"),
                    r["gap_s"]
                )
            })
            .collect();
        reasons.push(format!(
            "{} watchdog trips outside a daemon stop or kill: {}",
            unexplained.len(),
            list.join("; ")
        ));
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
        "watchdog_trips_machine_stall": machine_trips,
        "watchdog_trip_table": trip_table,
        "machine_watcher": watcher_summary,
        "injected_timeline": timeline.iter().map(|e| json!({"kind": e.kind, "start_s": e.start_ns.saturating_sub(soak_start_ns) as f64 * 1e-9,
            "end_s": e.end_ns.saturating_sub(soak_start_ns) as f64 * 1e-9})).collect::<Vec<_>>(),
        "daemon": daemon_report,
        "publish_to_receive_us": p["publish_to_receive_us"],
        "input_age_us": {"p50": last.input_age.p50_ns as f64 / 1e3, "p99": last.input_age.p99_ns as f64 / 1e3, "p99.9": last.input_age_p999_ns as f64 / 1e3, "max": last.input_age.max_ns as f64 / 1e3},
        "commands_dropped": dropped,
        "overruns": overruns,
        "wakeup_lateness_us": {"p50": last.lateness.p50_ns as f64 / 1e3, "p99": last.lateness.p99_ns as f64 / 1e3, "p99.9": last.lateness_p999_ns as f64 / 1e3, "max": lateness_max as f64 / 1e3},
        "tick_compute_us": {"p50": last.compute.p50_ns as f64 / 1e3, "p99": last.compute.p99_ns as f64 / 1e3, "p99.9": last.compute_p999_ns as f64 / 1e3, "max": last.compute.max_ns as f64 / 1e3},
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

/// `hexcue soak`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// How long to run, s (at least 20).
    #[arg(long, value_name = "S")]
    pub seconds: f64,
    /// The iceoryx2 prefix of the chain (default: a private one).
    #[arg(long, value_name = "NAME")]
    pub prefix: Option<String>,
    /// Where the report (JSON) goes.
    #[arg(long, value_name = "JSON")]
    pub report: PathBuf,
    /// Tunings to switch among (default: the F, Omega, C and N of scenario 1).
    #[arg(long, value_name = "NAME", num_args = 1..)]
    pub tunings: Vec<String>,
    /// Where the stand-ins' reports go (default: next to the report).
    #[arg(long, value_name = "DIR")]
    pub work_dir: Option<PathBuf>,
    /// Scenarios the flight model loops (repeatable; default: the six shipped upsets in
    /// ./scenarios, or the embedded demo flight where there is none).
    #[arg(long, value_name = "CSV")]
    pub scenario: Vec<PathBuf>,
    #[command(flatten)]
    pub config: crate::commands::ConfigArg,
}

pub fn main(a: &Args) -> Result<(), Error> {
    let path = a.config.path()?;
    let loaded = crate::config::Config::load(&path)?;
    if !(a.seconds.is_finite() && a.seconds >= 20.0) {
        return Err(
            crate::error::InputError::new("command line", format!("a soak needs at least 20 s, found {}", a.seconds))
                .field("--seconds")
                .into(),
        );
    }
    let tunings = if a.tunings.is_empty() {
        crate::commands::report::scenario_tunings(1)
    } else {
        a.tunings.clone()
    };
    for t in &tunings {
        crate::config::tuning::Tuning::load(t, &loaded.tuning_dir, &[])?;
    }
    let work_dir = a.work_dir.clone().unwrap_or_else(|| a.report.with_extension("d"));
    let scenarios = if a.scenario.is_empty() {
        let root = std::path::Path::new("scenarios");
        let upsets: Vec<PathBuf> = crate::config::scenario::UPSETS
            .iter()
            .map(|n| root.join(format!("{n}.csv")))
            .collect();
        if upsets.iter().all(|p| p.is_file()) {
            upsets
        } else {
            std::fs::create_dir_all(&work_dir).map_err(|e| crate::error::io_error(&work_dir, e))?;
            let demo = work_dir.join("demo-scenario.csv");
            std::fs::write(&demo, crate::config::scenario::DEMO_SCENARIO_CSV).map_err(|e| crate::error::io_error(&demo, e))?;
            vec![demo]
        }
    } else {
        for s in &a.scenario {
            crate::config::scenario::Scenario::load(s)?;
        }
        a.scenario.clone()
    };
    let prefix = a.prefix.clone().unwrap_or_else(|| format!("hexcue-soak-{}", std::process::id()));
    let options = SoakOptions {
        seconds: a.seconds,
        config: path,
        tunings,
        scenarios,
        work_dir,
        prefix,
    };
    let r = run(&options, &a.report)?;
    crate::commands::say(&format!(
        "soak {} s: {} ticks, faults {}, {} outside limits, {} non-finite, {} speed / {} accel breaches, {} watchdog trips ({} unexplained), rss growth {} KiB: {}",
        r["seconds"], r["ticks"], r["faults_injected"], r["commands_outside_limits"], r["nonfinite_commands"], r["speed_breaches"], r["accel_breaches"],
        r["watchdog_trips"], r["watchdog_trips_unexplained"], r["rss_growth_kib"], r["verdict"]
    ));
    if r["verdict"] == "pass" {
        Ok(())
    } else {
        Err(Error::runtime(format!("soak verdict: fail: {}", r["reasons"])))
    }
}
