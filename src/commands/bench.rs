//! `hexcue bench --json`: the cost of one tick of each algorithm variant, measured in-process.
//!
//! One tick is the whole pipeline (validation, MDA, buffet, kinematics, limiter) on the demo
//! flight. The adaptive case has every one of its sixteen parameters adapting. The MPC case waits
//! for each tick's solve, whose own time is reported beside (`mpc`).

use serde_json::json;

use crate::algo::platform::geometry::Geometry;
use crate::chain::sample_of;
use crate::commands::replay::replay_core;
use crate::config::scenario::{Scenario, DEMO_SCENARIO_CSV};
use crate::config::tuning::Tuning;
use crate::config::Config;
use crate::error::Error;
use crate::runtime::rt::now_ns;

/// `--set` overrides that make every parameter of s1-c adapt (step 0.001, delta 0.01, a
/// fidelity weight in every channel): the most work an adaptive tick can do.
pub fn every_parameter_adapting() -> Vec<String> {
    let mut o = Vec::new();
    for ch in ["surge", "sway"] {
        for i in [1, 2, 4, 5, 7, 8] {
            o.push(format!("{ch}.G{i}=0.001"));
            o.push(format!("{ch}.dP{i}=0.01"));
        }
        o.push(format!("{ch}.W0=0.1"));
        o.push(format!("{ch}.W1=0.01"));
    }
    for ch in ["heave", "yaw"] {
        for i in [1, 2] {
            o.push(format!("{ch}.G{i}=0.001"));
            o.push(format!("{ch}.dP{i}=0.01"));
        }
        o.push(format!("{ch}.W0=0.01"));
    }
    o
}

/// The four variants the contract names, with the tuning each is measured on.
pub fn variants(config: &Config) -> Result<Vec<(&'static str, Tuning)>, Error> {
    let dir = &config.tuning_dir;
    Ok(vec![
        ("adaptive", Tuning::load("s1-c", dir, &every_parameter_adapting())?),
        ("classical", Tuning::load("classical-s1", dir, &[])?),
        ("body_frame", Tuning::load("body-frame-s1", dir, &[])?),
        ("none", Tuning::load("n", dir, &[])?),
    ])
}

/// Time `ticks` ticks of each variant; the contract's JSON.
pub fn run(config: &Config, geometry: &Geometry, ticks: usize) -> Result<serde_json::Value, Error> {
    let mut out = serde_json::Map::new();
    for (name, tuning) in variants(config)? {
        let times = in_process_ticks(config, geometry, &tuning, ticks)?;
        out.insert(
            name.to_string(),
            json!({"p50": times.quantile(0.5), "p99": times.quantile(0.99), "p99.9": times.quantile(0.999), "max": times.max()}),
        );
    }
    let mpc = mpc_ticks(config, geometry, ticks.min(MPC_TICKS))?;
    out.insert(
        "mpc".to_string(),
        json!({"p50": mpc.tick.quantile(0.5), "p99": mpc.tick.quantile(0.99), "p99.9": mpc.tick.quantile(0.999), "max": mpc.tick.max()}),
    );
    Ok(json!({
        "budget_ns": config.period_ns(),
        "tick_ns": out,
        "mpc": {
            "tuning": "mpc",
            "ticks": mpc.tick.count(),
            "solve_us": mpc.solve.summary_us(),
            "iterations": {"p50": mpc.iterations.quantile(0.5), "p99": mpc.iterations.quantile(0.99), "max": mpc.iterations.max()},
            "not_solved": mpc.not_solved,
            "solver_priority": mpc.solver_priority,
            "note": "the shipped mpc tuning on the demo flight after 180 ticks of warm-up, every tick waiting for its solve (no budget); solve: the solver thread's wall time from the tick's request to its solution, at the daemon's solver priority; the goal is p99 <= 1500 us, max <= 3000 us",
        },
        "ticks_per_variant": ticks,
        "note": "the daemon's per-tick function (validation, MDA, buffet, cab motion, perception and vestibular model, kinematics, limiter, state machine) on the demo flight, in a hot loop after a second's warm-up, HdrHistogram; includes ~20 ns of clock reads",
        "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "bridge": crate::runtime::bridge::bench::latency(config.validation, crate::commands::platform::driver_priority(config))?,
        "omct_s": omct_seconds(config, geometry)?,
    }))
}

/// Wall-clock seconds of the whole offline OMCT (every test at every frequency, on every core) of
/// a classical tuning and of an adaptive one, free (issue 21's goal: under 10 s each).
pub fn omct_seconds(config: &Config, geometry: &Geometry) -> Result<serde_json::Value, Error> {
    use crate::commands::omct::{run_offline, Definition, Selection};
    let definition = Definition::builtin();
    let all = Selection::all(&definition);
    let mut out = serde_json::Map::new();
    for (name, tuning) in [
        ("classical", Tuning::load("classical-s1", &config.tuning_dir, &[])?),
        ("adaptive", Tuning::load("s1-c", &config.tuning_dir, &[])?),
    ] {
        let start = std::time::Instant::now();
        let r = run_offline(&tuning, config, geometry, &definition, &all, 1.0);
        let points: usize = r.tests.iter().map(|t| t.points.len()).sum();
        out.insert(
            name.to_string(),
            json!({"seconds": start.elapsed().as_secs_f64(), "points": points, "tuning": tuning.name}),
        );
    }
    Ok(serde_json::Value::Object(out))
}

/// The demo flight as the chain takes it, one sample a tick.
fn demo_samples(config: &Config) -> Result<Vec<crate::chain::validate::AircraftSample>, Error> {
    let flight = Scenario::parse("demo", DEMO_SCENARIO_CSV)?;
    Ok(flight
        .ticks(config.dt_s())
        .enumerate()
        .map(|(k, (t, r))| sample_of(k as u64 + 1, t, r.specific_force, r.body_rates, r.alpha_deg, r.flap_deg))
        .collect())
}

/// Ticks of the MPC timed by the bench at most: a tick costs about a millisecond.
pub const MPC_TICKS: usize = 5400;

/// Ticks of the MPC run before the bench times them.
pub const MPC_WARMUP_TICKS: usize = 180;

/// What the bench measures of the MPC.
pub struct MpcTicks {
    /// The whole tick, solve included, ns.
    pub tick: crate::runtime::latency::Latency,
    /// The solver thread's time from request to solution, ns.
    pub solve: crate::runtime::latency::Latency,
    pub iterations: crate::runtime::latency::Latency,
    /// Solves that ended other than solved (iteration cap, infeasible): the tick fell back.
    pub not_solved: u64,
    pub solver_priority: i32,
}

/// `ticks` ticks of the shipped `mpc` tuning on the demo flight, each waiting for its solve, the
/// solver at the daemon's priority for it.
pub fn mpc_ticks(config: &Config, geometry: &Geometry, ticks: usize) -> Result<MpcTicks, Error> {
    let solver_priority = crate::runtime::daemon::mpc_solver_priority(&config.loop_);
    let tuning = Tuning::load("mpc", &config.tuning_dir, &[])?;
    let samples = demo_samples(config)?;
    // The solver thread starts with the motion: at the daemon's priority for it, as in serve.
    crate::chain::mpc::set_solver_priority(Some((crate::runtime::rt::set_realtime_priority, solver_priority)));
    let mut core = replay_core(&tuning, config, geometry, &samples[0]);
    crate::chain::mpc::set_solver_priority(None);
    let period = config.period_ns();
    let mut m = MpcTicks {
        tick: crate::runtime::latency::Latency::new(),
        solve: crate::runtime::latency::Latency::new(),
        iterations: crate::runtime::latency::Latency::new(),
        not_solved: 0,
        solver_priority,
    };
    // A second's warm-up first, as for the other variants: the first solves fault in the
    // solver's workspace.
    for k in 0..ticks + MPC_WARMUP_TICKS {
        let s = &samples[k % samples.len()];
        let t0 = now_ns();
        std::hint::black_box(core.tick(k as u64 * period, Some((s, 0)), false));
        if k < MPC_WARMUP_TICKS {
            continue;
        }
        m.tick.record(now_ns() - t0);
        if let Some(solve_s) = core.chain.motion.mpc_solve_s() {
            m.solve.record((solve_s * 1e9) as u64);
        }
        if let Some(mpc) = core.chain.motion.active().mpc.as_ref() {
            m.iterations.record(u64::from(mpc.last_solution.iterations));
            if mpc.last_solution.outcome != crate::algo::mpc::Outcome::Solved {
                m.not_solved += 1;
            }
        }
    }
    Ok(m)
}

/// `ticks` ticks of `tuning` through the daemon's per-tick function on the demo flight, in a hot
/// loop in this process: the cost of a tick with warm caches.
pub fn in_process_ticks(
    config: &Config,
    geometry: &Geometry,
    tuning: &Tuning,
    ticks: usize,
) -> Result<crate::runtime::latency::Latency, Error> {
    let samples = demo_samples(config)?;
    let mut core = replay_core(tuning, config, geometry, &samples[0]);
    let period = config.period_ns();
    let mut times = crate::runtime::latency::Latency::new();
    for k in 0..ticks + 180 {
        let s = &samples[k % samples.len()];
        let t0 = now_ns();
        std::hint::black_box(core.tick(k as u64 * period, Some((s, 0)), false));
        if k >= 180 {
            times.record(now_ns() - t0);
        }
    }
    Ok(times)
}

/// The cyclictest method: a thread that does nothing but sleep to absolute deadlines every
/// `period_ns` and records how late it wakes, at SCHED_FIFO `priority` (0: normal) on `cpus`
/// (empty: any), until `stop` (or `max_wakes`). What the machine gives a thread that does no work:
/// the floor the loop's own lateness is judged against.
pub fn baseline_lateness(
    period_ns: u64,
    priority: i32,
    cpus: &[usize],
    stop: &std::sync::atomic::AtomicBool,
    max_wakes: Option<u64>,
) -> crate::runtime::latency::Latency {
    watch_wakes(period_ns, priority, cpus, stop, max_wakes, None).0
}

/// A wake later than its deadline by more than the watcher's threshold: when (CLOCK_MONOTONIC,
/// ns) and by how much, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LateWake {
    pub woke_ns: u64,
    pub late_ns: u64,
}

/// [`baseline_lateness`], also keeping every wake later than `late_over_ns` (at most
/// [`LATE_WAKES_KEPT`]), with its time: the soak's machine watcher.
pub fn watch_wakes(
    period_ns: u64,
    priority: i32,
    cpus: &[usize],
    stop: &std::sync::atomic::AtomicBool,
    max_wakes: Option<u64>,
    late_over_ns: Option<u64>,
) -> (crate::runtime::latency::Latency, Vec<LateWake>) {
    use crate::runtime::rt;
    if priority > 0 {
        let _ = rt::set_realtime_priority(priority);
    }
    if !cpus.is_empty() {
        let _ = rt::set_affinity(cpus);
    }
    let mut lateness = crate::runtime::latency::Latency::new();
    let mut late = Vec::with_capacity(if late_over_ns.is_some() { LATE_WAKES_KEPT } else { 0 });
    let mut deadline = rt::now_ns() + period_ns;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) && max_wakes.is_none_or(|m| lateness.count() < m) {
        rt::sleep_until(deadline);
        let woke = rt::now_ns();
        let late_ns = woke.saturating_sub(deadline);
        lateness.record(late_ns);
        if late_over_ns.is_some_and(|over| late_ns > over) && late.len() < LATE_WAKES_KEPT {
            late.push(LateWake { woke_ns: woke, late_ns });
        }
        deadline += period_ns;
        let now = rt::now_ns();
        if now > deadline {
            // A late wake is recorded once, not as a burst of catch-up wakes.
            deadline = now + period_ns - (now - deadline) % period_ns;
        }
    }
    (lateness, late)
}

/// At most this many late wakes are kept by [`watch_wakes`].
pub const LATE_WAKES_KEPT: usize = 4096;

/// A figure of the loop (ns) over the same quantile of a reference distribution: how many times
/// the machine's floor (or the in-process cost) it is. NaN when the reference is empty or zero.
pub fn ratio_to(figure_ns: u64, reference: &crate::runtime::latency::Latency, quantile: f64) -> f64 {
    match reference.quantile(quantile) {
        0 => f64::NAN,
        r => figure_ns as f64 / r as f64,
    }
}

/// Minor page faults of the daemon's loop thread so far (`/proc/PID/task/TID/stat`, field 10).
fn loop_thread_minor_faults(pid: u32) -> Option<u64> {
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).ok()?.flatten() {
        let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
        if comm.trim() == "hexcue-rt" {
            let stat = std::fs::read_to_string(task.path().join("stat")).ok()?;
            // Fields after the parenthesised command name: state is field 3, minflt field 10.
            let rest = &stat[stat.rfind(')')? + 2..];
            return rest.split_whitespace().nth(7)?.parse().ok();
        }
    }
    None
}

/// The real-time loop on this machine: the daemon, a stand-in flight model (the demo flight,
/// looped) and a stand-in platform as processes for `seconds`, with `load_threads` busy threads
/// competing for the CPUs; the daemon's own figures (telemetry), and beside them, measured in the
/// same run at the loop's priority and CPUs, the baseline of [`baseline_lateness`].
pub fn loop_lateness(config_path: &std::path::Path, seconds: f64, load_threads: usize) -> Result<serde_json::Value, Error> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::{Duration, Instant};

    let config = Config::load(config_path)?;
    let dir = std::env::temp_dir().join(format!("hexcue-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| crate::error::io_error(&dir, e))?;
    let flight = dir.join("demo.csv");
    std::fs::write(&flight, DEMO_SCENARIO_CSV).map_err(|e| crate::error::io_error(&flight, e))?;
    let platform_report = dir.join("platform.json");
    let chain = crate::commands::demo::Chain::new(config_path, format!("hexcue-bench-{}", std::process::id()), true)?;
    let mut platform = chain.spawn("platform", "platform", &["--report".into(), platform_report.display().to_string()])?;
    let mut daemon = chain.spawn("daemon", "serve", &["--auto-engage".into()])?;
    crate::commands::demo::wait_for_daemon(&chain.prefix, Duration::from_secs(20))?;
    // The stand-in flight model publishes at the loop's rate from a real-time thread below the
    // drivers': at normal priority its late wake-ups, not the daemon, set the input age's tail
    // (docs/realtime.md, "The flight model's own jitter"). Its publish intervals are reported.
    let fm_stats = dir.join("flight-model.json");
    let fm_priority = (config.loop_.realtime_priority - 10).max(0);
    let mut fm = chain.spawn(
        "flight model",
        "flight-model",
        &[
            "--loop".into(),
            "--scenario".into(),
            flight.display().to_string(),
            "--realtime-priority".into(),
            fm_priority.to_string(),
            "--stats".into(),
            fm_stats.display().to_string(),
        ],
    )?;
    let node = crate::runtime::transport::node("hexcue-bench")?;
    let telemetry = crate::runtime::transport::subscriber(&crate::runtime::transport::telemetry(&node, &chain.prefix)?)?;
    // Let it engage and settle.
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_secs(4) {
        if crate::runtime::signals::stop_requested() {
            return Err(crate::runtime::signals::interrupted("waiting for the daemon to settle"));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let faults_before = loop_thread_minor_faults(daemon.child.id());
    let stop = Arc::new(AtomicBool::new(false));
    let baseline = {
        let (stop, period, priority, cpus) = (
            stop.clone(),
            config.period_ns(),
            config.loop_.realtime_priority,
            config.loop_.cpu_affinity.clone(),
        );
        std::thread::Builder::new()
            .name("hexcue-baseline".into())
            .spawn(move || baseline_lateness(period, priority, &cpus, &stop, None))
            .map_err(|e| Error::runtime(format!("cannot start the baseline thread: {e}")))?
    };
    let load: Vec<_> = (0..load_threads)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let start = Instant::now();
    let mut first: Option<crate::runtime::protocol::Telemetry> = None;
    let mut last = None;
    while start.elapsed().as_secs_f64() < seconds && !crate::runtime::signals::stop_requested() {
        while let Ok(Some(t)) = telemetry.receive() {
            let t = *t.payload();
            first.get_or_insert(t);
            last = Some(t);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let faults_after = loop_thread_minor_faults(daemon.child.id());
    stop.store(true, Ordering::SeqCst);
    for l in load {
        let _ = l.join();
    }
    let baseline = baseline.join().map_err(|_| Error::runtime("the baseline thread panicked"))?;
    daemon.stop(Duration::from_secs(20));
    fm.stop(Duration::from_secs(2));
    platform.stop(Duration::from_secs(10));
    let platform = crate::commands::read_json(&platform_report).unwrap_or(json!({}));
    let flight_model = crate::commands::read_json(&fm_stats).unwrap_or(json!({}));
    let _ = std::fs::remove_dir_all(&dir);
    // The same tuning's tick in a hot loop in this process, for the in-loop/in-process ratio.
    let geometry = crate::config::geometry::load(&config.geometry)?;
    let tuning = Tuning::load(&config.default_tuning, &config.tuning_dir, &[])?;
    let hot = in_process_ticks(&config, &geometry, &tuning, 20_000)?;
    let (Some(first), Some(last)) = (first, last) else {
        return Err(Error::runtime("no telemetry from the daemon"));
    };
    let us = |ns: u64| ns as f64 / 1e3;
    let loop_lateness = json!({"p50": us(last.lateness.p50_ns), "p99": us(last.lateness.p99_ns), "p99.9": us(last.lateness_p999_ns), "max": us(last.lateness.max_ns)});
    Ok(json!({
        "seconds": seconds,
        "load_threads": load_threads,
        "spin_us": config.loop_.spin_us,
        "realtime_priority": config.loop_.realtime_priority,
        "cpu_affinity": config.loop_.cpu_affinity,
        "ticks": last.tick_count - first.tick_count,
        "overruns": last.overruns - first.overruns,
        "wakeup_lateness_us": loop_lateness,
        "tick_compute_us": {"p50": us(last.compute.p50_ns), "p99": us(last.compute.p99_ns), "p99.9": us(last.compute_p999_ns), "max": us(last.compute.max_ns)},
        "input_age_us": {"p50": us(last.input_age.p50_ns), "p99": us(last.input_age.p99_ns), "p99.9": us(last.input_age_p999_ns), "max": us(last.input_age.max_ns)},
        "mpc_solve_us": {"p50": us(last.mpc_solve.p50_ns), "p99": us(last.mpc_solve.p99_ns), "max": us(last.mpc_solve.max_ns)},
        "mpc_fallbacks": last.mpc_fallbacks - first.mpc_fallbacks,
        "baseline": {"wakeup_lateness_us": baseline.summary_us()},
        "lateness_ratio_to_baseline": {
            "p50": ratio_to(last.lateness.p50_ns, &baseline, 0.5),
            "p99": ratio_to(last.lateness.p99_ns, &baseline, 0.99),
        },
        "in_process_tick_us": hot.summary_us(),
        "tick_compute_ratio_to_in_process_p99": ratio_to(last.compute.p99_ns, &hot, 0.99),
        "tuning": config.default_tuning,
        "publish_gaps_over_50ms": last.publish_gaps,
        "loop_thread_minor_faults": faults_after.zip(faults_before).map(|(a, b)| a.saturating_sub(b)),
        "publish_to_receive_us": platform.get("publish_to_receive_us").cloned().unwrap_or(serde_json::Value::Null),
        "flight_model": {
            "realtime_priority": fm_priority,
            "publish_interval_us": flight_model.get("publish_interval_us").cloned().unwrap_or(serde_json::Value::Null),
        },
        "note": "the daemon's figures are since it started (engage included), HdrHistogram at 3 significant digits; the baseline is a thread of this process sleeping to absolute deadlines at the loop's period, priority and CPUs, over the measured seconds",
    }))
}

/// `hexcue bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print the contract's JSON.
    #[arg(long)]
    pub json: bool,
    /// Ticks timed per variant.
    #[arg(long, value_name = "N", default_value_t = 50_000)]
    pub ticks: usize,
    /// Instead, run the daemon beside the stand-ins for S seconds and report its wake-up
    /// lateness and tick cost.
    #[arg(long, value_name = "S")]
    pub loop_seconds: Option<f64>,
    /// With --loop-seconds: this many busy threads compete for the CPUs.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub load: usize,
    /// The platform driver's `--spin-us` in the driver latency figure.
    #[arg(long, value_name = "US", default_value_t = crate::runtime::driver::DEFAULT_SPIN_US, value_parser = clap::value_parser!(u64).range(0..=2000))]
    pub driver_spin_us: u64,
    /// Instead, measure the evaluation rate of `hexcue tune` and `hexcue sweep` (JSON).
    #[arg(long)]
    pub evaluations: bool,
    #[command(flatten)]
    pub config: crate::commands::ConfigArg,
}

pub fn main(a: &Args) -> Result<(), Error> {
    if let Some(seconds) = a.loop_seconds {
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err(
                crate::error::InputError::new("command line", format!("must be a positive number of seconds, found {seconds}"))
                    .field("--loop-seconds")
                    .into(),
            );
        }
        let r = loop_lateness(&a.config.path()?, seconds, a.load)?;
        crate::commands::say_json(&r);
        return Ok(());
    }
    if a.evaluations {
        crate::commands::say_json(&crate::commands::tune::evaluate::rate_report(&a.config.load()?)?);
        return Ok(());
    }
    if a.ticks == 0 {
        return Err(crate::error::InputError::new("command line", "must be at least 1")
            .field("--ticks")
            .into());
    }
    let config = a.config.load()?;
    let geometry = crate::config::geometry::load(&config.geometry)?;
    // A driver or bridge runs beside the daemon, which holds `/dev/cpu_dma_latency` at
    // `loop.cpu_dma_latency_us` while it runs: so does the bench, or its wake-ups are an idle
    // machine's, not a running simulator's.
    let held_latency = u32::try_from(config.loop_.cpu_dma_latency_us)
        .ok()
        .and_then(|us| crate::runtime::rt::hold_cpu_dma_latency(us as i32).ok());
    let mut r = run(&config, &geometry, a.ticks)?;
    r["cpu_dma_latency_held_us"] = serde_json::json!(held_latency.as_ref().map(|_| config.loop_.cpu_dma_latency_us));
    // What a platform driver adds from the daemon's publish to its packet (docs/drivers.md).
    r["driver_udp_latency_us"] = crate::runtime::driver::latency::bench_latency(
        &geometry,
        2000,
        2_000_000,
        crate::commands::platform::driver_priority(&config),
        a.driver_spin_us,
    )?;
    if a.json {
        crate::commands::say_json(&r);
    } else {
        crate::commands::say(&format!("one tick of the whole chain, in-process (budget {} ns):", r["budget_ns"]));
        for (name, v) in r["tick_ns"].as_object().into_iter().flatten() {
            crate::commands::say(&format!(
                "  {name:11} p50 {:>6} ns  p99 {:>6} ns  max {:>8} ns",
                v["p50"], v["p99"], v["max"]
            ));
        }
        let solve = &r["mpc"]["solve_us"];
        crate::commands::say(&format!(
            "the mpc tuning's solve (goal p99 1500 us, max 3000 us): p50 {:.0} us  p99 {:.0} us  max {:.0} us, {} not solved",
            solve["p50"].as_f64().unwrap_or(f64::NAN),
            solve["p99"].as_f64().unwrap_or(f64::NAN),
            solve["max"].as_f64().unwrap_or(f64::NAN),
            r["mpc"]["not_solved"]
        ));
        crate::commands::say("the whole offline OMCT of one tuning (goal 10 s):");
        for (name, v) in r["omct_s"].as_object().into_iter().flatten() {
            crate::commands::say(&format!(
                "  {name:11} {:.2} s, {} points",
                v["seconds"].as_f64().unwrap_or(f64::NAN),
                v["points"]
            ));
        }
        crate::commands::say("a simulator bridge, datagram sent to sample published (budget 100000 ns at p99):");
        for (name, v) in r["bridge"]["arrival_to_publish_ns"].as_object().into_iter().flatten() {
            crate::commands::say(&format!(
                "  {name:11} p50 {:>6} ns  p99 {:>6} ns  max {:>8} ns",
                v["p50"], v["p99"], v["max"]
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::latency::Latency;
    use std::sync::atomic::AtomicBool;

    #[test]
    fn ratios_are_taken_against_the_references_own_quantile() {
        // A baseline of 1..=1000 µs: its p50 is 500 µs and its p99 990 µs (to 3 digits).
        let mut baseline = Latency::new();
        for us in 1..=1000u64 {
            baseline.record(us * 1000);
        }
        assert!((ratio_to(650_000, &baseline, 0.5) - 1.3).abs() < 0.01);
        assert!((ratio_to(990_000, &baseline, 0.99) - 1.0).abs() < 0.01);
        assert!(ratio_to(1, &Latency::new(), 0.99).is_nan(), "an empty reference gives no ratio");
    }

    #[test]
    fn the_baseline_records_one_lateness_per_wake_and_stops_when_told() {
        let stop = AtomicBool::new(false);
        let b = baseline_lateness(1_000_000, 0, &[], &stop, Some(25));
        assert_eq!(b.count(), 25, "one lateness per period");
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        assert_eq!(
            baseline_lateness(1_000_000, 0, &[], &stop, None).count(),
            0,
            "a stopped baseline records nothing"
        );
    }
}
