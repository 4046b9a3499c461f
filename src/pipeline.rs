//! The 180 Hz pipeline, one explicit ordered chain per tick, shared by `replay`, `serve` and
//! `bench`: validation → MDA → buffet → cab motion → kinematics and limiter.
//!
//! Nothing here allocates, locks or does I/O (tests/no_alloc.rs counts it).

use nalgebra::Vector3;

use crate::config::Config;
use crate::frames::Pose;
use crate::mda::{Mda, MdaOutput};
use crate::perception::{cab_motion, perception_error, CabMotion, PerceptionScales, PerceptionStats};
use crate::tuning::Tuning;
use crate::validate::{AircraftSample, InputValidator, Rejection};

/// Everything one tick produced.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TickResult {
    /// The sample was rejected; the MDA ran on the last good one.
    pub rejection: Option<Rejection>,
    /// The MDA produced a non-finite value and was reset; its output was replaced by neutral.
    pub mda_fault: bool,
    pub mda: MdaOutput,
    /// The commanded pose, buffet included, before the limiter.
    pub pose: Pose,
    pub cab: CabMotion,
    pub perception_error: f64,
}

/// The chain of one tuning, from aircraft sample to commanded pose.
#[derive(Debug, Clone)]
pub struct Pipeline {
    pub validator: InputValidator,
    pub mda: Mda,
    pub scales: PerceptionScales,
    /// The last sample that passed validation: what the MDA is fed after a rejection.
    pub held: AircraftSample,
    pub perception: PerceptionStats,
    pub mda_faults: u64,
}

impl Pipeline {
    pub fn new(tuning: &Tuning, config: &Config, dt: f64) -> Self {
        Self {
            validator: InputValidator::new(config.validation),
            mda: Mda::new(tuning, &config.capabilities, dt),
            scales: PerceptionScales::of(tuning),
            held: AircraftSample::neutral(),
            perception: PerceptionStats::default(),
            mda_faults: 0,
        }
    }

    /// One tick of the pipeline for `sample`.
    #[inline]
    pub fn tick(&mut self, sample: &AircraftSample, check_sequence: bool) -> TickResult {
        // 1. Validation: a bad sample never reaches the MDA.
        let rejection = self.validator.check(sample, check_sequence).err();
        if rejection.is_none() {
            self.held = *sample;
        }
        let input = self.held;
        // 2. The motion drive algorithm.
        let mut mda = self.mda.tick(&input.specific_force, &input.angular_rate);
        let mda_fault = !mda.is_finite();
        if mda_fault {
            self.mda.reset();
            self.mda_faults += 1;
            mda = MdaOutput::default();
        }
        let pose = mda.pose;
        // 3. What the cab feels, and the perception error (eqs. 5.1-5.2).
        let cab = cab_motion(&pose, &mda.accel, &mda.euler_rates);
        let perception_error = perception_error(&cab, &input.specific_force, &input.angular_rate, &self.scales);
        self.perception.add(perception_error);
        TickResult {
            rejection,
            mda_fault,
            mda,
            pose,
            cab,
            perception_error,
        }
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
