"""The README's Quick start and ROS steps are what CI runs."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _section(title: str) -> str:
    return ROOT.joinpath("README.md").read_text().split(f"## {title}", 1)[1].split("\n## ", 1)[0]


def _blocks(section: str) -> list[str]:
    return re.findall(r"```sh\n(.*?)\n```", section, flags=re.S)


def test_quick_start_has_two_commands_and_ci_runs_the_second() -> None:
    blocks = _blocks(_section("Quick start"))
    assert len(blocks) == 2 and all("\n" not in b for b in blocks)
    assert blocks[1] in ROOT.joinpath(".ci", "run").read_text().splitlines()


def test_ci_installs_the_readme_ros_packages_before_the_tests() -> None:
    (install,) = _blocks(_section("ROS 1 (the robot link)"))
    packages = install.split("--no-install-recommends", 1)[1].split()
    lines = ROOT.joinpath(".ci", "run").read_text().splitlines()
    test_line = lines.index(_blocks(_section("Quick start"))[1])
    apt = next(i for i, line in enumerate(lines) if "apt-get install" in line)
    assert "apt-get update" in "\n".join(lines[:apt])
    assert apt < test_line and lines[apt].split("--no-install-recommends", 1)[1].split() == packages
