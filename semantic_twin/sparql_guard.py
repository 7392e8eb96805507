"""Checks on untrusted SPARQL text before any engine parses it: nesting depth, operator chains, SERVICE, LOAD.

pyoxigraph's parser and evaluator recurse once per nesting level and per chained operator, and
overflow the native stack (the whole process dies) at a few thousand of either; its SERVICE and
LOAD fetch any URL with no timeout (the API relays the allowed ones under one). This module scans
the text with `sparql_text`'s lexer (strings, IRIs and comments are skipped, so nothing inside
them counts) and refuses what the engine must never see.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import InvalidQueryError
from .sparql_text import Token, tokens

MAX_DEPTH = 64  # brackets ( { [ open at once; the engine crashed at 3,000 ({ }) and 10,000 (( ))
MAX_OPERATORS = 256  # chained operators in one text; the engine crashed at 3,000 OPTIONAL/MINUS/path steps
SERVICE_CONNECT_TIMEOUT_S = 2.0
SERVICE_READ_TIMEOUT_S = 5.0  # between two reads of an allowed endpoint's answer, not its whole transfer


class RefusedQueryError(InvalidQueryError):
    """SPARQL text that names a feature or a size the server refuses before evaluating anything."""


@dataclass(frozen=True)
class QueryLimits:
    """What untrusted SPARQL may contain: bracket depth, operator count, the allowed remote endpoints and their timeouts."""

    max_depth: int = MAX_DEPTH
    max_operators: int = MAX_OPERATORS
    service_allow: tuple[str, ...] = field(default=())
    service_connect_timeout_s: float = SERVICE_CONNECT_TIMEOUT_S
    service_read_timeout_s: float = SERVICE_READ_TIMEOUT_S

    def allows(self, url: str) -> bool:
        """Whether `url` is one of the allowed endpoints (exactly, or below one that ends with '/')."""
        return any(url == a or (a.endswith("/") and url.startswith(a)) for a in self.service_allow)


_OPEN, _CLOSE = "({[", ")}]"
# Each of these makes the engine's parse tree one level deeper when chained.
_CHAIN_WORDS = {"UNION", "OPTIONAL", "MINUS"}
_CHAIN_OPS = {"||", "&&", "!", "/", "|", "^", "+", "-", "*"}


def check(sparql: str, limits: QueryLimits) -> None:
    """Refuse (RefusedQueryError) text deeper or longer than `limits`, or naming a SERVICE / LOAD it does not allow.

    One lazy pass: a refusal comes as soon as the limit is crossed, not after lexing the whole text.
    """
    depth = operators = 0
    remote: str | None = None  # SERVICE or LOAD seen: the next token (after SILENT) must be an allowed IRI
    for t in tokens(sparql):
        if remote is not None:
            if t.kind == "word" and t.text.upper() == "SILENT":
                continue
            _check_remote(remote, t, limits)
            remote = None
        if t.kind == "punct":
            if t.text in _OPEN:
                depth += 1
                if depth > limits.max_depth:
                    raise RefusedQueryError(
                        f"the query nests brackets more than {limits.max_depth} deep (the nesting-depth limit, "
                        "--sparql-max-depth); flatten it")
            elif t.text in _CLOSE:
                depth = max(0, depth - 1)
        elif t.kind == "op" and t.text in _CHAIN_OPS:
            operators += 1
        elif t.kind == "word":
            word = t.text.upper()
            if word in _CHAIN_WORDS:
                operators += 1
            elif word in ("SERVICE", "LOAD"):
                remote = word
        if operators > limits.max_operators:
            raise RefusedQueryError(
                f"the query chains more than {limits.max_operators} operators (UNION, OPTIONAL, MINUS, ||, &&, "
                "path and arithmetic operators; the operator limit, --sparql-max-operators); split it")
    if remote is not None:
        _check_remote(remote, None, limits)


def _check_remote(what: str, target: Token | None, limits: QueryLimits) -> None:
    """SERVICE / LOAD must name an allowed endpoint as a full IRI (never a variable or a prefixed name)."""
    if target is None or target.kind != "iri":
        raise RefusedQueryError(f"{what} must name its endpoint as a full <IRI> on this server's allow list "
                                "(--sparql-service-allow); it names none")
    url = target.text[1:-1]
    if not limits.allows(url):
        hint = ("this server allows no remote endpoint" if not limits.service_allow
                else "allowed: " + ", ".join(limits.service_allow))
        raise RefusedQueryError(f"{what} <{url}> is refused: the server fetches only from endpoints allowed by "
                                f"--sparql-service-allow; {hint}")


__all__ = ["MAX_DEPTH", "MAX_OPERATORS", "SERVICE_CONNECT_TIMEOUT_S", "SERVICE_READ_TIMEOUT_S", "QueryLimits", "RefusedQueryError", "check"]
