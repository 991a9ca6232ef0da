"""Live probes of the running five-node graph (``quad probe``): a foreign burst or a duplicated
node on its domain (the one-writer rule), and a stalled node (recovery).

Each probe runs the paper-000 step (hover, step at 1 s, cut to ``duration`` s) through the
ROS pipeline in ``lockstep`` or ``realtime`` mode while, from ``at`` s of simulated time on,

- ``burst:<topic>``: a second publisher (this process's node, not the table's writer)
  publishes ``n`` random but well-typed, plausible messages on a chain topic (values near
  hover, the topic's frame, stamps up to 0.5 s ahead of the simulated time), as fast as it
  can;
- ``duplicate:<node>``: a second process of a chain node (same name, same parameters) is
  started on the domain (lockstep: the chain is held, its simulator stopped, until this
  process's graph shows the duplicate's publishers, at most :data:`HOLD_S` s, so that the
  duplicate joins mid-run however long its start-up takes);
- ``stall:<node>:<seconds>``: the node's process is stopped (SIGSTOP) at :data:`STALL_AT` s
  of simulated time of ``config/experiments/stall_hover.yaml`` (a hover at 3 m over the
  ground) and resumed (SIGCONT) that many seconds of wall time later. It prints the failsafes
  the nodes reported, any crash ``dynamics_sim`` reported, the largest and the final distance
  (over the last second) from the undisturbed run. In lockstep a stopped node stops the chain:
  the run must still equal the in-process loop bit for bit. In realtime the vehicle must be
  back within :data:`GOAL_M` of the undisturbed run by the end, or have crashed with the
  crash reported and a failsafe having acted (a fall longer than the height allows).

Per probe it prints the foreign messages the chain's nodes refused (``foreign:<topic>`` on
``/quad/status``, the most any one consumer refused) against those sent, the foreign
publishers the runner reported (and how long after the first look at the graph that showed
it), and the largest distance of the vehicle from the undisturbed run (lockstep: the
in-process loop, which the run must equal bit for bit; realtime: an undisturbed realtime run
of the same scenario, goal <= :data:`GOAL_M`).

``python -m quad_control.bench.probe`` or ``quad probe [--mode lockstep|realtime|both]
[--probe NAME ...] [--n N] [--duration S]``; :func:`run_probe` is what the tests call.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import shutil
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: The probes of ``quad probe`` (default: all).
STALLED = ("sensor_emulator", "cascade_controller", "rate_controller", "mixer", "dynamics_sim")
PROBES = ("burst:/imu/data", "burst:/mocap/pose", "burst:/sim/imu", "burst:/sim/odom",
          "burst:/motors/command", "burst:/control/vehicle_rates_setpoint",
          "burst:/control/wrench_demand", "duplicate:mixer", "duplicate:dynamics_sim",
          *(f"stall:{n}:{s}" for s in ("0.3", "2") for n in STALLED))
#: Lockstep duplicate probes: the longest wall time [s] the chain is held (its simulator
#: stopped) after the duplicate was started, until the graph shows it (a start-up on a loaded
#: machine takes seconds, more than a short run lasts). Below the runner's ``stall_s`` (20 s).
HOLD_S = 15.0
#: Realtime duplicate probes: the duplicate runs at this niceness (``nice -n``), so that its
#: start-up (interpreter, imports: about a CPU-second) takes idle CPU only instead of the
#: realtime chain's: at normal priority on two cores it stalled the chain for 0.4 s, and the
#: failsafes (``imu_lost``) acted. CPU contention is outside what the one-writer rule guards.
DUPLICATE_NICE = 19
#: Realtime duplicate probes: simulated time [s] the duplicate must be in the graph before the
#: run ends for the probe to count (a start-up can outlast a short run).
MIN_OVERLAP_S = 1.0
#: Simulated seconds of a probe run: bursts and lockstep duplicates; realtime duplicates (the
#: niced start-up takes 4-8 s of a realtime run here, and the duplicate must fly with the
#: chain for a while); stall probes fly their scenario's own duration (None).
RUN_S = 8.0
REALTIME_DUPLICATE_S = 16.0
#: Simulated time [s] at which a stall probe stops its node.
STALL_AT = 3.0
#: The scenario of the stall probes.
STALL_SCENARIO = "stall_hover"
MODES = ("lockstep", "realtime")
#: The largest distance [m] from the undisturbed run a probe may leave the vehicle at.
GOAL_M = 0.35


@dataclass
class ProbeResult:
    """What one probe measured (see the module docstring)."""

    probe: str
    mode: str
    sent: int = 0
    #: per consumer node: foreign messages it refused on the probed topic
    refused: dict[str, int] = field(default_factory=dict)
    #: per chain topic: the foreign publishers the runner reported
    reported: dict[str, list[str]] = field(default_factory=dict)
    #: wall time [s] from the first look at the graph that showed the foreign publisher to
    #: the runner's report (None: not measured)
    report_delay_s: float | None = None
    max_dev_m: float = math.nan
    #: lockstep: the run equals the in-process loop bit for bit (None in realtime)
    equal: bool | None = None
    error: str = ""
    #: the bag holds exactly what the run's nodes published (:func:`~quad_control.ros.
    #: pipeline.check_counts`)
    counts_ok: bool = False
    foreign_nodes: list[str] = field(default_factory=list)
    #: duplicate probes: simulated time [s] at which this process's graph first showed the
    #: duplicate (None: it did not join within the run)
    joined_at_s: float | None = None
    #: duplicate probes: simulated time [s] the duplicate was in the graph before the end
    overlap_s: float = 0.0
    #: stall probes: wall time [s] the node was stopped (0: not a stall probe)
    stalled_s: float = 0.0
    #: stall probes: per node, the failsafes it reported (in order)
    failsafes: dict[str, list[str]] = field(default_factory=dict)
    #: stall probes: the crash dynamics_sim reported ('' none)
    crash: str = ""
    #: stall probes: largest distance [m] from the undisturbed run over the last second
    final_dev_m: float = math.nan
    #: stall probes: the cascade's flight phase and land detector state at the end ('' unknown)
    end_state: str = ""

    @property
    def ok(self) -> bool:
        if self.stalled_s:
            if self.error or not self.counts_ok:
                return False
            if self.mode == "lockstep":
                return bool(self.equal)
            if self.crash:  # physically lost: the failsafe acted and the crash is reported
                return bool(self.failsafes)
            return self.final_dev_m <= GOAL_M
        if self.error or not self.reported or not self.counts_ok:
            return False
        if self.mode == "lockstep":
            return bool(self.equal) and (not self.sent or max(self.refused.values(), default=0)
                                         == self.sent)
        if self.probe.startswith("duplicate:") and self.overlap_s < MIN_OVERLAP_S:
            return False
        return self.max_dev_m <= GOAL_M and sum(self.refused.values()) > 0

    def line(self) -> str:
        if self.stalled_s:
            return self._stall_line()
        refused = max(self.refused.values(), default=0)
        what = (f"foreign refused {refused}/{self.sent} (per consumer: "
                f"{', '.join(f'{n} {k}' for n, k in sorted(self.refused.items())) or '-'})"
                if self.sent else
                f"foreign refused {sum(self.refused.values())} (per consumer: "
                f"{', '.join(f'{n} {k}' for n, k in sorted(self.refused.items())) or '-'})")
        rep = "; ".join(f"{t}: {', '.join(v)}" for t, v in self.reported.items()) or "none"
        delay = (f" ({self.report_delay_s:.2f} s after the graph showed it)"
                 if self.report_delay_s is not None else "")
        eq = "" if self.equal is None else f", lockstep equal: {'yes' if self.equal else 'NO'}"
        err = f", ERROR: {self.error}" if self.error else ""
        joined = ("" if not self.probe.startswith("duplicate:") else
                  "; the duplicate never joined the graph" if self.joined_at_s is None else
                  f"; joined at t = {self.joined_at_s:.2f} s ({self.overlap_s:.2f} s before "
                  "the end)")
        return (f"{self.mode:8s} {self.probe:40s} {what}; max deviation {self.max_dev_m:.3f} m"
                f"{eq}{joined}; reported: {rep}{delay}{err} -> {'ok' if self.ok else 'FAIL'}")


    def _stall_line(self) -> str:
        fs = "; ".join(f"{n}: {', '.join(v)}" for n, v in sorted(self.failsafes.items()))
        eq = "" if self.equal is None else f", lockstep equal: {'yes' if self.equal else 'NO'}"
        crash = f", crash: {self.crash}" if self.crash else ""
        end = f", at the end: {self.end_state}" if self.end_state else ""
        err = f", ERROR: {self.error}" if self.error else ""
        return (f"{self.mode:8s} {self.probe:40s} stopped {self.stalled_s:.2f} s; failsafes: "
                f"{fs or 'none'}; max deviation {self.max_dev_m:.3f} m, over the last second "
                f"{self.final_dev_m:.3f} m{eq}{crash}{end}{err} -> "
                f"{'ok' if self.ok else 'FAIL'}")


# ---------------------------------------------------------------------------- messages
def plausible(topic: str, t: float, rng: np.random.Generator):
    """A random but well-typed, plausible message of a chain topic near hover at simulated
    time ``t`` (its stamp up to 0.5 s ahead)."""
    from quad_control.loop.stages import CascadeCommand, ImuSample
    from quad_control.nodes import convert
    from quad_sim.dynamics import State

    ts = t + float(rng.uniform(0.0, 0.5))
    small = rng.normal(0.0, 0.2, 3)
    q = np.array([*rng.normal(0.0, 0.05, 3), 1.0])
    q /= np.linalg.norm(q)
    if topic in ("/imu/data", "/sim/imu"):
        m = convert.imu_msg(ImuSample(ts, small, np.array([0.0, 0.0, 9.81]) + small))
        return m
    if topic == "/mocap/pose":
        return convert.pose_msg(ts, np.array([0.0, 0.0, 2.0]) + small, q)
    if topic == "/sim/odom":
        s = State(position=np.array([0.0, 0.0, 2.0]) + small, velocity=small.copy(),
                  quaternion=q, angular_velocity=small.copy())
        return convert.odometry(ts, s)
    if topic == "/motors/command":
        return convert.motor_msg(ts, 4.905 + rng.uniform(-1.0, 1.0, 4))
    if topic == "/control/vehicle_rates_setpoint":
        return convert.rates_setpoint_msg(CascadeCommand(ts, 19.62 + float(small[0]), small,
                                                         q))
    if topic == "/control/wrench_demand":
        return convert.wrench_msg(ts, np.array([0.0, 0.0, 19.62, *(0.1 * small)]))
    raise ValueError(f"no plausible messages of {topic}")


# ---------------------------------------------------------------------------- one probe
def default_duration(probe: str, mode: str) -> float | None:
    """Simulated seconds a probe flies by default (:data:`RUN_S`,
    :data:`REALTIME_DUPLICATE_S`, None: the stall scenario's own)."""
    if probe.startswith("stall:"):
        return None
    return REALTIME_DUPLICATE_S if (mode == "realtime" and probe.startswith("duplicate:")
                                    ) else RUN_S


def _niced() -> list[str]:
    """The command prefix of a realtime duplicate: :data:`DUPLICATE_NICE` (none: no ``nice``
    on this machine, normal priority)."""
    nice = shutil.which("nice")
    return [] if nice is None else [nice, "-n", str(DUPLICATE_NICE)]


def scenario_of(probe: str) -> str:
    """The scenario a probe flies: ``stall_hover`` for stall probes, else ``paper000_step``."""
    return STALL_SCENARIO if probe.startswith("stall:") else "paper000_step"


def _scenario(duration: float | None, name: str = "paper000_step"):
    """The scenario ``name`` of ``config/experiments``, cut to ``duration`` s (None: as is)."""
    from quad_control.config import CONFIG_DIR
    from quad_control.loop.scenario import load_scenario

    sc = load_scenario(CONFIG_DIR / "experiments" / f"{name}.yaml")
    return sc if duration is None else dataclasses.replace(sc, duration=duration)


def _overrides(mode: str) -> dict | None:
    return {"dynamics_sim": {"mode": "realtime"}} if mode == "realtime" else None


def _positions(bag: Path) -> dict[int, np.ndarray]:
    """The true positions of a run's bag by stamp [ns]."""
    from quad_control.analysis.bag import load_topics
    from quad_control.nodes import convert

    topics, _, _ = load_topics(bag)
    out = {}
    for m in topics["/sim/odom"]:
        ns = round(convert.seconds(m.header.stamp) * 1e9)
        p = m.pose.pose.position
        out[ns] = np.array([p.x, p.y, p.z])
    return out


def _deviation(run: dict[int, np.ndarray], ref: dict[int, np.ndarray]) -> float:
    common = sorted(set(run) & set(ref))
    if not common:
        return math.inf
    return float(max(np.linalg.norm(run[k] - ref[k]) for k in common))


def reference(mode: str, duration: float | None, out: Path,
              scenario: str = "paper000_step") -> dict[int, np.ndarray]:
    """The undisturbed positions by stamp of ``scenario`` (:func:`scenario_of` a probe): the
    in-process loop (lockstep) or an undisturbed realtime pipeline run (realtime)."""
    from quad_control.loop.closed_loop import run_inprocess
    from quad_control.ros.pipeline import run_pipeline

    sc = _scenario(duration, scenario)
    if mode == "lockstep":
        ref = run_inprocess(sc)
        return {round(t * 1e9): np.array(p) for t, p in zip(ref.t, ref.position, strict=True)}
    bag = out / (f"undisturbed_{scenario}" + ("" if duration is None else f"_{duration:g}s"))
    run_pipeline(sc, overrides=_overrides(mode), progress=False, bag=bag)
    return _positions(bag)


def run_probe(probe: str, mode: str, out: Path, ref: dict[int, np.ndarray], *,
              n: int = 10_000, duration: float | None = 8.0, at: float = 0.5,
              seed: int = 0) -> ProbeResult:
    """One probe (see the module docstring); ``ref``: :func:`reference` of the mode and of the
    probe's scenario (:func:`scenario_of`), cut to the same ``duration`` [s] (None: the
    scenario's own)."""
    from quad_control.nodes.common import message_class
    from quad_control.nodes.writers import expected_writers
    from quad_control.ros.pipeline import PipelineError, bag_topics, check_counts, run_pipeline
    from quad_control.topics import TOPICS, graph_nodes

    kind, _, what = probe.partition(":")
    res = ProbeResult(probe, mode)
    rng = np.random.default_rng(seed)
    state: dict = {}
    sc = _scenario(duration, scenario_of(probe))
    if kind == "stall":
        what, _, secs = what.partition(":")
        res.stalled_s = float(secs)
        at = STALL_AT

    def burst(g) -> None:
        try:
            pub = g.deep_publisher(what, message_class(what), n + 10)
            t = state["t"]
            for _ in range(n):
                pub.publish(plausible(what, t, rng))
                res.sent += 1
        except Exception as exc:  # the run ended (the graph closed) before the burst did
            res.error = res.error or f"burst cut short after {res.sent} messages: {exc}"

    def during(g, board) -> None:
        t = board.latest["dynamics_sim"].sim_time_s or 0.0
        state["now"] = t
        if kind == "stall":
            stall(g, board, t)
            return
        if "started" in state or t < at:
            if "started" in state and "shown" not in state:
                _graph_shows(g)
            if "held" in state and ("shown" in state or
                                    time.monotonic() - state["started"] > HOLD_S):
                resume("held")
            return
        state["started"] = time.monotonic()
        state["t"] = t
        if kind == "burst":
            th = threading.Thread(target=burst, args=(g,), daemon=True)
            th.start()
            state["thread"] = th
        else:
            state["proc"] = g.start(what, params=state["params"][what],
                                    prefix=[] if mode == "lockstep" else _niced())
            if mode == "lockstep":  # hold the chain until the duplicate is in the graph
                sim = next(p for p in g.processes if p.name == "dynamics_sim" and p.alive())
                os.kill(sim.popen.pid, signal.SIGSTOP)
                state["held"] = sim
        _graph_shows(g)


    def stall(g, board, t: float) -> None:
        for name, r in board.latest.items():  # every failsafe any node reported, in order
            fs = r.values.get("failsafe", "")
            seen = res.failsafes.setdefault(name, []) if fs else None
            if fs and (not seen or seen[-1] != fs):
                seen.append(fs)
        if "started" in state or t < at:
            return
        proc = next(p for p in reversed(g.processes) if p.name == what and p.alive())
        state["started"] = time.monotonic()
        state["stopped"] = proc
        os.kill(proc.popen.pid, signal.SIGSTOP)
        timer = threading.Timer(res.stalled_s, resume, args=("stopped",))
        timer.daemon = True
        state["timer"] = timer
        timer.start()

    def resume(key: str) -> None:
        """Continue the process stopped under ``key`` ('stopped': a stall probe's node,
        'held': the simulator a lockstep duplicate probe holds), if any and still alive."""
        proc = state.pop(key, None)
        if proc is not None and proc.alive():
            os.kill(proc.popen.pid, signal.SIGCONT)

    def _graph_shows(g) -> None:
        """Note when this process first sees a foreign publisher of the probed topics."""
        names = expected_writers(what) if kind == "burst" else (what,)
        for topic in watched:
            infos = g.node.get_publishers_info_by_topic(topic)
            count = sum(1 for i in infos if i.node_name in (names or ()))
            if len(infos) > count or count > 1:
                state.setdefault("shown", time.monotonic())
                if res.joined_at_s is None:
                    res.joined_at_s = state["now"]
                return

    from quad_control.loop.configuration import node_parameters

    state["params"] = node_parameters(sc, "baseline", _overrides(mode))
    watched = ((what,) if kind == "burst" else () if kind == "stall" else
               tuple(t.name for t in TOPICS if what in t.publishers))
    bag = out / f"{mode}_{probe.replace(':', '_').replace('/', '_')}"
    try:
        run = run_pipeline(sc, overrides=_overrides(mode), progress=False, bag=bag,
                           during=during, log_dir=bag.with_name(bag.name + "_logs"))
    except PipelineError as exc:
        res.error = str(exc).splitlines()[0]
        return res
    finally:
        if "timer" in state:
            state["timer"].cancel()
        resume("stopped")  # never leave a node stopped
        resume("held")
        if "thread" in state:
            state["thread"].join(30)
        if "proc" in state:
            state["proc"].stop()
    consumers = (*graph_nodes(), "bag_recorder")
    for topic in watched:
        for node in consumers:
            r = run.status.get(node)
            if r is not None and r.foreign.get(topic):
                res.refused[node] = res.refused.get(node, 0) + r.foreign[topic]
    res.reported = run.foreign_writers
    if kind == "duplicate":
        res.overlap_s = (0.0 if res.joined_at_s is None else
                         max(0.0, float(sc.duration) - res.joined_at_s))
    res.foreign_nodes = run.foreign_nodes
    if "shown" in state and run.foreign_writers_at:
        res.report_delay_s = max(0.0, min(run.foreign_writers_at.values()) - state["shown"])
    from quad_control.bag import open_bag

    with open_bag(bag) as b:
        counts = {t: i.count for t, i in b.topics.items()}
    pos = _positions(bag)
    try:  # the bag holds what the run's nodes published, however many foreign ones came
        check_counts(counts, {t: run.published.get(t, 0) for t in bag_topics()})
        res.counts_ok = True
    except PipelineError as exc:
        res.error = " ".join(str(exc).split())
    res.max_dev_m = _deviation(pos, ref)
    if kind == "stall":
        last = max(pos, default=0) - 1_000_000_000
        res.final_dev_m = _deviation({k: v for k, v in pos.items() if k >= last}, ref)
        sim = run.status.get("dynamics_sim")
        res.crash = sim.values.get("crash", "") if sim is not None else ""
        cascade = run.status.get("cascade_controller")
        if cascade is not None:
            res.end_state = ", ".join(f"{k} {cascade.values[k]}" for k in
                                      ("flight_phase", "land_detector") if cascade.values.get(k))
        res.failsafes = {k: v for k, v in res.failsafes.items() if v}
    if mode == "lockstep":
        res.equal = set(pos) == set(ref) and all(np.array_equal(pos[k], ref[k]) for k in ref)
    return res


# ---------------------------------------------------------------------------- command line
def add_subcommands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("probe", help="foreign bursts, duplicated nodes and stalled nodes "
                                     "against the running graph (one writer per chain topic, "
                                     "recovery)")
    _arguments(p)
    p.set_defaults(func=_run)


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mode", choices=(*MODES, "both"), default="both",
                   help="the pipeline mode of the runs (default: both)")
    p.add_argument("--probe", action="append", choices=PROBES,
                   help="a probe to run (repeatable; default: all)")
    p.add_argument("--n", type=int, default=10_000, help="messages per burst")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated seconds per run (default: 8 for bursts and lockstep "
                        "duplicates, 16 for realtime duplicates, the stall scenario's 12)")
    p.add_argument("--out", type=Path, default=None, help="folder for the bags (default: a "
                                                          "temporary one)")


def _run(args: argparse.Namespace) -> int:
    import tempfile

    modes = MODES if args.mode == "both" else (args.mode,)
    probes = args.probe or PROBES
    tmp = tempfile.TemporaryDirectory(prefix="quad_probe_")
    out = args.out or Path(tmp.name)
    out.mkdir(parents=True, exist_ok=True)
    ok = True
    for mode in modes:
        refs: dict[tuple, dict] = {}
        for probe in probes:
            name = scenario_of(probe)
            duration = args.duration or default_duration(probe, mode)
            if (name, duration) not in refs:
                refs[name, duration] = reference(mode, duration, out / mode, name)
            r = run_probe(probe, mode, out / mode, refs[name, duration], n=args.n,
                          duration=duration)
            ok &= r.ok
            print(r.line(), flush=True)
    tmp.cleanup()
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m quad_control.bench.probe",
                                description=__doc__.split("\n\n")[0])
    _arguments(p)
    return _run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
