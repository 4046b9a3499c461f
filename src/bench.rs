//! `hexcue bench --json`: the cost of one tick of each algorithm variant, measured in-process.
//!
//! One tick is the whole pipeline (validation, MDA, buffet, kinematics, limiter) on the demo
//! flight. The adaptive case has every one of its sixteen parameters adapting.

use serde_json::json;

use crate::config::Config;
use crate::constants::TICK_DT_S;
use crate::error::Error;
use crate::pipeline::{sample_of, Pipeline};
use crate::platform::geometry::Geometry;
use crate::rt::now_ns;
use crate::scenario::{Scenario, DEMO_SCENARIO_CSV};
use crate::tuning::Tuning;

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
    let flight = Scenario::parse("demo", DEMO_SCENARIO_CSV)?;
    let samples: Vec<_> = flight
        .ticks(TICK_DT_S)
        .enumerate()
        .map(|(k, (t, r))| sample_of(k as u64 + 1, t, r.specific_force, r.body_rates, r.alpha_deg, r.flap_deg))
        .collect();
    let mut out = serde_json::Map::new();
    for (name, tuning) in variants(config)? {
        let mut pipeline = Pipeline::new(&tuning, config, *geometry, TICK_DT_S);
        let mut times: Vec<u64> = Vec::with_capacity(ticks);
        // Warm up caches and branch predictors on the first second.
        for s in samples.iter().take(180) {
            std::hint::black_box(pipeline.tick(s, false));
        }
        for k in 0..ticks {
            let s = &samples[k % samples.len()];
            let t0 = now_ns();
            std::hint::black_box(pipeline.tick(s, false));
            times.push(now_ns() - t0);
        }
        times.sort_unstable();
        let q = |p: f64| times[((p * times.len() as f64) as usize).min(times.len() - 1)];
        out.insert(
            name.to_string(),
            json!({"p50": q(0.5), "p99": q(0.99), "max": times[times.len() - 1]}),
        );
    }
    Ok(json!({
        "budget_ns": (TICK_DT_S * 1e9).round() as u64,
        "tick_ns": out,
        "ticks_per_variant": ticks,
        "note": "whole pipeline per tick: validation, MDA, buffet, kinematics, limiter, on the demo flight; includes ~20 ns of clock reads",
        "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
    }))
}

/// The real-time loop's wake-up lateness and tick cost on this machine: the daemon, a stand-in
/// flight model (the demo flight, looped) and a stand-in platform as processes for `seconds`,
/// with `load_threads` busy threads competing for the CPUs; the daemon's own telemetry.
pub fn loop_lateness(config_path: &std::path::Path, seconds: f64, load_threads: usize) -> Result<serde_json::Value, Error> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::{Duration, Instant};

    let dir = std::env::temp_dir().join(format!("hexcue-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| crate::error::io_error(&dir, e))?;
    let flight = dir.join("demo.csv");
    std::fs::write(&flight, DEMO_SCENARIO_CSV).map_err(|e| crate::error::io_error(&flight, e))?;
    let chain = crate::demo::Chain::new(config_path, format!("hexcue-bench-{}", std::process::id()), true)?;
    let mut platform = chain.spawn("platform", "platform", &[])?;
    let mut daemon = chain.spawn("daemon", "serve", &["--auto-engage".into()])?;
    crate::demo::wait_for_daemon(&chain.prefix, Duration::from_secs(20))?;
    let mut fm = chain.spawn(
        "flight model",
        "flight-model",
        &["--loop".into(), "--scenario".into(), flight.display().to_string()],
    )?;
    let node = crate::transport::node("hexcue-bench")?;
    let telemetry = crate::transport::subscriber(&crate::transport::telemetry(&node, &chain.prefix)?)?;
    // Let it engage and settle; the figures are cumulative since the daemon started, so take the
    // difference of the overrun count and report the percentiles of the whole run.
    std::thread::sleep(Duration::from_secs(4));
    let stop = Arc::new(AtomicBool::new(false));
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
    let mut first: Option<crate::protocol::Telemetry> = None;
    let mut last = None;
    while start.elapsed().as_secs_f64() < seconds {
        while let Ok(Some(t)) = telemetry.receive() {
            let t = *t.payload();
            first.get_or_insert(t);
            last = Some(t);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    stop.store(true, Ordering::SeqCst);
    for l in load {
        let _ = l.join();
    }
    daemon.stop(Duration::from_secs(20));
    fm.stop(Duration::from_secs(2));
    platform.stop(Duration::from_secs(5));
    let _ = std::fs::remove_dir_all(&dir);
    let (Some(first), Some(last)) = (first, last) else {
        return Err(Error::runtime("no telemetry from the daemon"));
    };
    let us = |ns: u64| ns as f64 / 1e3;
    Ok(json!({
        "seconds": seconds,
        "load_threads": load_threads,
        "ticks": last.tick_count - first.tick_count,
        "overruns": last.overruns - first.overruns,
        "wakeup_lateness_us": {"p50": us(last.lateness.p50_ns), "p99": us(last.lateness.p99_ns), "max": us(last.lateness.max_ns)},
        "tick_compute_us": {"p50": us(last.compute.p50_ns), "p99": us(last.compute.p99_ns), "max": us(last.compute.max_ns)},
        "note": "percentiles since the daemon started (1/8 resolution); overruns counted over the measured seconds",
    }))
}
