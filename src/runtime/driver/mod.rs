//! Platform drivers: what turns actuator commands into moving legs.
//!
//! Like ros2_control's hardware interface, the process around a driver never knows which hardware
//! it feeds: [`PlatformDriver`] is the interface (write a command, read feedback where the
//! hardware has it, report faults), and [`run`] is the one driver process written over it:
//! subscribe to `PREFIX/actuators`, check every command against the geometry, pass it on, watch
//! for silence (100 ms: the legs are parked), honour the e-stop, park on SIGTERM, and report.
//! The software stand-in ([`standin`]) is its first implementation, the UDP and serial drivers
//! the others.
//!
//! Parking is the process's job, not the hardware's: from the last commanded lengths and speeds,
//! a [`Limiter`] at the command period drives the legs to the park pose within their speed and
//! acceleration limits, so every value any driver is handed is inside the limits. The same
//! limiter brings the legs back onto the daemon's commands when they resume after a watchdog
//! park (a daemon that was only late, or restarted elsewhere): the legs never jump to them.
//!
//! The process wakes on the daemon's publish (`PREFIX/actuators-event`, notified by the daemon's
//! wire thread after each command), so a command reaches the hardware within microseconds; it
//! also wakes every millisecond to poll the hardware's feedback and run its timers.
//!
//! A hardware fault (non-zero fault bits in the feedback) latches the e-stop at once in the
//! driver (it parks) and, through the `on_fault` hook of [`run`], in the daemon.

pub mod anticipate;
pub mod latency;
pub mod serial;
pub mod serial_format;
pub mod standin;
pub mod udp;
pub mod udp_packet;

use std::sync::atomic::{AtomicBool, Ordering};

use serde_json::json;
use tracing::{info, warn};

use crate::algo::frames::Pose;
use crate::algo::platform::geometry::{Geometry, LEGS};
use crate::algo::platform::kinematics::{forward_kinematics, leg_lengths};
use crate::algo::platform::limiter::Limiter;
use crate::chain::core::park_pose;
use crate::error::Error;
use crate::runtime::protocol::{driver_mode, status_flags, ActuatorCommand, DaemonState, DriverFeedback};
use crate::runtime::{rt, transport};

/// How long without a command before the driver parks the legs (contract: 100 ms).
pub const WATCHDOG_S: f64 = 0.1;

/// What the hardware said back about the legs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// The command the hardware last applied (its `seq`), if it says.
    pub echo_seq: Option<u64>,
    /// The legs' measured lengths, m.
    pub actual_length_m: [f64; LEGS],
    /// The hardware's fault bits; non-zero latches the e-stop.
    pub fault_bits: u32,
}

/// Where a driver's device can put the legs: the lengths its values can stand for. The process
/// refuses to start when the geometry's legs do not fit in it ([`DeviceStroke::check`], exit 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceStroke {
    pub min_m: f64,
    pub max_m: f64,
}

impl DeviceStroke {
    /// Refuse a stroke that cannot represent every leg length the geometry allows.
    pub fn check(&self, g: &Geometry) -> Result<(), String> {
        let range = serial_format::DeviceRange::new(32, self.min_m, self.max_m).map_err(|e| e.to_string())?;
        serial_format::check_representable(g.leg_min_m, g.leg_max_m, &range).map_err(|e| e.to_string())
    }

    /// `MIN..MAX` in metres, as `--stroke` takes it.
    pub fn parse(text: &str) -> Result<DeviceStroke, String> {
        let (a, b) = text
            .split_once("..")
            .ok_or_else(|| format!("--stroke {text:?}: expected MIN..MAX in metres"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| format!("--stroke {text:?}: {v:?} is not a number"))
        };
        let (min_m, max_m) = (parse(a)?, parse(b)?);
        if !(min_m.is_finite() && max_m.is_finite() && min_m < max_m) {
            return Err(format!("--stroke {text:?}: MIN must be below MAX, both finite"));
        }
        Ok(DeviceStroke { min_m, max_m })
    }
}

/// Why a driver could not do what it was asked.
#[derive(Debug)]
pub enum DriverError {
    /// The device, socket or port failed.
    Io(std::io::Error),
    /// Anything else, said in words.
    Other(String),
}

impl std::fmt::Display for DriverError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DriverError::Io(e) => write!(f, "{e}"),
            DriverError::Other(m) => write!(f, "{m}"),
        }
    }
}

impl From<std::io::Error> for DriverError {
    fn from(e: std::io::Error) -> Self {
        DriverError::Io(e)
    }
}

/// One platform's hardware, as the driver process sees it.
pub trait PlatformDriver {
    /// A short name for logs and the report (`standin`, `udp`, `serial`).
    fn name(&self) -> &'static str;

    /// Send one command: legs inside the geometry's limits (the process guarantees it), with the
    /// command's sequence number, time, speeds, state and flags. `parking` says the process
    /// synthesised it (watchdog, e-stop, shutdown) rather than the daemon.
    fn write(&mut self, command: &ActuatorCommand, parking: bool) -> Result<(), DriverError>;

    /// Poll the hardware: called every cycle of the process (about 1 kHz, and after every write);
    /// returns feedback when some arrived (called again at once while it returns some). `dt_s` is
    /// the time since the last poll.
    fn read(&mut self, dt_s: f64) -> Option<Feedback>;

    /// Called once after the legs were parked for shutdown, before the report (a serial
    /// controller's stop string goes out here).
    fn finish(&mut self) -> Result<(), DriverError> {
        Ok(())
    }

    /// Feedback packets refused so far (for `PREFIX/driver`; the report has them by reason).
    fn feedback_rejected(&self) -> u64 {
        0
    }

    /// What this driver adds to the report (packets sent, feedback rejected by reason, ...).
    fn report(&self) -> serde_json::Value {
        json!({})
    }
}

/// Options of the driver process.
#[derive(Debug, Clone)]
pub struct DriverOptions {
    pub prefix: String,
    /// The daemon's tick period: the period of the commands the process synthesises when it
    /// parks the legs itself.
    pub dt_s: f64,
    /// Stop after this many seconds (else at SIGINT or SIGTERM).
    pub seconds: Option<f64>,
    /// SCHED_FIFO priority of the process's thread (0: the normal scheduler). A driver is part
    /// of the real-time chain: at normal priority a busy machine can starve it past its own
    /// watchdog although the daemon published on time.
    pub realtime_priority: i32,
    /// Lock the process's memory.
    pub lock_memory: bool,
    /// Poll for the next command from this long before the daemon's publish is due until this
    /// long after, ns, instead of sleeping until the command's event wakes the thread (0: always
    /// sleep). Before: the driver's own timer wakes late by up to its wake-up; after: the
    /// daemon's wire thread publishes late by up to its own. See [`anticipate`] and
    /// `docs/drivers.md`.
    pub spin_ns: u64,
}

/// The drivers' default polling window on each side of the daemon's publish, µs: about the 99th
/// percentile of a thread's timer wake-up on the 2-vCPU machine of `docs/performance.md`
/// (2 x 100 µs a period: 3.6 % of a CPU at 180 Hz). A real-time host needs a tenth of it.
pub const DEFAULT_SPIN_US: u64 = 100;

/// The driver process's account of what it received and did (contract, "Driver report", and the
/// checks the soak relies on).
#[derive(Debug, Clone, Default)]
pub struct DriverStats {
    pub commands_received: u64,
    pub commands_written: u64,
    pub write_errors: u64,
    /// Sequence numbers that never arrived (a gap the daemon did not flag as a skipped tick).
    pub missing_seq: u64,
    /// Sequence numbers the daemon skipped after a deadline overrun (flagged, by contract).
    pub skipped_after_overrun: u64,
    pub daemon_restarts: u64,
    pub max_gap_s: f64,
    pub max_leg_speed_mps: f64,
    pub max_leg_accel_mps2: f64,
    pub speed_breaches: u64,
    pub accel_breaches: u64,
    /// Commands whose lengths were outside the geometry's limits (refused: never written).
    pub outside_limits: u64,
    /// Commands with a non-finite value (refused: never written).
    pub nonfinite: u64,
    pub watchdog_parks: u64,
    pub watchdog_trip_times_s: Vec<f64>,
    /// CLOCK_MONOTONIC of each watchdog trip, ns: comparable with other processes' clocks.
    pub watchdog_trip_monotonic_ns: Vec<u64>,
    /// Gap (s) each watchdog trip closed: time from the last command to the next one.
    pub watchdog_trip_gaps_s: Vec<f64>,
    /// CLOCK_MONOTONIC when each of those gaps began (the last command's arrival), ns: the trip
    /// itself fires later than 100 ms after it when the stand-in was not running either.
    pub watchdog_trip_gap_start_ns: Vec<u64>,
    /// For the same trips, the time between the daemon's publishing of those two commands, s:
    /// small when the daemon published on time and only the receiving was late.
    pub watchdog_trip_publish_gaps_s: Vec<f64>,
    /// The daemon's publish to this process's receive, ns.
    pub publish_to_receive: crate::runtime::latency::Latency,
    last_publish_ns: u64,
    pub estops: u64,
    pub states: [u64; 6],
    pub max_input_age_s: f64,
    pub feedback_received: u64,
    pub max_tracking_error_m: f64,
    pub hardware_faults: u64,
    pub last_fault_bits: u32,
    /// The fault bits of the latest feedback (0 once the hardware says no fault again).
    pub last_fault_bits_now: u32,
    /// The seq of the last command written when the first hardware fault arrived: the next
    /// packet after it already parks.
    pub hardware_fault_after_seq: Option<u64>,
    /// The legs' last measured lengths and the tracking error then (actual minus the last
    /// command written), m.
    pub last_actual_length_m: Option<[f64; LEGS]>,
    pub last_tracking_error_m: f64,
    /// Parks the process made on its own, by reason.
    pub estop_parks: u64,
    pub shutdown_parks: u64,
    /// Times the legs were brought back onto the daemon's commands after a watchdog park.
    pub rejoins: u64,
    /// Seconds from the start to the first command (a driver started before its daemon waits,
    /// its legs parked).
    pub first_command_after_s: Option<f64>,
    /// The last lengths written, and whether they were the park pose's at rest at the exit.
    pub last_written_length_m: [f64; LEGS],
    pub parked_at_exit: bool,
    last: Option<(u64, [f64; LEGS], Option<[f64; LEGS]>)>,
    last_rx_ns: Option<u64>,
    /// A watchdog trip waits for the command that closes its gap.
    trip_open: bool,
}

impl DriverStats {
    /// Account for one command received at `now_ns`; whether it may be written.
    fn receive(&mut self, c: &ActuatorCommand, g: &Geometry, dt: f64, now_ns: u64) -> bool {
        self.commands_received += 1;
        if let Some(s) = DaemonState::from_u32(c.state) {
            self.states[s as usize] += 1;
        }
        if c.input_age_s.is_finite() && c.input_age_s > self.max_input_age_s && c.state == DaemonState::Running as u32 {
            self.max_input_age_s = c.input_age_s;
        }
        if let Some(t) = self.last_rx_ns {
            let gap = now_ns.saturating_sub(t) as f64 * 1e-9;
            self.max_gap_s = self.max_gap_s.max(gap);
            if std::mem::take(&mut self.trip_open) {
                self.watchdog_trip_gaps_s.push(gap);
                self.watchdog_trip_gap_start_ns.push(t);
                let published = c.publish_monotonic_ns.saturating_sub(self.last_publish_ns) as f64 * 1e-9;
                self.watchdog_trip_publish_gaps_s
                    .push(if c.publish_monotonic_ns > 0 && self.last_publish_ns > 0 {
                        published
                    } else {
                        f64::NAN
                    });
            }
        }
        self.last_rx_ns = Some(now_ns);
        if c.publish_monotonic_ns > 0 {
            self.publish_to_receive.record(now_ns.saturating_sub(c.publish_monotonic_ns));
            self.last_publish_ns = c.publish_monotonic_ns;
        }
        let finite = c
            .length_m
            .iter()
            .chain(c.speed_mps.iter())
            .chain(c.pose.iter())
            .all(|v| v.is_finite());
        if !finite {
            self.nonfinite += 1;
            return false;
        }
        let tol = 1e-6;
        if c.length_m.iter().any(|&l| l < g.leg_min_m - tol || l > g.leg_max_m + tol) {
            self.outside_limits += 1;
            return false;
        }
        // Speed and acceleration of the commanded lengths themselves, tick to tick.
        match self.last {
            Some((seq, prev, prev_speed)) if c.seq > seq && c.seq - seq <= 20 => {
                let gap = c.seq - seq - 1;
                if c.status_flags & status_flags::DEADLINE_OVERRUN != 0 {
                    self.skipped_after_overrun += gap;
                } else {
                    self.missing_seq += gap;
                }
                let span = (c.seq - seq) as f64 * dt;
                let mut speed = [0.0; LEGS];
                for i in 0..LEGS {
                    speed[i] = (c.length_m[i] - prev[i]) / span;
                }
                let vmax = speed.iter().map(|v| v.abs()).fold(0.0, f64::max);
                self.max_leg_speed_mps = self.max_leg_speed_mps.max(vmax);
                if vmax > g.max_speed_mps * (1.0 + 1e-6) + tol {
                    self.speed_breaches += 1;
                }
                // Acceleration over two whole single ticks only: across a skipped tick the
                // commanded trajectory has a kink of the skip, not of the limiter.
                if let (Some(ps), 0) = (prev_speed, gap) {
                    let amax = (0..LEGS).map(|i| ((speed[i] - ps[i]) / span).abs()).fold(0.0, f64::max);
                    self.max_leg_accel_mps2 = self.max_leg_accel_mps2.max(amax);
                    if amax > g.max_accel_mps2 * (1.0 + 1e-6) + 1e-3 {
                        self.accel_breaches += 1;
                    }
                }
                self.last = Some((c.seq, c.length_m, (gap == 0).then_some(speed)));
            }
            Some((seq, _, _)) if c.seq <= seq => {
                // A new daemon counts from 1 again: start a new chain.
                self.daemon_restarts += 1;
                self.last = Some((c.seq, c.length_m, None));
            }
            _ => self.last = Some((c.seq, c.length_m, None)),
        }
        true
    }

    /// The report: the contract's driver report, and the checks of what arrived.
    pub fn to_json(&self, g: &Geometry, driver: &str, extra: serde_json::Value) -> serde_json::Value {
        let states: serde_json::Map<String, serde_json::Value> = DaemonState::ALL
            .iter()
            .zip(self.states)
            .map(|(s, c)| (s.name().to_string(), json!(c)))
            .collect();
        let mut r = json!({
            "driver": driver,
            "commands_received": self.commands_received,
            "packets_sent": self.commands_written,
            "feedback": {"received": self.feedback_received, "rejected": 0},
            "last_fault_bits": self.last_fault_bits,
            "last_actual_length_m": self.last_actual_length_m,
            "last_tracking_error_m": self.last_tracking_error_m,
            "parks": {"watchdog": self.watchdog_parks, "estop": self.estop_parks, "shutdown": self.shutdown_parks},
            "rejoins": self.rejoins,
            "hardware_fault_after_seq": self.hardware_fault_after_seq,
            "first_command_after_s": self.first_command_after_s,
            "last_written_length_m": self.last_written_length_m,
            "parked_at_exit": self.parked_at_exit,
            "watchdog_parks": self.watchdog_parks,
            "estops": self.estops,
            "max_tracking_error_m": self.max_tracking_error_m,
            "write_errors": self.write_errors,
            "hardware_faults": self.hardware_faults,
            "commands": self.commands_received,
            "missing_seq": self.missing_seq,
            "skipped_after_overrun": self.skipped_after_overrun,
            "daemon_restarts": self.daemon_restarts,
            "max_gap_s": self.max_gap_s,
            "max_leg_speed_mps": self.max_leg_speed_mps,
            "max_leg_accel_mps2": self.max_leg_accel_mps2,
            "speed_breaches": self.speed_breaches,
            "accel_breaches": self.accel_breaches,
            "commands_outside_limits": self.outside_limits,
            "nonfinite_commands": self.nonfinite,
            "states": states,
            "max_input_age_s": self.max_input_age_s,
            "limits": {"leg_min_m": g.leg_min_m, "leg_max_m": g.leg_max_m, "max_speed_mps": g.max_speed_mps, "max_accel_mps2": g.max_accel_mps2},
        });
        // The watchdog's trips, for the soak's table (one json! of them all would pass the
        // macro's recursion limit).
        r["watchdog_trips"] = json!(self.watchdog_parks);
        r["watchdog_trip_times_s"] = json!(self.watchdog_trip_times_s);
        r["watchdog_trip_monotonic_ns"] = json!(self.watchdog_trip_monotonic_ns);
        r["watchdog_trip_gaps_s"] = json!(self.watchdog_trip_gaps_s);
        r["watchdog_trip_gap_start_ns"] = json!(self.watchdog_trip_gap_start_ns);
        r["watchdog_trip_publish_gaps_s"] = self
            .watchdog_trip_publish_gaps_s
            .iter()
            .map(|g| if g.is_finite() { json!(g) } else { serde_json::Value::Null })
            .collect();
        r["publish_to_receive_us"] = self.publish_to_receive.summary_us();
        if let (Some(obj), serde_json::Value::Object(extra)) = (r.as_object_mut(), extra) {
            for (k, v) in extra {
                match (obj.get_mut(&k), v) {
                    // A driver's own feedback counts replace the generic ones.
                    (Some(serde_json::Value::Object(mine)), serde_json::Value::Object(theirs)) => {
                        for (k2, v2) in theirs {
                            mine.insert(k2, v2);
                        }
                    }
                    (_, v) => {
                        obj.insert(k, v);
                    }
                }
            }
        }
        r
    }
}

/// Why the process is parking the legs itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ParkReason {
    Watchdog,
    EStop,
    Shutdown,
}

/// Drives the legs from where the last command left them to a pose within the limits: a limiter
/// started at the last command's lengths and speeds, commanded the park pose (or, to rejoin, the
/// daemon's commanded poses).
struct Parker {
    limiter: Limiter,
    park: Pose,
    park_lengths: [f64; LEGS],
    seq: u64,
    next_ns: u64,
    period_ns: u64,
}

impl Parker {
    fn new(g: &Geometry, dt_s: f64, from: &ActuatorCommand, now_ns: u64) -> Parker {
        let mut limiter = Limiter::new(*g, dt_s);
        // Only lengths reach the hardware, and a park must arrive: the legs one by one, as
        // time-optimal as each can be.
        limiter.limit_legs_independently();
        limiter.continue_from(from.length_m, from.speed_mps);
        let park = park_pose(g);
        Parker {
            limiter,
            park,
            park_lengths: leg_lengths(g, &park),
            seq: from.seq,
            next_ns: now_ns,
            period_ns: (dt_s * 1e9) as u64,
        }
    }

    /// The next parking command, when one is due at `now_ns`.
    fn next(&mut self, now_ns: u64, state: DaemonState) -> Option<ActuatorCommand> {
        if now_ns < self.next_ns {
            return None;
        }
        self.next_ns += self.period_ns;
        // Late: go on from now, never a burst (each step is a whole tick of motion).
        if now_ns > self.next_ns {
            self.next_ns = now_ns + self.period_ns;
        }
        let park = self.park;
        Some(self.command(&park, state))
    }

    /// One step paced by the daemon's command `c`, numbered as it: onto its pose (`rejoin`), or
    /// toward the park pose under the e-stop. The clock's next step is a period from `now_ns`.
    fn step(&mut self, c: &ActuatorCommand, rejoin: bool, now_ns: u64) -> ActuatorCommand {
        let mut out = if rejoin {
            let state = DaemonState::from_u32(c.state).unwrap_or(DaemonState::Parking);
            let mut out = self.command(&Pose::from_array(c.pose), state);
            out.status_flags = c.status_flags;
            out
        } else {
            let park = self.park;
            let mut out = self.command(&park, DaemonState::EStop);
            out.status_flags = c.status_flags | status_flags::ESTOP;
            out
        };
        out.seq = c.seq;
        out.input_seq = c.input_seq;
        out.time_s = c.time_s;
        self.seq = c.seq;
        self.next_ns = now_ns + self.period_ns;
        out
    }

    fn command(&mut self, toward: &Pose, state: DaemonState) -> ActuatorCommand {
        let out = self.limiter.apply(toward);
        self.seq += 1;
        ActuatorCommand {
            seq: self.seq,
            length_m: out.length_m,
            speed_mps: out.speed_mps,
            pose: out.pose.to_array(),
            leg_flags: out.leg_flags,
            status_flags: if state == DaemonState::EStop { status_flags::ESTOP } else { 0 },
            state: state as u32,
            ..ActuatorCommand::default()
        }
    }

    /// Nanoseconds until the next command is due.
    fn due_in(&self, now_ns: u64) -> u64 {
        self.next_ns.saturating_sub(now_ns)
    }

    /// At rest in the park pose.
    fn done(&self) -> bool {
        self.at(&self.park_lengths, 1e-4)
    }

    /// At rest within `tol` of `lengths`.
    fn at(&self, lengths: &[f64; LEGS], tol: f64) -> bool {
        let (l, v) = (self.limiter.lengths(), self.limiter.speeds());
        (0..LEGS).all(|i| (l[i] - lengths[i]).abs() < tol && v[i].abs() < 1e-9)
    }

    /// On `c`: its lengths within 1 µm and its speeds within what one tick of acceleration
    /// can change, so that handing the legs over to the daemon's commands is within the limits.
    fn joined(&self, c: &ActuatorCommand, g: &Geometry, dt_s: f64) -> bool {
        let (l, v) = (self.limiter.lengths(), self.limiter.speeds());
        (0..LEGS).all(|i| (l[i] - c.length_m[i]).abs() < 1e-6 && (v[i] - c.speed_mps[i]).abs() <= 0.5 * g.max_accel_mps2 * dt_s)
    }
}

/// The hook a driver process calls when the hardware reports a fault (its fault bits): the
/// command layer latches the daemon's e-stop through the control service. Whether it was latched.
pub type FaultHook<'a> = &'a mut dyn FnMut(u32) -> bool;

/// The driver process: run `driver` on the commands of `PREFIX/actuators` until `stop` is set (or
/// `seconds` have passed), then park and return the report. `on_fault` is called on the first
/// feedback of each run of non-zero fault bits.
pub fn run(
    driver: &mut dyn PlatformDriver,
    geometry: &Geometry,
    options: &DriverOptions,
    stop: &AtomicBool,
    on_fault: FaultHook<'_>,
) -> Result<serde_json::Value, Error> {
    rt::go_realtime("driver", options.realtime_priority, options.lock_memory);
    let node = transport::node(&format!("hexcue-driver-{}", driver.name()))?;
    let mut subscriber = transport::HealingSubscriber::new(transport::actuators(&node, &options.prefix)?)?;
    let events = transport::actuators_event(&node, &options.prefix)?;
    let listener = transport::listener(&events)?;
    // The driver's side of the telemetry, at 10 Hz.
    let feedback_service = transport::driver_feedback(&node, &options.prefix)?;
    let feedback_publisher = transport::publisher(&feedback_service)?;
    let mut feedback_seq = 0u64;
    let mut next_feedback_ns = rt::now_ns();
    let mut last_echo_seq = 0u64;
    let dt = options.dt_s;
    let park = park_pose(geometry);
    let park_cmd = ActuatorCommand {
        length_m: leg_lengths(geometry, &park),
        pose: park.to_array(),
        ..ActuatorCommand::default()
    };
    let mut stats = DriverStats::default();
    let mut last_written: ActuatorCommand = park_cmd;
    let mut parker: Option<(Parker, ParkReason)> = None;
    let mut estop_latched = false;
    // A fault from the hardware: latched here until the daemon's commands have shown the e-stop
    // and then its release (`ctl reset`).
    let mut hardware_latch = false;
    let mut hardware_latch_seen_daemon = false;
    let mut fault_active = false;
    let poll_ns = 1_000_000u64;
    let start = rt::now_ns();
    let mut last_poll = start;
    let mut stopping = false;
    let period_ns = (dt * 1e9).round().max(1.0) as u64;
    let mut grid = anticipate::PublishGrid::new(period_ns);
    let mut last_publish_ns = 0u64;
    info!(prefix = %options.prefix, driver = driver.name(), "driver listening");
    loop {
        let now = rt::now_ns();
        let t = now.saturating_sub(start) as f64 * 1e-9;
        if !stopping && (stop.load(Ordering::Relaxed) || options.seconds.is_some_and(|s| t >= s)) {
            stopping = true;
            if stats.commands_received > 0 {
                stats.shutdown_parks += 1;
                let from_here = parker.take().map(|(p, _)| p);
                let p = from_here.unwrap_or_else(|| Parker::new(geometry, dt, &last_written, now));
                parker = Some((p, ParkReason::Shutdown));
            }
        }
        while let Ok(Some(sample)) = subscriber.get().receive() {
            let c = *sample.payload();
            let now = rt::now_ns();
            if stats.first_command_after_s.is_none() {
                stats.first_command_after_s = Some(t);
            }
            let ok = stats.receive(&c, geometry, dt, now);
            grid.observe(c.publish_monotonic_ns);
            last_publish_ns = last_publish_ns.max(c.publish_monotonic_ns);
            if stopping || !ok {
                continue;
            }
            let daemon_latched = c.status_flags & status_flags::ESTOP != 0 || c.state == DaemonState::EStop as u32;
            if hardware_latch {
                if daemon_latched {
                    hardware_latch_seen_daemon = true;
                } else if hardware_latch_seen_daemon {
                    hardware_latch = false;
                    hardware_latch_seen_daemon = false;
                    info!("the daemon's e-stop was reset: the hardware fault latch is released");
                }
            }
            let latched = daemon_latched || hardware_latch;
            if latched && !estop_latched {
                // The driver parks on its own as fast as the limits allow, from the very next
                // command, and holds until the latch clears.
                estop_latched = true;
                stats.estops += 1;
                stats.estop_parks += 1;
                warn!("e-stop latched: parking");
                let from_here = parker.take().map(|(p, _)| p);
                parker = Some((
                    from_here.unwrap_or_else(|| Parker::new(geometry, dt, &last_written, now)),
                    ParkReason::EStop,
                ));
            } else if !latched && estop_latched {
                estop_latched = false;
                info!("e-stop released");
                if let Some((_, reason)) = &mut parker {
                    // Parked by the latch: rejoin the daemon's commands from here.
                    *reason = ParkReason::Watchdog;
                }
            }
            if let Some((p, reason)) = &mut parker {
                // While the daemon's commands flow, they pace the parking (one step each,
                // numbered as they are, so the hardware sees one sequence): toward the park pose
                // under the e-stop; after a watchdog park, onto the daemon's commands, handing
                // over once the legs meet them (never a jump).
                let rejoin = *reason == ParkReason::Watchdog;
                let step = p.step(&c, rejoin, now);
                match driver.write(&step, true) {
                    Ok(()) => stats.commands_written += 1,
                    Err(e) => {
                        stats.write_errors += 1;
                        warn!("{}: write failed while parking: {e}", driver.name());
                    }
                }
                last_written = step;
                if rejoin && p.joined(&c, geometry, dt) {
                    info!("commands again after a watchdog park: the legs are on them");
                    stats.rejoins += 1;
                    parker = None;
                }
                continue;
            }
            match driver.write(&c, false) {
                Ok(()) => stats.commands_written += 1,
                Err(e) => {
                    stats.write_errors += 1;
                    warn!("{}: write failed: {e}", driver.name());
                }
            }
            last_written = c;
        }
        // The watchdog: no command for 100 ms (or none yet after one came) and the legs park.
        if let Some(last) = stats.last_rx_ns {
            let silent = now.saturating_sub(last) as f64 * 1e-9 > WATCHDOG_S;
            if silent && parker.is_none() && !stopping {
                stats.watchdog_parks += 1;
                stats.trip_open = true;
                stats.watchdog_trip_times_s.push(t);
                stats.watchdog_trip_monotonic_ns.push(now);
                warn!("watchdog: no command for {} ms; parking", (WATCHDOG_S * 1e3) as u32);
                let from_here = parker.take().map(|(p, _)| p);
                parker = Some((
                    from_here.unwrap_or_else(|| Parker::new(geometry, dt, &last_written, now)),
                    ParkReason::Watchdog,
                ));
            }
        }
        let commands_flowing = stats
            .last_rx_ns
            .is_some_and(|last| now.saturating_sub(last) as f64 * 1e-9 <= WATCHDOG_S);
        if let Some((p, reason)) = &mut parker {
            let state = if *reason == ParkReason::EStop {
                DaemonState::EStop
            } else {
                DaemonState::Parking
            };
            // While the daemon's commands flow they step the limiter (above), not the clock.
            let paced = commands_flowing && !stopping;
            if let Some(c) = if paced { None } else { p.next(now, state) } {
                match driver.write(&c, true) {
                    Ok(()) => stats.commands_written += 1,
                    Err(e) => {
                        stats.write_errors += 1;
                        warn!("{}: write failed while parking: {e}", driver.name());
                    }
                }
                last_written = c;
            }
        }
        let mut polled = 0;
        while let Some(f) = driver.read(now.saturating_sub(last_poll) as f64 * 1e-9) {
            last_poll = now;
            stats.feedback_received += 1;
            let err = (0..LEGS)
                .filter(|&i| f.actual_length_m[i].is_finite())
                .map(|i| (f.actual_length_m[i] - last_written.length_m[i]).abs())
                .fold(0.0, f64::max);
            stats.max_tracking_error_m = stats.max_tracking_error_m.max(err);
            stats.last_tracking_error_m = err;
            stats.last_fault_bits_now = f.fault_bits;
            stats.last_actual_length_m = Some(f.actual_length_m);
            if let Some(e) = f.echo_seq {
                last_echo_seq = e;
            }
            if f.fault_bits != 0 {
                stats.hardware_faults += 1;
                stats.last_fault_bits = f.fault_bits;
                if !fault_active {
                    stats.hardware_fault_after_seq.get_or_insert(last_written.seq);
                    warn!(fault_bits = f.fault_bits, "{}: hardware fault: latching the e-stop", driver.name());
                    hardware_latch = true;
                    hardware_latch_seen_daemon = false;
                    if !estop_latched && stats.commands_received > 0 && !stopping {
                        estop_latched = true;
                        stats.estops += 1;
                        stats.estop_parks += 1;
                        let from_here = parker.take().map(|(p, _)| p);
                        parker = Some((
                            from_here.unwrap_or_else(|| Parker::new(geometry, dt, &last_written, now)),
                            ParkReason::EStop,
                        ));
                    }
                    if !on_fault(f.fault_bits) {
                        warn!("could not latch the daemon's e-stop; the driver holds its own latch");
                    }
                }
                fault_active = true;
            } else {
                fault_active = false;
            }
            polled += 1;
            if polled >= 64 {
                break;
            }
        }
        if polled == 0 {
            last_poll = now;
        }
        if now >= next_feedback_ns {
            next_feedback_ns = now + 100_000_000;
            feedback_seq += 1;
            let mode = match (&parker, stats.commands_received) {
                (_, 0) => driver_mode::WAITING,
                (None, _) => driver_mode::FOLLOWING,
                (Some((_, ParkReason::Watchdog)), _) => driver_mode::WATCHDOG_PARK,
                (Some((_, ParkReason::EStop)), _) => driver_mode::ESTOP,
                (Some((_, ParkReason::Shutdown)), _) => driver_mode::SHUTDOWN,
            };
            transport::send(
                &feedback_publisher,
                DriverFeedback {
                    seq: feedback_seq,
                    time_s: t,
                    commands_received: stats.commands_received,
                    packets_sent: stats.commands_written,
                    feedback_received: stats.feedback_received + driver.feedback_rejected(),
                    feedback_rejected: driver.feedback_rejected(),
                    echo_seq: last_echo_seq,
                    commanded_length_m: last_written.length_m,
                    actual_length_m: stats.last_actual_length_m.unwrap_or([f64::NAN; LEGS]),
                    tracking_error_m: stats.last_tracking_error_m,
                    max_tracking_error_m: stats.max_tracking_error_m,
                    watchdog_parks: stats.watchdog_parks,
                    estops: stats.estops,
                    // While a hardware fault holds the latch, the bits that latched it (a one-packet
                    // fault would otherwise fall between two samples).
                    fault_bits: if hardware_latch {
                        stats.last_fault_bits
                    } else {
                        stats.last_fault_bits_now
                    },
                    mode,
                },
            );
        }
        if stopping && parker.as_ref().is_none_or(|(p, _)| p.done()) {
            break;
        }
        // Sleep until the daemon publishes, the next parking command is due, or a millisecond;
        // while commands flow, sleep only until just before the next publish is due, then poll.
        let now = rt::now_ns();
        let wait = parker.as_ref().map_or(poll_ns, |(p, _)| p.due_in(now).min(poll_ns));
        let due = (options.spin_ns > 0 && now.saturating_sub(last_publish_ns) < 3 * period_ns)
            .then(|| grid.at_or_after(last_publish_ns + period_ns / 2))
            .flatten();
        match due {
            Some(due) if now + options.spin_ns < due => {
                // On the clock, not on the listener: its timed wait is coarser than the window.
                // Nothing is due before: the command comes after, parking steps are paced by
                // the commands while they flow, and a stop waits at most one period.
                rt::sleep_until(due - options.spin_ns);
            }
            Some(due) if now < due + options.spin_ns => {
                let until = (due + options.spin_ns).min(now + wait);
                while rt::now_ns() < until && !subscriber.get().has_samples().unwrap_or(true) {
                    std::hint::spin_loop();
                }
                // The command's event is spent: the next wait sleeps.
                let _ = listener.try_wait(|_| {});
            }
            _ => {
                transport::wait_event(&listener, wait);
            }
        }
    }
    if let Err(e) = driver.finish() {
        warn!("{}: finishing failed: {e}", driver.name());
    }
    stats.last_written_length_m = last_written.length_m;
    stats.parked_at_exit = parker.as_ref().is_some_and(|(p, _)| p.done()) || (stats.commands_received == 0);
    Ok(stats.to_json(geometry, driver.name(), driver.report()))
}

/// The pose legs of `lengths` form (forward kinematics from neutral), for reports.
pub fn pose_of_lengths(g: &Geometry, lengths: &[f64; LEGS]) -> Option<Pose> {
    forward_kinematics(g, lengths, &Pose::NEUTRAL).ok().map(|fk| fk.pose)
}
