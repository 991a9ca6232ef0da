"""The code blocks of the READMEs, docs/howto.md, docs/ground.md and every folder README, run.

Every fenced ``python`` block of the READMEs below is ruff-checked (the project's rules) and
executed in a subprocess whose working folder is a fresh temporary one (blocks reach the shipped
files through ``quad_control.config.CONFIG_DIR``); a block defining ``test_*`` functions runs
under pytest. ``sh`` blocks are syntax-checked with ``bash -n``, and run (``bash -e``) only when
an HTML comment just before the fence says so; they run in a temporary folder holding a link
to this checkout's ``.venv`` and a copy of ``config/``, so their paths are the repository
root's, with ``.venv/bin`` first on the PATH. The marker comment, just before a fence:

    <!-- test: run -->                 run this sh block
    <!-- test: skip -->                neither run nor ruff-check it
    <!-- test: integration -->         it starts ROS node processes (marker ``integration``)
    <!-- test: ... nodes=a,b -->       start nodes a and b first (RosGraph), run the block on
                                       their ROS domain
    <!-- test: ... expect="text" -->   stdout must contain text
    <!-- test: ... expect_log="a|b" --> the started nodes' logs must contain a and b

A python block that uses ``RosGraph``, ``run_pipeline`` or ``rclpy.init`` is integration
without a marker. A block of a folder README that runs a whole pipeline is left out here (the
tests of ``quad_control.ros`` cover it).
"""

from __future__ import annotations

import fcntl
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: the top README, the how-to page and every folder README (each one's examples run)
READMES = ("README.md", "docs/howto.md", "docs/ground.md",
           *sorted(str(p.relative_to(ROOT)) for p in ROOT.glob("quad_control/**/README.md")),
           "quad_sim/README.md", "config/README.md")
_MARK = re.compile(r"^<!--\s*test:(.*?)-->\s*$")
_FENCE = re.compile(r"^```([A-Za-z0-9_+-]*)\s*$")
_ROS = ("RosGraph", "run_pipeline(", "rclpy.init(")
#: the extracted blocks live outside the checkout: name the project's packages for isort
_FIRST_PARTY = "lint.isort.known-first-party = ['quad_control', 'quad_sim']"


@dataclass
class Block:
    file: str
    line: int  # of the opening fence, 1-based
    lang: str
    code: str
    marks: dict = field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.file}:{self.line}"

    @property
    def integration(self) -> bool:
        return bool(self.marks.get("integration")) or any(s in self.code for s in _ROS)


def _marks(text: str) -> dict:
    out: dict = {}
    for tok in shlex.split(text):
        k, eq, v = tok.partition("=")
        out[k] = v if eq else True
    return out


def readme_blocks(rel: str) -> list[Block]:
    lines = (ROOT / rel).read_text().splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        j = i + 1
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        prev = next((lines[k] for k in range(i - 1, -1, -1) if lines[k].strip()), "")
        mk = _MARK.match(prev.strip())
        blocks.append(Block(rel, i + 1, m.group(1), "\n".join(lines[i + 1:j]) + "\n",
                            _marks(mk.group(1)) if mk else {}))
        i = j + 1
    return blocks


ALL = [b for rel in READMES for b in readme_blocks(rel)]
PYTHON = [b for b in ALL if b.lang == "python" and not b.marks.get("skip")]
SHELL = [b for b in ALL if b.lang == "sh"]


def _param(b: Block):
    return pytest.param(b, id=b.id, marks=[pytest.mark.integration] if b.integration else [])


def _env(extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{ROOT / '.venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env.update(extra or {})
    return env


def _check(b: Block, proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == 0, (f"{b.id} ({b.lang}) exited {proc.returncode}\n--- stdout\n"
                                  f"{proc.stdout[-3000:]}\n--- stderr\n{proc.stderr[-3000:]}")
    if isinstance(b.marks.get("expect"), str):
        assert b.marks["expect"] in proc.stdout, (b.id, proc.stdout[-3000:])


def test_readme_blocks_found():
    """The how-to examples are here and marked as the tests expect."""
    ids = {b.id for b in PYTHON + SHELL}
    assert len(ids) == len(PYTHON) + len(SHELL)
    assert sum(b.file == "docs/howto.md" and b.lang == "python" for b in PYTHON) >= 5
    assert sum(b.file == "docs/howto.md" and b.marks.get("run") is True for b in SHELL) >= 2


def test_readme_python_blocks_pass_ruff(tmp_path):
    files = []
    for b in PYTHON:
        f = tmp_path / (re.sub(r"[^a-z0-9]+", "_", b.id.lower()) + ".py")
        f.write_text(b.code)
        files.append((f, b))
    proc = subprocess.run([str(ROOT / ".venv" / "bin" / "ruff"), "check", "--no-cache",
                           "--config", str(ROOT / "pyproject.toml"),
                           "--config", _FIRST_PARTY,
                           *[str(f) for f, _ in files]],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    names = "\n".join(f"{f.name} = {b.id}" for f, b in files)
    assert proc.returncode == 0, f"{proc.stdout}\n{proc.stderr}\n{names}"


@pytest.mark.parametrize("block", [_param(b) for b in SHELL])
def test_readme_sh_blocks_parse(block):
    proc = subprocess.run(["bash", "-n"], input=block.code, capture_output=True, text=True,
                          timeout=10)
    assert proc.returncode == 0, (block.id, proc.stderr)


def _run_python(b: Block, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    f = cwd / "example.py"
    if re.search(r"^def test_", b.code, re.M):
        f = cwd / "test_example.py"
        f.write_text(b.code)
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
               "-W", "ignore::pytest.PytestUnknownMarkWarning", str(f)]
    else:
        f.write_text(b.code)
        cmd = [sys.executable, str(f)]
    return subprocess.run(cmd, cwd=cwd, env=_env(env), capture_output=True, text=True,
                          timeout=180)


RUN_PYTHON = [b for b in PYTHON
              if not b.marks.get("nodes") and not (b.file != "README.md"
                                                   and "run_pipeline(" in b.code)]


@pytest.mark.parametrize("block", [_param(b) for b in RUN_PYTHON])
def test_readme_python_block_runs(block, tmp_path):
    _check(block, _run_python(block, tmp_path))


@pytest.mark.integration
@pytest.mark.parametrize("block", [b for b in PYTHON if b.marks.get("nodes")], ids=lambda b: b.id)
def test_readme_python_block_with_nodes(block, tmp_path):
    """Nodes started first (each alone, on an isolated domain), then the block as a separate
    process on their domain, as a user's script next to running nodes."""
    from quad_control.ros import RosGraph

    names = str(block.marks["nodes"]).split(",")
    with RosGraph(log_dir=tmp_path / "logs") as g:
        procs = [g.start(n) for n in names]
        deadline = time.monotonic() + 30
        while not set(names) <= set(g.node.get_node_names()):
            assert time.monotonic() < deadline, [p.log_tail(10) for p in procs]
            assert all(p.alive() for p in procs), [p.log_tail(10) for p in procs]
            time.sleep(0.1)
        proc = _run_python(block, tmp_path, g.env)
        _check(block, proc)
        wanted = str(block.marks.get("expect_log", "")).split("|") if block.marks.get(
            "expect_log") else []
        deadline = time.monotonic() + 10
        while True:
            logs = "\n".join(p.log_text() for p in procs)
            missing = [w for w in wanted if w not in logs]
            if not missing or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert not missing, (missing, logs[-3000:])
        assert all(p.alive() for p in procs)
        codes = g.close()
    assert set(codes.values()) == {0}, codes


@pytest.mark.parametrize("block", [_param(b) for b in SHELL if b.marks.get("run")])
def test_readme_sh_block_runs(block, tmp_path):
    """An integration block's nodes run on a ROS domain of their own (claimed as RosGraph
    claims one, localhost only): nodes a block starts itself (a recorder, a player) would
    otherwise share domain 0 with whatever else runs on the machine, a parallel run of the
    same block included. (Shared once claimed: other graphs' automatic claims still skip it.)"""
    from quad_control.ros.graph import claim_domain

    (tmp_path / ".venv").symlink_to(ROOT / ".venv")
    shutil.copytree(ROOT / "config", tmp_path / "config")
    claim = claim_domain() if block.integration else None
    if claim and not claim.user_set:  # shared from now on: a `quad experiment` in the block
        fcntl.flock(claim.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)  # joins it without a warning
    env = _env({"ROS_DOMAIN_ID": str(claim.domain_id),
                "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"} if claim else None)
    if claim:
        env.pop("ROS_LOCALHOST_ONLY", None)
        env.pop("ROS_STATIC_PEERS", None)
    try:
        proc = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", block.code], cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=240)
    finally:
        if claim:
            claim.release()
    _check(block, proc)
