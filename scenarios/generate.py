#!/usr/bin/env python3
"""Generate hexcue's scenario files.

Six upset scenarios after Ko (2012), Table 3.1 / Section 7.1.1, flown on JSBSim's B747 with
scripted entries and a scripted recovery after "control handover", plus synthetic standard inputs.

Every output is a CSV at exactly 180 Hz with the columns of the scenario-file contract:
t_s, fx_mps2, fy_mps2, fz_mps2, p_radps, q_radps, r_radps, alpha_deg, flap_deg, phi_deg,
theta_deg, psi_deg. Specific force at the pilot station in body axes (x fwd, y right, z down);
level flight reads about (0, 0, -9.81).

Deterministic: JSBSim is deterministic for a given input sequence, and the only random input,
the turbulence of s1 and s2, comes from numpy generators with fixed seeds.

Usage: python generate.py [--out DIR] [--only NAME ...] [--no-plots]
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

import jsbsim

RATE_HZ = 180
DT = 1.0 / RATE_HZ
FT = 0.3048
G0 = 9.80665
HERE = os.path.dirname(os.path.abspath(__file__))

# Ko (2012), Table B.5: stall angles of attack by flap setting.
TABLE_B5_FLAP = [0, 5, 10, 15, 20, 25, 30]
TABLE_B5_ALPHA_B = [9, 16.5, 17.2, 17.6, 18.0, 16.8, 16.8]
TABLE_B5_ALPHA_CLMAX = [11, 20.2, 21.0, 21.5, 22.0, 20.5, 20.5]


def alpha_clmax(flap_deg):
    return float(np.interp(flap_deg, TABLE_B5_FLAP, TABLE_B5_ALPHA_CLMAX))


def wrap180(a):
    return (a + 180.0) % 360.0 - 180.0


# ---------------------------------------------------------------------------------------------
# JSBSim wrapper
# ---------------------------------------------------------------------------------------------

class Flight:
    """JSBSim's B747 stepped at 180 Hz, with a log of one row per frame.

    Properties used (JSBSim 1.3):
      accelerations/a-pilot-{x,y,z}-ft_sec2  specific force at the EYEPOINT (pilot station) in body
          axes: FGAuxiliary computes F/m + pdot x r + w x (w x r) with F the aero, propulsion and
          ground forces (gravity excluded), so level flight reads (0, 0, -g). It is computed from
          the previous frame's FGAccelerations output, so the value read after frame k+1 is the one
          of the state of frame k: the log realigns it.
      velocities/{p,q,r}-rad_sec   body rates (body relative to the Earth-fixed frame), body axes
      attitude/{phi,theta,psi}-deg Euler 3-2-1 attitude relative to the local NED frame
      aero/alpha-deg, fcs/flap-pos-deg
    """

    def __init__(self, alt_ft, kcas, flap_deg, gear, gamma_deg=0.0, psi_deg=0.0,
                 lat=35.0, lon=137.0):
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        if not fdm.load_model('B747'):
            raise RuntimeError('JSBSim aircraft B747 not found')
        name = fdm.get_model_name()
        if '747' not in name:
            raise RuntimeError(f'unexpected aircraft {name!r}')
        self.model_name = name
        fdm.set_dt(DT)
        # order matters: a later position change re-derives the airspeed
        for k, v in [('ic/lat-geod-deg', lat), ('ic/long-gc-deg', lon), ('ic/h-sl-ft', alt_ft),
                     ('ic/psi-true-deg', psi_deg), ('ic/gamma-deg', gamma_deg),
                     ('ic/vc-kts', kcas)]:
            fdm[k] = v
        fdm['fcs/flap-cmd-norm'] = flap_deg / 30.0
        fdm['gear/gear-cmd-norm'] = 1.0 if gear else 0.0
        fdm.run_ic()
        fdm['fcs/flap-pos-deg'] = flap_deg
        fdm['gear/gear-pos-norm'] = 1.0 if gear else 0.0
        for i in range(4):
            fdm[f'propulsion/engine[{i}]/set-running'] = 1
        fdm.run()
        fdm['simulation/do_simple_trim'] = 1  # raises if the trim fails
        self.fdm = fdm
        self.trim = {
            'pitch_trim': fdm['fcs/pitch-trim-cmd-norm'],
            'throttle': fdm['fcs/throttle-cmd-norm[0]'],
            'elev': fdm['fcs/elevator-cmd-norm'],
            'ail': fdm['fcs/aileron-cmd-norm'],
            'rud': fdm['fcs/rudder-cmd-norm'],
        }
        self.ctl = {'elev': self.trim['elev'], 'ail': self.trim['ail'], 'rud': self.trim['rud'],
                    'pitch_trim': self.trim['pitch_trim'], 'throttle': self.trim['throttle'],
                    'gust_n': 0.0, 'gust_e': 0.0, 'gust_d': 0.0}
        self.log = []
        self.k = 0
        self.s = self.read()

    def read(self):
        f = self.fdm
        m = f['inertia/mass-slugs']
        return {
            't': self.k * DT,
            'p': f['velocities/p-rad_sec'], 'q': f['velocities/q-rad_sec'],
            'r': f['velocities/r-rad_sec'],
            'phi': f['attitude/phi-deg'], 'theta': f['attitude/theta-deg'],
            'psi': f['attitude/psi-deg'],
            'alpha': f['aero/alpha-deg'], 'beta': f['aero/beta-deg'],
            'flap': f['fcs/flap-pos-deg'],
            'fx': f['accelerations/a-pilot-x-ft_sec2'] * FT,
            'fy': f['accelerations/a-pilot-y-ft_sec2'] * FT,
            'fz': f['accelerations/a-pilot-z-ft_sec2'] * FT,
            # normal load factor at the centre of gravity, current frame (for the controllers)
            'nz': -f['forces/fbz-total-lbs'] / (m * G0 / FT),
            'kcas': f['velocities/vc-kts'], 'h': f['position/h-sl-ft'],
            'hdot': f['velocities/h-dot-fps'], 'qbar': f['aero/qbar-psf'],
            'gamma': f['flight-path/gamma-deg'],
            'rud_pos': f['fcs/rudder-pos-rad'], 'yd': f['fcs/yaw-damper-final'],
            'elev_pos': f['fcs/elevator-pos-rad'],
            'thrust': sum(f[f'propulsion/engine[{i}]/thrust-lbs'] for i in range(4)),
        }

    def step(self, **ctl):
        self.ctl.update(ctl)
        f = self.fdm
        c = self.ctl
        f['fcs/elevator-cmd-norm'] = float(np.clip(c['elev'], -1, 1))
        f['fcs/aileron-cmd-norm'] = float(np.clip(c['ail'], -1, 1))
        f['fcs/rudder-cmd-norm'] = float(np.clip(c['rud'], -1, 1))
        f['fcs/pitch-trim-cmd-norm'] = float(np.clip(c['pitch_trim'], -1, 1))
        for i in range(4):
            f[f'fcs/throttle-cmd-norm[{i}]'] = float(np.clip(c['throttle'], 0, 1))
        f['atmosphere/gust-north-fps'] = c['gust_n']
        f['atmosphere/gust-east-fps'] = c['gust_e']
        f['atmosphere/gust-down-fps'] = c['gust_d']
        f.run()
        self.k += 1
        new = self.read()
        # a-pilot read after frame k+1 belongs to the state of frame k (see the class doc).
        for a in ('fx', 'fy', 'fz'):
            self.s[a] = new[a]
        self.s.update({'ctl_' + k: v for k, v in c.items()})
        self.log.append(self.s)
        self.s = new
        return new

    def arrays(self):
        keys = self.log[0].keys()
        return {k: np.array([r[k] for r in self.log]) for k in keys}


# ---------------------------------------------------------------------------------------------
# Turbulence: Dryden lateral and vertical gusts from a seeded generator
# ---------------------------------------------------------------------------------------------

def dryden(n, sigma, L_ft, V_fps, seed):
    """Dryden lateral/vertical gust, H(s) = (1 + sqrt(3) T s) / (1 + T s)^2 with T = L/V, driven by
    seeded white noise, discretised at 180 Hz, scaled to the standard deviation sigma."""
    rng = np.random.default_rng(seed)
    w = rng.standard_normal(n)
    T = L_ft / V_fps
    # state space of 1/(1+Ts)^2: x1' = (-x1 + u)/T, x2' = (-x2 + x1)/T; y = x2 + sqrt(3) T x2'
    x1 = x2 = 0.0
    y = np.empty(n)
    a = math.exp(-DT / T)
    for i in range(n):
        x1 = a * x1 + (1 - a) * w[i]
        x2n = a * x2 + (1 - a) * x1
        y[i] = x2n + math.sqrt(3) * T * (x2n - x2) / DT
        x2 = x2n
    y -= y.mean()
    return y * (sigma / y.std())


def ramp(t, t0, t1):
    """Smooth 0->1 between t0 and t1."""
    if t <= t0:
        return 0.0
    if t >= t1:
        return 1.0
    x = (t - t0) / (t1 - t0)
    return 0.5 - 0.5 * math.cos(math.pi * x)


# ---------------------------------------------------------------------------------------------
# Scripted recovery controller ("pilot" after control handover)
# ---------------------------------------------------------------------------------------------

# load-factor loop of the recovery column: per g, per g*s, per rad/s
KN_P, KN_I, KN_Q = 0.5, 1.0, 2.0
QBAR_REF = 80.0  # psf; above it the gains scale with QBAR_REF / qbar
# level-flight hold: flight-path loop, g per deg and g per deg*s; reference slew, deg/s
KG_P, KG_I, GAMMA_RATE = 0.04, 0.0, 1.0


class Recovery:
    """Unload, roll wings level, recover pitch, power: the textbook upset recovery as a simple
    controller.

    Phases: 'unload' (push to n_unload g, roll wings level, thrust idle while the nose is high)
    until the angle of attack is below alpha_ok, the bank below 30 deg and the airspeed above
    v_pull; 'pull' (pull to n_pull g, angle-of-attack limited) until the flight path is back to
    about level; 'hold' (level flight: flight path and airspeed hold).
    The column is a PI law on normal load factor with pitch-rate damping and an angle-of-attack
    limiter; the pitch trim follows the column to relieve it (as a pilot re-trims).
    """

    def __init__(self, fl, v_target, alpha_max, alpha_ok, v_pull, n_unload=0.5, n_pull=1.8,
                 nose_high_deg=10.0, trim_rate=0.15, kphi=0.03, kp=2.5, rud=None,
                 thrust_max=1.0, trim_range=(-1.0, 1.0), bumpless=False, theta_pull=90.0):
        self.fl = fl
        self.v_target = v_target
        self.alpha_max = alpha_max
        self.alpha_ok = alpha_ok
        self.v_pull = v_pull
        self.n_unload = n_unload
        self.n_pull = n_pull
        self.nose_high = nose_high_deg
        self.trim_rate = trim_rate
        self.kphi = kphi
        self.kp = kp
        self.rud = rud  # None: rudder at its trim; a callable(s) for scenario-specific use
        self.thrust_max = thrust_max
        self.trim_range = trim_range
        self.theta_pull = theta_pull
        self.phase = 'unload'
        self.ncmd = None
        self.gamma_ref = None
        self.Ig = 0.0
        # bumpless: start the column integrator at the present total elevator; otherwise the
        # pilot's first move is a decisive one (the column goes to minus the trim at 2/s)
        ks = float(np.clip(QBAR_REF / max(fl.s['qbar'], 1.0), 0.3, 1.0))
        self.I = (fl.ctl['elev'] + fl.ctl['pitch_trim'] - ks * KN_Q * fl.s['q']) if bumpless else 0.0
        self.Iv = 0.0
        self.phase_times = {}

    def __call__(self, s):
        fl = self.fl
        c = {}
        # lateral: roll wings level (wheel rate-limited to full travel in 0.5 s)
        phi = wrap180(s['phi'])
        ail = float(np.clip(-self.kphi * phi - self.kp * s['p'], -1, 1))
        c['ail'] = rate_limit(fl.ctl['ail'], ail, 2.0)
        if self.rud is not None:
            c['rud'] = self.rud(s)
        # longitudinal phase logic
        if self.phase == 'unload':
            target = self.n_unload
            if (s['alpha'] < self.alpha_ok and abs(phi) < 30 and s['kcas'] > self.v_pull
                    and s['theta'] < self.theta_pull):
                self.phase = 'pull'
                self.phase_times['pull'] = s['t']
        if self.phase == 'pull':
            target = self.n_pull
            # stop pulling a little before the flight path is level (lead for the 1 g/s slew)
            if s['gamma'] > -1.0 - 3.0 * (self.n_pull - 1.0):
                self.phase = 'hold'
                self.phase_times['hold'] = s['t']
        if self.phase == 'hold':
            # level flight: the flight-path reference comes back to 0 at 1 deg/s at most
            if self.gamma_ref is None:
                self.gamma_ref = s['gamma']
            self.gamma_ref = rate_limit(self.gamma_ref, 0.0, GAMMA_RATE)
            eg = self.gamma_ref - s['gamma']
            cphi = max(math.cos(math.radians(phi)), 0.5)
            self.Ig = float(np.clip(self.Ig + KG_I * eg * DT, -0.1, 0.1))
            target = math.cos(math.radians(s['gamma'])) / cphi + KG_P * eg + self.Ig
            target = float(np.clip(target, 0.7, 1.5))
        # the load-factor demand moves at most 1 g/s
        if self.ncmd is None:
            self.ncmd = s['nz']
        self.ncmd = rate_limit(self.ncmd, target, 1.0)
        # column: positive = nose down. PI on nz, pitch-rate damping, alpha limiter
        e = s['nz'] - self.ncmd
        a_ex = max(0.0, s['alpha'] - self.alpha_max)
        # gains scheduled down at high dynamic pressure (elevator power grows with it)
        ks = float(np.clip(QBAR_REF / max(s['qbar'], 1.0), 0.3, 1.0))
        u = ks * (KN_P * e + KN_Q * s['q']) + self.I + 0.15 * a_ex
        trim = fl.ctl['pitch_trim']
        col = u - trim
        sat = col > 1 or col < -1
        # anti-windup: hold the integrator while the column is saturated or the angle-of-attack
        # limiter is pushing against a pull demand
        if (not sat or (col > 1 and e < 0) or (col < -1 and e > 0)) and not (a_ex > 0 and e < 0):
            self.I = float(np.clip(self.I + ks * KN_I * e * DT, -1.5, 1.5))
        col = rate_limit(fl.ctl['elev'], float(np.clip(col, -1, 1)), 2.0)
        c['elev'] = col
        # the pilot re-trims toward a column at rest (beyond a dead band)
        relief = math.copysign(max(abs(col) - 0.2, 0.0), col)
        c['pitch_trim'] = float(np.clip(trim + np.clip(0.5 * relief, -self.trim_rate,
                                                       self.trim_rate) * DT, *self.trim_range))
        # power (levers moved at 0.5/s at most, 0.15/s in level flight)
        if self.phase == 'unload' and s['theta'] > self.nose_high:
            thr = 0.0
        else:
            ev = self.v_target - s['kcas']
            self.Iv = float(np.clip(self.Iv + 0.005 * ev * DT, -0.5, 0.5))
            thr = float(np.clip(fl.trim['throttle'] + 0.05 * ev + self.Iv, 0.0, self.thrust_max))
        c['throttle'] = rate_limit(fl.ctl['throttle'], thr, 0.15 if self.phase == 'hold' else 0.5)
        return c


def rate_limit(prev, target, rate_per_s):
    d = rate_per_s * DT
    return float(prev + np.clip(target - prev, -d, d))


class Escape:
    """Windshear escape after handover: full thrust, wings level, pitch toward 15 deg but never
    past the angle-of-attack limit (the stick-shaker discipline). Once out of the shear
    (level_off()), the pitch demand comes down at 1 deg/s toward the attitude of level flight
    and the thrust toward the speed target; near level flight a Recovery controller in its
    level-flight phase takes over."""

    def __init__(self, fl, alpha_max, v_target, theta_cmd=15.0):
        self.fl = fl
        self.alpha_max = alpha_max
        self.v_target = v_target
        self.theta_cmd = theta_cmd
        self.th_ref = fl.s['theta']
        self.I = fl.ctl['elev'] + fl.ctl['pitch_trim']
        self.phase = 'escape'
        self.hold = None
        self.Iv = 0.0
        self.phase_times = {}

    def level_off(self, s):
        if self.phase == 'escape':
            self.phase = 'level'
            self.phase_times['level'] = s['t']

    def __call__(self, s):
        fl = self.fl
        if self.hold is None and self.phase == 'level' and abs(s['gamma']) < 1.0:
            self.hold = Recovery(fl, v_target=self.v_target, alpha_max=self.alpha_max,
                                 alpha_ok=self.alpha_max, v_pull=0.0, bumpless=True)
            self.hold.phase = 'hold'
            self.hold.Iv = self.Iv
            self.phase_times['hold'] = s['t']
        if self.hold is not None:
            return self.hold(s)
        c = {}
        phi = wrap180(s['phi'])
        c['ail'] = rate_limit(fl.ctl['ail'], float(np.clip(-0.03 * phi - 2.5 * s['p'], -1, 1)),
                              2.0)
        if self.phase == 'escape':
            target, thr, thr_rate = self.theta_cmd, 1.0, 0.5
        else:
            target = s['alpha']  # the attitude of level flight
            ev = self.v_target - s['kcas']
            self.Iv = float(np.clip(self.Iv + 0.005 * ev * DT, -0.5, 0.5))
            thr = float(np.clip(fl.trim['throttle'] + 0.05 * ev + self.Iv, 0, 1))
            thr_rate = 0.1
        c['throttle'] = rate_limit(fl.ctl['throttle'], thr, thr_rate)
        # the pitch demand moves at 3 deg/s (escape) or 1 deg/s (level-off) at most
        self.th_ref = rate_limit(self.th_ref, target, 3.0 if self.phase == 'escape' else 1.0)
        # pitch attitude law with angle-of-attack limiter (column positive = nose down)
        e = s['theta'] - self.th_ref
        e = max(e, 0.5 * (s['alpha'] - self.alpha_max))
        u = 0.06 * e + self.I + 2.0 * s['q']
        trim = fl.ctl['pitch_trim']
        col = u - trim
        if -1 < col < 1:
            self.I = float(np.clip(self.I + 0.02 * e * DT, -1.5, 1.5))
        c['elev'] = rate_limit(fl.ctl['elev'], float(np.clip(col, -1, 1)), 2.0)
        return c


class PitchTrack:
    """A pilot tracking a pitch command with the column (scripted entries)."""

    def __init__(self, fl, kp=0.06, ki=0.02, kq=2.0):
        self.fl = fl
        self.kp, self.ki, self.kq = kp, ki, kq
        self.I = fl.ctl['elev']

    def __call__(self, s, theta_cmd):
        e = s['theta'] - theta_cmd
        col = self.kp * e + self.I + self.kq * s['q']
        if -1 < col < 1:
            self.I = float(np.clip(self.I + self.ki * e * DT, -1.5, 1.5))
        return float(np.clip(col, -1, 1))


def turbulence_inputs(n, seed, sigma_v_fps, sigma_w_fps, sigma_u_fps, V_fps, L_ft=1000.0):
    return (dryden(n, sigma_u_fps, L_ft, V_fps, seed),
            dryden(n, sigma_v_fps, L_ft, V_fps, seed + 1),
            dryden(n, sigma_w_fps, L_ft, V_fps, seed + 2))


def apply_turbulence(c, s, k, turb, weight):
    """Gusts in the aircraft's heading frame (along, lateral, vertical) to NED."""
    u, v, w = turb
    ps = math.radians(s['psi'])
    c['gust_n'] = (math.cos(ps) * u[k] - math.sin(ps) * v[k]) * weight
    c['gust_e'] = (math.sin(ps) * u[k] + math.cos(ps) * v[k]) * weight
    c['gust_d'] = w[k] * weight


# ---------------------------------------------------------------------------------------------
# The six upset scenarios
# ---------------------------------------------------------------------------------------------

def s1_severe_stall():
    """Nagoya A300 (B1816) after Ko Table 3.1: during an ILS approach, go-around thrust and the
    stabiliser running to full nose-up while the crew pushes; the nose rises at about 2 deg/s
    to 45 deg while the airspeed decays; handover at 45 deg; the angle of attack keeps rising
    past the stall while thrust spools down and the trim comes back. Turbulence from the entry on.
    """
    dur = 80.0
    n = int(round(dur * RATE_HZ))
    fl = Flight(3000, 125, 30, True, gamma_deg=-3.0, psi_deg=340.0)
    turb = turbulence_inputs(n, seed=1, sigma_v_fps=6.0, sigma_w_fps=3.0, sigma_u_fps=2.0,
                             V_fps=200.0)
    phase, rec, t_ho = 'approach', None, None
    qmax_dps = 2.0
    for k in range(n):
        s = fl.s
        t = s['t']
        c = {}
        if phase == 'approach' and t >= 5.0:
            phase = 'entry'
        if phase == 'entry':
            c['throttle'] = 1.0
            c['pitch_trim'] = max(-1.0, fl.ctl['pitch_trim'] - 0.1 * DT)
            # the crew pushes only as much as it takes to keep the pitch rate below qmax
            e = math.degrees(s['q']) - qmax_dps
            c['elev'] = float(np.clip(fl.ctl['elev'] + 0.5 * e * DT, 0.0, 1.0))
            if s['theta'] >= 45.0:
                phase, t_ho = 'recovery', t
                rec = Recovery(fl, v_target=130, alpha_max=12, alpha_ok=10, v_pull=105,
                               n_unload=0.7, n_pull=1.8, thrust_max=0.8,
                               trim_range=(-1.0, 0.3))
        if phase == 'recovery':
            c.update(rec(s))
        apply_turbulence(c, s, k, turb, ramp(t, 5.0, 8.0))
        fl.step(**c)
    return fl, {'handover_s': t_ho, 'phases': rec.phase_times, 'flap_deg': 30,
                'turbulence': 'Dryden, sigma lateral 6 ft/s, vertical 3, longitudinal 2; '
                              'L = 1000 ft; seeds 1-3; from t = 5 s'}


def s2_modest_stall():
    """Bournemouth B737 (G-THOF) after Ko Table 3.1: on the ILS approach the thrust stays at idle
    while the stabiliser trims to full nose-up and the column is held back, the speed decays;
    at about 112 kt full thrust is applied with the column still back; the thrust pitches the
    nose up; handover at 19.7 deg. Turbulence from the entry on."""
    dur = 70.0
    n = int(round(dur * RATE_HZ))
    fl = Flight(3000, 125, 30, True, gamma_deg=-3.0, psi_deg=260.0)
    turb = turbulence_inputs(n, seed=11, sigma_v_fps=6.0, sigma_w_fps=3.0, sigma_u_fps=2.0,
                             V_fps=200.0)
    phase, rec, t_ho = 'approach', None, None
    for k in range(n):
        s = fl.s
        t = s['t']
        c = {}
        if phase == 'approach' and t >= 5.0:
            phase = 'decay'
        if phase == 'decay':
            c['throttle'] = 0.0
            c['pitch_trim'] = max(-1.0, fl.ctl['pitch_trim'] - 0.1 * DT)
            c['elev'] = -1.0
            if s['kcas'] < 112.0:
                phase = 'thrust'
        if phase == 'thrust':
            c['throttle'] = 1.0
            c['pitch_trim'] = -1.0
            c['elev'] = -1.0
            if s['theta'] >= 19.7:
                phase, t_ho = 'recovery', t
                rec = Recovery(fl, v_target=130, alpha_max=12, alpha_ok=10, v_pull=118,
                               n_unload=0.7, n_pull=1.6, thrust_max=0.8,
                               trim_range=(-1.0, 0.3), theta_pull=5.0)
        if phase == 'recovery':
            c.update(rec(s))
        apply_turbulence(c, s, k, turb, ramp(t, 5.0, 8.0))
        fl.step(**c)
    return fl, {'handover_s': t_ho, 'phases': rec.phase_times, 'flap_deg': 30,
                'turbulence': 'Dryden, sigma lateral 6 ft/s, vertical 3, longitudinal 2; '
                              'L = 1000 ft; seeds 11-13; from t = 5 s'}


def s3_large_roll():
    """Stansted B747F (HL-7451) after Ko Table 3.1: climbing out with flaps 10, the captain's
    attitude indicator is stuck at wings level; trusting it he holds a small left wheel and
    some back pressure; the aircraft rolls steadily into a steep left bank and the nose drops;
    handover at 85 deg of bank. Recovery: unload, roll wings level, pull out (about 2 g), power."""
    dur = 70.0
    n = int(round(dur * RATE_HZ))
    fl = Flight(6000, 200, 10, False, gamma_deg=3.0, psi_deg=230.0)
    phase, rec, t_ho = 'climb', None, None
    for k in range(n):
        s = fl.s
        t = s['t']
        c = {}
        if phase == 'climb' and t >= 5.0:
            phase = 'entry'
        if phase == 'entry':
            # wrong wheel: left aileron building up over 4 s; back pressure to hold the nose
            c['ail'] = fl.trim['ail'] - 0.45 * ramp(t, 5.0, 9.0)
            c['elev'] = fl.trim['elev'] - 0.15 * ramp(t, 8.0, 14.0)
            if abs(wrap180(s['phi'])) >= 85.0:
                phase, t_ho = 'recovery', t
                rec = Recovery(fl, v_target=200, alpha_max=12, alpha_ok=10, v_pull=0.0,
                               n_unload=0.8, n_pull=2.0)
        if phase == 'recovery':
            c.update(rec(s))
        fl.step(**c)
    return fl, {'handover_s': t_ho, 'phases': rec.phase_times, 'flap_deg': 10}


def s4_rudder_hardover():
    """Pittsburgh B737 (N513AU) after Ko Table 3.1: level at 6000 ft with flaps 5, the rudder
    runs within a second to 80 % of full travel, nose left, and stays there; the pedals are dead
    (the surface is held at the jam: the yaw damper's share is cancelled); the crew does nothing
    for 3 s; then handover. Recovery: opposite wheel, unload, power: the rudder stays jammed,
    so sideslip and a bank angle persist."""
    dur = 70.0
    n = int(round(dur * RATE_HZ))
    fl = Flight(6000, 190, 5, False, gamma_deg=0.0, psi_deg=280.0)
    jam = 0.8
    phase, rec, t_ho = 'cruise', None, None

    def rudder(s):
        # hold the surface at the jam: cancel the yaw damper's (one frame old) contribution
        return jam - s['yd']

    for k in range(n):
        s = fl.s
        t = s['t']
        c = {}
        if t >= 5.0:
            j = jam * ramp(t, 5.0, 6.0)
            c['rud'] = j - s['yd']
        if phase == 'cruise' and t >= 5.0:
            phase = 'entry'
        if phase == 'entry' and (abs(wrap180(s['phi'])) >= 50.0 or t >= 12.0):
            phase, t_ho = 'recovery', t
            rec = Recovery(fl, v_target=190, alpha_max=12, alpha_ok=10, v_pull=0.0,
                           n_unload=0.8, n_pull=2.0, rud=rudder)
        if phase == 'recovery':
            c.update(rec(s))
        fl.step(**c)
    return fl, {'handover_s': t_ho, 'phases': rec.phase_times, 'flap_deg': 5,
                'rudder_jam': f'{jam:.0%} of full travel, nose left'}


class Microburst:
    """Microburst as functions of the horizontal distance r from its centre: a downdraft core, a
    radial outflow (headwind in, tailwind out) and the updraft of the ring vortex on the side
    where the aircraft enters (the far side's updraft is left out so that the sequence is the
    thesis's: updraft, then downdraft)."""

    def __init__(self, w_down_fps=35.0, r_core_ft=2500.0, w_up_fps=25.0, r_up_ft=5000.0,
                 s_up_ft=1000.0, u_out_fps=25.0):
        self.wd, self.rc, self.wu, self.ru, self.su, self.uo = (
            w_down_fps, r_core_ft, w_up_fps, r_up_ft, s_up_ft, u_out_fps)

    def down(self, r, entry_side=True):
        up = self.wu * math.exp(-((r - self.ru) / self.su) ** 2) if entry_side else 0.0
        return self.wd * math.exp(-(r / self.rc) ** 2) - up

    def outflow(self, r):
        x = r / self.rc
        return self.uo * x * math.exp(0.5 * (1.0 - x * x))


def s5_windshear():
    """Charlotte DC-9 (N954VJ) after Ko Table 3.1: on the ILS approach, flaps 30, gear down,
    the aircraft flies through the centre of a microburst: headwind and an updraft first (it
    balloons, the load factor rises), then a strong downdraft and tailwind (the load factor
    drops). The entry is flown by a pitch-attitude hold at fixed thrust; handover when the
    downdraft sets in. Recovery: windshear escape (full thrust, pitch 15 deg, angle of attack
    below the stick shaker), then level off once out of the shear."""
    dur = 90.0
    n = int(round(dur * RATE_HZ))
    heading = 180.0
    fl = Flight(2500, 125, 30, True, gamma_deg=-3.0, psi_deg=heading)
    mb = Microburst()
    theta0 = fl.s['theta']
    hold = PitchTrack(fl)
    # position (north, east) in ft relative to the microburst centre, 10000 ft ahead
    hn, he = math.cos(math.radians(heading)), math.sin(math.radians(heading))
    x, y = -10000.0 * hn, -10000.0 * he
    phase, rec, t_ho = 'approach', None, None
    for k in range(n):
        s = fl.s
        t = s['t']
        c = {}
        r = math.hypot(x, y)
        along = x * hn + y * he  # < 0 before the centre
        fade = ramp(t, 5.0, 10.0)  # the field is faded in after 5 s of trimmed approach
        w = mb.down(r, entry_side=along < 0) * fade
        uo = mb.outflow(r) * fade
        c['gust_d'] = w
        c['gust_n'] = uo * (x / r if r > 1 else 0.0)
        c['gust_e'] = uo * (y / r if r > 1 else 0.0)
        if phase == 'approach':
            c['elev'] = hold(s, theta0)
            if w > 5.0 and along < 0 and (s['nz'] < 0.85 or s['hdot'] < -20.0):
                phase, t_ho = 'recovery', t
                rec = Escape(fl, alpha_max=11.0, v_target=135.0, theta_cmd=15.0)
        if phase == 'recovery':
            if along > 1.5 * mb.rc:
                rec.level_off(s)
            c.update(rec(s))
        fl.step(**c)
        x += fl.fdm['velocities/v-north-fps'] * DT
        y += fl.fdm['velocities/v-east-fps'] * DT
    return fl, {'handover_s': t_ho, 'phases': rec.phase_times, 'flap_deg': 30,
                'microburst': (f'downdraft {mb.wd:.0f} ft/s (core radius {mb.rc:.0f} ft), '
                               f'updraft ring {mb.wu:.0f} ft/s at {mb.ru:.0f} ft, outflow '
                               f'{mb.uo:.0f} ft/s; entered 10000 ft from the centre')}


def s6_pilot_induced_stall():
    """Flight-test stall after Ko Table 3.1 / Section 7.1.1: clean at 10000 ft, thrust idle, a
    pitch flight director raises the pitch to 16 deg over 20 s and holds it; the pilot tracks it
    and the speed bleeds off into the stall. The director disappears when the angle of attack
    passes 15 deg (past JSBSim's CLmax at 13.2 deg and Table B.5's 11 deg for flaps up);
    recovery: unload, wings level, power, pull out."""
    dur = 80.0
    n = int(round(dur * RATE_HZ))
    fl = Flight(10000, 220, 0, False, gamma_deg=0.0, psi_deg=90.0)
    theta0 = fl.s['theta']
    track = PitchTrack(fl)
    phase, rec, t_ho = 'cruise', None, None
    for k in range(n):
        s = fl.s
        t = s['t']
        c = {}
        if phase == 'cruise' and t >= 5.0:
            phase = 'director'
        if phase == 'director':
            c['throttle'] = 0.0
            fd = theta0 + (16.0 - theta0) * ramp(t, 5.0, 25.0)
            c['elev'] = track(s, fd)
            if s['alpha'] >= 15.0:
                phase, t_ho = 'recovery', t
                # the pilot pulls out too early and too hard (Liu's observation): a
                # secondary stall before the final recovery
                rec = Recovery(fl, v_target=220, alpha_max=13, alpha_ok=10, v_pull=150,
                               n_unload=0.6, n_pull=1.9)
        if phase == 'recovery':
            c.update(rec(s))
        fl.step(**c)
    return fl, {'handover_s': t_ho, 'phases': rec.phase_times, 'flap_deg': 0}


UPSETS = [
    ('s1-severe-stall', s1_severe_stall),
    ('s2-modest-stall', s2_modest_stall),
    ('s3-large-roll', s3_large_roll),
    ('s4-rudder-hardover', s4_rudder_hardover),
    ('s5-windshear', s5_windshear),
    ('s6-pilot-induced-stall', s6_pilot_induced_stall),
]

# ---------------------------------------------------------------------------------------------
# Synthetic standard inputs
# ---------------------------------------------------------------------------------------------

def times(duration_s):
    return np.arange(int(round(duration_s * RATE_HZ)) + 1) / RATE_HZ


def grav_force(phi, theta):
    """Specific force of a body at rest (or in unaccelerated flight) at attitude phi, theta
    (radians): f = -g * (-sin theta, sin phi cos theta, cos phi cos theta)."""
    return (G0 * np.sin(theta), -G0 * np.sin(phi) * np.cos(theta),
            -G0 * np.cos(phi) * np.cos(theta))


def blank(t):
    z = np.zeros_like(t)
    return {'t': t, 'fx': z.copy(), 'fy': z.copy(), 'fz': np.full_like(t, -G0),
            'p': z.copy(), 'q': z.copy(), 'r': z.copy(), 'alpha': z.copy(), 'flap': z.copy(),
            'phi': z.copy(), 'theta': z.copy(), 'psi': z.copy()}


def cumtrapz(y, dt):
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1])) * dt
    return out


SURGE_T0 = 1.0


def surge_step():
    """Thesis Section 6.5: a 10 m/s^2 surge step on top of level flight (fz = -g), from
    t = 1 s (the first second is level flight, so that a filter initialised on the first row
    starts at rest), 20 s in all."""
    d = blank(times(20.0))
    d['fx'] = np.where(d['t'] >= SURGE_T0 - 1e-9, 10.0, 0.0)
    return d, {'step_t0_s': SURGE_T0}


TURN_V_MPS = 250 * 0.514444  # 250 kt true airspeed
TURN_BANK_DEG = 30.0


def coordinated_turn():
    """Steady coordinated level turn at 30 deg of bank and 250 kt: 5 s straight, roll-in over
    5 s, 40 s hold, roll-out over 5 s, 5 s straight. Pitch attitude 0 (body x along the
    velocity). psi' = g tan(phi) / V, p = phi', q = psi' sin(phi), r = psi' cos(phi); the
    specific force stays along body z: f = (0, 0, -g / cos(phi))."""
    n_sub = 10
    tf = np.arange(int(round(60.0 * RATE_HZ * n_sub)) + 1) / (RATE_HZ * n_sub)
    bank = np.radians(TURN_BANK_DEG)
    phi = np.zeros_like(tf)
    phid = np.zeros_like(tf)
    for i, t in enumerate(tf):
        if 5.0 <= t < 10.0:
            x = (t - 5.0) / 5.0
            phi[i] = bank * (0.5 - 0.5 * math.cos(math.pi * x))
            phid[i] = bank * 0.5 * math.pi / 5.0 * math.sin(math.pi * x)
        elif 10.0 <= t < 50.0:
            phi[i] = bank
        elif 50.0 <= t < 55.0:
            x = (t - 50.0) / 5.0
            phi[i] = bank * (0.5 + 0.5 * math.cos(math.pi * x))
            phid[i] = -bank * 0.5 * math.pi / 5.0 * math.sin(math.pi * x)
    psid = G0 * np.tan(phi) / TURN_V_MPS
    psi = cumtrapz(psid, 1.0 / (RATE_HZ * n_sub))
    sl = slice(None, None, n_sub)
    d = blank(tf[sl])
    d['phi'] = np.degrees(phi[sl])
    d['psi'] = np.degrees(psi[sl]) % 360.0
    d['p'] = phid[sl]
    d['q'] = psid[sl] * np.sin(phi[sl])
    d['r'] = psid[sl] * np.cos(phi[sl])
    d['fz'] = -G0 / np.cos(phi[sl])
    return d, {'bank_deg': TURN_BANK_DEG, 'tas_mps': TURN_V_MPS,
               'turn_rate_dps': math.degrees(G0 * math.tan(bank) / TURN_V_MPS)}


def roll_doublet():
    """A roll-rate doublet about body x through the reference point, at rest in level
    attitude otherwise: p = +10 deg/s for 2 s from t = 2 s, then -10 deg/s for 2 s; the bank
    goes to 20 deg and back to 0; the specific force is gravity seen from the rolled body."""
    d = blank(times(20.0))
    t = d['t']
    rate = math.radians(10.0)
    d['p'] = np.where((t >= 2.0) & (t < 4.0), rate, np.where((t >= 4.0) & (t < 6.0), -rate, 0.0))
    phi = np.where(t < 2.0, 0.0, np.where(t < 4.0, rate * (t - 2.0),
                                          np.where(t < 6.0, rate * (6.0 - t), 0.0)))
    d['phi'] = np.degrees(phi)
    d['fx'], d['fy'], d['fz'] = grav_force(phi, np.zeros_like(phi))
    return d, {'rate_dps': 10.0, 'peak_bank_deg': 20.0}


SWEEP_W0, SWEEP_W1, SWEEP_T, SWEEP_PAD = 0.1, 10.0, 120.0, 2.0
SWEEP_F_AMP = 1.0            # m/s^2
SWEEP_ANG_AMP = math.radians(3.0)
SWEEP_RATE_AMP = 0.1         # rad/s


def sweep_shape(t):
    """Exponential sine sweep 0.1 -> 10 rad/s over 120 s after 2 s of rest, 2 s of rest after;
    returns phase, instantaneous frequency and a taper (3 s cosine fade in and 1 s fade out)."""
    tau = np.clip(t - SWEEP_PAD, 0.0, SWEEP_T)
    k = SWEEP_W1 / SWEEP_W0
    phase = SWEEP_W0 * SWEEP_T / math.log(k) * (k ** (tau / SWEEP_T) - 1.0)
    w = SWEEP_W0 * k ** (tau / SWEEP_T)
    taper = np.array([ramp(x, 0.0, 3.0) * (1.0 - ramp(x, SWEEP_T - 1.0, SWEEP_T)) for x in tau])
    taper[(t < SWEEP_PAD) | (t > SWEEP_PAD + SWEEP_T)] = 0.0
    return phase, w, taper


def sweep(axis):
    """Per-axis sweep. Translational axes: pure translation, attitude level, f = gravity
    reaction + 1 m/s^2 sin. Rotational axes: pure rotation about the reference point of one
    Euler angle, angle amplitude min(3 deg, 0.1 rad/s / w) (so rates stay below 0.1 rad/s),
    rate = d(angle)/dt exactly, specific force = gravity seen from the rotated body."""
    n_sub = 10
    tf = np.arange(int(round((SWEEP_T + 2 * SWEEP_PAD) * RATE_HZ * n_sub)) + 1) / (RATE_HZ * n_sub)
    phase, w, taper = sweep_shape(tf)
    sl = slice(None, None, n_sub)
    d = blank(tf[sl])
    if axis in ('surge', 'sway', 'heave'):
        s = SWEEP_F_AMP * taper * np.sin(phase)
        key = {'surge': 'fx', 'sway': 'fy', 'heave': 'fz'}[axis]
        d[key] = d[key] + s[sl]
        return d, {'amplitude': f'{SWEEP_F_AMP} m/s^2'}
    amp = np.minimum(SWEEP_ANG_AMP, SWEEP_RATE_AMP / w) * taper
    ang = amp * np.sin(phase)
    damp = np.gradient(amp, tf)
    dphase = w.copy()
    dphase[(tf < SWEEP_PAD) | (tf > SWEEP_PAD + SWEEP_T)] = 0.0
    rate = damp * np.sin(phase) + amp * dphase * np.cos(phase)
    ang, rate = ang[sl], rate[sl]
    if axis == 'roll':
        d['phi'], d['p'] = np.degrees(ang), rate
        d['fx'], d['fy'], d['fz'] = grav_force(ang, np.zeros_like(ang))
    elif axis == 'pitch':
        d['theta'], d['q'] = np.degrees(ang), rate
        d['fx'], d['fy'], d['fz'] = grav_force(np.zeros_like(ang), ang)
    else:
        d['psi'], d['r'] = np.degrees(ang) % 360.0, rate
    return d, {'amplitude': 'min(3 deg, 0.1 rad/s / w) in angle'}


SYNTHETIC = [
    ('surge-step', surge_step),
    ('coordinated-turn', coordinated_turn),
    ('roll-doublet', roll_doublet),
] + [(f'sweep-{a}', (lambda a=a: sweep(a)))
     for a in ('surge', 'sway', 'heave', 'roll', 'pitch', 'yaw')]

# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------

COLUMNS = [('t_s', 't'), ('fx_mps2', 'fx'), ('fy_mps2', 'fy'), ('fz_mps2', 'fz'),
           ('p_radps', 'p'), ('q_radps', 'q'), ('r_radps', 'r'), ('alpha_deg', 'alpha'),
           ('flap_deg', 'flap'), ('phi_deg', 'phi'), ('theta_deg', 'theta'), ('psi_deg', 'psi')]


def fmt(x):
    s = f'{x:.6g}'
    return '0' if s in ('-0', '0') else s


def write_csv(path, d, extra=()):
    cols = COLUMNS + list(extra)
    d = dict(d)
    psi = np.asarray(d['psi']) % 360.0
    d['psi'] = np.where(psi >= 359.9995, 0.0, psi)  # so that it never prints as 360
    n = len(d['t'])
    with open(path, 'w', newline='\n') as fh:
        fh.write(','.join(c for c, _ in cols) + '\n')
        for i in range(n):
            row = [f"{d['t'][i]:.6f}"] + [fmt(float(d[k][i])) for _, k in cols[1:]]
            fh.write(','.join(row) + '\n')


def upset_arrays(fl):
    a = fl.arrays()
    d = {k: a[k] for k in ('t', 'fx', 'fy', 'fz', 'p', 'q', 'r', 'alpha', 'flap', 'phi',
                           'theta', 'psi', 'beta')}
    return d, a


def key_numbers(name, d, log, meta):
    nz = -d['fz'] / G0
    flap = float(meta['flap_deg'])
    k = {
        'duration_s': round(float(d['t'][-1]), 2),
        'handover_s': round(float(meta['handover_s']), 2),
        'flap_deg': flap,
        'theta_max_deg': round(float(d['theta'].max()), 1),
        'theta_min_deg': round(float(d['theta'].min()), 1),
        'theta_at_handover_deg': round(float(np.interp(meta['handover_s'], d['t'], d['theta'])), 1),
        'bank_max_abs_deg': round(float(np.abs(wrap_deg(d['phi'])).max()), 1),
        'alpha_max_deg': round(float(d['alpha'].max()), 1),
        'alpha_clmax_table_b5_deg': alpha_clmax(flap),
        'beta_max_abs_deg': round(float(np.abs(d['beta']).max()), 1),
        'nz_pilot_min': round(float(nz.min()), 2),
        'nz_pilot_max': round(float(nz.max()), 2),
        'kcas_min': round(float(log['kcas'].min()), 0),
        'kcas_max': round(float(log['kcas'].max()), 0),
        'alt_start_ft': round(float(log['h'][0]), 0),
        'alt_min_ft': round(float(log['h'].min()), 0),
        'alt_max_ft': round(float(log['h'].max()), 0),
    }
    return k


def wrap_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


THESIS = {
    's1-severe-stall': 'Full thrust and full nose-up trim on an ILS approach, turbulence; '
                       'pitch at initial recovery about 45.4 deg; the hardest scenario',
    's2-modest-stall': 'As s1 but pitch at initial recovery about 19.7 deg',
    's3-large-roll': 'ADI stuck at zero roll, wrong wheel input: large roll upset; some '
                     'flights reached 2.3 g (above the 2.0 g flaps-extended limit)',
    's4-rudder-hardover': 'Rudder stays jammed, pedals dead; some flights reached 2.3 g; '
                          'large angular rates',
    's5-windshear': 'Microburst: powerful downdraft following an updraft; recovered without '
                    'difficulty',
    's6-pilot-induced-stall': 'Pitch flight director (NASA flight test) leads into the stall; '
                              'pilots tended to pull up too early: secondary stall',
}


def plot_upset(path, name, d, log, meta):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t = d['t']
    fig, ax = plt.subplots(5, 1, figsize=(10, 12), sharex=True)
    ax[0].plot(t, wrap_deg(d['phi']), label='phi (bank)')
    ax[0].plot(t, d['theta'], label='theta (pitch)')
    ax[0].plot(t, d['alpha'], label='alpha')
    ax[0].plot(t, d['beta'], label='beta')
    ax[0].axhline(alpha_clmax(meta['flap_deg']), color='grey', ls=':',
                  label=f"Table B.5 alpha_CLmax (flap {meta['flap_deg']:g})")
    ax[0].set_ylabel('deg')
    ax[1].plot(t, d['fx'], label='fx')
    ax[1].plot(t, d['fy'], label='fy')
    ax[1].plot(t, d['fz'], label='fz')
    ax[1].set_ylabel('specific force, pilot, m/s^2')
    ax[2].plot(t, np.degrees(d['p']), label='p')
    ax[2].plot(t, np.degrees(d['q']), label='q')
    ax[2].plot(t, np.degrees(d['r']), label='r')
    ax[2].set_ylabel('body rate, deg/s')
    ax[3].plot(t, log['kcas'], label='airspeed (KCAS)')
    ax[3].set_ylabel('kt')
    a3 = ax[3].twinx()
    a3.plot(t, log['h'], color='tab:red', label='altitude (ft)')
    a3.set_ylabel('ft', color='tab:red')
    ax[4].plot(t, log['ctl_elev'], label='column (+ nose down)')
    ax[4].plot(t, log['ctl_pitch_trim'], label='pitch trim')
    ax[4].plot(t, log['ctl_ail'], label='wheel (+ right)')
    ax[4].plot(t, log['rud_pos'] / 0.35, label='rudder surface (norm)')
    ax[4].plot(t, log['ctl_throttle'], label='throttle')
    ax[4].set_ylabel('controls')
    ax[4].set_xlabel('t, s')
    for a in ax:
        a.axvline(meta['handover_s'], color='k', lw=0.8)
        a.grid(alpha=0.3)
        a.legend(loc='upper right', fontsize=7)
    ax[0].set_title(f'{name}: JSBSim B747, handover at {meta["handover_s"]:.1f} s (black line)')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_synthetic(path, name, d):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t = d['t']
    fig, ax = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for k in ('fx', 'fy', 'fz'):
        ax[0].plot(t, d[k], label=k)
    ax[0].set_ylabel('m/s^2')
    for k in ('p', 'q', 'r'):
        ax[1].plot(t, np.degrees(d[k]), label=k)
    ax[1].set_ylabel('deg/s')
    ax[2].plot(t, d['phi'], label='phi')
    ax[2].plot(t, d['theta'], label='theta')
    ax[2].plot(t, wrap_deg(d['psi']), label='psi (wrapped)')
    ax[2].set_ylabel('deg')
    ax[2].set_xlabel('t, s')
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc='upper right', fontsize=7)
    ax[0].set_title(name)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def numbers_table(summary):
    rows = ['| scenario | duration s | handover s | pitch at handover / max / min deg | '
            'max bank deg | max alpha deg (Table B.5 alpha_CLmax) | max sideslip deg | '
            'load factor at pilot min..max g | airspeed kt | altitude ft (start, min..max) |',
            '|---|---|---|---|---|---|---|---|---|---|']
    for name, k in summary['upsets'].items():
        rows.append(
            f"| {name} | {k['duration_s']:.0f} | {k['handover_s']:.1f} | "
            f"{k['theta_at_handover_deg']} / {k['theta_max_deg']} / {k['theta_min_deg']} | "
            f"{k['bank_max_abs_deg']} | {k['alpha_max_deg']} ({k['alpha_clmax_table_b5_deg']:g} at "
            f"flap {k['flap_deg']:g}) | {k['beta_max_abs_deg']} | "
            f"{k['nz_pilot_min']}..{k['nz_pilot_max']} | {k['kcas_min']:.0f}..{k['kcas_max']:.0f} | "
            f"{k['alt_start_ft']:.0f}, {k['alt_min_ft']:.0f}..{k['alt_max_ft']:.0f} |")
    rows.append('')
    rows.append('| scenario | what the thesis says (Section 3.1.2, 7.1.1) |')
    rows.append('|---|---|')
    for name in summary['upsets']:
        rows.append(f'| {name} | {THESIS[name]} |')
    return '\n'.join(rows)


def update_readme(summary):
    path = os.path.join(HERE, 'README.md')
    if not os.path.exists(path):
        return
    text = open(path).read()
    a, b = '<!-- numbers:begin -->', '<!-- numbers:end -->'
    if a not in text or b not in text:
        return
    head, rest = text.split(a, 1)
    _, tail = rest.split(b, 1)
    text = head + a + '\n' + numbers_table(summary) + '\n' + b + tail
    with open(path, 'w') as fh:
        fh.write(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', default=HERE)
    ap.add_argument('--only', nargs='*')
    ap.add_argument('--no-plots', action='store_true')
    args = ap.parse_args(argv)
    os.makedirs(os.path.join(args.out, 'plots'), exist_ok=True)
    t_start = time.time()
    summary = {'jsbsim_version': jsbsim.__version__, 'rate_hz': RATE_HZ, 'upsets': {},
               'synthetic': {}}
    for name, fn in UPSETS:
        if args.only and name not in args.only:
            continue
        t0 = time.time()
        fl, meta = fn()
        d, log = upset_arrays(fl)
        write_csv(os.path.join(args.out, name + '.csv'), d, extra=[('beta_deg', 'beta')])
        k = key_numbers(name, d, log, meta)
        k['model'] = fl.model_name
        k['notes'] = {kk: vv for kk, vv in meta.items()
                      if kk not in ('handover_s', 'flap_deg', 'phases')}
        k['phases_s'] = {kk: round(vv, 2) for kk, vv in meta['phases'].items()}
        summary['upsets'][name] = k
        if not args.no_plots:
            plot_upset(os.path.join(args.out, 'plots', name + '.png'), name, d, log, meta)
        print(f'{name}: {time.time() - t0:.1f} s  ' + json.dumps(
            {kk: k[kk] for kk in ('theta_max_deg', 'bank_max_abs_deg', 'alpha_max_deg',
                                   'nz_pilot_max', 'duration_s')}), flush=True)
    for name, fn in SYNTHETIC:
        if args.only and name not in args.only:
            continue
        d, meta = fn()
        write_csv(os.path.join(args.out, name + '.csv'), d)
        summary['synthetic'][name] = meta
        if not args.no_plots:
            plot_synthetic(os.path.join(args.out, 'plots', name + '.png'), name, d)
        print(f'{name}: {len(d["t"])} rows', flush=True)
    if not args.only:
        with open(os.path.join(args.out, 'summary.json'), 'w') as fh:
            json.dump(summary, fh, indent=1, sort_keys=True)
            fh.write('\n')
        if args.out == HERE:
            update_readme(summary)
    print(f'generated in {time.time() - t_start:.0f} s')


if __name__ == '__main__':
    sys.exit(main())
