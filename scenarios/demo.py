"""The embedded demo flight of `hexcue demo` (30 s, synthetic, 180 Hz).

Level flight, a coordinated 30 deg bank turn and roll-out, then a pull-up into a modest stall
(flaps 20, angle of attack past the buffet onset of Table B.5) and its recovery. Attitude is
integrated from the body rates, and the specific force follows from a coordinated flight at
load factor n: f = (fx, 0, -g n) in body axes, with the pull-up's n from the pitch rate.
Run: python3 scenarios/demo.py > scenarios/demo.csv
"""
import math

G = 9.80665
DT = 1.0 / 180.0
V = 80.0  # m/s


def smooth(t, t0, t1):
    """0 before t0, 1 after t1, a raised cosine between."""
    if t <= t0:
        return 0.0
    if t >= t1:
        return 1.0
    return 0.5 - 0.5 * math.cos(math.pi * (t - t0) / (t1 - t0))


def bump(t, t0, t1):
    """A smooth pulse of unit height between t0 and t1."""
    if t <= t0 or t >= t1:
        return 0.0
    return math.sin(math.pi * (t - t0) / (t1 - t0)) ** 2


print("t_s,fx_mps2,fy_mps2,fz_mps2,p_radps,q_radps,r_radps,alpha_deg,flap_deg,phi_deg,theta_deg,psi_deg")
phi = theta = psi = 0.0
n_steps = int(30.0 / DT) + 1
for k in range(n_steps):
    t = k * DT
    # Roll into a 30 deg bank (3-6 s), hold, roll out (12-15 s).
    phi_cmd = math.radians(30.0) * (smooth(t, 3.0, 6.0) - smooth(t, 12.0, 15.0))
    p = 2.0 * (phi_cmd - phi)
    # Pull-up (16-20 s) to the stall, push-over recovery (21-24 s).
    q = math.radians(6.0) * bump(t, 16.0, 20.0) - math.radians(7.0) * bump(t, 21.0, 24.5) - 0.5 * theta * smooth(t, 25.0, 27.0)
    # Coordinated turn rate g tan(phi) / V about the vertical, in body axes.
    turn = G * math.tan(phi) / V
    q_body = q + turn * math.sin(phi) * math.cos(theta)
    r = turn * math.cos(phi) * math.cos(theta)
    n = 1.0 / math.cos(phi) * math.cos(theta) + V * q / G
    alpha = 3.0 + 16.0 * smooth(t, 17.0, 20.0) - 16.0 * smooth(t, 21.0, 23.5)
    fx = 1.5 * bump(t, 21.0, 25.0) - 0.8 * bump(t, 19.0, 21.5)
    print(f"{t:.6f},{fx:.5f},0.00000,{-G * n:.5f},{p:.6f},{q_body:.6f},{r:.6f},{alpha:.3f},20,"
          f"{math.degrees(phi):.4f},{math.degrees(theta):.4f},{math.degrees(psi):.4f}")
    # Euler kinematics (3-2-1).
    dphi = p + (q_body * math.sin(phi) + r * math.cos(phi)) * math.tan(theta)
    dtheta = q_body * math.cos(phi) - r * math.sin(phi)
    dpsi = (q_body * math.sin(phi) + r * math.cos(phi)) / math.cos(theta)
    phi += dphi * DT
    theta += dtheta * DT
    psi += dpsi * DT
