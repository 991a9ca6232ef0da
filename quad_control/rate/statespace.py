"""A MIMO discrete state-space rate controller loaded from a design file.

    x[k+1] = A x[k] + B u[k],   tau[k] = C x[k] + D u[k],   u = [omega^d (3), omega (3)]

(rad/s in, N m out, body axes). Two-degree-of-freedom laws and couplings between the axes fit
(paper 001's robust controller couples roll and yaw). The design file (YAML)::

    kind: quad_control rate controller (discrete state space)
    airframe: x500            # refused on another airframe
    dt: 0.004                 # [s], refused unless it is 1 / rate_controller.rate_hz
    A: [[...]]  B: [[...]]  C: [[...]]  D: [[...]]
    description: free text    # optional; any other key is kept as information
    fingerprint: {...}        # optional (quad synth-rate): airframe file values, dt, model
                              # set; refused when the airframe file's values differ
                              # (quad_control.robust.design_io, quad_control.fingerprint)

``design`` is a path (absolute, or relative to the working folder or to the installed
package's root, where ``config/`` lives) or a name: ``x500_robust`` is
``config/rate/x500_robust.yaml``, and ``robust`` on the airframe ``x500`` is
``config/rate/x500_robust.yaml`` too (``<airframe>_<name>``), so one variant names the robust
controller of whichever vehicle flies it.

The state starts at zero (bumpless from hover: the torque demand is zero there). When ticks
are skipped (``dt`` a multiple m of the design's sample time), the state advances m - 1 steps
on the previous input (what the controller would have seen, held) before the new sample.
An anti-windup filter may correct the state after a sample's update (``inject``: x+ = A x +
B u + v_x, paper 000 (15)); :func:`design_fingerprint` identifies the system an AW design was
made for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from quad_control.blocks import DiscreteStateSpace, StateSpace
from quad_control.config import CONFIG_DIR
from quad_control.fingerprint import check, num, sha256
from quad_control.params import Param
from quad_control.rate.base import register
from quad_control.robust.design_io import check_design, remake
from quad_sim.validation import InputError

KIND = "quad_control rate controller (discrete state space)"


def save_design(path: str | Path, system: StateSpace, airframe: str,
                extra: dict | None = None) -> Path:
    """Write a design file for :class:`StateSpaceRateController` (``system`` discrete)."""
    if system.isctime():
        raise InputError("state-space rate controller: a discrete system (dt = the rate-loop "
                         "sample time), not a continuous one")
    if (system.ninputs, system.noutputs) != (6, 3):
        raise InputError(f"state-space rate controller: {system.ninputs} inputs and "
                         f"{system.noutputs} outputs, need 6 ([omega^d, omega]) and 3 (tau)")
    data = {"kind": KIND, "airframe": airframe, **system.to_dict(), **(extra or {})}
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(yaml.safe_dump(data, sort_keys=False, width=110))
    return p


#: where design names are looked up
RATE_DIR = CONFIG_DIR / "rate"


def resolve_design(design: str | Path, airframe: str | None = None) -> Path:
    """The design file that ``design`` names (module docstring): a path as given, else relative
    to the package root; a name ``NAME`` (no suffix, no folder) as ``config/rate/NAME.yaml``,
    else ``config/rate/<airframe>_NAME.yaml``. InputError naming what was tried."""
    text = str(design)
    if not text:
        raise InputError("rate_controller.statespace.design: empty; name a design file")
    p = Path(text)
    tried = [p]
    if not p.is_absolute():
        tried.append(CONFIG_DIR.parent / p)
    if not p.suffix and len(p.parts) == 1:
        tried.append(RATE_DIR / f"{text}.yaml")
        if airframe:
            tried.append(RATE_DIR / f"{airframe}_{text}.yaml")
    for c in tried:
        if c.is_file():
            return c
    raise InputError(f"rate_controller.statespace.design: no such file {text!r} (tried "
                     f"{', '.join(str(c) for c in tried)})")


def design_fingerprint(system: DiscreteStateSpace) -> str:
    """SHA-256 of a design's system (A, B, C, D, dt to 12 significant digits): what an AW
    design made over this controller records, so that another system is refused."""
    return sha256({k: [[num(x) for x in row] for row in np.atleast_2d(v)] if k != "dt"
                   else num(v) for k, v in system.to_dict().items()})


def load_design(path: str | Path, airframe: str | None = None) -> tuple[DiscreteStateSpace,
                                                                        dict]:
    """The system and the whole file's contents (``path``: a path or a name,
    :func:`resolve_design`); refuses a file that is not a design."""
    p = resolve_design(path, airframe)
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise InputError(f"rate_controller.statespace.design {p}: not valid YAML ({exc})") from None
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise InputError(f"rate_controller.statespace.design {p}: not a state-space rate "
                         f"controller design (kind must be {KIND!r})")
    sys_ = DiscreteStateSpace.from_dict(data, source=f"rate controller design {p}")
    if (sys_.ninputs, sys_.noutputs) != (6, 3):
        raise InputError(f"rate controller design {p}: {sys_.ninputs} inputs, {sys_.noutputs} "
                         "outputs; need 6 ([omega^d, omega] [rad/s]) and 3 (tau [N m])")
    return sys_, data


def check_made_for(data: dict, system: DiscreteStateSpace, airframe: str | None, ts: float,
                   source: str) -> None:
    """Refuse a design (the file's contents ``data``, its system) made for another airframe
    (its ``airframe``; with a ``fingerprint`` of ``quad synth-rate``, every value of the airframe
    file) or another sample time than ``ts`` [s]. ``airframe`` None: the name is not checked."""
    made = {"airframe": data.get("airframe"), "dt": system.dt}
    now = {"airframe": airframe, "dt": ts}
    if airframe is None or made["airframe"] is None:
        del made["airframe"], now["airframe"]
    fp = data.get("fingerprint")
    how = remake(airframe or "NAME") if isinstance(fp, dict) else \
        "a design made for this airframe and sample time"
    check(made, now, source=source, remake=how,
          labels={"airframe": "airframe", "dt": "sample time"})
    if isinstance(fp, dict) and airframe is not None:  # quad synth-rate designs
        check_design(fp, airframe, ts, source)


#: options of ``type: statespace`` (node parameter ``statespace.design``)
PARAMS = (Param("design", "str", "",
                description="design file (YAML: A, B, C, D, dt, airframe); used when "
                            "type: statespace"),)


@register("statespace", params=PARAMS, description="type: statespace.")
class StateSpaceRateController:
    """Parameters: ``design`` (path of the design file). Context: ``airframe`` (checked)."""

    name = "statespace"

    def __init__(self, params: dict, ts: float, airframe=None, **_context) -> None:
        self.system, self.design = load_design(params["design"],
                                               airframe.name if airframe else None)
        check_made_for(self.design, self.system, airframe.name if airframe else None, ts,
                       f"rate controller design {params['design']}")
        self.ts = ts
        self.reset()

    @property
    def state(self) -> np.ndarray:
        return self.x.copy()

    def reset(self) -> None:
        self.x = np.zeros(self.system.nstates)
        self._u_prev = np.zeros(6)

    def update(self, rate_sp: np.ndarray, rate: np.ndarray, dt: float) -> np.ndarray:
        s = self.system
        for _ in range(max(1, round(dt / self.ts)) - 1):  # skipped ticks: held input
            self.x = s.next_state(self.x, self._u_prev)
        u = np.concatenate([np.asarray(rate_sp, float), np.asarray(rate, float)])
        tau = s.output(self.x, u)
        self.x = s.next_state(self.x, u)
        self._u_prev = u
        return tau

    def inject(self, v_x: np.ndarray) -> None:
        """Anti-windup correction of the state (after this sample's update), [state units]."""
        v = np.asarray(v_x, float)
        if v.shape != self.x.shape:
            raise InputError(f"rate_controller.statespace: AW correction of {v.size} states, "
                             f"the design has {self.x.size}")
        self.x = self.x + v

    def linear_model(self) -> DiscreteStateSpace:
        return self.system
