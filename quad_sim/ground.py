"""Ground contact: a flat ground plane touched at the airframe's landing-gear points (feet).

Pure Python, world ENU (z up), body FLU, SI units. :class:`QuadrotorDynamics
<quad_sim.dynamics.QuadrotorDynamics>` adds the contact wrench of :class:`GroundContact` to its
equations of motion (inside each RK4 stage) when a ground is given; without one nothing
changes.

Contact model, per foot i at body position b_i (world position r_i = p + R b_i, velocity
v_i = v + R (omega x b_i)), penetration d_i = h - r_i,z:

* normal force (spring-damper, no adhesion): F_n = max(0, k d_i - c v_i,z) for d_i > 0;
* friction (stick-slip, regularised Coulomb): the foot is tied to an anchor point a_i set where
  it touched down, by a tangential spring-damper F_t = -k_t (r_i,xy - a_i) - c_t v_i,xy,
  limited to |F_t| <= mu F_n. After each step an anchor whose spring force exceeds mu F_n is
  moved towards the foot until it equals it (the foot slides). A vehicle at rest therefore
  stays at rest under any horizontal force below mu m g (no creep, unlike purely viscous
  friction), and slides with Coulomb friction above it.

How the numbers are chosen (:meth:`GroundParams.coefficients`), for n feet and mass m:

* stiffness from the static deflection delta (default 2 mm): k = m g / (n delta); the
  vertical mode then has omega_n = sqrt(g / delta) = 70 rad/s (11 Hz), the static offset 2 mm
  is constant (it is no jitter);
* damping from the damping ratio zeta of that vertical mode (default 1, critical):
  c = 2 zeta sqrt(n k m) / n per foot; a touchdown then does not bounce;
* tangential spring and damper equal to the normal ones (k_t = k, c_t = c), mu = 0.8
  (rubber feet on concrete or a floor mat);
* step-size bound: RK4 is stable for real negative eigenvalues lambda with |lambda dt| <
  2.78 and oscillatory ones with |lambda dt| < 2.8. The contact modes are the vertical one
  (omega_n, 2 zeta omega_n), roll and pitch (stiffness k sum y_i^2 about x over J_xx, damping
  c sum y_i^2 / J_xx) and the tangential ones. :meth:`GroundContact.step_bound` returns the
  largest |lambda| dt of these; the constructor refuses a ground whose value exceeds 1.0 at
  the integration step (margin ~2.8 to RK4's limit). With the defaults the vertical mode is
  the fastest, lambda = omega_n = sqrt(g / delta) = 70 rad/s for any vehicle: 0.07 at 1 kHz;
  the roll and pitch modes of the x500 and the tiltquad are slower (the feet are close to
  the CG for their inertia).

Crash detection at each touchdown (the first foot contact after all feet were off the
ground) and while in contact:

* touchdown speed above ``crash_speed_m_s`` (default 2.0 m/s: about 3 x PX4's default landing
  speed MPC_LAND_SPEED = 0.7 m/s, and the speed of a free fall from 0.2 m, what the landing
  gear of a 2 kg class frame takes without damage);
* tilt (angle between body z and world z) above ``crash_tilt_deg`` (default 60 deg: PX4's
  failure detector FD_FAIL_R / FD_FAIL_P, the attitude beyond which PX4 declares a failure)
  at a touchdown or while touching.

Each is a :class:`ContactEvent` in :attr:`GroundContact.events` (``touchdown``, ``liftoff``,
``crash``), which the simulator node reports on ``/quad/status`` and in its log.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_sim.validation import InputError, check_range

#: ContactEvent kinds
TOUCHDOWN = "touchdown"
LIFTOFF = "liftoff"
CRASH = "crash"
#: the largest |lambda dt| of the contact modes accepted (RK4's limit is about 2.78)
STEP_BOUND = 1.0


@dataclass(frozen=True)
class GroundParams:
    """A ground plane and its contact properties (SI).

    Attributes
    ----------
    height_m : float
        Ground height [m], world z.
    static_deflection_m : float
        Compression [m] of the feet under the vehicle's weight at rest (sets the stiffness).
    damping_ratio : float
        Damping ratio [-] of the vertical contact mode (1 = critical).
    friction : float
        Coulomb friction coefficient mu [-].
    crash_speed_m_s : float
        Touchdown speed [m/s] (downward) above which a touchdown is a crash.
    crash_tilt_deg : float
        Tilt [deg] above which a contact is a crash.
    """

    height_m: float = 0.0
    static_deflection_m: float = 0.002
    damping_ratio: float = 1.0
    friction: float = 0.8
    crash_speed_m_s: float = 2.0
    crash_tilt_deg: float = 60.0

    def __post_init__(self) -> None:
        check_range("ground.height_m", self.height_m, -1000.0, 1000.0)
        check_range("ground.static_deflection_m", self.static_deflection_m, 1e-4, 0.1)
        check_range("ground.damping_ratio", self.damping_ratio, 0.05, 5.0)
        check_range("ground.friction", self.friction, 0.0, 5.0)
        check_range("ground.crash_speed_m_s", self.crash_speed_m_s, 0.0, 100.0, lo_open=True)
        check_range("ground.crash_tilt_deg", self.crash_tilt_deg, 0.0, 180.0, lo_open=True)

    def coefficients(self, mass: float, gravity: float, n_feet: int) -> tuple[float, float]:
        """(k [N/m], c [N s/m]) per foot: k = m g / (n delta), c = 2 zeta sqrt(n k m) / n."""
        k = mass * gravity / (n_feet * self.static_deflection_m)
        c = 2.0 * self.damping_ratio * math.sqrt(n_feet * k * mass) / n_feet
        return k, c


@dataclass(frozen=True)
class ContactEvent:
    """A ground event at time ``t`` [s]: ``kind`` (touchdown, liftoff, crash), the downward
    speed [m/s] of the vehicle at that instant and its tilt [deg]; ``reason`` for a crash."""

    t: float
    kind: str
    speed: float
    tilt_deg: float
    reason: str = ""

    def text(self) -> str:
        s = f"{self.kind} at t = {self.t:.3f} s: speed {self.speed:.2f} m/s down, tilt " \
            f"{self.tilt_deg:.1f} deg"
        return s + (f" ({self.reason})" if self.reason else "")


def _tilt_deg(qx: float, qy: float) -> float:
    """Angle [deg] between body z and world z of a unit quaternion (x, y, z, w)."""
    c = 1.0 - 2.0 * (qx * qx + qy * qy)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


class GroundContact:
    """The contact of one vehicle's feet with a :class:`GroundParams` ground.

    Parameters
    ----------
    params : GroundParams
    feet : array (n, 3)
        Foot positions [m], body FLU, relative to the CG.
    mass, gravity, inertia : float, float, (3, 3)
        The vehicle's (kg, m/s^2, kg m^2): they set k and c and the step bound.
    dt : float
        Integration step [s]; refused if :meth:`step_bound` exceeds :data:`STEP_BOUND`.
    """

    def __init__(self, params: GroundParams, feet, mass: float, gravity: float,
                 inertia, dt: float) -> None:
        self.params = params
        f = np.asarray(feet, float)
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 3:
            raise InputError(f"landing_gear: {f.shape} given, need >= 3 feet of 3 coordinates")
        self.feet = [tuple(float(x) for x in row) for row in f]
        self.h = float(params.height_m)
        self.k, self.c = params.coefficients(mass, gravity, len(self.feet))
        self.mu = float(params.friction)
        #: reach [m] of the farthest foot from the CG (contact is impossible above h + reach)
        self.reach = max(math.sqrt(x * x + y * y + z * z) for x, y, z in self.feet)
        self.anchors: list[tuple[float, float] | None] = [None] * len(self.feet)
        self.in_contact = False
        self.crashed = False
        self.events: list[ContactEvent] = []
        self._J = np.asarray(inertia, float)
        self._m = mass
        bound = self.step_bound(dt)
        if bound > STEP_BOUND:
            raise InputError(
                f"ground: contact modes too fast for the step dt = {dt:g} s (max |lambda dt| "
                f"{bound:.2f}, allowed <= {STEP_BOUND}); raise ground.static_deflection_m or "
                "lower ground.damping_ratio")

    def step_bound(self, dt: float) -> float:
        """max |lambda| dt over the linearised contact modes at rest (vertical, roll, pitch,
        tangential): stable for RK4 below about 2.78."""
        n = len(self.feet)
        m, k, c = self._m, self.k, self.c
        modes = [(n * k / m, n * c / m)]  # (stiffness/inertia, damping/inertia): vertical
        modes.append((n * k / m, n * c / m))  # tangential (k_t = k, c_t = c)
        f = np.array(self.feet)
        for axis, lever in ((0, f[:, 1] ** 2), (1, f[:, 0] ** 2)):  # roll, pitch
            J = self._J[axis, axis]
            modes.append((k * float(lever.sum()) / J, c * float(lever.sum()) / J))
        worst = 0.0
        for kk, cc in modes:  # s^2 + cc s + kk = 0
            disc = cc * cc - 4.0 * kk
            if disc >= 0:
                lam = (cc + math.sqrt(disc)) / 2.0
            else:
                lam = math.sqrt(kk)
            worst = max(worst, lam * dt)
        return worst

    def near(self, pz: float) -> bool:
        """Whether some foot can touch at CG height ``pz`` [m]."""
        return pz - self.reach <= self.h

    def wrench(self, s) -> tuple[float, float, float, float, float, float]:
        """Contact force (world) [N] and torque (body) [N m] at the state vector
        ``s = [p(3), v(3), q(4), omega(3)]``."""
        px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz = s
        xx, yy, zz = qx * qx, qy * qy, qz * qz
        xy, xz, yz = qx * qy, qx * qz, qy * qz
        wxq, wyq, wzq = qw * qx, qw * qy, qw * qz
        R = ((1 - 2 * (yy + zz), 2 * (xy - wzq), 2 * (xz + wyq)),
             (2 * (xy + wzq), 1 - 2 * (xx + zz), 2 * (yz - wxq)),
             (2 * (xz - wyq), 2 * (yz + wxq), 1 - 2 * (xx + yy)))
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        Fx = Fy = Fz = tx = ty = tz = 0.0
        k, c, mu, h = self.k, self.c, self.mu, self.h
        for (bx, by, bz), anchor in zip(self.feet, self.anchors, strict=True):
            rz = pz + r20 * bx + r21 * by + r22 * bz
            d = h - rz
            if d <= 0.0:
                continue
            # foot velocity: v + R (omega x b)
            ox, oy, oz = wy * bz - wz * by, wz * bx - wx * bz, wx * by - wy * bx
            vfx = vx + r00 * ox + r01 * oy + r02 * oz
            vfy = vy + r10 * ox + r11 * oy + r12 * oz
            vfz = vz + r20 * ox + r21 * oy + r22 * oz
            fn = k * d - c * vfz
            if fn <= 0.0:
                continue
            rx = px + r00 * bx + r01 * by + r02 * bz
            ry = py + r10 * bx + r11 * by + r12 * bz
            ax, ay = anchor if anchor is not None else (rx, ry)
            ftx = -k * (rx - ax) - c * vfx
            fty = -k * (ry - ay) - c * vfy
            ft = math.sqrt(ftx * ftx + fty * fty)
            lim = mu * fn
            if ft > lim:
                ftx *= lim / ft
                fty *= lim / ft
            Fx += ftx
            Fy += fty
            Fz += fn
            # body torque b x (R^T F)
            fbx = r00 * ftx + r10 * fty + r20 * fn
            fby = r01 * ftx + r11 * fty + r21 * fn
            fbz = r02 * ftx + r12 * fty + r22 * fn
            tx += by * fbz - bz * fby
            ty += bz * fbx - bx * fbz
            tz += bx * fby - by * fbx
        return Fx, Fy, Fz, tx, ty, tz

    def after_step(self, t: float, s, before) -> None:
        """Update the anchors (slip), the contact state and the events after a step ending at
        time ``t`` [s] in state ``s`` from the state ``before`` (a touchdown's speed is the
        one before the step that touched: the damper acts within it)."""
        px, py, pz, _vx, _vy, vz, qx, qy, qz, qw = s[:10]
        if not self.near(pz):
            touching = False
            self.anchors = [None] * len(self.feet)
        else:
            xx, yy, zz = qx * qx, qy * qy, qz * qz
            R = ((1 - 2 * (yy + zz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
                 (2 * (qx * qy + qw * qz), 1 - 2 * (xx + zz), 2 * (qy * qz - qw * qx)),
                 (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (xx + yy)))
            touching = False
            for i, (bx, by, bz) in enumerate(self.feet):
                rx = px + R[0][0] * bx + R[0][1] * by + R[0][2] * bz
                ry = py + R[1][0] * bx + R[1][1] * by + R[1][2] * bz
                rz = pz + R[2][0] * bx + R[2][1] * by + R[2][2] * bz
                d = self.h - rz
                if d <= 0.0:
                    self.anchors[i] = None
                    continue
                touching = True
                a = self.anchors[i]
                if a is None:
                    self.anchors[i] = (rx, ry)
                    continue
                ex, ey = rx - a[0], ry - a[1]
                e = math.sqrt(ex * ex + ey * ey)
                lim = self.mu * d  # spring stretch at the Coulomb limit (k_t = k)
                if e > lim:  # slide: the anchor follows the foot
                    self.anchors[i] = (rx - ex * lim / e, ry - ey * lim / e)
        tilt = _tilt_deg(qx, qy)
        p = self.params
        if touching and not self.in_contact:
            speed = -before[5]
            self.events.append(ContactEvent(t, TOUCHDOWN, speed, tilt))
            if speed > p.crash_speed_m_s and not self.crashed:
                self._crash(t, speed, tilt, f"touchdown speed {speed:.2f} m/s > "
                            f"crash_speed_m_s = {p.crash_speed_m_s:g} m/s")
        elif not touching and self.in_contact:
            self.events.append(ContactEvent(t, LIFTOFF, -vz, tilt))
        if touching and tilt > p.crash_tilt_deg and not self.crashed:
            self._crash(t, -vz, tilt, f"tilt {tilt:.1f} deg > crash_tilt_deg = "
                        f"{p.crash_tilt_deg:g} deg on the ground")
        self.in_contact = touching

    def _crash(self, t: float, speed: float, tilt: float, reason: str) -> None:
        self.crashed = True
        self.events.append(ContactEvent(t, CRASH, speed, tilt, reason))

    def energy(self, s) -> float:
        """Elastic energy [J] stored in the feet (normal and tangential springs) at ``s``."""
        px, py, pz, _vx, _vy, _vz, qx, qy, qz, qw = s[:10]
        R = np.array([[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz),
                       2 * (qx * qz + qw * qy)],
                      [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz),
                       2 * (qy * qz - qw * qx)],
                      [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx),
                       1 - 2 * (qx * qx + qy * qy)]])
        e = 0.0
        for b, a in zip(self.feet, self.anchors, strict=True):
            r = np.array([px, py, pz]) + R @ np.array(b)
            d = self.h - r[2]
            if d > 0:
                e += 0.5 * self.k * d * d
                if a is not None:
                    e += 0.5 * self.k * ((r[0] - a[0]) ** 2 + (r[1] - a[1]) ** 2)
        return e


def default_feet(rotor_positions) -> np.ndarray:
    """Landing-gear points derived from the rotor geometry: one foot under each rotor at half
    its horizontal distance from the CG, at gear height = half the mean horizontal rotor
    distance below the lowest rotor [m] (x500: 0.123 m below the rotor plane)."""
    P = np.asarray(rotor_positions, float)
    arm = np.hypot(P[:, 0], P[:, 1])
    z = float(P[:, 2].min()) - 0.5 * float(arm.mean())
    return np.column_stack([0.5 * P[:, 0], 0.5 * P[:, 1], np.full(len(P), z)])


__all__ = ["CRASH", "LIFTOFF", "STEP_BOUND", "TOUCHDOWN", "ContactEvent", "GroundContact",
           "GroundParams", "default_feet"]
