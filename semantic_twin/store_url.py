"""The store a location names: the embedded store (a directory, or memory), one SPARQL server, or a fleet of them."""

from __future__ import annotations

from pathlib import Path

from .fleet import FleetStore
from .store import EmbeddedStore, RemoteStore, Store
from .virtuoso import VirtuosoStore


def open_store(data_dir: Path | None = None, url: str | None = None) -> Store:
    """The embedded store in `data_dir` (memory if None), or the remote store at `url` (several, comma-separated:
    a fleet, see `fleet`)."""
    if url is not None:
        urls = [u.strip() for u in url.split(",") if u.strip()] or [url]
        if len(urls) > 1:
            return FleetStore([remote_store(u) for u in urls], urls)
        return remote_store(urls[0])
    return EmbeddedStore(data_dir)


def remote_store(url: str) -> Store:
    """The store at one server URL: `virtuoso+http://…` takes the Virtuoso adapter, any other the plain protocol."""
    if url.startswith("virtuoso+"):
        return VirtuosoStore(url[len("virtuoso+"):])
    return RemoteStore(url)
