//! The daemon beside real processes over real shared memory: the stand-in flight model, the
//! stand-in platform, and this test recording every service on its own prefix.

use crate::common;

use std::time::{Duration, Instant};

use common::{record, spawn, stop_recording, unique_prefix, wait_for_daemon, Recording};
use hexcue::runtime::protocol::{status_flags, DaemonState};

const DT: f64 = 1.0 / 180.0;

fn demo_csv() -> String {
    common::root().join("scenarios/demo.csv").display().to_string()
}

fn read_report(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn state(c: &hexcue::runtime::protocol::ActuatorCommand) -> DaemonState {
    DaemonState::from_u32(c.state).unwrap()
}

/// Wait until the recording thread has seen a command satisfying `f` (polling a side channel:
/// the daemon's telemetry through a ctl status request).
fn wait_for_state(prefix: &str, want: DaemonState, secs: f64) -> bool {
    let mut client = hexcue::commands::ctl::ControlClient::connect(prefix).unwrap();
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < secs {
        if let Ok(r) = client.status() {
            if r.state == want as u32 {
                return true;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Leg limits and speeds of every recorded command.
fn assert_commands_within_limits(r: &Recording) {
    let g = common::geometry();
    let mut last: Option<&hexcue::runtime::protocol::ActuatorCommand> = None;
    for (_, c) in &r.commands {
        for (i, &l) in c.length_m.iter().enumerate() {
            assert!(
                l.is_finite() && l >= g.leg_min_m && l <= g.leg_max_m,
                "leg {} at {l} m in command {}",
                i + 1,
                c.seq
            );
        }
        if let Some(p) = last {
            if c.seq == p.seq + 1 {
                for i in 0..6 {
                    let v = (c.length_m[i] - p.length_m[i]) / DT;
                    assert!(
                        v.abs() <= g.max_speed_mps * 1.000001,
                        "leg {} moved at {v} m/s in command {}",
                        i + 1,
                        c.seq
                    );
                }
            }
        }
        last = Some(c);
    }
}

fn assert_report_clean(report: &serde_json::Value) {
    for key in ["commands_outside_limits", "nonfinite_commands", "speed_breaches", "accel_breaches"] {
        assert_eq!(report[key], 0, "platform stand-in counted {key}: {report}");
    }
}

#[test]
fn the_chain_flies_a_scenario_and_parks_on_sigterm() {
    let prefix = unique_prefix("chain");
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("platform.json");
    let rec = record(&prefix);
    let mut platform = spawn(&["platform", "--report", report.to_str().unwrap()], &prefix);
    let mut daemon = spawn(&["serve", "--auto-engage"], &prefix);
    wait_for_daemon(&prefix);
    let mut fm = spawn(&["flight-model", "--scenario", &demo_csv(), "--seconds", "13"], &prefix);
    let (status, out, err) = fm.wait(40.0).expect("the flight model ends");
    assert!(status.success(), "flight model: {err}");
    let published: u64 = serde_json::from_str::<serde_json::Value>(out.trim()).unwrap()["published"]
        .as_u64()
        .unwrap();
    // SIGTERM while running (the input has just gone stale, so it is washing out): parked, exit 0.
    daemon.signal(libc::SIGTERM);
    let (status, _, err) = daemon.wait(20.0).expect("the daemon exits after parking");
    assert_eq!(status.code(), Some(0), "daemon: {err}");
    platform.signal(libc::SIGTERM);
    let (status, _, err) = platform.wait(10.0).expect("the platform stand-in exits");
    assert!(status.success(), "platform: {err}");
    let r = stop_recording(rec);

    // Every command arrives: consecutive sequence numbers, skipped only after a counted overrun.
    let report = read_report(&report);
    assert_eq!(report["missing_seq"], 0, "{report}");
    let running: Vec<_> = r.commands.iter().filter(|(_, c)| state(c) == DaemonState::Running).collect();
    assert!(running.len() as f64 > 8.0 / DT, "only {} running ticks", running.len());
    for w in r.commands.windows(2) {
        let (a, b) = (&w[0].1, &w[1].1);
        assert!(
            b.seq == a.seq + 1 || b.status_flags & status_flags::DEADLINE_OVERRUN != 0,
            "commands {} then {}",
            a.seq,
            b.seq
        );
    }
    // input_seq follows the flight model (which numbers its samples 1, 2, 3, ...): never
    // backwards, only seqs it published, and to its last one.
    let mut last_input = 0;
    let mut fresh_ages = Vec::new();
    for (_, c) in &r.commands {
        assert!(
            c.input_seq >= last_input,
            "input_seq went back from {last_input} to {}",
            c.input_seq
        );
        last_input = c.input_seq;
        assert!(
            c.input_seq <= published,
            "input_seq {} but only {published} were published",
            c.input_seq
        );
        if state(c) == DaemonState::Running && c.status_flags & status_flags::INPUT_STALE == 0 {
            fresh_ages.push(c.input_age_s);
        }
    }
    assert!(
        last_input + 2 >= published,
        "the daemon followed the flight model to seq {last_input} of {published}"
    );
    // Each output says how old its input was: known and never negative (how old is a figure of
    // the machine's scheduling, reported by `hexcue bench --loop-seconds` and the soak).
    assert!(!fresh_ages.is_empty());
    assert!(fresh_ages.iter().all(|a| a.is_finite() && *a >= 0.0), "input ages {fresh_ages:?}");
    fresh_ages.sort_by(f64::total_cmp);
    eprintln!("input age p99 {:.6} s", fresh_ages[fresh_ages.len() * 99 / 100]);
    // No command outside the limits, and the last one parked.
    assert_commands_within_limits(&r);
    assert_report_clean(&report);
    assert_eq!(state(&r.commands.last().unwrap().1), DaemonState::Parked);
    assert!(r.commands.iter().any(|(_, c)| state(c) == DaemonState::Parking));
    assert!(!r.telemetry.is_empty(), "telemetry at 10 Hz");
}

#[test]
fn kill_9_of_the_flight_model_washes_out_and_parks() {
    let prefix = unique_prefix("fmkill");
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("platform.json");
    let rec = record(&prefix);
    let mut platform = spawn(&["platform", "--report", report.to_str().unwrap()], &prefix);
    let mut daemon = spawn(&["serve", "--auto-engage"], &prefix);
    wait_for_daemon(&prefix);
    let fm = spawn(&["flight-model", "--scenario", &demo_csv(), "--loop"], &prefix);
    assert!(wait_for_state(&prefix, DaemonState::Running, 20.0), "the daemon engages");
    std::thread::sleep(Duration::from_secs(3));
    fm.signal(libc::SIGKILL);
    let killed = hexcue::runtime::rt::now_ns();
    assert!(wait_for_state(&prefix, DaemonState::Parked, 20.0), "the daemon parks");
    std::thread::sleep(Duration::from_millis(200));
    daemon.signal(libc::SIGTERM);
    assert_eq!(daemon.wait(20.0).expect("exits").0.code(), Some(0));
    platform.signal(libc::SIGTERM);
    platform.wait(10.0).expect("exits");
    let r = stop_recording(rec);
    drop(fm);

    let cfg = common::config();
    let after: Vec<_> = r.commands.iter().filter(|(t, _)| *t > killed).collect();
    let first_stale = after
        .iter()
        .find(|(_, c)| c.status_flags & status_flags::INPUT_STALE != 0)
        .expect("the input goes stale");
    let first_parking = after.iter().find(|(_, c)| state(c) == DaemonState::Parking).expect("it parks");
    let parked = after.iter().find(|(_, c)| state(c) == DaemonState::Parked).expect("it ends parked");
    let secs = |t: u64| (t - killed) as f64 * 1e-9;
    // Within the limits (plus the recorder's own polling and scheduling, up to 0.25 s late).
    assert!(
        secs(first_stale.0) <= cfg.loop_.stale_limit_s + 0.25,
        "stale after {} s",
        secs(first_stale.0)
    );
    assert!(
        secs(first_parking.0) >= cfg.loop_.park_limit_s - 0.1,
        "parked too early: {} s",
        secs(first_parking.0)
    );
    assert!(
        secs(first_parking.0) <= cfg.loop_.park_limit_s + 0.25,
        "parking after {} s",
        secs(first_parking.0)
    );
    assert!(
        secs(parked.0) <= cfg.loop_.park_limit_s + cfg.loop_.engage_time_s + 0.3,
        "parked after {} s",
        secs(parked.0)
    );
    // Between the silence and parking the MDA washes out on the neutral aircraft.
    assert!(
        after
            .iter()
            .filter(|(t, c)| *t < first_parking.0 && state(c) == DaemonState::Running)
            .count()
            > 100
    );
    assert_commands_within_limits(&r);
    assert_report_clean(&read_report(&report));
}

#[test]
fn bursts_of_nan_and_absurd_samples_are_rejected_and_the_actuators_do_not_jump() {
    let prefix = unique_prefix("nan");
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("platform.json");
    let rec = record(&prefix);
    let mut platform = spawn(&["platform", "--report", report.to_str().unwrap()], &prefix);
    let mut daemon = spawn(&["serve", "--auto-engage"], &prefix);
    wait_for_daemon(&prefix);
    let mut fm = spawn(
        &[
            "flight-model",
            "--scenario",
            &demo_csv(),
            "--seconds",
            "9",
            "--faults",
            "nan=4,absurd=6,seqback=7",
        ],
        &prefix,
    );
    let (status, out, _) = fm.wait(30.0).expect("the flight model ends");
    assert!(status.success());
    let injected: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    daemon.signal(libc::SIGTERM);
    assert_eq!(daemon.wait(20.0).unwrap().0.code(), Some(0));
    platform.signal(libc::SIGTERM);
    platform.wait(10.0).unwrap();
    let r = stop_recording(rec);

    // 20 samples a burst, 5 backwards sequence numbers; some may be overtaken by a newer sample
    // within a tick, so count what the daemon took: every sample it saw was judged.
    let bursts = injected["nan_bursts"].as_u64().unwrap() + injected["absurd_bursts"].as_u64().unwrap();
    assert!(bursts >= 3 && injected["seq_back"].as_u64().unwrap() >= 1, "{injected}");
    let rejected = r.telemetry.last().unwrap().1.rejected_inputs;
    assert!(rejected >= 10 * bursts, "only {rejected} rejections for {bursts} bursts");
    let invalid: Vec<usize> = r
        .commands
        .iter()
        .enumerate()
        .filter(|(_, (_, c))| c.status_flags & status_flags::INPUT_INVALID != 0)
        .map(|(i, _)| i)
        .collect();
    assert!(invalid.len() >= 30, "{} ticks flagged invalid", invalid.len());
    // The legs move on as before: no step a tick beyond what they did just before the bursts.
    // A step is per tick of time: commands skipped after an overrun (a busy machine) or missed
    // by the recorder make two recorded commands several ticks apart.
    let step = |i: usize| {
        let (a, b) = (&r.commands[i - 1].1, &r.commands[i].1);
        let ticks = b.seq.saturating_sub(a.seq).max(1) as f64;
        (0..6).map(|k| (b.length_m[k] - a.length_m[k]).abs()).fold(0.0, f64::max) / ticks
    };
    let first = invalid[0];
    let before = (first.saturating_sub(90)..first).filter(|&i| i > 0).map(step).fold(0.0, f64::max);
    let during = invalid.iter().filter(|&&i| i > 0).map(|&i| step(i)).fold(0.0, f64::max);
    assert!(
        during <= 1.5 * before + 2e-4,
        "legs stepped {during} m a tick during the bursts, {before} m before"
    );
    for &i in &invalid {
        assert_ne!(state(&r.commands[i].1), DaemonState::Fault);
    }
    assert_commands_within_limits(&r);
    assert_report_clean(&read_report(&report));
}

#[test]
fn a_new_daemon_starts_after_kill_9_and_the_platform_parked_in_between() {
    let prefix = unique_prefix("dkill");
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("platform.json");
    let mut platform = spawn(&["platform", "--report", report.to_str().unwrap()], &prefix);
    let first = spawn(&["serve", "--auto-engage"], &prefix);
    wait_for_daemon(&prefix);
    let _fm = spawn(&["flight-model", "--scenario", &demo_csv(), "--loop"], &prefix);
    assert!(wait_for_state(&prefix, DaemonState::Running, 20.0));
    std::thread::sleep(Duration::from_secs(1));
    let started = Instant::now();
    first.signal(libc::SIGKILL);
    drop(first);
    std::thread::sleep(Duration::from_millis(600));
    let killed_for = started.elapsed().as_secs_f64();
    let mut second = spawn(&["serve", "--auto-engage"], &prefix);
    wait_for_daemon(&prefix);
    assert!(wait_for_state(&prefix, DaemonState::Running, 20.0), "the new daemon engages");
    second.signal(libc::SIGTERM);
    assert_eq!(second.wait(20.0).unwrap().0.code(), Some(0));
    platform.signal(libc::SIGTERM);
    platform.wait(10.0).unwrap();
    let report = read_report(&report);
    assert!(
        report["watchdog_trips"].as_u64().unwrap() >= 1,
        "a trip while the daemon was dead: {report}"
    );
    assert!(report["daemon_restarts"].as_u64().unwrap() >= 1, "{report}");
    assert!(report["max_gap_s"].as_f64().unwrap() >= killed_for - 0.05, "{report}");
    assert_report_clean(&report);
}

#[test]
fn a_malformed_config_is_refused_at_start_with_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(common::config_path()).unwrap();
    let line = text.lines().position(|l| l.starts_with("stale_limit_s")).unwrap() + 1;
    let path = common::config_copy(dir.path(), None, &[("stale_limit_s = 0.05", "stale_limit_s = -1")]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hexcue"))
        .args(["serve", "--prefix", &unique_prefix("badcfg"), "--config"])
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("{}:{line}: loop.stale_limit_s: must be greater than 0", path.display())),
        "{err}"
    );

    // A broken tuning in the tuning directory is refused too, naming its file, line and key.
    let tunings = common::tunings_copy(dir.path());
    let broken = tunings.join("s3-f.toml");
    std::fs::write(
        &broken,
        std::fs::read_to_string(&broken).unwrap().replace("zeta_hp = 1.0", "zeta_hp = 0"),
    )
    .unwrap();
    let path = common::config_copy(dir.path(), Some(&tunings), &[]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hexcue"))
        .args(["serve", "--prefix", &unique_prefix("badtuning"), "--config"])
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "{}:9: surge.zeta_hp: a damping ratio must be greater than 0",
            broken.display()
        )),
        "{err}"
    );
}
