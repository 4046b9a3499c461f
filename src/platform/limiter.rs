//! The safety limiter: the last stage before the wire.
//!
//! It takes any pose (a non-finite one included) and returns six leg lengths that are always
//! finite, inside the usable range `[min + margin, max - margin]`, and within the leg speed and
//! acceleration limits relative to its own previous outputs, every tick, for any input sequence.
//!
//! Each tick:
//!
//! 1. **Position.** A pose whose legs do not all fit the usable range is pulled back toward neutral
//!    along the straight line in pose space, `pose.scaled(s)`, with s in [0, 1] the largest value
//!    found by a bracketed search (bisection safeguarded regula falsi) for which every leg fits.
//!    Neutral (s = 0) always fits (the geometry loader checks it), so a target always exists. A
//!    non-finite pose is not pulled back: the legs hold, decelerating to rest where they are, and
//!    the output pose is the last finite one.
//! 2. **Rate.** Per leg, the output speed v' must satisfy, at once:
//!    `|v'| <= v_max`, `|v' - v| <= a_max dt` (v the previous output speed), and the braking
//!    constraint `L + v' dt + D(v') <= hi`, `L + v' dt - D(-v') >= lo`, where D(v) is the distance
//!    the leg covers after this tick if it then brakes at `a_max` every tick (discrete, exact:
//!    `D(v) = dt (n v - a_max dt n (n + 1) / 2)`, `n = floor(v / (a_max dt))`). The braking
//!    constraint contains the position constraint and is invariant: if the previous output
//!    satisfied it, braking at full deceleration satisfies it again, so the set of allowed v' is
//!    never empty, whatever comes in. The leg takes the command's speed `(T - L) / dt` exactly
//!    when it is allowed (a command within every limit passes unchanged, bit for bit); otherwise
//!    and it arrives at nearly the target's own speed u (`|(T - L)/dt - u| <= a_max dt`, which
//!    holds for a leg that tracked last tick); otherwise it heads for the target time-optimally
//!    (the fastest approach from which it can still stop on a target moving at u), clamped to
//!    the allowed interval, so that it joins the target without overshoot.
//!
//! Nothing here allocates, locks or does I/O.

use crate::frames::Pose;

use super::flags::LegFlags;
use super::geometry::{Geometry, LEGS};
use super::kinematics::{forward_kinematics, leg_lengths};

/// What the limiter sends to the wire for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimiterOutput {
    /// Leg lengths, m: finite, in [min + margin, max - margin].
    pub length_m: [f64; LEGS],
    /// Leg speeds, m/s: (this length - previous length) / dt.
    pub speed_mps: [f64; LEGS],
    /// Per-leg flag bits ([`LegFlags`]).
    pub leg_flags: [u32; LEGS],
    /// The pose after pull-back (the input scaled toward neutral if it did not fit; the last
    /// finite pose if the input was not finite). The legs track it within the rate limits.
    pub pose: Pose,
}

/// Relative tolerance on the speed and acceleration flags of the command, so that a command
/// exactly at a limit is not flagged by rounding.
const FLAG_TOLERANCE: f64 = 1e-9;

/// `x > limit`, or x is not a number.
#[inline]
fn exceeds(x: f64, limit: f64) -> bool {
    x.is_nan() || x > limit
}

/// The safety limiter. Create with [`Limiter::new`], then call [`Limiter::apply`] every tick.
#[derive(Debug, Clone)]
pub struct Limiter {
    geometry: Geometry,
    dt: f64,
    lo: f64,
    hi: f64,
    v_max: f64,
    /// Largest speed change per tick, m/s.
    dv: f64,
    /// `v_max dt + D(v_max)`: beyond this distance to a limit the braking constraint is slack.
    f_vmax: f64,
    /// Bound on |x|, |y|, |z| of any pose that fits (|leg| + |p| + |b|), m.
    translation_bound: f64,
    length: [f64; LEGS],
    speed: [f64; LEGS],
    target: [f64; LEGS],
    command: [f64; LEGS],
    command_speed: [f64; LEGS],
    command_valid: bool,
    pose: Pose,
}

impl Limiter {
    /// A limiter for `geometry` ticking every `dt` seconds, at rest at neutral.
    pub fn new(geometry: Geometry, dt: f64) -> Limiter {
        assert!(dt > 0.0 && dt.is_finite(), "tick period must be positive");
        let (lo, hi) = geometry.usable_range_m();
        let dv = geometry.max_accel_mps2 * dt;
        let v_max = geometry.max_speed_mps;
        let radius = |j: &[nalgebra::Vector3<f64>; LEGS]| j.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let translation_bound = geometry.leg_max_m + radius(&geometry.base_joints_m) + radius(&geometry.platform_joints_m);
        let mut l = Limiter {
            geometry,
            dt,
            lo,
            hi,
            v_max,
            dv,
            f_vmax: 0.0,
            translation_bound,
            length: [0.0; LEGS],
            speed: [0.0; LEGS],
            target: [0.0; LEGS],
            command: [0.0; LEGS],
            command_speed: [0.0; LEGS],
            command_valid: false,
            pose: Pose::NEUTRAL,
        };
        l.f_vmax = v_max * dt + l.braking_distance(v_max);
        l.reset_to_pose(&Pose::NEUTRAL);
        l
    }

    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The last output lengths, m.
    pub fn lengths(&self) -> [f64; LEGS] {
        self.length
    }

    /// The last output speeds, m/s.
    pub fn speeds(&self) -> [f64; LEGS] {
        self.speed
    }

    /// Start again at rest at `lengths` (each clamped into the usable range; a non-finite one
    /// replaced by its neutral length). The output pose becomes the forward kinematics of those
    /// lengths (neutral if it does not converge). Not for the tick path: it runs a Newton solve.
    pub fn reset_to(&mut self, lengths: [f64; LEGS]) {
        let neutral = self.geometry.neutral_lengths_m();
        for i in 0..LEGS {
            let l = if lengths[i].is_finite() {
                lengths[i].clamp(self.lo, self.hi)
            } else {
                neutral[i]
            };
            self.length[i] = l;
        }
        self.pose = forward_kinematics(&self.geometry, &self.length, &Pose::NEUTRAL)
            .map(|s| s.pose)
            .unwrap_or(Pose::NEUTRAL);
        self.rest();
    }

    /// Start again at rest at `pose`, pulled back toward neutral if it does not fit.
    pub fn reset_to_pose(&mut self, pose: &Pose) {
        let pose = if pose.is_finite() { *pose } else { Pose::NEUTRAL };
        let (target, _) = self.pull_back(&pose, &leg_lengths(&self.geometry, &pose));
        self.length = leg_lengths(&self.geometry, &target);
        self.pose = target;
        self.rest();
    }

    fn rest(&mut self) {
        self.speed = [0.0; LEGS];
        self.target = self.length;
        self.command = self.length;
        self.command_speed = [0.0; LEGS];
        self.command_valid = false;
    }

    /// D(v): the distance covered after this tick by a leg leaving it at speed v >= 0 and then
    /// braking by `dv` every tick to rest.
    #[inline]
    fn braking_distance(&self, v: f64) -> f64 {
        if v <= 0.0 {
            return 0.0;
        }
        let n = (v / self.dv).floor();
        self.dt * (n * v - self.dv * n * (n + 1.0) * 0.5)
    }

    /// The largest speed v' such that `v' dt + D(v') <= room` (room: distance to the limit ahead),
    /// capped at `v_max`. `v dt + D(v)` is continuous, increasing and linear between multiples of
    /// `dv`, so it inverts in closed form.
    #[inline]
    fn max_speed_within(&self, room: f64) -> f64 {
        if room >= self.f_vmax {
            return self.v_max;
        }
        if room <= 0.0 {
            return room / self.dt;
        }
        let unit = self.dv * self.dt;
        // F(n) = unit n (n + 1) / 2 is the value at v = n dv; find F(n) <= room < F(n + 1).
        let mut n = ((1.0 + 8.0 * room / unit).sqrt() * 0.5 - 0.5).floor().max(0.0);
        while unit * (n + 1.0) * (n + 2.0) * 0.5 <= room {
            n += 1.0;
        }
        while n > 0.0 && unit * n * (n + 1.0) * 0.5 > room {
            n -= 1.0;
        }
        (room / (self.dt * (n + 1.0)) + self.dv * n * 0.5).min(self.v_max)
    }

    /// Worst violation of the usable range over the legs of `pose.scaled(s)`: <= 0 when it fits.
    #[inline]
    fn violation(&self, pose: &Pose, s: f64) -> f64 {
        let l = leg_lengths(&self.geometry, &pose.scaled(s));
        let mut worst = f64::NEG_INFINITY;
        for &li in &l {
            let v = (li - self.hi).max(self.lo - li);
            if v.is_nan() {
                return f64::INFINITY;
            }
            worst = worst.max(v);
        }
        worst
    }

    /// Pull a finite pose back toward neutral until it fits: returns the pose and the scale s.
    fn pull_back(&self, pose: &Pose, lengths: &[f64; LEGS]) -> (Pose, f64) {
        if lengths.iter().all(|&l| l >= self.lo && l <= self.hi) {
            return (*pose, 1.0);
        }
        // No pose that fits has a translation beyond `translation_bound`, and angles beyond pi
        // only wrap: search s in [0, s_cap].
        let a = pose.to_array();
        let mut s_cap: f64 = 1.0;
        for (k, v) in a.iter().enumerate() {
            let bound = if k < 3 { self.translation_bound } else { std::f64::consts::PI };
            if v.abs() > bound {
                s_cap = s_cap.min(bound / v.abs());
            }
        }
        let g_hi = self.violation(pose, s_cap);
        if g_hi <= 0.0 {
            return (pose.scaled(s_cap), s_cap);
        }
        let (mut s_lo, mut s_hi) = (0.0, s_cap);
        let mut g_lo = self.violation(pose, 0.0);
        let mut g_hi = g_hi;
        let mut side = 0i8;
        for i in 0..80 {
            if g_lo > -1e-10 || s_hi - s_lo <= 1e-13 * s_cap {
                break;
            }
            // Regula falsi with the Illinois modification, every fourth step a bisection.
            let mut s = if i % 4 == 3 {
                0.5 * (s_lo + s_hi)
            } else {
                s_lo - g_lo * (s_hi - s_lo) / (g_hi - g_lo)
            };
            if !(s > s_lo && s < s_hi) {
                s = 0.5 * (s_lo + s_hi);
            }
            let g = self.violation(pose, s);
            if g <= 0.0 {
                s_lo = s;
                g_lo = g;
                if side == -1 {
                    g_hi *= 0.5;
                }
                side = -1;
            } else {
                s_hi = s;
                g_hi = g;
                if side == 1 {
                    g_lo *= 0.5;
                }
                side = 1;
            }
        }
        (pose.scaled(s_lo), s_lo)
    }

    /// One tick: limit `pose` and return what goes on the wire.
    pub fn apply(&mut self, pose: &Pose) -> LimiterOutput {
        let mut flags = [0u32; LEGS];
        let finite = pose.is_finite();
        let mut target = self.length;
        let mut pulled = false;
        if finite {
            let command = leg_lengths(&self.geometry, pose);
            let (reference, reference_speed) = if self.command_valid {
                (self.command, self.command_speed)
            } else {
                (self.length, self.speed)
            };
            for i in 0..LEGS {
                let c = command[i];
                if c < self.lo {
                    flags[i] |= LegFlags::BELOW_MIN;
                }
                if exceeds(c, self.hi) {
                    flags[i] |= LegFlags::ABOVE_MAX;
                }
                let vc = (c - reference[i]) / self.dt;
                if exceeds(vc.abs(), self.v_max * (1.0 + FLAG_TOLERANCE)) {
                    flags[i] |= LegFlags::SPEED;
                }
                if exceeds((vc - reference_speed[i]).abs(), self.dv * (1.0 + FLAG_TOLERANCE)) {
                    flags[i] |= LegFlags::ACCEL;
                }
                self.command_speed[i] = vc;
            }
            self.command = command;
            self.command_valid = command.iter().all(|c| c.is_finite());
            let (p, s) = self.pull_back(pose, &command);
            pulled = s < 1.0;
            self.pose = p;
            target = if pulled { leg_lengths(&self.geometry, &p) } else { command };
        } else {
            self.command_valid = false;
        }

        let mut out = LimiterOutput {
            length_m: [0.0; LEGS],
            speed_mps: [0.0; LEGS],
            leg_flags: [0; LEGS],
            pose: self.pose,
        };
        for i in 0..LEGS {
            let (l, v, t) = (self.length[i], self.speed[i], target[i]);
            let ub = self.v_max.min(v + self.dv).min(self.max_speed_within(self.hi - l));
            let lb = (-self.v_max).max(v - self.dv).max(-self.max_speed_within(l - self.lo));
            let want = (t - l) / self.dt;
            let u = (t - self.target[i]) / self.dt;
            let (mut next, changed) = if lb > ub {
                // Only rounding can get here: brake.
                (l + (v - v.clamp(-self.dv, self.dv)) * self.dt, true)
            } else if !finite {
                // Hold: brake to rest as hard as allowed.
                (l + 0.0f64.clamp(lb, ub) * self.dt, true)
            } else if want >= lb && want <= ub && (want - u).abs() <= self.dv {
                // On the target (or one step from it, arriving at nearly its speed): follow it
                // exactly. A leg that tracked last tick has want = u.
                (t, false)
            } else {
                // Head for the target as fast as one can and still stop on it, supposing it keeps
                // its speed u: relative to it, the room left is T_prev - L.
                let room = self.target[i] - l;
                let approach = u + room.signum() * self.max_speed_within(room.abs());
                (l + approach.clamp(lb, ub) * self.dt, true)
            };
            next = next.clamp(self.lo, self.hi);
            self.target[i] = if finite { t } else { next };
            self.speed[i] = (next - l) / self.dt;
            self.length[i] = next;
            if changed || pulled || !finite {
                flags[i] |= LegFlags::CLAMPED;
            }
            out.length_m[i] = next;
            out.speed_mps[i] = self.speed[i];
            out.leg_flags[i] = flags[i];
        }
        out
    }
}
