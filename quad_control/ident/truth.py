"""What simulation knows: the experiment controller's FRF and the true plant's FRF.

* :func:`rate_controller_frf`: (C_r, C_y) of the rate controller of a parameter set
  (``Linearizable.linear_model()``, inputs [omega^d, omega]), u = C_r omega^d - C_y omega.
* :func:`plant_frf`: the small-signal FRF of the simulated plant from the torque demand
  tau_c^d (held over the tick) to the gyro sample, the P_o that the identification estimates.
  It runs the same code the loop runs (mixer at hover, :class:`PlantStage`, the IMU model with
  its latency, noise and bias off) open loop, one torque axis at a time, with a multisine of
  peak ``torque`` [N m] on the grid, and reads the FRF of the last period after
  ``lead_in_s`` (the transients of motors, servos and structural modes decay; the rigid body
  only integrates, and its constant offset lies on the DC bin). Any airframe works, servos
  included. The asymmetric motor lag (tau_up != tau_down) is piecewise linear and homogeneous,
  so this *describing-function* linearisation does not depend on the amplitude. A vehicle
  that does not rest at the mixer's hover (the tiltquad's inexact decoupling) is trimmed
  first, and its unexcited run subtracted (comments in the code).
* :func:`linear_model_frf`: the analytic linearisation of :mod:`quad_control.aw.linearize`
  (fixed rotors, one mean motor time constant) for comparison.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from quad_control.aw.linearize import linearize
from quad_control.config import default_params, load_airframe
from quad_control.ident.frf import controller_frf
from quad_control.ident.multisine import axis_value
from quad_control.loop.configuration import sensor_params
from quad_control.loop.stages import PlantStage, SensorStage
from quad_control.mixer import MixerSpec, make_mixer
from quad_control.rate import make_rate_controller
from quad_sim.dynamics import State
from quad_sim.validation import InputError

#: the mixer of :func:`plant_frf` unless told: the saturated inverse, the airframe's own
DEFAULT_MIXER = MixerSpec()


def rate_controller_frf(params: dict, freq_hz: np.ndarray):
    """(C_r, C_y) (K, 3, 3) of the rate controller of the flat ``rate_controller`` params."""
    kind = str(params["type"])
    sub = {k[len(kind) + 1:]: v for k, v in params.items() if k.startswith(kind + ".")}
    ctrl = make_rate_controller(kind, sub, 1.0 / float(params["rate_hz"]),
                                airframe=load_airframe(params["airframe"]),
                                needs_linear_model=True)
    return controller_frf(ctrl.linear_model(), np.asarray(freq_hz, float))


def plant_frf(airframe, harmonics, period_s: float = 4.0, rate_hz: float = 250.0,
              physics_rate_hz: float = 1000.0, sensor: dict | None = None,
              torque: float = 1e-3, lead_in_s: float = 2.0,
              mixer: MixerSpec = DEFAULT_MIXER):
    """(K, 3, 3) FRF torque demand -> gyro of the simulated plant (module docstring).
    ``airframe``: name, path or Airframe; ``sensor``: flat sensor_emulator params (default the
    shipped ones; noise and bias are switched off, the latency kept)."""
    af = load_airframe(airframe) if isinstance(airframe, str) else airframe
    h = np.asarray(harmonics, int)
    sp = dict(default_params("sensor_emulator") if sensor is None else sensor)
    sp["imu.rate_hz"] = rate_hz
    mocap, imu = sensor_params(sp)
    imu = dataclasses.replace(imu, gyro_noise_std=0.0, accel_noise_std=0.0,
                              gyro_bias=(0.0, 0.0, 0.0), accel_bias=(0.0, 0.0, 0.0),
                              gyro_bias_walk_std=0.0, accel_bias_walk_std=0.0)
    mocap = dataclasses.replace(mocap, rate_hz=min(mocap.rate_hz, rate_hz))
    n_tick = round(physics_rate_hz / rate_hz)
    if abs(n_tick * rate_hz - physics_rate_hz) > 1e-9 * physics_rate_hz:
        raise InputError(f"physics rate {physics_rate_hz:g} Hz is not a multiple of the tick "
                         f"rate {rate_hz:g} Hz")
    N = round(period_s * rate_hz)
    n_lead = int(np.ceil(lead_in_s * rate_hz))
    ts = 1.0 / rate_hz
    Y = np.empty((len(h), 3, 3), complex)
    U = np.empty((len(h), 3, 3), complex)
    hover = np.array([0.0, 0.0, af.mass * af.gravity, 0.0, 0.0, 0.0])

    def run(axis: int | None, bias: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Gyro samples and torque demands of n ticks, open loop: hover + bias + multisine."""
        sensors = SensorStage(mocap, imu, 1.0 / physics_rate_hz)
        mix = make_mixer(mixer, af)
        plant = PlantStage(af, 1.0 / physics_rate_hz, n_tick, n_tick,
                           State.hover(np.zeros(3), 0.0))
        gyro: list[np.ndarray] = []

        def on_truth(s) -> None:
            if s.tick:
                gyro.append(sensors.imu_step(s.t, s.state.angular_velocity,
                                             s.specific_force).gyro)

        on_truth(plant.sample())
        last = af.hover_controls
        taus = np.zeros((n, 3))
        for k in range(n):
            w = hover.copy()
            w[3:] += bias
            if axis is not None:
                taus[k, axis] = axis_value(k * ts, torque, period_s)
                w[3 + axis] += taus[k, axis]
            alloc = mix.allocate(w, last)
            last = alloc.controls
            plant.apply(alloc.controls)
            plant.advance_tick(on_truth)
        return np.array(gyro[:n]), taus

    # A vehicle that does not hover at rest open loop (inexact decoupling, plant_errors: a
    # torque bias that the mixer cannot know) spins up and leaks a ramp into every bin. Then
    # the bias is trimmed (torque demand -J alpha, alpha the fitted angular acceleration,
    # until |alpha| < 1e-3 rad/s^2) and the unexcited run of the same trim is subtracted: the
    # FRF is the small-signal one about the trimmed trajectory. A vehicle at rest (the x500)
    # takes neither step (its numbers are unchanged).
    bias = np.zeros(3)
    base = None
    n_trim = round(rate_hz)
    t_trim = np.arange(n_trim) / rate_hz
    g0, _ = run(None, bias, n_trim)
    if np.max(np.abs(g0)) > 1e-9:
        J = np.asarray(af.inertia, float)
        for _ in range(12):
            alpha = np.polyfit(t_trim[n_trim // 2:], g0[n_trim // 2:], 1)[0]
            if np.max(np.abs(alpha)) < 1e-3:
                break
            bias = bias - J @ alpha
            g0, _ = run(None, bias, n_trim)
        base, _ = run(None, bias, n_lead + N)
    for axis in range(3):
        g, taus = run(axis, bias, n_lead + N)
        if base is not None:
            g = g - base
        g = g[n_lead:]                                     # y(k) at the tick of u(k)
        u = taus[n_lead:]
        Y[:, :, axis] = np.fft.rfft(g, axis=0)[h]
        U[:, :, axis] = np.fft.rfft(u, axis=0)[h]
    return np.array([Y[k] @ np.linalg.inv(U[k]) for k in range(len(h))])


def linear_model_frf(config, freq_hz) -> np.ndarray:
    """(K, 3, 3) torque -> body rate of :func:`quad_control.aw.linearize.linearize`."""

    m = linearize(config)
    C = m.Cy[9:12]
    B = m.Bp[:, 1:4]
    n = m.Ap.shape[0]
    return np.array([C @ np.linalg.solve(np.exp(2j * np.pi * f * m.ts) * np.eye(n) - m.Ap, B)
                     for f in np.asarray(freq_hz, float)])
