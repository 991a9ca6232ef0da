"""Every module of the package imports on its own: no import cycle that only shows when a
module is the first of the package a user (or a node's entry point) imports.

One fresh interpreter walks every module; before each it forgets every ``quad_control`` and
``quad_sim`` module already imported (third-party packages stay loaded, so the walk is fast),
so each import starts the package's import graph from that module.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import importlib, pkgutil, sys, traceback
import quad_control, quad_sim
names = []
for pkg in (quad_control, quad_sim):
    names.append(pkg.__name__)
    names += [m.name for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")]
failed = []
for name in names:
    for k in [k for k in sys.modules if k.split(".")[0] in ("quad_control", "quad_sim")]:
        del sys.modules[k]
    try:
        importlib.import_module(name)
    except Exception as exc:
        failed.append(f"{name}: {type(exc).__name__}: {exc}")
print(len(names))
print("\n".join(failed))
"""


def test_every_module_imports_alone():
    r = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    assert int(lines[0]) > 100  # the walk found the package's modules
    assert lines[1:] == [], "\n".join(lines[1:])
