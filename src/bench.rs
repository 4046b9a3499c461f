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
