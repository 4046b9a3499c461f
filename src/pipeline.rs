//! The 180 Hz pipeline, one explicit ordered chain per tick, shared by `replay`, `serve` and
//! `bench`: validation → MDA (with the blend of a tuning switch) → buffet → cab motion →
//! kinematics and limiter.
//!
//! Nothing here allocates, locks or does I/O (tests/no_alloc.rs counts it). A tuning switch hands
//! a [`Motion`] built elsewhere to [`MdaStage::begin_transition`]; the one it replaces comes back
//! through [`MdaStage::take_retired`], to be dropped elsewhere too.

use nalgebra::Vector3;

use crate::buffet::{Buffet, BuffetSample};
use crate::config::Config;
use crate::frames::{EulerAngles, Pose};
use crate::mda::{Mda, MdaOutput};
use crate::perception::{cab_motion, perception_error, CabMotion, PerceptionScales, PerceptionStats};
use crate::platform::geometry::Geometry;
use crate::platform::limiter::{Limiter, LimiterOutput};
use crate::protocol::fixed_str;
use crate::tuning::Tuning;
use crate::validate::{AircraftSample, InputValidator, Rejection};

/// One tuning, ready to run: its MDA and what the perception error divides by.
#[derive(Debug, Clone)]
pub struct Motion {
    /// The tuning's name, NUL-padded, as the wire carries it.
    pub name: [u8; 32],
    pub mda: Mda,
    pub scales: PerceptionScales,
}

impl Motion {
    pub fn new(tuning: &Tuning, config: &Config, dt: f64) -> Self {
        Self {
            name: fixed_str(&tuning.name),
            mda: Mda::new(tuning, &config.capabilities, dt),
            scales: PerceptionScales::of(tuning),
        }
    }

    pub fn name(&self) -> &str {
        crate::protocol::read_str(&self.name)
    }
}

/// The quintic smoothstep s(τ) = 10τ³ - 15τ⁴ + 6τ⁵ and its first two derivatives in τ: zero
/// slope and curvature at both ends, so a blend along it starts and ends without a jerk step.
#[inline]
pub fn smoothstep(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (
        t3 * (10.0 - 15.0 * t + 6.0 * t2),
        30.0 * t2 * (1.0 - t) * (1.0 - t),
        60.0 * t * (1.0 - t) * (1.0 - 2.0 * t),
    )
}

/// `(1 - s) a + s b` along the blend, with the derivative terms of the moving weight:
/// velocity gets s' (b - a), acceleration 2 s' (v_b - v_a) + s'' (b - a).
fn blend(a: &MdaOutput, b: &MdaOutput, s: (f64, f64, f64)) -> MdaOutput {
    let (w, dw, ddw) = s;
    let mix = |x: f64, y: f64| (1.0 - w) * x + w * y;
    let pa = a.pose.to_array();
    let pb = b.pose.to_array();
    let mut p = [0.0; 6];
    for i in 0..6 {
        p[i] = mix(pa[i], pb[i]);
    }
    let dpos = b.pose.position() - a.pose.position();
    let dvel = b.velocity - a.velocity;
    let dang = Vector3::new(pb[3] - pa[3], pb[4] - pa[4], pb[5] - pa[5]);
    let velocity = a.velocity * (1.0 - w) + b.velocity * w + dpos * dw;
    let accel = a.accel * (1.0 - w) + b.accel * w + dvel * (2.0 * dw) + dpos * ddw;
    let rates = EulerAngles::new(
        mix(a.euler_rates.roll, b.euler_rates.roll) + dw * dang.x,
        mix(a.euler_rates.pitch, b.euler_rates.pitch) + dw * dang.y,
        mix(a.euler_rates.yaw, b.euler_rates.yaw) + dw * dang.z,
    );
    MdaOutput {
        pose: Pose::from_array(p),
        accel,
        velocity,
        euler_rates: rates,
        tilt: [mix(a.tilt[0], b.tilt[0]), mix(a.tilt[1], b.tilt[1])],
        tilt_rate: [mix(a.tilt_rate[0], b.tilt_rate[0]), mix(a.tilt_rate[1], b.tilt_rate[1])],
    }
}

/// The MDA of the active tuning, and during a switch the incoming one beside it.
#[derive(Debug)]
pub struct MdaStage {
    active: Box<Motion>,
    incoming: Option<Box<Motion>>,
    retired: Option<Box<Motion>>,
    /// Progress of the blend, τ in [0, 1].
    tau: f64,
    /// τ per tick.
    tau_step: f64,
    dt: f64,
}

impl MdaStage {
    pub fn new(active: Box<Motion>, transition_s: f64, dt: f64) -> Self {
        Self {
            active,
            incoming: None,
            retired: None,
            tau: 0.0,
            tau_step: dt / transition_s.max(dt),
            dt,
        }
    }

    pub fn active(&self) -> &Motion {
        &self.active
    }

    pub fn incoming(&self) -> Option<&Motion> {
        self.incoming.as_deref()
    }

    pub fn in_transition(&self) -> bool {
        self.incoming.is_some()
    }

    /// Progress of the blend in [0, 1] (0 when there is none).
    pub fn transition_progress(&self) -> f64 {
        if self.incoming.is_some() {
            self.tau
        } else {
            0.0
        }
    }

    /// Start blending to `next`. A switch while another is under way is refused: `next` comes
    /// back (see docs/daemon.md).
    pub fn begin_transition(&mut self, next: Box<Motion>) -> Result<(), Box<Motion>> {
        if self.incoming.is_some() || self.retired.is_some() {
            return Err(next);
        }
        self.incoming = Some(next);
        self.tau = 0.0;
        Ok(())
    }

    /// Replace the active motion at once (when the platform is parked: nothing to blend).
    pub fn replace(&mut self, next: Box<Motion>) -> Result<(), Box<Motion>> {
        if self.incoming.is_some() || self.retired.is_some() {
            return Err(next);
        }
        self.retired = Some(std::mem::replace(&mut self.active, next));
        Ok(())
    }

    /// The motion a finished switch replaced, for the caller to drop off the real-time thread.
    pub fn take_retired(&mut self) -> Option<Box<Motion>> {
        self.retired.take()
    }

    /// Reset every MDA to neutral with its baseline parameters.
    pub fn reset(&mut self) {
        self.active.mda.reset();
        if let Some(i) = &mut self.incoming {
            i.mda.reset();
        }
    }

    /// Finish any blend now, keeping the incoming tuning (used when the platform parks).
    pub fn settle(&mut self) {
        if let Some(next) = self.incoming.take() {
            self.retired = Some(std::mem::replace(&mut self.active, next));
        }
    }

    /// The adaptive parameters of the active tuning.
    pub fn params(&self) -> [f64; 16] {
        self.active.mda.params()
    }

    pub fn scales(&self) -> &PerceptionScales {
        &self.active.scales
    }

    #[inline]
    pub fn tick(&mut self, f: &Vector3<f64>, w: &Vector3<f64>) -> MdaOutput {
        let a = self.active.mda.tick(f, w);
        let Some(incoming) = &mut self.incoming else {
            return a;
        };
        let b = incoming.mda.tick(f, w);
        let (s, ds, dds) = smoothstep(self.tau);
        // Derivatives of s in time: τ advances by tau_step each dt.
        let rate = self.tau_step / self.dt;
        let out = blend(&a, &b, (s, ds * rate, dds * rate * rate));
        self.tau += self.tau_step;
        if self.tau >= 1.0 {
            let next = self.incoming.take().expect("incoming is set");
            self.retired = Some(std::mem::replace(&mut self.active, next));
            self.tau = 0.0;
        }
        out
    }
}

/// What cueing produced for one tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Cue {
    /// The newest sample was rejected; the MDA ran on the last good one.
    pub rejection: Option<Rejection>,
    /// The MDA produced a non-finite value and was reset; its output was replaced by neutral.
    pub fault: bool,
    /// The sample the MDA was fed.
    pub input: AircraftSample,
    pub mda: MdaOutput,
    pub buffet: BuffetSample,
    /// The cue: the MDA's pose with the buffet's heave added.
    pub pose: Pose,
    pub cab: CabMotion,
    pub perception_error: f64,
}

/// Validation, the MDA stage, the buffet and the cab motion.
#[derive(Debug)]
pub struct Cueing {
    pub validator: InputValidator,
    pub motion: MdaStage,
    pub buffet: Option<Buffet>,
    /// The last sample that passed validation.
    pub held: AircraftSample,
    pub perception: PerceptionStats,
    pub faults: u64,
}

/// What the cueing is fed on a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CueInput<'a> {
    /// A new sample from the flight model.
    Sample(&'a AircraftSample),
    /// No new sample: keep the last good one.
    Hold,
    /// The input is stale: feed the neutral aircraft so the platform washes out.
    Neutral,
}

impl Cueing {
    pub fn new(motion: Box<Motion>, config: &Config, dt: f64) -> Self {
        Self {
            validator: InputValidator::new(config.validation),
            motion: MdaStage::new(motion, config.loop_.transition_time_s, dt),
            buffet: config.buffet.enabled.then(|| Buffet::new(config.buffet.seed)),
            held: AircraftSample::neutral(),
            perception: PerceptionStats::default(),
            faults: 0,
        }
    }

    /// Back to neutral: MDA states and parameters, buffet, perception statistics. The last good
    /// sample is kept: it is still the aircraft's state.
    pub fn reset(&mut self) {
        self.motion.reset();
        if let Some(b) = &mut self.buffet {
            b.reset();
        }
        self.perception = PerceptionStats::default();
    }

    #[inline]
    pub fn tick(&mut self, input: CueInput<'_>, check_sequence: bool) -> Cue {
        // 1. Validation: a bad sample never reaches the MDA.
        let mut rejection = None;
        let used = match input {
            CueInput::Sample(s) => {
                match self.validator.check(s, check_sequence) {
                    Ok(()) => self.held = *s,
                    Err(r) => rejection = Some(r),
                }
                self.held
            }
            CueInput::Hold => self.held,
            CueInput::Neutral => AircraftSample {
                seq: self.held.seq,
                time_s: self.held.time_s,
                ..AircraftSample::neutral()
            },
        };
        // 2. The motion drive algorithm (two of them, blended, during a tuning switch).
        let mut mda = self.motion.tick(&used.specific_force, &used.angular_rate);
        let fault = !mda.is_finite();
        if fault {
            self.motion.reset();
            self.faults += 1;
            mda = MdaOutput::default();
        }
        // 3. Stall buffet, added as heave (Section 7.1.2).
        let buffet = match &mut self.buffet {
            Some(b) => b.step(used.alpha_rad / crate::constants::DEG, used.flap_deg),
            None => BuffetSample::default(),
        };
        let mut pose = mda.pose;
        pose.z += buffet.pos_m;
        let mut accel = mda.accel;
        accel.z += buffet.accel_mps2;
        // 4. What the cab feels, and the perception error (eqs. 5.1-5.2).
        let cab = cab_motion(&pose, &accel, &mda.euler_rates);
        let perception_error = perception_error(&cab, &used.specific_force, &used.angular_rate, self.motion.scales());
        self.perception.add(perception_error);
        Cue {
            rejection,
            fault,
            input: used,
            mda,
            buffet,
            pose,
            cab,
            perception_error,
        }
    }
}

/// The whole offline chain: cueing, then kinematics and the limiter.
#[derive(Debug)]
pub struct Pipeline {
    pub cueing: Cueing,
    pub limiter: Limiter,
}

impl Pipeline {
    pub fn new(tuning: &Tuning, config: &Config, geometry: Geometry, dt: f64) -> Self {
        Self {
            cueing: Cueing::new(Box::new(Motion::new(tuning, config, dt)), config, dt),
            limiter: Limiter::new(geometry, dt),
        }
    }

    #[inline]
    pub fn tick(&mut self, sample: &AircraftSample, check_sequence: bool) -> (Cue, LimiterOutput) {
        let cue = self.cueing.tick(CueInput::Sample(sample), check_sequence);
        // 5. Inverse kinematics and the safety limiter, last before the wire.
        let legs = self.limiter.apply(&cue.pose);
        (cue, legs)
    }
}

/// The aircraft sample of a scenario row.
pub fn sample_of(seq: u64, t: f64, f: Vector3<f64>, w: Vector3<f64>, alpha_deg: f64, flap_deg: f64) -> AircraftSample {
    AircraftSample {
        seq,
        time_s: t,
        specific_force: f,
        angular_rate: w,
        alpha_rad: alpha_deg * crate::constants::DEG,
        flap_deg,
    }
}
