//! Runtime control: bumpless switching between every pair of F, Omega, C and N, refusals that
//! change nothing, and a storm of requests that the loop does not feel.

use crate::common;

use std::time::{Duration, Instant};

use common::{record, spawn_with, stop_recording, unique_prefix, wait_for_daemon};
use hexcue::commands::ctl::ControlClient;
use hexcue::runtime::protocol::{read_str, status_flags, DaemonState};

const DT: f64 = 1.0 / 180.0;

/// A config like the shipped one with a 1 s blend, starting on s1-f.
fn test_config(dir: &std::path::Path, tuning_dir: &std::path::Path) -> std::path::PathBuf {
    common::config_copy(
        dir,
        Some(tuning_dir),
        &[
            ("transition_time_s = 2.0", "transition_time_s = 1.0"),
            ("default_tuning = \"s1-c\"", "default_tuning = \"s1-f\""),
        ],
    )
}

fn wait_running(client: &mut ControlClient) {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(20) {
        if client.status().unwrap().state == DaemonState::Running as u32 {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("the daemon never ran");
}

/// Ask for a switch until it is accepted (a request during a blend is refused, by design).
fn switch(client: &mut ControlClient, name: &str) {
    let start = Instant::now();
    loop {
        let r = client.set_tuning(name).unwrap();
        if r.accepted == 1 {
            return;
        }
        assert!(read_str(&r.message).contains("transition"), "{name}: {}", read_str(&r.message));
        assert!(start.elapsed() < Duration::from_secs(10));
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn switching_between_every_pair_of_f_omega_c_and_n_is_bumpless() {
    let dir = tempfile::tempdir().unwrap();
    let config = test_config(dir.path(), &common::root().join("config/tunings"));
    let prefix = unique_prefix("switch");
    let report = dir.path().join("platform.json");
    let daemon_report = dir.path().join("daemon.json");
    let rec = record(&prefix);
    let mut platform = spawn_with(&["platform", "--report", report.to_str().unwrap()], &prefix, &config);
    let mut daemon = spawn_with(
        &["serve", "--auto-engage", "--report", daemon_report.to_str().unwrap()],
        &prefix,
        &config,
    );
    wait_for_daemon(&prefix);
    // A steady input: the coordinated 30 deg turn, looped.
    let turn = common::root().join("scenarios/coordinated-turn.csv");
    let _fm = spawn_with(&["flight-model", "--loop", "--scenario", turn.to_str().unwrap()], &prefix, &config);
    let mut client = ControlClient::connect(&prefix).unwrap();
    wait_running(&mut client);
    std::thread::sleep(Duration::from_secs(2));

    // An Eulerian circuit of the complete directed graph on F, Omega, C, N: every ordered pair
    // once; then to the MPC (`ctl tuning mpc`) and from it.
    let path = [
        "s1-f", "s1-omega", "s1-c", "n", "s1-f", "s1-c", "s1-omega", "n", "s1-omega", "s1-f", "n", "s1-c", "s1-f", "mpc", "s1-c",
    ];
    let mut pairs = std::collections::BTreeSet::new();
    for w in path.windows(2) {
        pairs.insert((w[0], w[1]));
        if w[0] == "mpc" {
            // A second of the MPC on its own before leaving it.
            std::thread::sleep(Duration::from_secs(1));
        }
        switch(&mut client, w[1]);
        // Wait for the blend to end, then check status names the new tuning.
        let start = Instant::now();
        loop {
            let r = client.status().unwrap();
            if r.next_tuning[0] == 0 && read_str(&r.tuning) == w[1] {
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(5), "switch to {} did not finish", w[1]);
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    assert_eq!(pairs.len(), 14);
    std::thread::sleep(Duration::from_millis(200));
    daemon.signal(libc::SIGTERM);
    assert_eq!(daemon.wait(20.0).unwrap().0.code(), Some(0));
    platform.signal(libc::SIGTERM);
    platform.wait(10.0).unwrap();
    let r = stop_recording(rec);

    // The tuning named by the commands changes exactly at the end of each blend, and the
    // transition flag is set only during the blends: 1 s each.
    let running: Vec<_> = r
        .commands
        .iter()
        .map(|(_, c)| c)
        .filter(|c| c.state == DaemonState::Running as u32)
        .collect();
    // Blends are measured in ticks of time, by sequence number: a tick skipped after an overrun
    // is not published but is part of the blend.
    let mut names = vec![read_str(&running[0].tuning).to_string()];
    let mut blend_start: Option<u64> = None;
    let mut blends = Vec::new();
    for w in running.windows(2) {
        let (a, b) = (w[0], w[1]);
        let flagged = a.status_flags & status_flags::TUNING_TRANSITION != 0;
        if flagged && blend_start.is_none() {
            blend_start = Some(a.seq);
        }
        if read_str(&a.tuning) != read_str(&b.tuning) {
            assert!(flagged, "the tuning changed outside a blend at command {}", b.seq);
            assert_eq!(
                b.status_flags & status_flags::TUNING_TRANSITION,
                0,
                "the flag outlived the blend at {}",
                b.seq
            );
            names.push(read_str(&b.tuning).to_string());
            blends.push(b.seq - blend_start.take().expect("a blend started"));
        } else if !flagged && b.status_flags & status_flags::TUNING_TRANSITION == 0 {
            assert!(blend_start.is_none(), "a blend stopped without a switch at {}", b.seq);
        }
    }
    assert_eq!(
        names,
        path.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        "the commands name every tuning in turn"
    );
    for b in &blends {
        assert!((*b as f64 * DT - 1.0).abs() <= 3.0 * DT, "a blend lasted {b} ticks");
    }
    // Commanded legs within the speed and acceleration limits throughout.
    let g = common::geometry();
    let cmds: Vec<_> = r.commands.iter().map(|(_, c)| c).collect();
    for w in cmds.windows(3) {
        if w[1].seq == w[0].seq + 1 && w[2].seq == w[1].seq + 1 {
            for i in 0..6 {
                let v1 = (w[1].length_m[i] - w[0].length_m[i]) / DT;
                let v2 = (w[2].length_m[i] - w[1].length_m[i]) / DT;
                assert!(v2.abs() <= g.max_speed_mps * 1.000001, "leg speed {v2}");
                assert!(
                    ((v2 - v1) / DT).abs() <= g.max_accel_mps2 * 1.0001 + 1e-6,
                    "leg acceleration {}",
                    (v2 - v1) / DT
                );
            }
        }
    }
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    for key in [
        "commands_outside_limits",
        "nonfinite_commands",
        "speed_breaches",
        "accel_breaches",
        "missing_seq",
    ] {
        assert_eq!(report[key], 0, "{key}: {report}");
    }
    // The MPC solved while it ran: its solves are in the telemetry and the daemon's report (a
    // tick whose solve missed the budget is flagged bit 64 and counted; how many depends on the
    // machine, so it is shown, not asserted).
    let on_mpc: Vec<_> = running.iter().filter(|c| read_str(&c.tuning) == "mpc").collect();
    assert!(!on_mpc.is_empty(), "commands named mpc");
    let fell_back = on_mpc.iter().filter(|c| c.status_flags & status_flags::MPC_FALLBACK != 0).count();
    eprintln!("mpc: {} commands, {fell_back} from the fallback", on_mpc.len());
    let solved = r.telemetry.iter().map(|(_, t)| t.mpc_solve.max_ns).max().unwrap_or(0);
    assert!(solved > 0, "the telemetry's mpc_solve saw a solve");
    let daemon_report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&daemon_report).unwrap()).unwrap();
    assert!(
        daemon_report["mpc_solve_us"]["count"].as_u64().unwrap_or(0) > 0,
        "the daemon's report counts the MPC's solves: {}",
        daemon_report["mpc_solve_us"]
    );
}

#[test]
fn refusals_name_their_reason_and_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let tunings = common::tunings_copy(dir.path());
    let config = test_config(dir.path(), &tunings);
    let prefix = unique_prefix("refuse");
    let rec = record(&prefix);
    let mut daemon = spawn_with(&["serve", "--auto-engage"], &prefix, &config);
    wait_for_daemon(&prefix);
    let turn = common::root().join("scenarios/coordinated-turn.csv");
    let _fm = spawn_with(&["flight-model", "--loop", "--scenario", turn.to_str().unwrap()], &prefix, &config);
    let mut client = ControlClient::connect(&prefix).unwrap();
    wait_running(&mut client);

    let before = client.status().unwrap();
    let r = client.set_tuning("no-such-tuning").unwrap();
    assert_eq!(r.accepted, 0);
    assert!(
        read_str(&r.message).contains("unknown tuning \"no-such-tuning\""),
        "{}",
        read_str(&r.message)
    );
    assert_eq!(read_str(&r.tuning), read_str(&before.tuning));

    // A directory with one broken file is refused whole, naming file, line and key.
    let broken = tunings.join("s2-c.toml");
    std::fs::write(
        &broken,
        std::fs::read_to_string(&broken)
            .unwrap()
            .replace("omega_hp = 4.0", "omega_hp = -4.0"),
    )
    .unwrap();
    std::fs::write(tunings.join("new-tuning.toml"), "algorithm = \"none\"\n").unwrap();
    let t0 = hexcue::runtime::rt::now_ns();
    let r = client.reload().unwrap();
    assert_eq!(r.accepted, 0);
    let msg = read_str(&r.message);
    assert!(
        msg.contains(&format!("{}:", broken.display())) && msg.contains("surge.omega_hp: a frequency must not be negative"),
        "{msg}"
    );
    // Nothing changed: the new file was not loaded with the broken one.
    let r = client.set_tuning("new-tuning").unwrap();
    assert_eq!(r.accepted, 0, "the refused reload must not have loaded new-tuning");
    // The CLI says so too, and exits non-zero.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hexcue"))
        .args(["ctl", "--json", "--prefix", &prefix, "--config"])
        .arg(&config)
        .arg("reload")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let json: serde_json::Value = serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap();
    assert_eq!(json["accepted"], false);
    assert_eq!(json["tuning"], read_str(&before.tuning));
    std::thread::sleep(Duration::from_millis(300));
    let after = client.status().unwrap();
    assert_eq!(read_str(&after.tuning), read_str(&before.tuning));
    assert_eq!(after.next_tuning[0], 0);
    daemon.signal(libc::SIGTERM);
    assert_eq!(daemon.wait(20.0).unwrap().0.code(), Some(0));
    let rec = stop_recording(rec);
    // The motion did not change: no transition flag and one tuning name after the refusals.
    for (t, c) in &rec.commands {
        if *t > t0 {
            assert_eq!(c.status_flags & status_flags::TUNING_TRANSITION, 0);
            assert_eq!(read_str(&c.tuning), read_str(&before.tuning));
        }
    }
}

#[test]
fn a_storm_of_control_requests_does_not_disturb_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    let config = test_config(dir.path(), &common::root().join("config/tunings"));
    let prefix = unique_prefix("storm");
    let report = dir.path().join("platform.json");
    let mut platform = spawn_with(&["platform", "--report", report.to_str().unwrap()], &prefix, &config);
    let mut daemon = spawn_with(&["serve", "--auto-engage"], &prefix, &config);
    wait_for_daemon(&prefix);
    let turn = common::root().join("scenarios/coordinated-turn.csv");
    let _fm = spawn_with(&["flight-model", "--loop", "--scenario", turn.to_str().unwrap()], &prefix, &config);
    let mut client = ControlClient::connect(&prefix).unwrap();
    wait_running(&mut client);

    // Two clients, as fast as they can, for 4 s: status, and engage (already running: answered by
    // the loop itself within a tick), interleaved with refused switches.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let workers: Vec<_> = (0..2)
        .map(|w| {
            let (prefix, stop) = (prefix.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut c = ControlClient::connect(&prefix).unwrap();
                let mut n = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    let r = match (w, n % 10) {
                        (1, 0) => c.engage(),
                        (1, 5) => c.set_tuning("no-such-tuning"),
                        _ => c.status(),
                    };
                    r.unwrap();
                    n += 1;
                }
                n
            })
        })
        .collect();
    std::thread::sleep(Duration::from_secs(4));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let requests: u64 = workers.into_iter().map(|w| w.join().unwrap()).sum();
    // Every request was answered (each worker unwraps its responses); how many there were is a
    // figure of the machine, not a verdict (docs/performance.md has the rates measured).
    assert!(requests > 0);
    eprintln!("{requests} control requests in 4 s");
    let status = client.status().unwrap();
    assert_eq!(status.state, DaemonState::Running as u32);
    daemon.signal(libc::SIGTERM);
    assert_eq!(daemon.wait(20.0).unwrap().0.code(), Some(0));
    platform.signal(libc::SIGTERM);
    platform.wait(10.0).unwrap();
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    // Nothing was lost: every sequence number arrived, or was skipped and flagged after an
    // overrun (whatever the machine's load made of the loop's timing).
    assert_eq!(report["missing_seq"], 0, "a command was dropped: {report}");
    assert_eq!(report["commands_outside_limits"], 0, "{report}");
}
