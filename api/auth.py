"""Who may do what: bearer tokens scoped to homes and rights (read, write), and the Host-header check.

`--token` is one token with every right on every home (writes need it; reads too with
`--auth-reads`). A TOML file (`--tokens FILE`) adds scoped tokens:

    [tokens.kitchen_robot]
    token = "…"
    homes = ["flat_3"]          # or ["*"] for every home
    rights = ["read", "write"]  # default ["read"]

A request that sends no token is anonymous: it may read (unless `--auth-reads`) and never write.
"""

from __future__ import annotations

import hmac
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from starlette.requests import Request

from .errors import ApiError
from .limits import send_error

RIGHTS = ("read", "write")


@dataclass(frozen=True)
class Principal:
    """A caller: its name, the homes it may address (None: all), and its rights."""

    name: str
    homes: frozenset[str] | None
    rights: frozenset[str]

    @property
    def scoped(self) -> bool:
        return self.homes is not None

    def may(self, right: str, home: str | None) -> bool:
        """Whether the caller holds `right` on `home` (None: on everything, i.e. an unscoped caller)."""
        if right not in self.rights:
            return False
        if self.homes is None:
            return True
        return home is not None and home in self.homes


ANONYMOUS_READER = Principal("anonymous", None, frozenset({"read"}))
ANONYMOUS_NOBODY = Principal("anonymous", None, frozenset())


@dataclass(frozen=True)
class _Token:
    secret: bytes
    principal: Principal


def load_tokens(path: Path) -> list[tuple[str, Principal]]:
    """The scoped tokens of a TOML file (see the module doc); ValueError names what is wrong."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"cannot read the token file {path}: {exc}") from exc
    tokens = data.get("tokens")
    if not isinstance(tokens, Mapping) or not tokens:
        raise ValueError(f"{path}: expected one or more [tokens.<name>] tables")
    out = []
    for name, entry in tokens.items():
        if not isinstance(entry, Mapping):
            raise ValueError(f"{path}: [tokens.{name}] must be a table")
        secret, homes, rights = entry.get("token"), entry.get("homes", []), entry.get("rights", ["read"])
        if not isinstance(secret, str) or len(secret) < 16:
            raise ValueError(f"{path}: [tokens.{name}] needs a token of at least 16 characters")
        if not (isinstance(homes, list) and homes and all(isinstance(h, str) for h in homes)):
            raise ValueError(f"{path}: [tokens.{name}] needs homes = [\"home_id\", …] or [\"*\"]")
        if not (isinstance(rights, list) and rights and set(rights) <= set(RIGHTS)):
            raise ValueError(f"{path}: [tokens.{name}] rights must be a list of {', '.join(RIGHTS)}")
        scope = None if "*" in homes else frozenset(homes)
        out.append((secret, Principal(str(name), scope, frozenset(rights))))
    return out


class Auth:
    """Identifies the caller of a request from its bearer token and checks its rights on a home."""

    def __init__(self, token: str | None, auth_reads: bool = False,
                 scoped: Iterable[tuple[str, Principal]] = ()) -> None:
        self._tokens = [_Token(s.encode(), p) for s, p in scoped]
        if token is not None:
            self._tokens.append(_Token(token.encode(), Principal("admin", None, frozenset(RIGHTS))))
        if auth_reads and not self._tokens:
            raise ValueError("auth_reads needs a token")
        self.auth_reads = auth_reads
        self.anonymous = ANONYMOUS_NOBODY if auth_reads else ANONYMOUS_READER

    @property
    def has_tokens(self) -> bool:
        return bool(self._tokens)

    def identify(self, request: Request) -> Principal:
        """The caller (anonymous without an Authorization header); a wrong token is a 401."""
        header = request.headers.get("authorization")
        if header is None:
            return self.anonymous
        scheme, _, value = header.partition(" ")
        if scheme.lower() != "bearer" or not value.strip():
            raise ApiError(401, "Unauthorized", "send 'Authorization: Bearer <token>'")
        given = value.strip().encode()
        found = None
        for t in self._tokens:  # every token compared, in constant time each
            if hmac.compare_digest(given, t.secret):
                found = t.principal
        if found is None:
            raise ApiError(401, "Unauthorized", "wrong bearer token")
        return found

    def reader(self, request: Request) -> Principal:
        """The caller, if it may read the store (unscoped) or some homes (scoped); else 401 / 403."""
        who = self.identify(request)
        if who.scoped and "read" in who.rights:
            return who
        return self.require(request, "read", None)

    def require(self, request: Request, right: str, home: str | None) -> Principal:
        """The caller, if it holds `right` on `home` (None: the whole store); else 401 / 403."""
        if right == "write" and not self._tokens:
            raise ApiError(403, "Forbidden", "this server has no token configured, so it refuses writes; "
                                             "start it with --token or $SEMANTIC_TWIN_TOKEN")
        who = self.identify(request)
        if who.may(right, home):
            return who
        if who is self.anonymous:
            raise ApiError(401, "Unauthorized", f"{right} access needs 'Authorization: Bearer <token>'")
        where = f"home {home!r}" if home is not None else "the whole store"
        raise ApiError(403, "Forbidden", f"token {who.name!r} has no {right} right on {where}")


class HostCheck:
    """Refuse requests whose Host header is not one of the server's names (a DNS-rebinding guard)."""

    def __init__(self, app, allowed: Iterable[str]) -> None:  # type: ignore[no-untyped-def]
        self.app = app
        self.allowed = {h.lower() for h in allowed}

    async def __call__(self, scope, receive, send) -> None:  # type: ignore[no-untyped-def]
        if scope["type"] == "http" and "*" not in self.allowed:
            host = next((v.decode("latin-1") for k, v in scope.get("headers", ()) if k == b"host"), "")
            if _hostname(host) not in self.allowed:
                await send_error(send, 421, "MisdirectedRequest",
                                 f"Host {host!r} is not a name of this server (allowed: {', '.join(sorted(self.allowed))}); "
                                 "start it with --allow-host NAME to add one")
                return
        await self.app(scope, receive, send)


def _hostname(host: str) -> str:
    """The name part of a Host header value ('[::1]:8000' → '::1', 'localhost:8000' → 'localhost')."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[1:host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def loopback_hosts() -> list[str]:
    """The Host names a loopback-bound server answers to by default."""
    return ["127.0.0.1", "localhost", "::1"]


__all__ = ["ANONYMOUS_READER", "Auth", "HostCheck", "Principal", "RIGHTS", "load_tokens", "loopback_hosts"]
