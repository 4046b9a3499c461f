//! Helpers shared by the integration tests: the shipped config and tunings, and synthetic flights.
#![allow(dead_code)]

use std::path::PathBuf;

use hexcue::config::Config;
use hexcue::constants::GRAVITY_MPS2;
use hexcue::scenario::{Scenario, ScenarioRow};
use hexcue::tuning::Tuning;
use nalgebra::Vector3;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn config() -> Config {
    Config::load(&root().join("config/hexcue.toml")).expect("the shipped config loads")
}

pub fn geometry() -> hexcue::platform::geometry::Geometry {
    hexcue::platform::geometry::Geometry::load(&config().geometry).expect("the shipped geometry loads")
}

pub fn tuning(name: &str, overrides: &[&str]) -> Tuning {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Tuning::load(name, &config().tuning_dir, &o).unwrap_or_else(|e| panic!("tuning {name}: {e}"))
}

/// Every tuning the repository ships, by stem.
pub fn shipped_tunings() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join("config/tunings"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Level flight: f = (0, 0, -g), no rates.
pub fn level() -> (Vector3<f64>, Vector3<f64>) {
    (Vector3::new(0.0, 0.0, -GRAVITY_MPS2), Vector3::zeros())
}

/// A scenario from a function of time, at 180 Hz.
pub fn synthetic(name: &str, seconds: f64, f: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>)) -> Scenario {
    let dt = hexcue::constants::TICK_DT_S;
    let n = (seconds / dt) as usize;
    let rows = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            let (force, rates) = f(t);
            ScenarioRow {
                t_s: t,
                specific_force: force,
                body_rates: rates,
                alpha_deg: 0.0,
                flap_deg: 0.0,
                attitude_deg: None,
            }
        })
        .collect();
    Scenario {
        source: name.to_string(),
        rows,
    }
}
