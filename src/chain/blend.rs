//! The MDA stage of the chain: the active tuning's motion drive algorithm and, during a tuning
//! switch, the incoming one beside it, blended bumplessly along a quintic smoothstep.
//!
//! A tuning switch hands a [`Motion`] built elsewhere to [`MdaStage::begin_transition`]; the box
//! comes back holding what it displaced, to be dropped elsewhere too (never on the real-time
//! thread).

use nalgebra::Vector3;

use crate::algo::frames::{EulerAngles, Pose};
use crate::algo::mda::Capabilities;
use crate::algo::mda::Tuning;
use crate::algo::mda::{Mda, MdaOutput};
use crate::algo::perception::PerceptionScales;
use crate::algo::platform::geometry::Geometry;
use crate::chain::mpc::{MpcMotion, SolveWait};

/// A tuning's name as the wire carries it: NUL-padded to 32 bytes (contract, `ActuatorCommand.tuning`).
pub type TuningName = [u8; 32];

/// `name` NUL-padded into 32 bytes, cut at a character boundary.
pub fn tuning_name(name: &str) -> TuningName {
    let mut f = [0u8; 32];
    let mut end = name.len().min(31);
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    f[..end].copy_from_slice(&name.as_bytes()[..end]);
    f
}

/// The text of a NUL-padded name.
pub fn tuning_name_str(name: &TuningName) -> &str {
    let end = name.iter().position(|&b| b == 0).unwrap_or(name.len());
    std::str::from_utf8(&name[..end]).unwrap_or("")
}

/// One tuning, ready to run: its MDA (for an MPC tuning, the fallback beside the MPC) and what
/// the perception error divides by.
#[derive(Debug, Clone)]
pub struct Motion {
    /// The tuning's name, NUL-padded, as the wire carries it.
    pub name: TuningName,
    pub mda: Mda,
    /// The MPC of an `algorithm = "mpc"` tuning, with its solver's thread (`chain::mpc`).
    pub mpc: Option<MpcMotion>,
    pub scales: PerceptionScales,
}

impl Motion {
    /// A tuning ready to run on `geometry` at tick period `dt`. For an MPC tuning this builds its
    /// QP and starts its solver's thread: not on the loop.
    pub fn new(tuning: &Tuning, capabilities: &Capabilities, geometry: &Geometry, dt: f64) -> Self {
        Self {
            name: tuning_name(&tuning.name),
            mda: Mda::new(tuning, capabilities, dt),
            mpc: tuning.mpc.as_ref().map(|m| MpcMotion::new(m, capabilities, geometry, dt)),
            scales: PerceptionScales::of(tuning),
        }
    }

    /// Offline (replay, reports, tests): an MPC waits for its solves, so the commands do not
    /// depend on the machine's load (docs/mpc.md).
    pub fn offline(mut self: Box<Self>) -> Box<Self> {
        if let Some(m) = &mut self.mpc {
            m.wait = SolveWait::Complete;
        }
        self
    }

    pub fn name(&self) -> &str {
        tuning_name_str(&self.name)
    }

    /// One tick of the tuning's motion; for an MPC, whether it fell back comes with it.
    #[inline]
    pub fn tick(&mut self, f: &Vector3<f64>, w: &Vector3<f64>) -> (MdaOutput, bool) {
        match &mut self.mpc {
            Some(m) => {
                let out = m.tick(&mut self.mda, f, w);
                (out, m.fell_back)
            }
            None => (self.mda.tick(f, w), false),
        }
    }

    fn reset(&mut self) {
        self.mda.reset();
        if let Some(m) = &mut self.mpc {
            m.reset();
        }
    }

    fn settle(&mut self, f: &Vector3<f64>, w: &Vector3<f64>) -> MdaOutput {
        let steady = self.mda.settle(f, w);
        if let Some(m) = &mut self.mpc {
            m.settle(f, w, &steady);
        }
        steady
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
///
/// Both live inline, in two slots: a new tuning arrives boxed (built off the real-time thread)
/// and its contents are swapped into the free slot, so the box goes back holding what the slot
/// held before, to be dropped off the loop. Nothing here allocates or frees, and the whole stage
/// (so the daemon's per-tick state) can be copied without touching the heap: the loop warms its
/// caches by running a copy of the tick ahead of its deadline (`runtime::daemon::rt_loop`).
#[derive(Debug, Clone)]
pub struct MdaStage {
    slots: [Motion; 2],
    /// The slot of the active tuning; the other is the incoming one while `blending`.
    active: usize,
    blending: bool,
    /// Progress of the blend, τ in [0, 1].
    tau: f64,
    /// τ per tick.
    tau_step: f64,
    dt: f64,
    /// This tick's command (or a part of it, during a blend) came from an MPC's fallback.
    fell_back: bool,
}

impl MdaStage {
    pub fn new(active: Box<Motion>, transition_s: f64, dt: f64) -> Self {
        let spare = (*active).clone();
        Self {
            slots: [*active, spare],
            active: 0,
            blending: false,
            tau: 0.0,
            tau_step: dt / transition_s.max(dt),
            dt,
            fell_back: false,
        }
    }

    pub fn active(&self) -> &Motion {
        &self.slots[self.active]
    }

    pub fn incoming(&self) -> Option<&Motion> {
        self.blending.then(|| &self.slots[1 - self.active])
    }

    pub fn in_transition(&self) -> bool {
        self.blending
    }

    /// Progress of the blend in [0, 1] (0 when there is none).
    pub fn transition_progress(&self) -> f64 {
        if self.blending {
            self.tau
        } else {
            0.0
        }
    }

    /// Start blending to `next`; the box comes back holding what the free slot held (to be
    /// dropped off the real-time thread). A switch while another is under way is refused: `next`
    /// comes back as it was (see docs/daemon.md).
    pub fn begin_transition(&mut self, mut next: Box<Motion>) -> Result<Box<Motion>, Box<Motion>> {
        if self.blending {
            return Err(next);
        }
        std::mem::swap(&mut self.slots[1 - self.active], &mut *next);
        self.blending = true;
        self.tau = 0.0;
        Ok(next)
    }

    /// Replace the active motion at once (when the platform is parked: nothing to blend); the box
    /// comes back holding the motion it replaced.
    pub fn replace(&mut self, mut next: Box<Motion>) -> Result<Box<Motion>, Box<Motion>> {
        if self.blending {
            return Err(next);
        }
        std::mem::swap(&mut self.slots[self.active], &mut *next);
        Ok(next)
    }

    /// Reset every MDA to neutral with its baseline parameters.
    pub fn reset(&mut self) {
        for s in &mut self.slots {
            s.reset();
        }
    }

    /// Start from the flight as it is: any blend finished, every filter at the steady state of
    /// the constant input (f, ω); the MDA's output there.
    pub fn settle(&mut self, specific_force: &Vector3<f64>, body_rates: &Vector3<f64>) -> MdaOutput {
        self.finish_transition();
        self.slots[self.active].settle(specific_force, body_rates)
    }

    /// Finish any blend now, keeping the incoming tuning (used when the platform parks).
    pub fn finish_transition(&mut self) {
        if self.blending {
            self.active = 1 - self.active;
            self.blending = false;
            self.tau = 0.0;
        }
    }

    /// The adaptive parameters of the active tuning.
    pub fn params(&self) -> [f64; 16] {
        self.active().mda.params()
    }

    /// The solve time of an MPC solution the active tuning first saw on the last tick, s.
    pub fn mpc_solve_s(&self) -> Option<f64> {
        self.active().mpc.as_ref().and_then(|m| m.new_solve_s)
    }

    /// The last tick's command came (in part, during a blend) from an MPC's fallback.
    pub fn fell_back(&self) -> bool {
        self.fell_back
    }

    pub fn scales(&self) -> &PerceptionScales {
        &self.active().scales
    }

    #[inline]
    pub fn tick(&mut self, f: &Vector3<f64>, w: &Vector3<f64>) -> MdaOutput {
        let (first, second) = self.slots.split_at_mut(1);
        let (active, incoming) = if self.active == 0 {
            (&mut first[0], &mut second[0])
        } else {
            (&mut second[0], &mut first[0])
        };
        let (a, a_fell_back) = active.tick(f, w);
        self.fell_back = a_fell_back;
        if !self.blending {
            return a;
        }
        let (b, b_fell_back) = incoming.tick(f, w);
        self.fell_back |= b_fell_back;
        let (s, ds, dds) = smoothstep(self.tau);
        // Derivatives of s in time: τ advances by tau_step each dt.
        let rate = self.tau_step / self.dt;
        let out = blend(&a, &b, (s, ds * rate, dds * rate * rate));
        self.tau += self.tau_step;
        if self.tau >= 1.0 {
            self.finish_transition();
        }
        out
    }
}
