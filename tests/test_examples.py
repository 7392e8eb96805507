"""The task-planning examples run standalone against the in-process twin (subprocess, as a user runs them)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(name: str, *args: str, returncode: int = 0) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("SEMANTIC_TWIN_URL", "SEMANTIC_TWIN_TOKEN")}
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                          timeout=180, env=env, cwd=EXAMPLES.parent)
    assert proc.returncode == returncode, proc.stdout + proc.stderr
    return proc.stdout


def test_what_can_be_done_lists_heatables_and_openables():
    out = run("what_can_be_done.py")
    assert "cup      by microwave  -> yes" in out
    assert "microwave  closed  open: yes" in out and "fridge     closed  open: yes" in out
    assert "heat(pot)? False" in out and "rule Microwave: no Metal objects" in out


def test_heat_milk_is_refused_with_the_kinematic_reason():
    """The 0.20 m carton held in the Hey5 does not fit through the checked placement into the 0.217 m cavity
    (docs/feasibility.md, Limitations): the example prints the plan's checks and exits 1, nothing simulated."""
    out = run("heat_milk.py", returncode=1)
    assert "feasible: False" in out and "why not: kinematic.place: placing of milk" in out
    assert "[ok ] kinematic.grasp" in out and "fingers closed to contact" in out  # the milk itself was picked
    assert "after:" not in out and "committed" not in out


def test_cup_in_microwave():
    out = run("cup_in_microwave.py")
    assert "after: cup inside microwave, microwave open: False" in out
    assert "why not: functional.appliance: rule Microwave: no Metal objects (pot is Metal)" in out


@pytest.mark.parametrize("name", ["what_can_be_done.py", "heat_milk.py", "cup_in_microwave.py"])
def test_examples_have_help(name):
    assert "--url" in run(name, "--help")
