"""Run a scenario through the ROS pipeline: every node its own process on an isolated domain,
for every controller stack (the graph is the variant's stack's,
:func:`quad_control.topics.graph_nodes`).

The node parameters come from :func:`quad_control.loop.configuration.node_parameters`, the same
mapping the in-process loop is built from (setpoint, reference and disturbance schedules
included, as parameters of the controller nodes and the simulator). The runner starts the
``bag_recorder`` first (with ``bag=``), then the consumers, the simulator last. It follows the
run on ``/quad/status`` (:mod:`quad_control.nodes.status`: every node's state and per-topic
publish counts, the simulator's simulated time, the recorder's per-topic record counts), not on
a per-topic reader (which would cost the chain a delivery per tick) nor on log lines:

1. until the simulator reports ``state: done`` (the duration is reached) it shows progress;
2. then it waits until the recorder has recorded, on every topic the graph's bag holds
   (:func:`bag_topics`), as many messages as the publishing node reports, and every chain
   node's counts have stopped changing (two consecutive reports after ``done`` equal);
3. only then it stops the chain nodes with SIGINT, then the recorder (which finalizes the bag).

**Whose counts.** Only the reports of the runner's own node processes count (a report's
``hardware_id`` is its process id): a second node of one name on the domain (a duplicated
``mixer``) is reported, not summed. The chain topics' publishers are checked against the graph
every :data:`WRITERS_CHECK_S` s: a publisher whose GID no node of the run reports
(``writer:<topic>``) is a *foreign* writer, reported on stderr within a second, naming the
node and topic (:attr:`PipelineRun.foreign_writers`; a writer the graph does not name yet is
reported by its GID once the run's own writers of the topic have reported theirs, and named by
a second line when discovery names it); the chain's nodes refuse its messages
(``foreign:<topic>``, :mod:`quad_control.nodes.writers`) and the recorder does not record
them, so the bag's counts still equal the chain's.

No fixed sleep: a slow machine just takes longer. :class:`PipelineError` (the recorder is still
stopped with SIGINT, so the bag so far is finalized) names

- a node that died, with its last log lines;
- a stall: a node that sends no status (``startup_s`` after its start, ``stall_s`` after its
  last one), or a simulated time that does not advance for ``stall_s`` of wall time, with what
  the simulator (and every node) reports it waits for;
- an incomplete drain (``drain_timeout_s`` after ``done``): each topic with the node that
  published it and both counts ("/control/rate_setpoint: published 301, recorded 173 after
  60 s");
- the overall ``timeout_s``.

:func:`check_counts` compares the bag's counts with the published ones (:attr:`PipelineRun.
published`).
"""

from __future__ import annotations

import importlib
import math
import re
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus

from quad_control.loop.configuration import node_parameters
from quad_control.loop.scenario import Scenario
from quad_control.nodes.common import QuadNode
from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC, NodeReport, StatusBoard
from quad_control.nodes.writers import UNKNOWN_NODE, Endpoint, expected_writers, gid_text
from quad_control.ros.graph import RosGraph
from quad_control.topics import DEFAULT_STACK, TOPICS, graph_nodes, graph_topics, recorded_topics


def graph_of(params: dict[str, dict]) -> tuple[str, ...]:
    """The node processes of a run's parameter set, in start order (consumers first, the
    simulator last): the graph of the stack ``dynamics_sim.start_graph`` names."""
    return graph_nodes(str(params["dynamics_sim"].get("start_graph", DEFAULT_STACK)))


def bag_topics(nodes: tuple[str, ...] = graph_nodes(), optional: bool = False
               ) -> tuple[str, ...]:
    """The topics the bag of a run of the graph ``nodes`` holds (every recorded topic of the
    table its nodes publish; ``optional``: also those published only with an option, which the
    recorder records when they appear)."""
    return recorded_topics(nodes, optional)


#: The bag topics of paper 000's graph (the cascade_rate stack).
BAG_TOPICS = bag_topics()
#: The cascade's outputs, published on cascade ticks only (held by the rate loop in between).
SETPOINT_TOPICS = tuple(t.name for t in TOPICS
                        if t.publishers == ("cascade_controller",) and t.recorded)

def recorder_priority(params: dict[str, dict]) -> int:
    """The recorder's SCHED_FIFO priority for a run: the highest one a chain node runs at
    (``realtime_priority``; -1 = ``QuadNode.AUTO_FIFO_PRIORITY`` in realtime mode), 0 if the
    chain runs on the normal scheduler. A normal recorder beside a FIFO chain gets too little
    CPU to acknowledge the reliable writers before their keep-last 1000 histories wrap, and
    messages are lost (measured at 500 Hz, and at a lower FIFO priority too)."""

    realtime = params["dynamics_sim"].get("mode") == "realtime"
    out = 0
    for name in graph_of(params):
        p = int(params.get(name, {}).get("realtime_priority", 0))
        if p < 0:
            p = QuadNode.AUTO_FIFO_PRIORITY if realtime else 0
        out = max(out, p)
    return out


#: In-process subscriptions by default: none (the report comes from the bag; progress from
#: ``/quad/status``).
RECORDED: dict[str, tuple[str, str]] = {}

#: Wall time [s] without progress (no status from a node, or the simulated time standing
#: still once every node reports) after which the run counts as stalled.
STALL_S = 20.0
#: Wall time [s] a node process gets to send its first status (imports, rclpy start-up).
STARTUP_S = 60.0
#: Wall time [s] after ``done`` for the recorder to record every published message.
DRAIN_TIMEOUT_S = 60.0
#: Poll interval [s] of the wait loops (they wake at once on a new status).
POLL_S = 0.1
#: Wall time [s] between two checks of the chain topics' publishers against the graph.
WRITERS_CHECK_S = 0.25


class PipelineError(RuntimeError):
    """A node died or the run stalled; the message names the node and its last log lines."""


@dataclass
class PipelineRun:
    """What a pipeline run produced: in-process topics, exit codes, times [s], logs, bag, and
    the final ``/quad/status`` figures: the simulator's real-time factor (simulated time over
    the wall time from its first truth to its last tick), the messages published per topic
    (summed over the nodes), the recorder's per-topic counts, every node's last report."""

    topics: dict[str, list]
    exit_codes: dict[str, int]
    wall_time_s: float
    sim_time_s: float
    node_logs: dict[str, str] = field(default_factory=dict)
    bag: Path | None = None
    real_time_factor: float | None = None
    published: dict[str, int] = field(default_factory=dict)
    recorded: dict[str, int] = field(default_factory=dict)
    status: dict[str, NodeReport] = field(default_factory=dict)
    #: per chain topic: the foreign publishers the runner saw (labels, see
    #: :class:`quad_control.nodes.writers.Endpoint`)
    foreign_writers: dict[str, list[str]] = field(default_factory=dict)
    #: per topic: foreign messages the run's nodes refused (summed over the nodes)
    foreign: dict[str, int] = field(default_factory=dict)
    #: per foreign publisher (label): when the runner reported it (``time.monotonic()``)
    foreign_writers_at: dict[str, float] = field(default_factory=dict)
    #: ``name (pid N)`` of status reports of nodes that are not the run's own processes
    foreign_nodes: list[str] = field(default_factory=list)


def check_counts(recorded: dict[str, int], expected: dict[str, int]) -> dict[str, dict]:
    """Per topic ``{expected, recorded, lost}``; raises :class:`PipelineError` on any loss.
    ``expected``: what the publishers report (:attr:`PipelineRun.published`)."""
    table = {t: {"expected": n, "recorded": recorded.get(t, 0), "lost": n - recorded.get(t, 0)}
             for t, n in expected.items()}
    bad = {t: v for t, v in table.items() if v["lost"] != 0}
    if bad:
        lines = "\n".join(f"  {t}: published {v['expected']}, recorded {v['recorded']}"
                          for t, v in bad.items())
        raise PipelineError(f"the bag does not hold every published message:\n{lines}")
    return table


def _msg_type(module: str, name: str):
    return getattr(importlib.import_module(module), name)


def node_failure(procs: dict, name: str, what: str) -> PipelineError:
    p = procs[name]
    sep = "\n" if "\n" in what else "; "  # a multi-line report: the log on lines of its own
    return PipelineError(f"node {name} {what}{sep}last lines of its log:\n{p.log_tail(15)}")


def run_pipeline(scenario: Scenario, variant: str = "baseline", overrides: dict | None = None,
                 record: dict | None = None, timeout_s: float = 600.0, progress: bool = True,
                 log_dir: Path | None = None, extra_nodes=None, bag: Path | None = None,
                 storage: str = "mcap", nodes: tuple[str, ...] | None = None,
                 stall_s: float = STALL_S, startup_s: float = STARTUP_S,
                 drain_timeout_s: float = DRAIN_TIMEOUT_S, *,
                 graph_options: dict | None = None,
                 during: Callable[[RosGraph, StatusBoard], None] | None = None
                 ) -> PipelineRun:
    """Run one variant of a scenario through the node processes of its stack's graph.

    ``record`` maps topic -> (module, type) to collect in this process (default
    :data:`RECORDED`; the runner also waits until each holds every published message);
    ``bag`` (a folder that must not exist) starts a ``bag_recorder`` of :func:`bag_topics`
    before the other nodes; ``extra_nodes(graph)`` may start more processes before the
    simulator; ``nodes``: the graph's nodes to start (default all; a test leaves one out to
    see the stall error). Raises :class:`PipelineError` if a node dies, the run stalls or the
    recorder does not get every message (see the module docstring for ``stall_s``,
    ``startup_s``, ``drain_timeout_s``, ``timeout_s``); the recorder is stopped with SIGINT
    first, so the bag so far is finalized. ``graph_options``: keyword arguments of
    :class:`RosGraph` (``wrap``, ``env_extra``: nodes in other network namespaces, see
    ``test/test_netns.py``). ``during(graph, board)`` is called on every status poll
    while the simulator runs, with the :class:`StatusBoard` of the reports so far (a test
    injects messages or changes parameters from it).
    """
    params = node_parameters(scenario, variant, overrides)
    nodes = graph_of(params) if nodes is None else tuple(nodes)
    recorder_topics = bag_topics(graph_of(params), optional=True)
    record = RECORDED if record is None else record
    # the recorder subscribes to every chain topic: the simulator waits for it (else the first
    # messages reach it only after DDS's late-joiner repair, seconds later)
    params["dynamics_sim"]["extra_subscribers"] = 1 if bag is not None else 0
    t0 = time.monotonic()
    with RosGraph(log_dir=log_dir, **(graph_options or {})) as g:
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        subs = {topic: g.subscribe(topic, _msg_type(*mt)) for topic, mt in record.items()}
        procs: dict = {}
        recorder = None
        watch = RunWatch(status, procs, chain=tuple(nodes), deadline=t0 + timeout_s,
                       stall_s=stall_s, startup_s=startup_s)
        if during is not None:
            watch.during = lambda: during(g, watch.board)
        watch.endpoints_of = lambda topic: [
            Endpoint(i.node_name, i.node_namespace, bytes(i.endpoint_gid))
            for i in g.node.get_publishers_info_by_topic(topic)]
        watch.exact_pids = g.wrap is None
        try:
            if bag is not None:
                rec = {"output": str(bag), "storage": storage, "topics": list(recorder_topics)}
                prio = recorder_priority(params)
                if prio:  # a chain on SCHED_FIFO would starve a normal recorder
                    rec["realtime_priority"] = prio
                recorder = watch.start(g, "bag_recorder", rec)
            for name in nodes:
                if name == "dynamics_sim" and extra_nodes is not None:
                    extra_nodes(g)
                watch.start(g, name, params[name])
            sim = watch.wait_done(Progress(scenario.duration, progress))
            wall = time.monotonic() - t0
            if progress:
                print(f"{Progress.cr()}[quad experiment]   t = {sim.sim_time_s:6.2f} / "
                      f"{scenario.duration:.2f} s ({wall:.1f} s wall)", file=sys.stderr,
                      flush=True)
            watch.wait_drained(recorder_topics if recorder is not None else (), subs,
                               drain_timeout_s)
            codes = {n: procs[n].stop(signal.SIGINT) for n in reversed(nodes)}
            if recorder is not None:
                codes["bag_recorder"] = recorder.stop(signal.SIGINT)
                if codes["bag_recorder"] != 0:
                    raise node_failure(procs, "bag_recorder",
                                f"exited with code {codes['bag_recorder']} on SIGINT")
        finally:
            if recorder is not None and recorder.alive():
                recorder.stop(signal.SIGINT)  # finalize the bag so far
        logs = {n: p.log_text() for n, p in procs.items()}
        topics = {t: list(s.messages) for t, s in subs.items()}
    board = watch.board
    rec = board.latest.get("bag_recorder")
    return PipelineRun(topics=topics, exit_codes=codes, wall_time_s=wall,
                       sim_time_s=round(sim.sim_time_s or 0.0, 9), node_logs=logs, bag=bag,
                       real_time_factor=sim.real_time_factor,
                       published={t: board.published(t) for t in board.topics()},
                       recorded=dict(rec.recorded) if rec else {}, status=dict(board.latest),
                       foreign_writers={t: list(v) for t, v in watch.foreign_writers.items()},
                       foreign_writers_at=dict(watch.foreign_writers_at),
                       foreign=board.foreign(), foreign_nodes=sorted(watch.foreign_nodes))


class Progress:
    """Progress on stderr: on a terminal one line rewritten in place (every second); else whole
    lines, one per tenth of the simulated duration (a log file gets no carriage returns)."""

    def __init__(self, duration: float, enabled: bool) -> None:
        self.duration = duration
        self.enabled = enabled
        self.tty = self.is_tty()
        self._last_print = 0.0
        self._tenth = 0

    @staticmethod
    def is_tty() -> bool:
        try:
            return sys.stderr.isatty()
        except (AttributeError, ValueError):
            return False

    @classmethod
    def cr(cls) -> str:
        """A carriage return before the final line on a terminal (it ends the in-place one)."""
        return "\r" if cls.is_tty() else ""

    def show(self, t: float) -> None:
        if not self.enabled:
            return
        line = f"[quad experiment]   t = {t:6.2f} / {self.duration:.2f} s"
        if self.tty:
            if time.monotonic() - self._last_print > 1.0:
                self._last_print = time.monotonic()
                print("\r" + line, end="", file=sys.stderr, flush=True)
            return
        tenth = math.floor(10 * t / self.duration + 1e-9) if self.duration > 0 else 0
        if self._tenth < tenth < 10:  # 100 %: the final line (with the wall time)
            self._tenth = tenth
            print(line, file=sys.stderr, flush=True)


class RunWatch:
    """The node processes of one run and their ``/quad/status`` reports."""

    def __init__(self, status, procs: dict, chain: tuple[str, ...], deadline: float,
                 stall_s: float, startup_s: float) -> None:
        self.sub = status
        self.procs = procs
        self.chain = chain
        self.deadline = deadline
        self.stall_s = stall_s
        self.startup_s = startup_s
        self.board = StatusBoard()
        self.started: dict[str, float] = {}
        self._seen = 0
        self.during: Callable[[], None] | None = None
        #: the graph's publishers of a topic (set by run_pipeline; None: no writer check)
        self.endpoints_of: Callable[[str], list[Endpoint]] | None = None
        #: a report is the run's own when its pid is the started process's (False: a wrapper
        #: such as ``ip netns exec`` may stand between, the first pid per name is taken)
        self.exact_pids = True
        self._pids: dict[str, str] = {}
        self.foreign_writers: dict[str, list[str]] = {}
        self.foreign_writers_at: dict[str, float] = {}
        self.foreign_nodes: set[str] = set()
        self._reported: set[tuple[str, bytes]] = set()
        #: (topic, gid) of foreign writers reported before the graph named them
        self._unnamed: set[tuple[str, bytes]] = set()
        self._writers_checked = -math.inf

    def start(self, g: RosGraph, name: str, params: dict):
        p = self.procs[name] = g.start(name, params=params)
        self.started[name] = time.monotonic()
        return p

    def poll(self) -> None:
        """Take the new reports (waiting at most :data:`POLL_S` for one); raise if a node
        died or the overall timeout passed."""
        try:
            self.sub.wait_for(until=lambda m: len(m) > self._seen, timeout=POLL_S)
        except TimeoutError:
            pass
        new = self.sub.messages[self._seen:]
        self._seen += len(new)
        for m in new:
            if self.own(m.name, m.hardware_id):
                self.board.add(m)
            elif f"{m.name} (pid {m.hardware_id})" not in self.foreign_nodes:
                self.foreign_nodes.add(f"{m.name} (pid {m.hardware_id})")
                print(f"[quad experiment] warning: a node {m.name} (pid {m.hardware_id}) "
                      f"that this run did not start reports on {STATUS_TOPIC}: a second "
                      f"{m.name} or a stray node on the domain (its counts are not the run's)",
                      file=sys.stderr, flush=True)
        if time.monotonic() - self._writers_checked >= WRITERS_CHECK_S:
            self._writers_checked = time.monotonic()
            self.check_writers()
        for name, p in self.procs.items():
            if not p.alive():
                raise node_failure(self.procs, name, f"exited with code {p.returncode} at t = "
                            f"{self.sim_time():.3f} s")
        if time.monotonic() > self.deadline:
            raise node_failure(self.procs, "dynamics_sim",
                        f"stalled: timed out at t = {self.sim_time():.3f} s{self.waits()}")

    def own(self, name: str, pid: str) -> bool:
        """Whether a status report of ``name`` from process ``pid`` is one of the run's
        nodes' (a report without a pid is taken as it is)."""
        p = self.procs.get(name)
        if not pid:
            return True
        if p is None:
            return False
        popen = getattr(p, "popen", None)
        if popen is None or str(popen.pid) == pid:
            return True
        return not self.exact_pids and self._pids.setdefault(name, pid) == pid

    def check_writers(self) -> list[tuple[str, Endpoint]]:
        """Compare the publishers of every chain topic of the run's graph with the GIDs its
        nodes report (``writer:<topic>``): print each foreign one once (node, namespace,
        GID, why) and return those found by this check.

        A publisher the graph does not name yet (its node name comes with discovery data
        that can lag its endpoint by a second or more on a loaded machine) is foreign as soon
        as every node of the run that writes the topic has reported its own GID: it is
        reported then, by GID, and named by a second line once the graph names it."""
        if self.endpoints_of is None:
            return []
        b = self.board
        own = {r.writers[t]: n for n, r in b.latest.items() for t in r.writers}
        found = []
        for t in graph_topics(self.chain):
            expected = expected_writers(t.name) or ()
            for e in self.endpoints_of(t.name):
                key = (t.name, e.gid)
                if key in self._unnamed and e.node != UNKNOWN_NODE:
                    self._unnamed.discard(key)
                    self._name_writer(t.name, e, expected)
                if key in self._reported or gid_text(e.gid) in own:
                    continue
                if e.node == UNKNOWN_NODE:
                    writers = self.own_writers(t.name, expected)
                    if not writers:
                        continue  # not known to be foreign yet: looked at again later
                    why = f"its GID is not the one {' or '.join(writers)} reports"
                    self._unnamed.add(key)
                else:
                    reported = b.latest.get(e.node)
                    if e.node in self.procs and (reported is None
                                                 or t.name not in reported.writers):
                        continue  # the run's node, before its first report names its GIDs
                    why = self._why(e.node, expected)
                self._reported.add(key)
                self.foreign_writers.setdefault(t.name, []).append(e.label)
                self.foreign_writers_at.setdefault(e.label, time.monotonic())
                found.append((t.name, e))
                print(f"[quad experiment] warning: foreign publisher on {t.name}: {e.label}, "
                      f"{why}; the chain's nodes refuse its messages (foreign:{t.name})",
                      file=sys.stderr, flush=True)
        return found

    def own_writers(self, topic: str, expected: tuple[str, ...]) -> list[str]:
        """The run's nodes that write ``topic``, once every one of them has reported its
        GID for it (empty before, or when no node of the run writes it)."""
        mine = [n for n in expected if n in self.procs]
        latest = self.board.latest
        done = all(n in latest and topic in latest[n].writers for n in mine)
        return mine if done else []

    def _why(self, node: str, expected: tuple[str, ...]) -> str:
        if node in self.procs:
            return f"a second {node} (not the run's: its GID is not the one {node} reports)"
        if node in expected:
            return f"a {node} that this run did not start"
        return "not a publisher of the topic in the topic table"

    def _name_writer(self, topic: str, e: Endpoint, expected: tuple[str, ...]) -> None:
        """The graph now names a writer reported by GID only: relabel it and say who."""
        unnamed = Endpoint(UNKNOWN_NODE, "", e.gid).label
        labels = self.foreign_writers.get(topic, [])
        if unnamed in labels:
            labels[labels.index(unnamed)] = e.label
        if unnamed in self.foreign_writers_at:
            self.foreign_writers_at.setdefault(e.label, self.foreign_writers_at.pop(unnamed))
        print(f"[quad experiment] warning: the foreign publisher on {topic} with gid "
              f"{gid_text(e.gid)} is {e.label}: {self._why(e.node, expected)}",
              file=sys.stderr, flush=True)

    def sim_time(self) -> float:
        r = self.board.latest.get("dynamics_sim")
        return (r.sim_time_s or 0.0) if r else 0.0

    def waits(self) -> str:
        """What each node reports it waits for (the simulator first)."""
        order = ["dynamics_sim", *(n for n in self.board.latest if n != "dynamics_sim")]
        parts = [f"\n  {n} waits for {self.board.latest[n].waiting_for}" for n in order
                 if n in self.board.latest and self.board.latest[n].waiting_for]
        return ":" + "".join(parts) if parts else ""

    def culprit(self) -> tuple[str, str]:
        """(node, why) where the chain stopped: from the simulator, follow what each node
        waits for to the node that publishes it (of several topics, the first whose publisher
        waits or refused messages itself), until a node refused the input it waits for,
        waits for a topic nobody publishes, or waits for nothing (it received its inputs but
        published no output: it refused them, see its ``refused:<topic>`` counts). Foreign
        messages (``foreign:<topic>``) never stop the chain: they take no tick."""
        b = self.board
        node, seen = "dynamics_sim", []
        while node in b.latest and node not in seen:
            seen.append(node)
            r = b.latest[node]
            topics = re.findall(r"(/[A-Za-z0-9_/]+)", r.waiting_for)
            m = re.search(r"(/[A-Za-z0-9_/]+) \((\d+) subscribers?\)", r.waiting_for)
            if m and (not topics or topics[0] == m.group(1)):
                return node, (f"{node} waits for a subscriber of {m.group(1)} ({m.group(2)} "
                              "now): the node that reads it is not running")
            if not topics:
                refused = ", ".join(f"{t}: {n}" for t, n in r.refused.items())
                return node, (f"{node} waits for nothing but publishes nothing more"
                              + (f" (refused messages: {refused})" if refused else ""))
            for t in topics:  # it refused the input it waits for: that tick has none
                if r.refused.get(t):
                    pubs = [n for n in b.publishers_of(t) if n != node]
                    return node, (f"{node} waits for {t} and refused {r.refused[t]} message(s)"
                                  f" of it from {', '.join(pubs) or 'its publisher'} (its "
                                  "log names the field and the bound): in lockstep a tick "
                                  "whose input is refused gets no other")
            # of several: the first whose publisher is stuck too, or refused inputs
            topic = next((t for t in topics if any(
                b.latest[p].waiting_for or b.latest[p].refused
                for p in b.publishers_of(t) if p != r.name)), topics[0])
            pubs = [n for n in b.publishers_of(topic) if n != node]
            if not pubs:
                return node, f"{node} waits for {topic}, which no running node publishes"
            node = pubs[0]
        first = seen[0] if seen else "dynamics_sim"
        return first, "the nodes wait for each other: " + " -> ".join(seen)

    def foreign_text(self) -> str:
        """The foreign publishers seen and the foreign messages refused, for a stall report
        ('' if none)."""
        parts = [f"\n  foreign publisher on {t}: {', '.join(v)}"
                 for t, v in self.foreign_writers.items()]
        parts += [f"\n  {t}: {n} foreign messages refused" for t, n in
                  self.board.foreign().items()]
        return "".join(parts)

    def check_alive_reports(self) -> None:
        """Every node sends a status: within ``startup_s`` of its start, then at least every
        ``stall_s``."""
        now = time.monotonic()
        for name, t_start in self.started.items():
            if name not in self.board.latest:
                if now - t_start > self.startup_s:
                    raise node_failure(self.procs, name, f"sent no status on {STATUS_TOPIC} in "
                                f"{self.startup_s:.0f} s after its start")
            elif now - self.board.arrived[name] > self.stall_s:
                r = self.board.latest[name]
                raise node_failure(self.procs, name, f"sent no status on {STATUS_TOPIC} for "
                            f"{now - self.board.arrived[name]:.0f} s (last: {r.state}, "
                            f"t = {self.sim_time():.3f} s){self.waits()}")

    def wait_done(self, progress: Progress) -> NodeReport:
        """Until the simulator reports ``done``; returns its report. Stalled: the simulated
        time stands still for ``stall_s`` once every node reports."""
        all_up: float | None = None
        last_t, moved = -1.0, 0.0
        while True:
            self.poll()
            self.check_alive_reports()
            now = time.monotonic()
            sim = self.board.latest.get("dynamics_sim")
            if sim is not None and sim.state == "done":
                return sim
            if all_up is None and all(n in self.board.latest for n in self.started):
                all_up = now
            t = self.sim_time()
            if t != last_t:
                last_t, moved = t, now
            if self.during is not None and sim is not None and sim.state == "running":
                self.during()
            if all_up is not None and now - max(moved, all_up) > self.stall_s:
                state = sim.state if sim is not None else "no status"
                who, why = self.culprit()
                raise node_failure(self.procs, who,
                            f"stopped the chain: {why}; the simulator stalled at t = {t:.3f} s "
                            f"({state}): the simulated time did not advance for "
                            f"{self.stall_s:.0f} s of wall time{self.waits()}"
                            f"{self.foreign_text()}")
            progress.show(t)

    def wait_drained(self, topics, subs: dict, timeout_s: float) -> None:
        """After ``done``: until every topic of ``topics`` is recorded as often as it was
        published, each in-process subscription of ``subs`` holds every published message, and
        every chain node's counts stood still over two reports after ``done``."""
        n_done = dict(self.board.n)
        limit = time.monotonic() + timeout_s
        while True:
            self.poll()
            self.check_alive_reports()
            b = self.board
            moving = [n for n in self.chain
                      if b.n.get(n, 0) < n_done.get(n, 0) + 2 or not b.settled(n)]
            missing = b.unrecorded(topics)
            short = {t: (b.published(t), len(s.messages)) for t, s in subs.items()
                     if len(s.messages) < b.published(t)}
            if not (moving or missing or short):
                return
            if time.monotonic() > min(limit, self.deadline):
                after = f"after {timeout_s:g} s"
                lines = [f"  {t}: published {p}, recorded {r} {after} (published by "
                         f"{', '.join(b.publishers_of(t)) or 'no node'})"
                         for t, (p, r) in missing.items()]
                lines += [f"  {t}: published {p}, received in this process {r} {after}"
                          for t, (p, r) in short.items()]
                lines += [f"  {n}: its counts still change (or it sends no status) {after}"
                          for n in moving]
                if missing:
                    who, what = "bag_recorder", "did not record every published message"
                elif moving:
                    who, what = moving[0], "did not finish publishing"
                else:
                    who, what = "dynamics_sim", "ran, but this process missed messages"
                raise node_failure(self.procs, who, f"{what} once the simulator was done:\n" +
                            "\n".join(lines))

