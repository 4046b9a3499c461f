//! The daemon's tick without its I/O: input freshness, the state machine, the cueing pipeline and
//! the limiter, from the newest aircraft sample to one actuator command.
//!
//! States (contract): parked → engaging → running → parking → parked, and fault. Engage and park
//! move between the park pose (legs near their minimum) and neutral along a quintic smoothstep
//! over `engage_time_s` (bounded speed, acceleration and jerk). A stale input feeds the MDA the
//! neutral aircraft so the platform washes out; a longer silence parks. A non-finite value inside
//! the pipeline resets the MDA and parks from the last good pose (state fault): it never reaches
//! the wire, and the limiter is last before the wire in every state.

use crate::config::Config;
use crate::frames::Pose;
use crate::pipeline::{smoothstep, Cue, CueInput, Cueing, Motion};
use crate::platform::geometry::Geometry;
use crate::platform::kinematics::leg_lengths;
use crate::platform::limiter::{Limiter, LimiterOutput};
use crate::protocol::{command, status_flags, ActuatorCommand, DaemonState};
use crate::validate::AircraftSample;

/// Answers of the loop to a control request.
pub mod answer {
    pub const ACCEPTED: u32 = 1;
    /// Accepted; the daemon was already there.
    pub const UNCHANGED: u32 = 2;
    pub const REFUSED_NO_INPUT: u32 = 3;
    pub const REFUSED_PARKING: u32 = 4;
    pub const REFUSED_TRANSITION: u32 = 5;
    pub const REFUSED_SHUTTING_DOWN: u32 = 6;
    pub const REFUSED_NO_TUNING: u32 = 7;
    pub const REFUSED_UNKNOWN: u32 = 8;

    pub fn accepted(code: u32) -> bool {
        code == ACCEPTED || code == UNCHANGED
    }

    pub fn describe(code: u32) -> &'static str {
        match code {
            ACCEPTED => "accepted",
            UNCHANGED => "accepted (already so)",
            REFUSED_NO_INPUT => "refused: no input from the flight model (stale)",
            REFUSED_PARKING => "refused: the platform is parking; engage again once parked",
            REFUSED_TRANSITION => "refused: a tuning transition is in progress; try again when it ends",
            REFUSED_SHUTTING_DOWN => "refused: the daemon is shutting down",
            REFUSED_NO_TUNING => "refused: no tuning was handed over",
            _ => "refused: unknown command",
        }
    }
}

/// How the core behaves, from the config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreSettings {
    pub dt_s: f64,
    pub stale_limit_ns: u64,
    pub park_limit_ns: u64,
    pub engage_time_s: f64,
    pub auto_engage: bool,
    /// Test-only: send the pose's leg lengths straight to the wire, no limiter (see
    /// [`super::TestHooks`]). Exists so that the soak harness can show it can fail.
    pub bypass_limiter: bool,
}

impl CoreSettings {
    pub fn from_config(config: &Config, auto_engage: bool) -> Self {
        Self {
            dt_s: 1.0 / config.loop_.rate_hz,
            stale_limit_ns: (config.loop_.stale_limit_s * 1e9) as u64,
            park_limit_ns: (config.loop_.park_limit_s * 1e9) as u64,
            engage_time_s: config.loop_.engage_time_s,
            auto_engage,
            bypass_limiter: false,
        }
    }
}

/// The pose the platform rests in when parked: straight down until every leg is 5 mm above its
/// usable minimum.
pub fn park_pose(g: &Geometry) -> Pose {
    let (lo, _) = g.usable_range_m();
    let target = lo + 0.005;
    let (mut a, mut b) = (0.0, g.leg_max_m);
    for _ in 0..100 {
        let z = 0.5 * (a + b);
        let shortest = leg_lengths(g, &Pose::new(0.0, 0.0, z, 0.0, 0.0, 0.0))
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        // z is down: lowering the platform shortens the legs.
        if shortest > target {
            a = z;
        } else {
            b = z;
        }
    }
    Pose::new(0.0, 0.0, a, 0.0, 0.0, 0.0)
}

/// Everything the loop knows between ticks.
#[derive(Debug)]
pub struct MotionCore {
    pub settings: CoreSettings,
    pub cueing: Cueing,
    pub limiter: Limiter,
    pub state: DaemonState,
    pub park_pose: Pose,
    /// Progress of engage or park, τ in [0, 1].
    tau: f64,
    /// Where a park started from when it does not follow the live cue (from engaging or fault).
    park_from: Option<Pose>,
    last_pose: Pose,
    last_rx_ns: Option<u64>,
    latest_rejected: bool,
    shutdown: bool,
    start_ns: u64,
    seq: u64,
    pub tick_count: u64,
    pub overruns: u64,
    pub stale_ticks: u64,
    pub limited_ticks: u64,
    pub last_cue: Cue,
    pub last_legs: Option<LimiterOutput>,
    /// The aircraft sample's publish time, for its age (0: unknown).
    input_publish_ns: u64,
    input_seq: u64,
}

impl MotionCore {
    pub fn new(motion: Box<Motion>, config: &Config, geometry: Geometry, settings: CoreSettings, start_ns: u64) -> Self {
        let park = park_pose(&geometry);
        let mut limiter = Limiter::new(geometry, settings.dt_s);
        limiter.reset_to_pose(&park);
        Self {
            settings,
            cueing: Cueing::new(motion, config, settings.dt_s),
            limiter,
            state: DaemonState::Parked,
            park_pose: park,
            tau: 0.0,
            park_from: None,
            last_pose: park,
            last_rx_ns: None,
            latest_rejected: false,
            shutdown: false,
            start_ns,
            seq: 0,
            tick_count: 0,
            overruns: 0,
            stale_ticks: 0,
            limited_ticks: 0,
            last_cue: Cue::default(),
            last_legs: None,
            input_publish_ns: 0,
            input_seq: 0,
        }
    }

    /// Park, then let [`MotionCore::finished`] report when it is safe to exit.
    pub fn request_shutdown(&mut self) {
        self.shutdown = true;
        self.begin_park();
    }

    /// Shutting down and at rest in the park pose.
    pub fn finished(&self) -> bool {
        self.shutdown && (self.state == DaemonState::Parked || (self.state == DaemonState::Fault && self.tau >= 1.0))
    }

    pub fn shutting_down(&self) -> bool {
        self.shutdown
    }

    fn input_stale(&self, now_ns: u64) -> bool {
        self.last_rx_ns
            .is_none_or(|t| now_ns.saturating_sub(t) > self.settings.stale_limit_ns)
    }

    fn begin_park(&mut self) {
        match self.state {
            DaemonState::Running => {
                self.state = DaemonState::Parking;
                self.park_from = None;
                self.tau = 0.0;
            }
            DaemonState::Engaging => {
                self.state = DaemonState::Parking;
                self.park_from = Some(self.last_pose);
                self.tau = 0.0;
            }
            _ => {}
        }
    }

    fn begin_engage(&mut self) {
        self.state = DaemonState::Engaging;
        self.tau = 0.0;
        self.park_from = None;
    }

    /// Act on a control command (engage or park); the answer code of [`answer`].
    pub fn command(&mut self, cmd: u32, now_ns: u64) -> u32 {
        match cmd {
            command::ENGAGE => {
                if self.shutdown {
                    return answer::REFUSED_SHUTTING_DOWN;
                }
                match self.state {
                    DaemonState::Engaging | DaemonState::Running => answer::UNCHANGED,
                    DaemonState::Parking => answer::REFUSED_PARKING,
                    DaemonState::Parked | DaemonState::Fault => {
                        if self.input_stale(now_ns) {
                            answer::REFUSED_NO_INPUT
                        } else {
                            self.begin_engage();
                            answer::ACCEPTED
                        }
                    }
                }
            }
            command::PARK => match self.state {
                DaemonState::Running | DaemonState::Engaging => {
                    self.begin_park();
                    answer::ACCEPTED
                }
                _ => answer::UNCHANGED,
            },
            _ => answer::REFUSED_UNKNOWN,
        }
    }

    /// Switch to `next`: blended while the platform moves, at once while it rests. A switch
    /// during another is refused and `next` comes back.
    pub fn switch_tuning(&mut self, next: Box<Motion>) -> Result<(), Box<Motion>> {
        match self.state {
            DaemonState::Running | DaemonState::Parking => self.cueing.motion.begin_transition(next),
            _ => self.cueing.motion.replace(next),
        }
    }

    /// One tick at `now_ns` with the newest sample, if a new one came; `overrun` says the
    /// previous tick missed its deadline.
    pub fn tick(&mut self, now_ns: u64, sample: Option<(&AircraftSample, u64)>, overrun: bool) -> ActuatorCommand {
        let dt = self.settings.dt_s;
        self.tick_count += 1;
        if overrun {
            self.overruns += 1;
        }
        if let Some((s, publish_ns)) = sample {
            // After a silence a new flight model may count again from 0: restart the sequence
            // check. Within a live stream a backwards sequence number is rejected.
            if self.input_stale(now_ns) {
                self.cueing.validator.restart_sequence();
            }
            self.last_rx_ns = Some(now_ns);
            self.input_publish_ns = publish_ns;
            self.input_seq = s.seq;
        }
        let stale = self.input_stale(now_ns);
        let silent = self
            .last_rx_ns
            .is_none_or(|t| now_ns.saturating_sub(t) > self.settings.park_limit_ns);
        if stale {
            self.stale_ticks += 1;
        }
        if silent && matches!(self.state, DaemonState::Running | DaemonState::Engaging) {
            self.begin_park();
        }

        // 1-4. Validation, MDA, buffet, cab motion. The platform washes out while stale or parking.
        let input = match (stale || self.state == DaemonState::Parking, sample) {
            (true, _) => CueInput::Neutral,
            (false, Some((s, _))) => CueInput::Sample(s),
            (false, None) => CueInput::Hold,
        };
        let cue = self.cueing.tick(input, true);
        if sample.is_some() {
            self.latest_rejected = cue.rejection.is_some();
        }
        if self.settings.auto_engage
            && !self.shutdown
            && self.state == DaemonState::Parked
            && !stale
            && sample.is_some()
            && !self.latest_rejected
        {
            self.begin_engage();
        }
        if cue.fault && matches!(self.state, DaemonState::Running | DaemonState::Parking) {
            self.state = DaemonState::Fault;
            self.park_from = Some(self.last_pose);
            self.tau = 0.0;
        }

        // The state machine chooses the pose.
        let step = dt / self.settings.engage_time_s;
        let pose = match self.state {
            DaemonState::Parked => self.park_pose,
            DaemonState::Engaging => {
                self.tau = (self.tau + step).min(1.0);
                let s = smoothstep(self.tau).0;
                if self.tau >= 1.0 {
                    self.state = DaemonState::Running;
                    self.cueing.reset();
                }
                self.park_pose.scaled(1.0 - s)
            }
            DaemonState::Running => cue.pose,
            DaemonState::Parking | DaemonState::Fault => {
                self.tau = (self.tau + step).min(1.0);
                let s = smoothstep(self.tau).0;
                let from = self.park_from.unwrap_or(cue.pose).to_array();
                let to = self.park_pose.to_array();
                let mut p = [0.0; 6];
                for i in 0..6 {
                    p[i] = (1.0 - s) * from[i] + s * to[i];
                }
                if self.tau >= 1.0 && self.state == DaemonState::Parking {
                    self.state = DaemonState::Parked;
                    self.cueing.motion.settle();
                }
                Pose::from_array(p)
            }
        };

        // 5. Kinematics and the safety limiter, last before the wire.
        let mut legs = self.limiter.apply(&pose);
        if self.settings.bypass_limiter {
            legs = self.unlimited(&pose);
        }
        if legs.pose.is_finite() {
            self.last_pose = legs.pose;
        }
        if legs.leg_flags.iter().any(|&f| f != 0) {
            self.limited_ticks += 1;
        }

        let mut status = 0;
        if stale {
            status |= status_flags::INPUT_STALE;
        }
        if self.latest_rejected {
            status |= status_flags::INPUT_INVALID;
        }
        if self.cueing.motion.in_transition() {
            status |= status_flags::TUNING_TRANSITION;
        }
        if overrun {
            status |= status_flags::DEADLINE_OVERRUN;
        }
        if self.state == DaemonState::Fault {
            status |= status_flags::PIPELINE_FAULT;
        }
        self.seq += 1;
        self.last_cue = cue;
        self.last_legs = Some(legs);
        ActuatorCommand {
            seq: self.seq,
            input_seq: self.input_seq,
            time_s: now_ns.saturating_sub(self.start_ns) as f64 * 1e-9,
            length_m: legs.length_m,
            speed_mps: legs.speed_mps,
            pose: legs.pose.to_array(),
            leg_flags: legs.leg_flags,
            status_flags: status,
            state: self.state as u32,
            tuning: self.cueing.motion.active().name,
            input_age_s: if self.input_publish_ns == 0 {
                -1.0
            } else {
                now_ns.saturating_sub(self.input_publish_ns) as f64 * 1e-9
            },
        }
    }

    /// The pose's leg lengths as they are, no limiter: the test-only bypass.
    fn unlimited(&mut self, pose: &Pose) -> LimiterOutput {
        let g = self.limiter.geometry();
        let length_m = leg_lengths(g, pose);
        let previous = self.last_legs.map_or(length_m, |l| l.length_m);
        let mut speed_mps = [0.0; 6];
        for i in 0..6 {
            speed_mps[i] = (length_m[i] - previous[i]) / self.settings.dt_s;
        }
        LimiterOutput {
            length_m,
            speed_mps,
            leg_flags: [0; 6],
            pose: *pose,
        }
    }

    /// Skip the sequence numbers of ticks that were skipped after an overrun.
    pub fn skip_ticks(&mut self, n: u64) {
        self.seq += n;
    }
}
