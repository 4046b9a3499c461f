//! The live source: one thread subscribes to `PREFIX/aircraft`, `actuators` and `telemetry`,
//! builds the rows, keeps the last seconds for browsers that connect later, and hands a batch to
//! every connected browser about 60 times a second. Another thread owns the control client: it
//! forwards the page's requests to the daemon one at a time and asks for its status (the tuning
//! list) once a second.
//!
//! The monitor is a process of its own: the daemon only ever copies its samples into one more
//! subscriber queue (iceoryx2 overwrites the oldest sample of a full queue; it never waits for a
//! reader), so nothing the monitor or a browser does can slow the loop.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::json;
use tokio::sync::{broadcast, oneshot};

use super::rows::{row_json, telemetry_json, CommandRow, RowBuilder};
use crate::commands::ctl::{tunings_of, ControlClient};
use crate::error::Error;
use crate::runtime::protocol::{command, read_str, ActuatorCommand, DaemonState, Telemetry};
use crate::runtime::transport;

/// Seconds of history a browser gets when it connects.
pub const HISTORY_S: f64 = 20.0;
/// How often a batch goes to the browsers: 60 a second, so the page can draw 30 frames a second
/// or more with new data in each.
pub const BATCH_PERIOD: Duration = Duration::from_micros(16_667);

/// What the browsers and the HTTP API read of the live streams.
#[derive(Debug, Default)]
pub struct LiveState {
    pub commands: VecDeque<CommandRow>,
    pub telemetry: VecDeque<serde_json::Value>,
    pub last_command: Option<ActuatorCommand>,
    pub last_telemetry: Option<Telemetry>,
    /// The daemon's latest answer to a status request, as JSON (tunings, next tuning).
    pub daemon: Option<serde_json::Value>,
}

impl LiveState {
    /// The contract's `GET /api/status`.
    pub fn status_json(&self) -> serde_json::Value {
        let c = self.last_command.as_ref();
        let t = self.last_telemetry.as_ref();
        json!({
            "state": c.map(|c| c.state).or(t.map(|t| t.state)),
            "state_name": c.map(|c| c.state).and_then(DaemonState::from_u32).map(|s| s.name()),
            "tuning": c.map(|c| read_str(&c.tuning).to_string()),
            "tick_count": t.map_or(0, |t| t.tick_count),
            "overruns": t.map_or(0, |t| t.overruns),
            "status_flags": c.map_or(0, |c| c.status_flags),
            "next_tuning": self.daemon.as_ref().map(|d| d["next_tuning"].clone()),
            "daemon_answers": self.daemon.is_some(),
        })
    }

    /// The backlog for a browser that connects now.
    pub fn backlog_json(&self) -> serde_json::Value {
        json!({
            "type": "data",
            "commands": self.commands.iter().map(row_json).collect::<Vec<_>>(),
            "telemetry": self.telemetry.iter().cloned().collect::<Vec<_>>(),
        })
    }
}

/// A control request from the page, and where its answer goes.
pub struct ControlJob {
    pub command: u32,
    pub tuning: String,
    pub reply: oneshot::Sender<serde_json::Value>,
}

/// The live source's handles.
pub struct Live {
    pub state: Arc<Mutex<LiveState>>,
    pub batches: broadcast::Sender<Arc<str>>,
    pub control: mpsc::Sender<ControlJob>,
}

/// Start the subscriber and control threads on `prefix`; they stop when `stop` is set.
pub fn start(prefix: &str, period_s: f64, stop: Arc<AtomicBool>) -> Result<Live, Error> {
    let state = Arc::new(Mutex::new(LiveState::default()));
    let (batches, _) = broadcast::channel::<Arc<str>>(256);
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), Error>>();
    {
        let (state, batches, prefix, stop) = (state.clone(), batches.clone(), prefix.to_string(), stop.clone());
        std::thread::Builder::new()
            .name("hexcue-monitor-subscriber".into())
            .spawn(move || subscribe(&prefix, period_s, &state, &batches, &stop, ready_tx))
            .map_err(|e| Error::runtime(format!("cannot start the monitor's subscriber thread: {e}")))?;
    }
    ready_rx
        .recv()
        .map_err(|_| Error::runtime("the monitor's subscriber thread stopped"))??;
    let (control, jobs) = mpsc::channel::<ControlJob>();
    {
        let (state, batches, prefix) = (state.clone(), batches.clone(), prefix.to_string());
        std::thread::Builder::new()
            .name("hexcue-monitor-control".into())
            .spawn(move || serve_control(&prefix, &state, &batches, jobs, &stop))
            .map_err(|e| Error::runtime(format!("cannot start the monitor's control thread: {e}")))?;
    }
    Ok(Live { state, batches, control })
}

fn subscribe(
    prefix: &str,
    period_s: f64,
    state: &Mutex<LiveState>,
    batches: &broadcast::Sender<Arc<str>>,
    stop: &AtomicBool,
    ready: mpsc::Sender<Result<(), Error>>,
) {
    let ports = (|| -> Result<_, Error> {
        let node = transport::node("hexcue-monitor")?;
        let aircraft = transport::HealingSubscriber::new(transport::aircraft(&node, prefix)?)?;
        let actuators = transport::HealingSubscriber::new(transport::actuators(&node, prefix)?)?;
        let telemetry = transport::HealingSubscriber::new(transport::telemetry(&node, prefix)?)?;
        Ok((node, aircraft, actuators, telemetry))
    })();
    let (_node, mut aircraft, mut actuators, mut telemetry) = match ports {
        Ok(p) => {
            let _ = ready.send(Ok(()));
            p
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    let mut rows = RowBuilder::new(period_s);
    let mut pending_commands: Vec<ActuatorCommand> = Vec::with_capacity(64);
    let mut batch_commands: Vec<serde_json::Value> = Vec::new();
    let mut batch_telemetry: Vec<serde_json::Value> = Vec::new();
    let mut last_batch = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        // Commands first, then the aircraft: a command is published after the sample it was
        // computed from, so that sample is in hand before its command is turned into a row.
        pending_commands.clear();
        while let Ok(Some(s)) = actuators.get().receive() {
            pending_commands.push(*s.payload());
        }
        while let Ok(Some(s)) = aircraft.get().receive() {
            rows.aircraft(s.payload());
        }
        let mut new_telemetry = Vec::new();
        while let Ok(Some(s)) = telemetry.get().receive() {
            new_telemetry.push(*s.payload());
        }
        if !pending_commands.is_empty() || !new_telemetry.is_empty() {
            let mut st = state.lock().unwrap_or_else(|e| e.into_inner());
            for c in &pending_commands {
                let row = rows.command(c);
                batch_commands.push(row_json(&row));
                st.commands.push_back(row);
                st.last_command = Some(*c);
            }
            for t in &new_telemetry {
                let j = telemetry_json(t);
                batch_telemetry.push(j.clone());
                st.telemetry.push_back(j);
                st.last_telemetry = Some(*t);
            }
            // The last seconds only; a daemon that restarted (its clock back near 0) starts afresh.
            let stale = |t: f64, newest: f64| t < newest - HISTORY_S || t > newest;
            let newest = st.commands.back().map_or(0.0, |r| r[1]);
            while st.commands.front().is_some_and(|r| stale(r[1], newest)) {
                st.commands.pop_front();
            }
            let newest = st.telemetry.back().and_then(|t| t["t_s"].as_f64()).unwrap_or(0.0);
            while st
                .telemetry
                .front()
                .is_some_and(|t| stale(t["t_s"].as_f64().unwrap_or(0.0), newest))
            {
                st.telemetry.pop_front();
            }
        }
        if last_batch.elapsed() >= BATCH_PERIOD && (!batch_commands.is_empty() || !batch_telemetry.is_empty()) {
            last_batch = Instant::now();
            let message = json!({
                "type": "data",
                "commands": std::mem::take(&mut batch_commands),
                "telemetry": std::mem::take(&mut batch_telemetry),
            });
            // No browser connected is not an error.
            let _ = batches.send(Arc::from(message.to_string()));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn serve_control(
    prefix: &str,
    state: &Mutex<LiveState>,
    batches: &broadcast::Sender<Arc<str>>,
    jobs: mpsc::Receiver<ControlJob>,
    stop: &AtomicBool,
) {
    let mut client = ControlClient::connect(prefix).ok();
    let mut last_status = Instant::now() - Duration::from_secs(10);
    while !stop.load(Ordering::Relaxed) {
        match jobs.recv_timeout(Duration::from_millis(200)) {
            Ok(job) => {
                let answer = match client.as_mut() {
                    None => json!({"accepted": false, "reason": "the monitor could not open the control service"}),
                    Some(c) => match c.request(job.command, &job.tuning, Duration::from_secs(2)) {
                        Ok(r) => {
                            let j = crate::commands::ctl::response_json(&r);
                            json!({
                                "accepted": r.accepted == 1,
                                "reason": read_str(&r.message),
                                "state": j["state"],
                                "tuning": j["tuning"],
                                "next_tuning": j["next_tuning"],
                            })
                        }
                        Err(e) => json!({"accepted": false, "reason": e.to_string()}),
                    },
                };
                let _ = job.reply.send(answer);
                // The answer may have changed the tuning or the state: refresh the status now.
                last_status = Instant::now() - Duration::from_secs(10);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => return,
        }
        if last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            if client.is_none() {
                client = ControlClient::connect(prefix).ok();
            }
            let daemon = client
                .as_mut()
                .and_then(|c| c.request(command::STATUS, "", Duration::from_millis(500)).ok())
                .map(|r| {
                    let j = crate::commands::ctl::response_json(&r);
                    json!({"tunings": tunings_of(&r), "state": j["state"], "tuning": j["tuning"], "next_tuning": j["next_tuning"]})
                });
            let message = json!({"type": "daemon", "daemon": daemon});
            state.lock().unwrap_or_else(|e| e.into_inner()).daemon = daemon;
            let _ = batches.send(Arc::from(message.to_string()));
        }
    }
}

/// The commands the page may send, by name.
pub fn command_of(name: &str) -> Option<u32> {
    match name {
        "engage" => Some(command::ENGAGE),
        "park" => Some(command::PARK),
        "tuning" => Some(command::SET_TUNING),
        "estop" => Some(command::ESTOP),
        "reset" => Some(command::RESET),
        _ => None,
    }
}
