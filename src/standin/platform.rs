//! `hexcue platform`: the software stand-in for the motion platform hardware.
//!
//! It subscribes to `PREFIX/actuators` and drives six simulated actuators: a second-order servo
//! per leg with hard end stops, forward kinematics to the achieved pose, and a watchdog: no
//! command for 100 ms and it parks itself and records a fault. Whatever it received is counted
//! for its report: commands, gaps, the highest leg speed and acceleration of the commanded
//! lengths, commands outside the limits, non-finite commands, watchdog trips.
//!
//! The simulated actuators sit behind [`ActuatorDriver`], the interface a real platform driver
//! implements too: the receiving side does not know which one it feeds.

use std::sync::atomic::{AtomicBool, Ordering};

use serde_json::json;
use tracing::{info, warn};

use crate::error::Error;
use crate::frames::Pose;
use crate::platform::geometry::{Geometry, LEGS};
use crate::platform::kinematics::forward_kinematics;
use crate::protocol::{ActuatorCommand, DaemonState};
use crate::rt;
use crate::transport;

/// What drives the legs: the stand-in's servos, or a real platform.
pub trait ActuatorDriver {
    /// A new command has arrived.
    fn command(&mut self, lengths_m: &[f64; LEGS]);
    /// Advance the actuators by `dt` seconds.
    fn advance(&mut self, dt: f64);
    /// The legs' measured lengths, m.
    fn lengths(&self) -> [f64; LEGS];
}

/// Six second-order servos (natural frequency 15 Hz, damping 0.9) with hard end stops.
#[derive(Debug, Clone)]
pub struct SimulatedActuators {
    min: f64,
    max: f64,
    target: [f64; LEGS],
    length: [f64; LEGS],
    speed: [f64; LEGS],
    omega: f64,
    zeta: f64,
}

impl SimulatedActuators {
    pub fn new(g: &Geometry, start: [f64; LEGS]) -> Self {
        Self {
            min: g.leg_min_m,
            max: g.leg_max_m,
            target: start,
            length: start,
            speed: [0.0; LEGS],
            omega: 2.0 * std::f64::consts::PI * 15.0,
            zeta: 0.9,
        }
    }
}

impl ActuatorDriver for SimulatedActuators {
    fn command(&mut self, lengths_m: &[f64; LEGS]) {
        for (t, l) in self.target.iter_mut().zip(lengths_m) {
            if l.is_finite() {
                *t = *l;
            }
        }
    }

    fn advance(&mut self, dt: f64) {
        for i in 0..LEGS {
            let accel = self.omega * self.omega * (self.target[i] - self.length[i]) - 2.0 * self.zeta * self.omega * self.speed[i];
            self.speed[i] += accel * dt;
            self.length[i] += self.speed[i] * dt;
            // Hard end stops.
            if self.length[i] < self.min || self.length[i] > self.max {
                self.length[i] = self.length[i].clamp(self.min, self.max);
                self.speed[i] = 0.0;
            }
        }
    }

    fn lengths(&self) -> [f64; LEGS] {
        self.length
    }
}

/// Counts of what arrived, checked against the platform's limits.
#[derive(Debug, Clone)]
pub struct ReceivedStats {
    pub commands: u64,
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
    pub outside_limits: u64,
    pub nonfinite: u64,
    pub watchdog_trips: u64,
    pub watchdog_trip_times_s: Vec<f64>,
    /// CLOCK_MONOTONIC of each trip, ns: comparable with other processes' clocks.
    pub watchdog_trip_monotonic_ns: Vec<u64>,
    pub states: [u64; 5],
    pub max_input_age_s: f64,
    pub achieved_max_abs: [f64; 6],
    last: Option<(u64, [f64; LEGS], Option<[f64; LEGS]>)>,
    last_rx_ns: Option<u64>,
}

impl ReceivedStats {
    fn new() -> Self {
        Self {
            commands: 0,
            missing_seq: 0,
            skipped_after_overrun: 0,
            daemon_restarts: 0,
            max_gap_s: 0.0,
            max_leg_speed_mps: 0.0,
            max_leg_accel_mps2: 0.0,
            speed_breaches: 0,
            accel_breaches: 0,
            outside_limits: 0,
            nonfinite: 0,
            watchdog_trips: 0,
            watchdog_trip_times_s: Vec::new(),
            watchdog_trip_monotonic_ns: Vec::new(),
            states: [0; 5],
            max_input_age_s: 0.0,
            achieved_max_abs: [0.0; 6],
            last: None,
            last_rx_ns: None,
        }
    }

    /// Account for one command received at `now_ns`.
    fn receive(&mut self, c: &ActuatorCommand, g: &Geometry, dt: f64, now_ns: u64) {
        self.commands += 1;
        if let Some(s) = DaemonState::from_u32(c.state) {
            self.states[s as usize] += 1;
        }
        if c.input_age_s.is_finite() && c.input_age_s > self.max_input_age_s && c.state == DaemonState::Running as u32 {
            self.max_input_age_s = c.input_age_s;
        }
        if let Some(t) = self.last_rx_ns {
            self.max_gap_s = self.max_gap_s.max(now_ns.saturating_sub(t) as f64 * 1e-9);
        }
        self.last_rx_ns = Some(now_ns);
        let finite = c
            .length_m
            .iter()
            .chain(c.speed_mps.iter())
            .chain(c.pose.iter())
            .all(|v| v.is_finite());
        if !finite {
            self.nonfinite += 1;
            return;
        }
        let tol = 1e-6;
        if c.length_m.iter().any(|&l| l < g.leg_min_m - tol || l > g.leg_max_m + tol) {
            self.outside_limits += 1;
        }
        // Speed and acceleration of the commanded lengths themselves, tick to tick.
        match self.last {
            Some((seq, prev, prev_speed)) if c.seq > seq && c.seq - seq <= 20 => {
                let gap = c.seq - seq - 1;
                if c.status_flags & crate::protocol::status_flags::DEADLINE_OVERRUN != 0 {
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
    }

    pub fn to_json(&self, g: &Geometry) -> serde_json::Value {
        let names = ["parked", "engaging", "running", "parking", "fault"];
        let states: serde_json::Map<String, serde_json::Value> =
            names.iter().zip(self.states).map(|(n, c)| (n.to_string(), json!(c))).collect();
        let a = self.achieved_max_abs;
        json!({
            "commands": self.commands,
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
            "watchdog_trips": self.watchdog_trips,
            "watchdog_trip_times_s": self.watchdog_trip_times_s,
            "watchdog_trip_monotonic_ns": self.watchdog_trip_monotonic_ns,
            "states": states,
            "max_input_age_s": self.max_input_age_s,
            "achieved_max_abs": {"x_m": a[0], "y_m": a[1], "z_m": a[2], "roll_deg": a[3] / crate::constants::DEG,
                                  "pitch_deg": a[4] / crate::constants::DEG, "yaw_deg": a[5] / crate::constants::DEG},
            "limits": {"leg_min_m": g.leg_min_m, "leg_max_m": g.leg_max_m, "max_speed_mps": g.max_speed_mps, "max_accel_mps2": g.max_accel_mps2},
        })
    }
}

/// How long without a command before the stand-in parks itself.
pub const WATCHDOG_S: f64 = 0.1;

/// Run the stand-in until `stop` is set or `seconds` have passed; the report of what it received.
pub fn run(prefix: &str, geometry: &Geometry, seconds: Option<f64>, stop: &AtomicBool) -> Result<serde_json::Value, Error> {
    let node = transport::node("hexcue-platform")?;
    let subscriber = transport::subscriber(&transport::actuators(&node, prefix)?)?;
    let park = crate::daemon::core::park_pose(geometry);
    let park_lengths = crate::platform::kinematics::leg_lengths(geometry, &park);
    let mut actuators = SimulatedActuators::new(geometry, park_lengths);
    let mut stats = ReceivedStats::new();
    let dt_cmd = crate::constants::TICK_DT_S;
    let step_ns = 1_000_000u64;
    let start = rt::now_ns();
    let mut next = start + step_ns;
    let mut tripped = false;
    let mut parking_target: Option<[f64; LEGS]> = None;
    let mut guess = Pose::NEUTRAL;
    let mut k: u64 = 0;
    info!(prefix, "platform stand-in listening");
    while !stop.load(Ordering::Relaxed) {
        let now = rt::now_ns();
        let t = now.saturating_sub(start) as f64 * 1e-9;
        if seconds.is_some_and(|s| t >= s) {
            break;
        }
        while let Ok(Some(sample)) = subscriber.receive() {
            let c = *sample.payload();
            stats.receive(&c, geometry, dt_cmd, now);
            if c.length_m.iter().all(|l| l.is_finite()) {
                actuators.command(&c.length_m);
                parking_target = None;
            }
            if tripped {
                tripped = false;
                info!("commands again after a watchdog park");
            }
        }
        // The watchdog: parks itself slowly (50 mm/s) if the commands stop.
        if let Some(last) = stats.last_rx_ns {
            if !tripped && now.saturating_sub(last) as f64 * 1e-9 > WATCHDOG_S {
                tripped = true;
                stats.watchdog_trips += 1;
                stats.watchdog_trip_times_s.push(t);
                stats.watchdog_trip_monotonic_ns.push(now);
                parking_target = Some(park_lengths);
                warn!("watchdog: no command for {} ms; parking", (WATCHDOG_S * 1e3) as u32);
            }
        }
        if let Some(target) = parking_target {
            let mut l = actuators.target;
            let mut done = true;
            for i in 0..LEGS {
                let d = (target[i] - l[i]).clamp(-0.05 * 1e-3, 0.05 * 1e-3);
                l[i] += d;
                done &= (target[i] - l[i]).abs() < 1e-9;
            }
            actuators.target = l;
            if done {
                parking_target = None;
            }
        }
        actuators.advance(step_ns as f64 * 1e-9);
        k += 1;
        if k % 10 == 0 {
            if let Ok(fk) = forward_kinematics(geometry, &actuators.lengths(), &guess) {
                guess = fk.pose;
                for (m, v) in stats.achieved_max_abs.iter_mut().zip(fk.pose.to_array()) {
                    *m = m.max(v.abs());
                }
            }
        }
        rt::sleep_until(next);
        next += step_ns;
        let after = rt::now_ns();
        if after > next {
            next = after + step_ns;
        }
    }
    Ok(stats.to_json(geometry))
}
