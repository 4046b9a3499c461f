//! The shared-memory protocol: the payloads of the four iceoryx2 services and their names.
//!
//! This file is the one source of truth: `docs/protocol.md`, `clients/python/hexcue_protocol.py`
//! and `clients/c/hexcue_protocol.h` mirror it, and `tests/protocol_layout.rs` checks every
//! field's offset in all three against the offsets the compiler gives here. Payloads are
//! `#[repr(C)]` plain data with fixed iceoryx2 type names; fields are only ever appended.

use iceoryx2::prelude::*;

/// The services, under a prefix: `PREFIX/aircraft` etc.
pub const AIRCRAFT_SERVICE: &str = "aircraft";
pub const ACTUATORS_SERVICE: &str = "actuators";
pub const CONTROL_SERVICE: &str = "control";
pub const TELEMETRY_SERVICE: &str = "telemetry";

/// Samples a subscriber of the daemon's outputs (actuators, telemetry) may hold when hexcue
/// creates those services: 64 ticks, 0.36 s, so a platform or recorder descheduled for a few
/// ticks loses nothing. A service another client created with iceoryx2's defaults holds 2.
pub const SUBSCRIBER_BUFFER: usize = 64;

/// The full service name of one of the services under `prefix`.
pub fn service_name(prefix: &str, service: &str) -> String {
    format!("{prefix}/{service}")
}

/// Published by the flight model: the aircraft at the pilot reference point.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexcue::AircraftState")]
#[repr(C)]
pub struct AircraftState {
    /// Sequence number, increasing by one per sample.
    pub seq: u64,
    /// Simulation time of the sample, s.
    pub time_s: f64,
    /// Specific force at the pilot reference point, aircraft body axes (x forward, y right,
    /// z down), m/s^2. Level flight reads about (0, 0, -9.81).
    pub specific_force_mps2: [f64; 3],
    /// Body rates p, q, r, rad/s.
    pub angular_rate_radps: [f64; 3],
    /// Angle of attack, rad.
    pub alpha_rad: f64,
    /// Flap setting, deg.
    pub flap_deg: f64,
    /// CLOCK_MONOTONIC when the sample was published, ns (0: unknown). Lets the daemon report the
    /// age of the input each command was computed from.
    pub publish_monotonic_ns: u64,
}

/// Leg flag bits of [`ActuatorCommand::leg_flags`]: 1 below minimum, 2 above maximum, 4 speed,
/// 8 acceleration, 16 clamped (defined with the limiter that raises them).
pub use crate::platform::flags::LegFlags as leg_flags;

/// Status bits of [`ActuatorCommand::status_flags`].
pub mod status_flags {
    /// No new aircraft sample for longer than the stale limit: the MDA is fed the neutral aircraft.
    pub const INPUT_STALE: u32 = 1;
    /// The newest aircraft sample was rejected by the validator.
    pub const INPUT_INVALID: u32 = 2;
    /// A blend between two tunings is in progress.
    pub const TUNING_TRANSITION: u32 = 4;
    /// The previous tick missed its deadline (and was skipped).
    pub const DEADLINE_OVERRUN: u32 = 8;
    /// The pipeline produced a non-finite value; the MDA was reset (added to the contract's bits).
    pub const PIPELINE_FAULT: u32 = 16;
}

/// The daemon's state, [`ActuatorCommand::state`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum DaemonState {
    Parked = 0,
    Engaging = 1,
    Running = 2,
    Parking = 3,
    Fault = 4,
}

impl DaemonState {
    pub fn from_u32(v: u32) -> Option<Self> {
        Some(match v {
            0 => DaemonState::Parked,
            1 => DaemonState::Engaging,
            2 => DaemonState::Running,
            3 => DaemonState::Parking,
            4 => DaemonState::Fault,
            _ => return None,
        })
    }

    pub fn name(&self) -> &'static str {
        match self {
            DaemonState::Parked => "parked",
            DaemonState::Engaging => "engaging",
            DaemonState::Running => "running",
            DaemonState::Parking => "parking",
            DaemonState::Fault => "fault",
        }
    }
}

/// Published by the daemon every tick: what the actuators are to do.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hexcue::ActuatorCommand")]
#[repr(C)]
pub struct ActuatorCommand {
    /// Sequence number of the command, one per tick (a skipped tick skips a number).
    pub seq: u64,
    /// `seq` of the aircraft sample this command was computed from (0: none yet).
    pub input_seq: u64,
    /// Daemon time since start (CLOCK_MONOTONIC), s.
    pub time_s: f64,
    /// Leg lengths, m, legs 1-6.
    pub length_m: [f64; 6],
    /// Leg speeds, m/s.
    pub speed_mps: [f64; 6],
    /// The commanded pose after the limiter: x, y, z (m), roll, pitch, yaw (rad).
    pub pose: [f64; 6],
    /// Per-leg [`leg_flags`].
    pub leg_flags: [u32; 6],
    /// [`status_flags`].
    pub status_flags: u32,
    /// [`DaemonState`].
    pub state: u32,
    /// The active tuning's name, NUL-padded.
    pub tuning: [u8; 32],
    /// Age of the input sample when it was used, s (its publish time to this tick; -1: unknown).
    pub input_age_s: f64,
}

impl Default for ActuatorCommand {
    fn default() -> Self {
        Self {
            seq: 0,
            input_seq: 0,
            time_s: 0.0,
            length_m: [0.0; 6],
            speed_mps: [0.0; 6],
            pose: [0.0; 6],
            leg_flags: [0; 6],
            status_flags: 0,
            state: 0,
            tuning: [0; 32],
            input_age_s: -1.0,
        }
    }
}

/// Percentiles of a timing distribution, ns.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexcue::Percentiles")]
#[repr(C)]
pub struct Percentiles {
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub max_ns: u64,
}

/// Published by the daemon at 10 Hz: how the loop is doing.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hexcue::Telemetry")]
#[repr(C)]
pub struct Telemetry {
    pub seq: u64,
    /// Daemon time since start, s.
    pub time_s: f64,
    /// Ticks run since start.
    pub tick_count: u64,
    /// Compute time of a tick, since start.
    pub compute: Percentiles,
    /// Wake-up lateness of the loop (wake time minus deadline), since start.
    pub lateness: Percentiles,
    /// Ticks that missed their deadline (and were skipped).
    pub overruns: u64,
    /// Aircraft samples rejected by the validator.
    pub rejected_inputs: u64,
    /// Ticks on which the input was stale.
    pub stale_ticks: u64,
    /// Age of the newest input, s (-1: none yet).
    pub input_age_s: f64,
    /// [`DaemonState`].
    pub state: u32,
    /// [`status_flags`] of the latest command.
    pub status_flags: u32,
    /// The active tuning, NUL-padded.
    pub tuning: [u8; 32],
    /// The adaptive parameters px1 px2 px4 px5 px7 px8 py1 py2 py4 py5 py7 py8 pz1 pz2 ppsi1 ppsi2.
    pub params: [f64; 16],
    /// The running perception error, eq. 5.2 (RMS since the last engage), and the latest eq. 5.1.
    pub perception_error_rms: f64,
    pub perception_error: f64,
    /// Ticks on which the limiter changed at least one leg.
    pub limited_ticks: u64,
    /// Pipeline faults (non-finite values) since start.
    pub pipeline_faults: u64,
    /// Commands computed but never published (the wire queue was full or no sample could be
    /// loaned) since start.
    pub commands_dropped: u64,
}

impl Default for Telemetry {
    fn default() -> Self {
        Self {
            seq: 0,
            time_s: 0.0,
            tick_count: 0,
            compute: Percentiles::default(),
            lateness: Percentiles::default(),
            overruns: 0,
            rejected_inputs: 0,
            stale_ticks: 0,
            input_age_s: -1.0,
            state: 0,
            status_flags: 0,
            tuning: [0; 32],
            params: [0.0; 16],
            perception_error_rms: 0.0,
            perception_error: 0.0,
            limited_ticks: 0,
            pipeline_faults: 0,
            commands_dropped: 0,
        }
    }
}

/// Commands of the control service.
pub mod command {
    pub const ENGAGE: u32 = 1;
    pub const PARK: u32 = 2;
    /// Set the tuning named in [`super::ControlRequest::tuning`].
    pub const SET_TUNING: u32 = 3;
    /// Re-read and validate the tuning directory.
    pub const RELOAD: u32 = 4;
    pub const STATUS: u32 = 5;
}

/// A request to the control service (request-response).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexcue::ControlRequest")]
#[repr(C)]
pub struct ControlRequest {
    /// Chosen by the client; echoed in the response.
    pub request_id: u64,
    /// One of [`command`].
    pub command: u32,
    pub _reserved: u32,
    /// The tuning for [`command::SET_TUNING`], NUL-padded.
    pub tuning: [u8; 32],
}

/// The answer to a [`ControlRequest`].
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hexcue::ControlResponse")]
#[repr(C)]
pub struct ControlResponse {
    pub request_id: u64,
    /// 1: accepted, 0: refused.
    pub accepted: u32,
    /// [`DaemonState`] after the request was taken.
    pub state: u32,
    /// The active tuning, NUL-padded.
    pub tuning: [u8; 32],
    /// The tuning being blended in, if a transition is in progress, NUL-padded.
    pub next_tuning: [u8; 32],
    /// Why the request was refused, or what was done, NUL-padded UTF-8.
    pub message: [u8; 192],
    pub tick_count: u64,
    pub overruns: u64,
    /// Number of tunings loaded.
    pub tunings_loaded: u32,
    pub status_flags: u32,
}

impl Default for ControlResponse {
    fn default() -> Self {
        Self {
            request_id: 0,
            accepted: 0,
            state: 0,
            tuning: [0; 32],
            next_tuning: [0; 32],
            message: [0; 192],
            tick_count: 0,
            overruns: 0,
            tunings_loaded: 0,
            status_flags: 0,
        }
    }
}

/// Write `s` into a NUL-padded byte field, truncating on a character boundary.
pub fn write_str<const N: usize>(field: &mut [u8; N], s: &str) {
    *field = [0; N];
    let mut end = s.len().min(N - 1);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    field[..end].copy_from_slice(&s.as_bytes()[..end]);
}

/// A NUL-padded byte field as text.
pub fn read_str(field: &[u8]) -> &str {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    std::str::from_utf8(&field[..end]).unwrap_or("")
}

/// A NUL-padded array from a string, for building payloads.
pub fn fixed_str<const N: usize>(s: &str) -> [u8; N] {
    let mut f = [0; N];
    write_str(&mut f, s);
    f
}

/// One field of a payload: name, offset, size (bytes) and type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
    pub ty: &'static str,
}

/// One payload: its Rust name, fields and total size.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PayloadLayout {
    pub name: &'static str,
    pub fields: Vec<FieldLayout>,
    pub size: usize,
}

/// Every field of every payload with its offset, size and type: what `docs/protocol.md` and the
/// Python and C mirrors are checked against.
pub fn layout() -> Vec<PayloadLayout> {
    use std::mem::{offset_of, size_of};
    macro_rules! fields {
        ($t:ty, $( $f:ident : $ty:literal ),* ) => {
            PayloadLayout {
                name: stringify!($t),
                fields: vec![ $( FieldLayout { name: stringify!($f), offset: offset_of!($t, $f), size: size_of_field(|v: &$t| &v.$f), ty: $ty } ),* ],
                size: size_of::<$t>(),
            }
        };
    }
    fn size_of_field<T, F>(_: impl Fn(&T) -> &F) -> usize {
        size_of::<F>()
    }
    vec![
        fields!(AircraftState, seq: "u64", time_s: "f64", specific_force_mps2: "f64[3]", angular_rate_radps: "f64[3]", alpha_rad: "f64", flap_deg: "f64", publish_monotonic_ns: "u64"),
        fields!(ActuatorCommand, seq: "u64", input_seq: "u64", time_s: "f64", length_m: "f64[6]", speed_mps: "f64[6]", pose: "f64[6]", leg_flags: "u32[6]", status_flags: "u32", state: "u32", tuning: "u8[32]", input_age_s: "f64"),
        fields!(Percentiles, p50_ns: "u64", p99_ns: "u64", max_ns: "u64"),
        fields!(Telemetry, seq: "u64", time_s: "f64", tick_count: "u64", compute: "Percentiles", lateness: "Percentiles", overruns: "u64", rejected_inputs: "u64", stale_ticks: "u64", input_age_s: "f64", state: "u32", status_flags: "u32", tuning: "u8[32]", params: "f64[16]", perception_error_rms: "f64", perception_error: "f64", limited_ticks: "u64", pipeline_faults: "u64", commands_dropped: "u64"),
        fields!(ControlRequest, request_id: "u64", command: "u32", _reserved: "u32", tuning: "u8[32]"),
        fields!(ControlResponse, request_id: "u64", accepted: "u32", state: "u32", tuning: "u8[32]", next_tuning: "u8[32]", message: "u8[192]", tick_count: "u64", overruns: "u64", tunings_loaded: "u32", status_flags: "u32"),
    ]
}

/// CLOCK_MONOTONIC now, ns: the clock every process of the chain shares.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}
