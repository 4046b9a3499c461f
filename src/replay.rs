//! `hexcue replay`: the offline desktop simulation of a scenario, as fast as it can run.
//!
//! Scenario CSV in; `motion.csv` (one row a tick), `summary.json` and PNG plots out.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use serde_json::json;

use crate::config::Config;
use crate::constants::{DEG, TICK_DT_S};
use crate::error::{io_error, Error};
use crate::frames::Pose;
use crate::mda::PARAM_NAMES;
use crate::pipeline::{sample_of, Pipeline};
use crate::plots::{self, Panel, Series, AIRCRAFT, PALETTE, SIMULATOR};
use crate::scenario::Scenario;
use crate::tuning::Tuning;
use crate::validate::Rejection;

/// One tick of a replay, as written to `motion.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    pub t_s: f64,
    pub pose: Pose,
    pub f_sim: Vector3<f64>,
    pub w_sim: Vector3<f64>,
    pub f_aa: Vector3<f64>,
    pub w_aa: Vector3<f64>,
    pub attitude_deg: Option<[f64; 3]>,
    /// Tilt coordination alone: roll, pitch angle (rad) and rate (rad/s).
    pub tilt: [f64; 2],
    pub tilt_rate: [f64; 2],
    pub params: [f64; 16],
    pub perception_error: f64,
    pub rejection: Option<Rejection>,
    pub mda_fault: bool,
    /// Status bits of the contract (2: input invalid) and 32: the MDA was reset.
    pub status_flags: u32,
}

/// A replay in memory: every tick and the summary.
#[derive(Debug, Clone)]
pub struct ReplayRun {
    pub tuning: String,
    pub records: Vec<TickRecord>,
    pub summary: serde_json::Value,
}

/// Status bit of a tick whose input was rejected (contract: 2, input invalid).
pub const STATUS_INPUT_INVALID: u32 = 2;
/// Status bit of a tick on which the MDA produced a non-finite value and was reset.
pub const STATUS_MDA_RESET: u32 = 32;

/// Replay `scenario` through `tuning`, in memory.
pub fn run(tuning: &Tuning, config: &Config, scenario: &Scenario, progress: bool) -> ReplayRun {
    let started = Instant::now();
    let dt = TICK_DT_S;
    let mut pipeline = Pipeline::new(tuning, config, dt);
    let total = (scenario.duration_s() / dt) as usize + 1;
    let mut records = Vec::with_capacity(total);
    let show = progress && std::io::stderr().is_terminal() && total > 20_000;
    for (k, (t, row)) in scenario.ticks(dt).enumerate() {
        let sample = sample_of(k as u64, t, row.specific_force, row.body_rates, row.alpha_deg, row.flap_deg);
        let r = pipeline.tick(&sample, false);
        let mut status = 0;
        if r.rejection.is_some() {
            status |= STATUS_INPUT_INVALID;
        }
        if r.mda_fault {
            status |= STATUS_MDA_RESET;
        }
        records.push(TickRecord {
            t_s: t,
            pose: r.pose,
            f_sim: r.cab.specific_force,
            w_sim: r.cab.body_rates,
            f_aa: row.specific_force,
            w_aa: row.body_rates,
            attitude_deg: row.attitude_deg,
            tilt: r.mda.tilt,
            tilt_rate: r.mda.tilt_rate,
            params: pipeline.mda.params(),
            perception_error: r.perception_error,
            rejection: r.rejection,
            mda_fault: r.mda_fault,
            status_flags: status,
        });
        if show && k % 5000 == 0 {
            eprint!(
                "\rreplay {}: {:5.1}% ({:.0} of {:.0} s)",
                tuning.name,
                100.0 * k as f64 / total as f64,
                t - scenario.rows[0].t_s,
                scenario.duration_s()
            );
        }
    }
    if show {
        eprintln!("\rreplay {}: 100.0%{:30}", tuning.name, "");
    }
    let summary = summarize(tuning, scenario, &pipeline, &records, dt, started.elapsed().as_secs_f64());
    ReplayRun {
        tuning: tuning.name.clone(),
        records,
        summary,
    }
}

fn summarize(tuning: &Tuning, scenario: &Scenario, p: &Pipeline, records: &[TickRecord], dt: f64, wall: f64) -> serde_json::Value {
    let max_abs = |f: &dyn Fn(&TickRecord) -> f64| records.iter().map(|r| f(r).abs()).fold(0.0, f64::max);
    let nonfinite = records.iter().filter(|r| r.mda_fault || !r.pose.is_finite()).count();
    let invalid = records.iter().filter(|r| r.rejection.is_some()).count();
    let rejections: serde_json::Map<String, serde_json::Value> = Rejection::ALL
        .iter()
        .map(|r| (r.name().to_string(), json!(p.validator.rejected[*r as usize])))
        .collect();
    let last = records.last().map(|r| r.params).unwrap_or([0.0; 16]);
    let params: serde_json::Map<String, serde_json::Value> = PARAM_NAMES.iter().zip(last).map(|(n, v)| (n.to_string(), json!(v))).collect();
    json!({
        "ticks": records.len(),
        "dt_s": dt,
        "tuning": tuning.name,
        "algorithm": tuning.algorithm.as_str(),
        "scenario": scenario.source,
        "nonfinite_outputs": nonfinite,
        "invalid_input_ticks": invalid,
        "rejections": rejections,
        "max_abs": {
            "x_m": max_abs(&|r| r.pose.x), "y_m": max_abs(&|r| r.pose.y), "z_m": max_abs(&|r| r.pose.z),
            "roll_deg": max_abs(&|r| r.pose.roll) / DEG, "pitch_deg": max_abs(&|r| r.pose.pitch) / DEG,
            "yaw_deg": max_abs(&|r| r.pose.yaw) / DEG,
        },
        "max_tilt_rate_deg_s": {"roll": max_abs(&|r| r.tilt_rate[0]) / DEG, "pitch": max_abs(&|r| r.tilt_rate[1]) / DEG},
        "perception_error": {"rms": p.perception.rms(), "max": p.perception.max},
        "final_params": params,
        "wall_time_s": wall,
    })
}

/// The columns of `motion.csv`.
pub fn csv_header() -> Vec<String> {
    let mut h: Vec<String> = [
        "t_s",
        "x_m",
        "y_m",
        "z_m",
        "roll_rad",
        "pitch_rad",
        "yaw_rad",
        "fx_sim_mps2",
        "fy_sim_mps2",
        "fz_sim_mps2",
        "p_sim_radps",
        "q_sim_radps",
        "r_sim_radps",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    h.extend(["fx_aa_mps2", "fy_aa_mps2", "fz_aa_mps2", "p_aa_radps", "q_aa_radps", "r_aa_radps"].map(String::from));
    h.extend(["flags", "status_flags"].map(String::from));
    h.extend(PARAM_NAMES.iter().map(|s| s.to_string()));
    h.extend(
        [
            "roll_tilt_rad",
            "pitch_tilt_rad",
            "roll_tilt_rate_radps",
            "pitch_tilt_rate_radps",
            "perception_error",
        ]
        .map(String::from),
    );
    h
}

fn write_motion_csv(path: &Path, run: &ReplayRun) -> Result<(), Error> {
    let file = std::fs::File::create(path).map_err(|e| io_error(path, e))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
    let csv_err = |e: csv::Error| Error::runtime(format!("{}: {e}", path.display()));
    w.write_record(csv_header()).map_err(csv_err)?;
    let mut row: Vec<String> = Vec::new();
    for r in &run.records {
        row.clear();
        let p = r.pose;
        let nums = [
            p.x, p.y, p.z, p.roll, p.pitch, p.yaw, r.f_sim.x, r.f_sim.y, r.f_sim.z, r.w_sim.x, r.w_sim.y, r.w_sim.z, r.f_aa.x, r.f_aa.y,
            r.f_aa.z, r.w_aa.x, r.w_aa.y, r.w_aa.z,
        ];
        row.push(format!("{:.6}", r.t_s));
        row.extend(nums.iter().map(|v| format!("{v:.7e}")));
        row.push("0".to_string());
        row.push(r.status_flags.to_string());
        row.extend(r.params.iter().map(|v| format!("{v:.7e}")));
        row.extend(
            [r.tilt[0], r.tilt[1], r.tilt_rate[0], r.tilt_rate[1], r.perception_error]
                .iter()
                .map(|v| format!("{v:.7e}")),
        );
        w.write_record(&row).map_err(csv_err)?;
    }
    w.flush().map_err(|e| io_error(path, e))?;
    Ok(())
}

/// Write `motion.csv`, `summary.json` and `plots/*.png` into `out`.
pub fn write_outputs(out: &Path, run: &ReplayRun, with_plots: bool) -> Result<Vec<PathBuf>, Error> {
    std::fs::create_dir_all(out).map_err(|e| io_error(out, e))?;
    let mut written = Vec::new();
    let motion = out.join("motion.csv");
    write_motion_csv(&motion, run)?;
    written.push(motion);
    let summary = out.join("summary.json");
    let text = serde_json::to_string_pretty(&run.summary).map_err(|e| Error::runtime(e.to_string()))?;
    std::fs::write(&summary, text + "\n").map_err(|e| io_error(&summary, e))?;
    written.push(summary);
    if with_plots {
        written.extend(write_plots(&out.join("plots"), run)?);
    }
    Ok(written)
}

fn column(run: &ReplayRun, f: impl Fn(&TickRecord) -> f64) -> Vec<(f64, f64)> {
    // Plot at most ~4000 points a line: enough for the eye, quick to draw.
    let stride = (run.records.len() / 4000).max(1);
    run.records.iter().step_by(stride).map(|r| (r.t_s, f(r))).collect()
}

/// The time histories a person would look at, aircraft and simulator on the same axes.
pub fn write_plots(dir: &Path, run: &ReplayRun) -> Result<Vec<PathBuf>, Error> {
    std::fs::create_dir_all(dir).map_err(|e| io_error(dir, e))?;
    let title = |what: &str| format!("{what}: {} ({})", run.tuning, run.summary["scenario"].as_str().unwrap_or(""));
    let mut out = Vec::new();

    let forces: Vec<Panel> = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, axis)| {
            Panel::new(
                format!("f{axis} (m/s^2)"),
                vec![
                    Series::new("aircraft", AIRCRAFT, column(run, |r| r.f_aa[i])),
                    Series::new("simulator", SIMULATOR, column(run, |r| r.f_sim[i])),
                ],
            )
        })
        .collect();
    let p = dir.join("specific_force.png");
    plots::time_history(&p, &title("Specific force"), "time (s)", &forces)?;
    out.push(p);

    let rates: Vec<Panel> = ["p", "q", "r"]
        .iter()
        .enumerate()
        .map(|(i, axis)| {
            Panel::new(
                format!("{axis} (deg/s)"),
                vec![
                    Series::new("aircraft", AIRCRAFT, column(run, |r| r.w_aa[i] / DEG)),
                    Series::new("simulator", SIMULATOR, column(run, |r| r.w_sim[i] / DEG)),
                ],
            )
        })
        .collect();
    let p = dir.join("angular_rate.png");
    plots::time_history(&p, &title("Angular rate"), "time (s)", &rates)?;
    out.push(p);

    let angle_fns: [fn(&TickRecord) -> f64; 3] = [|r| r.pose.roll, |r| r.pose.pitch, |r| r.pose.yaw];
    let angles: Vec<Panel> = ["roll", "pitch", "yaw"]
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let mut series = vec![Series::new("simulator", SIMULATOR, column(run, |r| angle_fns[i](r) / DEG))];
            if i < 2 {
                series.push(Series::new("tilt coordination", PALETTE[2], column(run, |r| r.tilt[i] / DEG)).dashed());
            }
            if run.records.first().is_some_and(|r| r.attitude_deg.is_some()) {
                series.insert(
                    0,
                    Series::new("aircraft", AIRCRAFT, column(run, |r| r.attitude_deg.map_or(f64::NAN, |a| a[i]))),
                );
            }
            Panel::new(format!("{name} (deg)"), series)
        })
        .collect();
    let p = dir.join("angles.png");
    plots::time_history(&p, &title("Euler angles"), "time (s)", &angles)?;
    out.push(p);

    let pos_fns: [fn(&TickRecord) -> f64; 3] = [|r| r.pose.x, |r| r.pose.y, |r| r.pose.z];
    let positions: Vec<Panel> = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, axis)| {
            Panel::new(
                format!("{axis} (m)"),
                vec![Series::new("simulator", SIMULATOR, column(run, |r| pos_fns[i](r)))],
            )
        })
        .collect();
    let p = dir.join("displacement.png");
    plots::time_history(&p, &title("Platform displacement"), "time (s)", &positions)?;
    out.push(p);

    let groups: [(&str, std::ops::Range<usize>); 4] = [("surge/pitch", 0..6), ("sway/roll", 6..12), ("heave", 12..14), ("yaw", 14..16)];
    let params: Vec<Panel> = groups
        .iter()
        .map(|(name, range)| {
            let series = range
                .clone()
                .enumerate()
                .map(|(k, i)| Series::new(PARAM_NAMES[i], PALETTE[k % PALETTE.len()], column(run, |r| r.params[i])))
                .collect();
            Panel::new(format!("{name} parameters"), series)
        })
        .collect();
    let p = dir.join("adaptive_parameters.png");
    plots::time_history(&p, &title("Adaptive parameters"), "time (s)", &params)?;
    out.push(p);

    let perception = vec![Panel::new(
        "||E|| (eq. 5.1)",
        vec![Series::new("perception error", SIMULATOR, column(run, |r| r.perception_error))],
    )];
    let p = dir.join("perception_error.png");
    plots::time_history(&p, &title("Perception error"), "time (s)", &perception)?;
    out.push(p);
    let _ = std::io::stdout().flush();
    Ok(out)
}
