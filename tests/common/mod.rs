//! Helpers shared by the integration tests: the shipped config and tunings, and synthetic flights.
#![allow(dead_code)]

use std::path::PathBuf;

use hexcue::algo::constants::GRAVITY_MPS2;
use hexcue::config::scenario::{Scenario, ScenarioRow};
use hexcue::config::tuning::Tuning;
use hexcue::config::Config;
use nalgebra::Vector3;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn config() -> Config {
    Config::load(&root().join("config/hexcue.toml")).expect("the shipped config loads")
}

pub fn geometry() -> hexcue::algo::platform::geometry::Geometry {
    hexcue::config::geometry::load(&config().geometry).expect("the shipped geometry loads")
}

pub fn tuning(name: &str, overrides: &[&str]) -> Tuning {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Tuning::load(name, &config().tuning_dir, &o).unwrap_or_else(|e| panic!("tuning {name}: {e}"))
}

/// Every tuning the repository ships, by stem.
pub fn shipped_tunings() -> Vec<String> {
    stems("config/tunings", "toml")
}

/// Every scenario the repository ships, by stem.
pub fn shipped_scenarios() -> Vec<String> {
    stems("scenarios", "csv")
}

/// The stems of the files of the repository's `dir` ending `.ext`, sorted.
fn stems(dir: &str, ext: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join(dir))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A replay summary's `max_abs` as the docs' tables print it: "x, y, z (m) | roll, pitch, yaw
/// (deg)".
pub fn excursion_cells(summary: &serde_json::Value) -> String {
    let m = &summary["max_abs"];
    let f = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
    format!(
        "{:.3}, {:.3}, {:.3} | {:.1}, {:.1}, {:.1}",
        f("x_m"),
        f("y_m"),
        f("z_m"),
        f("roll_deg"),
        f("pitch_deg"),
        f("yaw_deg")
    )
}

/// Level flight: f = (0, 0, -g), no rates.
pub fn level() -> (Vector3<f64>, Vector3<f64>) {
    (Vector3::new(0.0, 0.0, -GRAVITY_MPS2), Vector3::zeros())
}

/// A scenario from a function of time, at 180 Hz.
pub fn synthetic(name: &str, seconds: f64, f: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>)) -> Scenario {
    let dt = hexcue::algo::constants::TICK_DT_S;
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

/// A prefix no other test or process uses.
pub fn unique_prefix(tag: &str) -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    format!("hexcue-test-{tag}-{}-{}", std::process::id(), N.fetch_add(1, Ordering::SeqCst))
}

/// The shipped config file.
pub fn config_path() -> PathBuf {
    root().join("config/hexcue.toml")
}

/// A hexcue subcommand with the shipped config and `prefix`, as a process that is stopped when
/// dropped.
pub fn spawn(args: &[&str], prefix: &str) -> Child {
    spawn_with(args, prefix, &config_path())
}

/// A hexcue subcommand with `config` and `prefix`; stdout and stderr are captured.
pub fn spawn_with(args: &[&str], prefix: &str, config: &std::path::Path) -> Child {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_hexcue"));
    c.args(args).arg("--config").arg(config).arg("--prefix").arg(prefix);
    c.stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    Child(Some(c.spawn().expect("hexcue starts")))
}

/// A copy of the shipped config in `dir`, with absolute paths, `tuning_dir` (default: the shipped
/// one) and each (from, to) text replacement applied; its path.
pub fn config_copy(dir: &std::path::Path, tuning_dir: Option<&std::path::Path>, edits: &[(&str, &str)]) -> PathBuf {
    let tunings = tuning_dir.map_or_else(|| root().join("config/tunings"), |p| p.to_path_buf());
    let mut text = std::fs::read_to_string(config_path())
        .unwrap()
        .replace("tuning_dir = \"tunings\"", &format!("tuning_dir = \"{}\"", tunings.display()))
        .replace(
            "geometry = \"geometry.toml\"",
            &format!("geometry = \"{}\"", root().join("config/geometry.toml").display()),
        );
    for (from, to) in edits {
        assert!(text.contains(from), "the shipped config has no `{from}`");
        text = text.replacen(from, to, 1);
    }
    let path = dir.join("hexcue.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// A copy of the shipped tunings in `dir/tunings`; its path.
pub fn tunings_copy(dir: &std::path::Path) -> PathBuf {
    let tunings = dir.join("tunings");
    std::fs::create_dir_all(&tunings).unwrap();
    for e in std::fs::read_dir(root().join("config/tunings")).unwrap().flatten() {
        std::fs::copy(e.path(), tunings.join(e.file_name())).unwrap();
    }
    tunings
}

/// A child process killed when dropped, so a failing test leaves nothing running.
pub struct Child(pub Option<std::process::Child>);

impl Child {
    pub fn pid(&self) -> i32 {
        self.0.as_ref().unwrap().id() as i32
    }

    pub fn signal(&self, sig: i32) {
        unsafe { libc::kill(self.pid(), sig) };
    }

    /// Wait for the exit, at most `secs`; the status, and stdout and stderr.
    pub fn wait(&mut self, secs: f64) -> Option<(std::process::ExitStatus, String, String)> {
        let start = std::time::Instant::now();
        let child = self.0.as_mut()?;
        while start.elapsed().as_secs_f64() < secs {
            if let Ok(Some(_)) = child.try_wait() {
                let out = self.0.take().unwrap().wait_with_output().ok()?;
                return Some((
                    out.status,
                    String::from_utf8_lossy(&out.stdout).into_owned(),
                    String::from_utf8_lossy(&out.stderr).into_owned(),
                ));
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        None
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Wait until the daemon on `prefix` answers.
pub fn wait_for_daemon(prefix: &str) {
    hexcue::commands::demo::wait_for_daemon(prefix, std::time::Duration::from_secs(20)).expect("the daemon answers");
}

/// Everything one test process saw on a prefix, with CLOCK_MONOTONIC receive times.
#[derive(Default)]
pub struct Recording {
    pub commands: Vec<(u64, hexcue::runtime::protocol::ActuatorCommand)>,
    pub aircraft: Vec<(u64, hexcue::runtime::protocol::AircraftState)>,
    pub telemetry: Vec<(u64, hexcue::runtime::protocol::Telemetry)>,
}

/// Record `prefix` on a thread until the returned flag is set; join for the recording.
pub fn record(prefix: &str) -> (std::sync::Arc<std::sync::atomic::AtomicBool>, std::thread::JoinHandle<Recording>) {
    use hexcue::runtime::transport;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let handle = {
        let (stop, prefix) = (stop.clone(), prefix.to_string());
        std::thread::spawn(move || {
            let node = transport::node("hexcue-test-recorder").unwrap();
            let cmds = transport::subscriber(&transport::actuators(&node, &prefix).unwrap()).unwrap();
            let air = transport::subscriber(&transport::aircraft(&node, &prefix).unwrap()).unwrap();
            let tel = transport::subscriber(&transport::telemetry(&node, &prefix).unwrap()).unwrap();
            ready_tx.send(()).unwrap();
            let mut r = Recording::default();
            while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                let now = hexcue::runtime::rt::now_ns();
                while let Ok(Some(s)) = cmds.receive() {
                    r.commands.push((now, *s.payload()));
                }
                while let Ok(Some(s)) = air.receive() {
                    r.aircraft.push((now, *s.payload()));
                }
                while let Ok(Some(s)) = tel.receive() {
                    r.telemetry.push((now, *s.payload()));
                }
                std::thread::sleep(std::time::Duration::from_micros(500));
            }
            r
        })
    };
    ready_rx.recv().unwrap();
    (stop, handle)
}

pub fn stop_recording(h: (std::sync::Arc<std::sync::atomic::AtomicBool>, std::thread::JoinHandle<Recording>)) -> Recording {
    h.0.store(true, std::sync::atomic::Ordering::SeqCst);
    h.1.join().unwrap()
}

/// The release binary as `cargo build --release` makes it, with no dev-only feature: built here
/// if it is not there yet (CI builds it first). Tests of what a user installs run this one.
pub fn release_binary() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let status = std::process::Command::new(env!("CARGO"))
                .args(["build", "--release", "--quiet", "--bin", "hexcue", "--manifest-path"])
                .arg(root().join("Cargo.toml"))
                .status()
                .expect("cargo runs");
            assert!(status.success(), "cargo build --release failed");
            let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root().join("target"), PathBuf::from);
            target.join("release/hexcue")
        })
        .clone()
}

/// Write a scenario CSV (the contract's columns) from rows of (t, f, w, alpha_deg).
pub fn write_scenario(path: &std::path::Path, rows: &[(f64, [f64; 3], [f64; 3], f64)]) {
    let mut text = String::from("t_s,fx_mps2,fy_mps2,fz_mps2,p_radps,q_radps,r_radps,alpha_deg,flap_deg\n");
    for (t, f, w, a) in rows {
        text += &format!("{t:.6},{},{},{},{},{},{},{a},0\n", f[0], f[1], f[2], w[0], w[1], w[2]);
    }
    std::fs::write(path, text).unwrap();
}
