//! `hexcue report`: one HTML page comparing tunings on a scenario.
//!
//! Each tuning is replayed through the scenario (as `hexcue replay` does, in memory) and the
//! page compares them: the fidelity regions of the baseline filters and the best reached while
//! adapting on this scenario ([`crate::commands::fidelity`]), the false lateral cue, the perception error
//! (eqs. 5.1-5.2: RMS and maximum from the replay summary), the excursions (`max_abs`), the
//! flagged ticks (`limit_flag_ticks` when the summary has it, else 0), the Sinacori and 3-D
//! diagrams, the time histories of specific force and angular rate, aircraft against each
//! tuning, and each tuning's Objective Motion Cueing Test ([`crate::commands::omct::report`]). The page is self-contained: the plots are embedded as base64 PNG data URIs.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::algo::constants::DEG;
use crate::commands::fidelity::{self, Channel, Criteria, FidelityReport};
use crate::commands::plots::{self, Panel, Series, AIRCRAFT, PALETTE};
use crate::commands::replay::{self, ReplayRun, TickRecord};
use crate::config::scenario::Scenario;
use crate::config::tuning::{Algorithm, Tuning};
use crate::config::Config;
use crate::error::{io_error, Error, InputError};

/// The four tunings of a thesis scenario (1-6): its F, Ω and C cases and N (Section 7.1.3).
pub fn scenario_tunings(scenario: u8) -> Vec<String> {
    vec![
        format!("s{scenario}-f"),
        format!("s{scenario}-omega"),
        format!("s{scenario}-c"),
        "n".to_string(),
    ]
}

/// What the report compares on a thesis scenario by default: its four tunings, and the model
/// predictive cueing beside them (`mpc`, docs/mpc.md).
pub fn report_tunings(scenario: u8) -> Vec<String> {
    let mut t = scenario_tunings(scenario);
    t.push("mpc".to_string());
    t
}

/// What the filter fidelity criteria and the OMCT say of an MPC tuning: nothing they can
/// measure. Its constraints make it non-linear, so it has no transfer function; the channel
/// tables of its file are its fallback's, not what it cues with.
const MPC_NOT_FILTERED: &str = "model predictive cueing: no linear filters (its constraints make it non-linear), so no fidelity region; \
     the channel tables in its file are its fallback's (docs/mpc.md)";

/// The case a tuning stands for: "F", "Ω", "C" or "N" for the thesis's stems (`sK-f`,
/// `sK-omega`, `sK-c`, `n`), else the tuning's name.
pub fn case_label(t: &Tuning) -> String {
    let name = t.name.as_str();
    if name == "n" {
        return "N".to_string();
    }
    match name.rsplit_once('-') {
        Some((s, "f")) if is_scenario(s) => "F".to_string(),
        Some((s, "omega")) if is_scenario(s) => "Ω".to_string(),
        Some((s, "c")) if is_scenario(s) => "C".to_string(),
        _ => name.to_string(),
    }
}

fn is_scenario(s: &str) -> bool {
    s.len() >= 2 && s.starts_with('s') && s[1..].chars().all(|c| c.is_ascii_digit())
}

/// Labels for the legend: the case letters when they tell the tunings apart, else the names.
fn labels(tunings: &[Tuning]) -> Vec<String> {
    let l: Vec<String> = tunings.iter().map(case_label).collect();
    let mut sorted = l.clone();
    sorted.sort();
    sorted.dedup();
    if sorted.len() == l.len() {
        l
    } else {
        tunings.iter().map(|t| t.name.clone()).collect()
    }
}

/// Replay `scenario_path` through each of `tunings` and write `out_dir/report.html`, with the
/// shipped fidelity criteria and every tuning's whole offline OMCT. Returns the page's path.
pub fn write_report(scenario_path: &Path, tunings: &[Tuning], config: &Config, out_dir: &Path) -> Result<PathBuf, Error> {
    let definition = crate::commands::omct::Definition::builtin();
    let omct = crate::commands::omct::Selection::all(&definition);
    write_report_with(scenario_path, tunings, config, out_dir, &Criteria::builtin(), Some(&omct))
}

/// As [`write_report`], with the given fidelity criteria, and the OMCT's tests and frequencies
/// in `omct` (none: no OMCT section).
pub fn write_report_with(
    scenario_path: &Path,
    tunings: &[Tuning],
    config: &Config,
    out_dir: &Path,
    criteria: &Criteria,
    omct: Option<&crate::commands::omct::Selection>,
) -> Result<PathBuf, Error> {
    if tunings.is_empty() {
        return Err(InputError::new("command line", "the report needs at least one tuning")
            .field("--tunings")
            .into());
    }
    let scenario = Scenario::load(scenario_path)?;
    std::fs::create_dir_all(out_dir).map_err(|e| io_error(out_dir, e))?;
    let geometry = crate::config::geometry::load(&config.geometry)?;
    let runs: Vec<ReplayRun> = tunings
        .iter()
        .map(|t| replay::run(t, config, &geometry, &scenario, false))
        .collect();
    let source = format!("replay of {}", scenario_path.display());
    let baseline: Vec<FidelityReport> = tunings.iter().map(|t| fidelity::evaluate_with(t, criteria)).collect();
    let adapted: Vec<FidelityReport> = tunings
        .iter()
        .zip(&runs)
        .map(|(t, r)| {
            let history: Vec<(f64, [f64; 16])> = r.records.iter().map(|k| (k.t_s, k.params)).collect();
            fidelity::evaluate_adapted_history(t, &history, &source, criteria)
        })
        .collect();
    let labels = labels(tunings);

    let tmp = out_dir.join(format!(".report-plots-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(|e| io_error(&tmp, e))?;
    let images = draw_all(&tmp, &scenario, tunings, &labels, &runs, &baseline, &adapted, criteria);
    // The OMCT is of the tunings, not of the scenario: beside the fidelity criteria it measures.
    // An MPC has no transfer function for the OMCT to measure (and its time-domain test would
    // take minutes): its row says so instead.
    let (omct_tunings, omct_labels): (Vec<Tuning>, Vec<String>) = tunings
        .iter()
        .zip(&labels)
        .filter(|(t, _)| t.algorithm != Algorithm::Mpc)
        .map(|(t, l)| (t.clone(), l.clone()))
        .unzip();
    let omct_section = match (&images, omct) {
        (Ok(_), Some(_)) if omct_tunings.is_empty() => None,
        (Ok(_), Some(selection)) => Some(crate::commands::omct::report::report_section(
            &omct_tunings,
            &omct_labels,
            config,
            &geometry,
            &tmp.join("omct"),
            selection,
        )),
        _ => None,
    };
    let _ = std::fs::remove_dir_all(&tmp);
    let images = images?;
    let omct_section = omct_section.transpose()?;

    let html = page(
        scenario_path,
        &scenario,
        tunings,
        &labels,
        &runs,
        &baseline,
        &adapted,
        criteria,
        &images,
        omct_section.as_deref(),
    );
    let path = out_dir.join("report.html");
    std::fs::write(&path, html).map_err(|e| io_error(&path, e))?;
    Ok(path)
}

/// One quantity of a tick, for a time history.
type Column = fn(&TickRecord) -> f64;

/// A figure of the page: caption and PNG bytes.
struct Image {
    caption: String,
    png: Vec<u8>,
}

fn column(run: &ReplayRun, f: impl Fn(&TickRecord) -> f64) -> Vec<(f64, f64)> {
    let stride = (run.records.len() / 4000).max(1);
    run.records.iter().step_by(stride).map(|r| (r.t_s, f(r))).collect()
}

#[allow(clippy::too_many_arguments)]
fn draw_all(
    dir: &Path,
    scenario: &Scenario,
    tunings: &[Tuning],
    labels: &[String],
    runs: &[ReplayRun],
    baseline: &[FidelityReport],
    adapted: &[FidelityReport],
    criteria: &Criteria,
) -> Result<Vec<Image>, Error> {
    let mut out = Vec::new();
    let mut add = |path: PathBuf, caption: String| -> Result<(), Error> {
        let png = std::fs::read(&path).map_err(|e| io_error(&path, e))?;
        out.push(Image { caption, png });
        Ok(())
    };
    // The diagrams leave out tunings that do not move (case N sits at the origin).
    let moving: Vec<usize> = (0..tunings.len())
        .filter(|&i| !matches!(tunings[i].algorithm, Algorithm::None | Algorithm::Mpc))
        .collect();
    if !moving.is_empty() {
        let cases: Vec<fidelity::Case<'_>> = moving.iter().map(|&i| (labels[i].as_str(), &baseline[i])).collect();
        let p = dir.join("sinacori_baseline.png");
        fidelity::plot_sinacori(
            &p,
            "Fidelity of the baseline filters at 1 rad/s (Figures 7.4-7.10)",
            &cases,
            criteria,
        )?;
        add(p, "Modified Sinacori criteria, baseline filters (before adaptation).".into())?;
        let cases: Vec<fidelity::Case<'_>> = moving.iter().map(|&i| (labels[i].as_str(), &adapted[i])).collect();
        let p = dir.join("sinacori_adapted.png");
        fidelity::plot_sinacori(
            &p,
            "Maximum fidelity during adaptation on this scenario (Figures 7.12-7.17)",
            &cases,
            criteria,
        )?;
        add(
            p,
            "Modified Sinacori criteria, the most liberal parameters each channel reached during this replay.".into(),
        )?;
        let cases: Vec<fidelity::Case<'_>> = moving.iter().map(|&i| (labels[i].as_str(), &baseline[i])).collect();
        let p = dir.join("criteria_3d.png");
        fidelity::plot_criteria_3d(&p, "3-D criteria, roll channel, baseline filters (Figure 7.11)", &cases, criteria)?;
        add(
            p,
            "3-D criteria: false lateral cue (eq. 4.3) against roll gain; solid boundaries at zero phase, dashed at each case's phase."
                .into(),
        )?;
    }
    let name = scenario.source.clone();
    let series = |f: &dyn Fn(&TickRecord) -> f64, g: &dyn Fn(&TickRecord) -> f64| -> Vec<Series> {
        let mut v = vec![Series::new("aircraft", AIRCRAFT, column(&runs[0], |r| f(r)))];
        for (i, run) in runs.iter().enumerate() {
            v.push(Series::new(labels[i].clone(), PALETTE[i % PALETTE.len()], column(run, |r| g(r))));
        }
        v
    };
    let force_fns: [(Column, Column); 3] = [
        (|r| r.f_aa.x, |r| r.f_sim.x),
        (|r| r.f_aa.y, |r| r.f_sim.y),
        (|r| r.f_aa.z, |r| r.f_sim.z),
    ];
    let panels: Vec<Panel> = ["fx", "fy", "fz"]
        .iter()
        .zip(force_fns)
        .map(|(n, (f, g))| Panel::new(format!("{n} (m/s^2)"), series(&f, &g)))
        .collect();
    let p = dir.join("specific_force.png");
    plots::time_history(&p, &format!("Specific force, aircraft and simulator: {name}"), "time (s)", &panels)?;
    add(p, "Specific force felt in the cab, aircraft (black) against each tuning.".into())?;
    let rate_fns: [(Column, Column); 3] = [
        (|r| r.w_aa.x / DEG, |r| r.w_sim.x / DEG),
        (|r| r.w_aa.y / DEG, |r| r.w_sim.y / DEG),
        (|r| r.w_aa.z / DEG, |r| r.w_sim.z / DEG),
    ];
    let panels: Vec<Panel> = ["p", "q", "r"]
        .iter()
        .zip(rate_fns)
        .map(|(n, (f, g))| Panel::new(format!("{n} (deg/s)"), series(&f, &g)))
        .collect();
    let p = dir.join("angular_rate.png");
    plots::time_history(&p, &format!("Angular rate, aircraft and simulator: {name}"), "time (s)", &panels)?;
    add(p, "Angular rate in the cab, aircraft (black) against each tuning.".into())?;
    let perception: Vec<Series> = runs
        .iter()
        .enumerate()
        .map(|(i, run)| Series::new(labels[i].clone(), PALETTE[i % PALETTE.len()], column(run, |r| r.perception_error)))
        .collect();
    let p = dir.join("perception_error.png");
    plots::time_history(
        &p,
        &format!("Perception error ||E|| (eq. 5.1): {name}"),
        "time (s)",
        &[Panel::new("||E||", perception)],
    )?;
    add(p, "Perception error of each tuning (eq. 5.1).".into())?;
    Ok(out)
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if chunk.len() > 1 { T[(n >> 6) as usize & 63] as char } else { '=' });
        out.push(if chunk.len() > 2 { T[n as usize & 63] as char } else { '=' });
    }
    out
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn num(v: &Value, digits: usize) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.digits$}"),
        None => "-".to_string(),
    }
}

fn region_cell(r: fidelity::Region, resp: fidelity::Response) -> String {
    format!(
        "<td class=\"{0}\">{0}<br><small>{1:.3} / {2:.1}&deg;</small></td>",
        r.as_str(),
        resp.gain,
        resp.phase_deg
    )
}

fn fidelity_table(title: &str, tunings: &[Tuning], labels: &[String], reports: &[FidelityReport]) -> String {
    let mut h = format!("<h2>{}</h2>\n<table>\n<tr><th>case</th><th>tuning</th>", esc(title));
    for c in Channel::ALL {
        h.push_str(&format!("<th>{}</th>", c.name()));
    }
    h.push_str("<th>roll, 3-D</th><th>false lateral cue<br>(m/s&sup2; per rad)</th></tr>\n");
    for ((t, l), r) in tunings.iter().zip(labels).zip(reports) {
        h.push_str(&format!("<tr><td>{}</td><td>{}</td>", esc(l), esc(&t.name)));
        if t.algorithm == Algorithm::Mpc {
            h.push_str(&format!(
                "<td class=\"not-filtered\" colspan=\"{}\">{}</td></tr>\n",
                Channel::ALL.len() + 2,
                esc(MPC_NOT_FILTERED)
            ));
            continue;
        }
        for c in Channel::ALL {
            h.push_str(&region_cell(r.region(c), r.response(c)));
        }
        h.push_str(&format!(
            "<td class=\"{0}\">{0}</td><td>{1:.3}<br><small>at {2:.2} rad/s</small></td></tr>\n",
            r.region_3d_roll.as_str(),
            r.false_lateral_cue,
            r.false_lateral_cue_at_rad_s
        ));
    }
    h.push_str("</table>\n");
    h
}

#[allow(clippy::too_many_arguments)]
fn page(
    scenario_path: &Path,
    scenario: &Scenario,
    tunings: &[Tuning],
    labels: &[String],
    runs: &[ReplayRun],
    baseline: &[FidelityReport],
    adapted: &[FidelityReport],
    criteria: &Criteria,
    images: &[Image],
    omct: Option<&str>,
) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str(&format!(
        "<title>hexcue report: {}</title>\n",
        esc(&scenario_path.display().to_string())
    ));
    h.push_str(
        "<style>body{font-family:sans-serif;margin:2em;max-width:2200px}table{border-collapse:collapse;margin-bottom:1.5em}\
         td,th{border:1px solid #999;padding:4px 8px;text-align:center}th{background:#eee}\
         td.high{background:#f4b4b4}td.medium{background:#b4c8f4}td.low{background:#fff}\
         img{max-width:100%;border:1px solid #ccc}figure{margin:1em 0}small{color:#444}</style>\n</head>\n<body>\n",
    );
    h.push_str(&format!("<h1>Scenario {}</h1>\n", esc(&scenario_path.display().to_string())));
    h.push_str(&format!(
        "<p>{} rows, {:.2} s; replayed at 180 Hz through {} tuning(s): {}.</p>\n",
        scenario.rows.len(),
        scenario.duration_s(),
        tunings.len(),
        tunings
            .iter()
            .zip(labels)
            .map(|(t, l)| format!("<b>{}</b> ({}, {})", esc(l), esc(&t.name), t.algorithm.as_str()))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    h.push_str(&lead(tunings, labels, runs));
    h.push_str(&format!(
        "<p>Fidelity at 1 rad/s: rotation k<sub>w</sub> HP (eq. 4.4), surge and sway k<sub>f</sub> (LP + (1 - LP) HP) (eq. 7.1), heave k<sub>f</sub> HP; \
         each cell gives the modified Sinacori region and gain / phase (positive for lead). Criteria: {}. \
         <b>The region boundaries are read from figures and are approximate.</b></p>\n",
        esc(&criteria.source)
    ));
    h.push_str(&fidelity_table(
        "Fidelity of the baseline filters (before adaptation)",
        tunings,
        labels,
        baseline,
    ));
    h.push_str(&fidelity_table(
        "Maximum fidelity during adaptation on this scenario (most liberal parameters per channel)",
        tunings,
        labels,
        adapted,
    ));

    h.push_str(
        "<h2>Replay</h2>\n<table>\n<tr><th>case</th><th>tuning</th><th>perception error RMS<br>(eq. 5.2, dimensionless)</th><th>perception error max<br>(eq. 5.1, dimensionless)</th>",
    );
    for k in ["x (m)", "y (m)", "z (m)", "roll (deg)", "pitch (deg)", "yaw (deg)"] {
        h.push_str(&format!("<th>max |{k}|</th>"));
    }
    h.push_str("<th>flagged ticks<br>(of which clamped)</th><th>invalid input ticks</th><th>non-finite outputs</th></tr>\n");
    for ((t, l), run) in tunings.iter().zip(labels).zip(runs) {
        let s = &run.summary;
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
            esc(l),
            esc(&t.name),
            num(&s["perception_error"]["rms"], 3),
            num(&s["perception_error"]["max"], 3)
        ));
        for (k, d) in [
            ("x_m", 3),
            ("y_m", 3),
            ("z_m", 3),
            ("roll_deg", 2),
            ("pitch_deg", 2),
            ("yaw_deg", 2),
        ] {
            h.push_str(&format!("<td>{}</td>", num(&s["max_abs"][k], d)));
        }
        let flagged = s.get("limit_flag_ticks").and_then(Value::as_u64).unwrap_or(0);
        let clamped = s["limit_flag_ticks_by_kind"]["clamped"].as_u64().unwrap_or(0);
        h.push_str(&format!(
            "<td>{} ({})</td><td>{}</td><td>{}</td></tr>\n",
            thousands(flagged),
            thousands(clamped),
            s["invalid_input_ticks"].as_u64().unwrap_or(0),
            s["nonfinite_outputs"].as_u64().unwrap_or(0)
        ));
    }
    h.push_str("</table>\n");
    h.push_str(
        "<p><small>A tick is one step of the 180 Hz loop (1/180 s). <b>Flagged ticks</b>: ticks on which at least one leg raised a \
         limit flag: below its minimum length, above its maximum, at its speed or acceleration limit, or <b>clamped</b> (the safety \
         limiter changed the command, so the platform did not do what the washout asked: the cue was cut). The perception error \
         (eqs. 5.1-5.2) divides each axis by its perception threshold (0.05 m/s², 0.5 deg/s), so it has no unit; lower is better, \
         and N (no motion at all) is the reference a tuning must beat. Excursions: m and deg.</small></p>\n",
    );
    h.push_str(&crate::commands::report_vestibular::vestibular_table(tunings, labels, runs));

    for img in images {
        h.push_str(&format!(
            "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{1}\"><figcaption>{0}</figcaption></figure>\n",
            esc(&img.caption),
            base64(&img.png)
        ));
    }
    if let Some(section) = omct {
        h.push_str(section);
        for (t, l) in tunings.iter().zip(labels).filter(|(t, _)| t.algorithm == Algorithm::Mpc) {
            h.push_str(&format!(
                "<p class=\"not-filtered\">{} ({}): OMCT not run. {}</p>\n",
                esc(l),
                esc(&t.name),
                esc(MPC_NOT_FILTERED)
            ));
        }
    }
    h.push_str("</body>\n</html>\n");
    h
}

/// A count with thin spaces between thousands: 1 072.
fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push('\u{2009}');
        }
        out.push(c);
    }
    out
}

/// What matters first: each tuning's perception error against no motion at all (N), and how
/// often the limiter had to clamp it, best first.
fn lead(tunings: &[Tuning], labels: &[String], runs: &[ReplayRun]) -> String {
    let error = |r: &ReplayRun| r.summary["perception_error"]["rms"].as_f64().unwrap_or(f64::NAN);
    let none = tunings
        .iter()
        .zip(runs)
        .find(|(t, _)| t.algorithm == Algorithm::None)
        .map(|(_, r)| error(r));
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by(|&a, &b| error(&runs[a]).total_cmp(&error(&runs[b])));
    let mut h = String::from("<h2>In short</h2>\n<ul>\n");
    for i in order {
        let (t, l, r) = (&tunings[i], &labels[i], &runs[i]);
        let e = error(r);
        let ticks = r.summary["ticks"].as_u64().unwrap_or(0);
        let clamped = r.summary["limit_flag_ticks_by_kind"]["clamped"].as_u64().unwrap_or(0);
        let mut line = format!("<li><b>{}</b> ({}): perception error {e:.1}", esc(l), esc(&t.name));
        match none {
            Some(n) if t.algorithm != Algorithm::None && n > 0.0 => {
                let verdict = if e > n { "worse than" } else { "against" };
                line += &format!(" ({verdict} {n:.1} with no motion at all)");
            }
            _ if t.algorithm == Algorithm::None => line += " (no motion: the reference)",
            _ => {}
        }
        if clamped > 0 {
            line += &format!(
                "; the limiter clamped the legs on {} ticks ({:.1} s, {:.0}% of the run)",
                thousands(clamped),
                clamped as f64 / 180.0,
                100.0 * clamped as f64 / ticks.max(1) as f64
            );
        } else if t.algorithm != Algorithm::None {
            line += "; never clamped";
        }
        h += &line;
        h += ".</li>\n";
    }
    h + "</ul>\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
        assert_eq!(base64(&[0xff, 0xfe, 0xfd]), "//79");
    }
}

/// `hexcue report`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario CSV.
    #[arg(long, value_name = "CSV")]
    pub scenario: PathBuf,
    /// Tunings to compare (default: the F, Omega, C and N of the scenario, from its file name
    /// sN-..., and mpc).
    #[arg(long, value_name = "NAME", num_args = 1..)]
    pub tunings: Vec<String>,
    /// Output directory: index.html and its pictures.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Leave out the OMCT section (every tuning's whole offline OMCT, the longest part of the
    /// page to compute).
    #[arg(long)]
    pub no_omct: bool,
    #[command(flatten)]
    pub config: crate::commands::ConfigArg,
}

pub fn main(a: &Args) -> Result<(), Error> {
    let config = a.config.load()?;
    crate::commands::args::output_dir(&a.out, "--out")?;
    let names = if a.tunings.is_empty() {
        default_tunings(&a.scenario)?
    } else {
        a.tunings.clone()
    };
    let loaded = names
        .iter()
        .map(|n| Tuning::load(n, &config.tuning_dir, &[]))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let page = if a.no_omct {
        write_report_with(&a.scenario, &loaded, &config, &a.out, &Criteria::builtin(), None)?
    } else {
        write_report(&a.scenario, &loaded, &config, &a.out)?
    };
    crate::commands::say(&page.display().to_string());
    Ok(())
}

/// The F, Omega, C, N and MPC tunings of a thesis scenario file (`sN-...csv`).
pub fn default_tunings(scenario: &Path) -> Result<Vec<String>, Error> {
    let stem = scenario.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let k = stem
        .strip_prefix('s')
        .and_then(|r| r.chars().next())
        .and_then(|c| c.to_digit(10))
        .filter(|k| (1..=6).contains(k));
    match k {
        Some(k) => Ok(report_tunings(k as u8)),
        None => Err(crate::error::InputError::new(
            "command line",
            format!("{stem} is not a thesis scenario (s1-... to s6-...): name the tunings"),
        )
        .field("--tunings")
        .into()),
    }
}
