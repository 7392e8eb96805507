"""Command-line options shared by the robot-link commands (no rospy here: replay-bag runs in the venv)."""

from __future__ import annotations

import argparse

from ..tiago import Topics


def topic_args(parser: argparse.ArgumentParser) -> None:
    """--topic-NAME options for every topic, defaulting to TIAGo's."""
    for name, default in Topics().__dict__.items():
        parser.add_argument(f"--topic-{name.replace('_', '-')}", dest=f"topic_{name}", default=default,
                            help=f"default {default}")


def topics_from(args: argparse.Namespace) -> Topics:
    """The Topics the options name."""
    return Topics(**{name: getattr(args, f"topic_{name}") for name in Topics().__dict__})
