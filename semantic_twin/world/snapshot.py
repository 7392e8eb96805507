"""Pickled home images beside the embedded store, trusted only when their revision matches the store's."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

from .image import HomeState

VERSION = 3  # 3: the image no longer remembers written facts (2: it moved to semantic_twin.world.image)


def path_of(snapshot_dir: Path | None, home: str) -> Path | None:
    """Where a home's snapshot lives in `snapshot_dir` (None: snapshots are not kept)."""
    return None if snapshot_dir is None else snapshot_dir / f"{home}.pickle"


def save(path: Path | None, state: HomeState, ontology_hash: str) -> None:
    """Write a home's image atomically (so a restart can skip re-deriving a large home)."""
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        with tmp.open("wb") as f:
            pickle.dump((VERSION, ontology_hash, state), f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except OSError:
        pass  # a snapshot is an optimisation; the store is the truth


def load(path: Path | None, revision: str, ontology_hash: str) -> HomeState | None:
    """The image at `path` if it was written at `revision` under the same ontology, else None."""
    if path is None or not path.exists():
        return None
    try:
        with path.open("rb") as f:
            version, onto_hash, state = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ValueError, TypeError, ImportError):
        return None
    if version != VERSION or onto_hash != ontology_hash or getattr(state, "revision", None) != revision:
        return None  # written before a later write (or a kill): the store decides
    return state
