"""SPARQL text read without a parser: its tokens (the one SPARQL lexer of the twin), IRIs and dataset clause."""

from __future__ import annotations

import functools
import re
from collections.abc import Callable, Iterator
from typing import NamedTuple

# One alternation, tried at each position; the first group that matches names the token.
_TOKEN = re.compile(r"""
    (?P<comment>\#[^\n\r]*)
  | (?P<string>'''(?:[^'\\]|\\.|'(?!''))*'''|\"\"\"(?:[^"\\]|\\.|"(?!""))*\"\"\"
               |'(?:[^'\\\n\r]|\\.)*'|"(?:[^"\\\n\r]|\\.)*")
  | (?P<iri><[^<>"{}|^`\\\s]*>)
  | (?P<var>[?$][A-Za-z0-9_\u00B7-\uFFFF]+)
  | (?P<word>[A-Za-z_\u00C0-\uFFFF][A-Za-z0-9_\-.\u00B7-\uFFFF]*(?::[A-Za-z0-9_\-.:%\u00B7-\uFFFF]*)?
             |:[A-Za-z0-9_\-.:%\u00B7-\uFFFF]*)
  | (?P<number>[0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?)
  | (?P<punct>[(){}\[\];,.])
  | (?P<op>\|\||&&|!=|<=|>=|\^\^|[!/|^+*\-<>=])
  | (?P<space>\s+)
  | (?P<other>.)
""", re.VERBOSE | re.DOTALL)


class Token(NamedTuple):
    """One token: kind ("string", "iri", "var", "word", "number", "punct", "op", "other"), text, and its span."""

    kind: str
    text: str
    start: int
    end: int


_KEPT_CHARS = 10_000  # texts up to this long keep their tokens (32 of them, the most recent)


def tokens(sparql: str) -> Iterator[Token]:
    """The SPARQL text's tokens, whitespace and comments left out (a lexer, not a parser).

    A request reads its text several times (the guard, the dataset clause, whether a home copy may
    answer): a short text is lexed once and its tokens kept for the next pass; a long one is lexed
    lazily on every pass.
    """
    return iter(_kept(sparql)) if len(sparql) <= _KEPT_CHARS else _lex(sparql)


@functools.lru_cache(maxsize=32)
def _kept(sparql: str) -> tuple[Token, ...]:
    return tuple(_lex(sparql))


def _lex(sparql: str) -> Iterator[Token]:
    for m in _TOKEN.finditer(sparql):
        kind = m.lastgroup or "other"
        if kind not in ("space", "comment"):
            yield Token(kind, m.group(), m.start(), m.end())


def iris(sparql: str) -> list[str]:
    """Every full IRI (`<…>`) written in the text, outside strings and comments."""
    return [t.text[1:-1] for t in tokens(sparql) if t.kind == "iri"]


def with_endpoints(sparql: str, replace: Callable[[str], str]) -> tuple[str, int]:
    """The text with the endpoint IRI of each SERVICE and LOAD (after SILENT) replaced by `replace(iri)`; and how many."""
    cuts: list[tuple[int, int, str]] = []
    remote = False
    for t in tokens(sparql):
        if t.kind == "word" and t.text.upper() in ("SERVICE", "LOAD"):
            remote = True
        elif remote and not (t.kind == "word" and t.text.upper() == "SILENT"):
            if t.kind == "iri":
                cuts.append((t.start, t.end, f"<{replace(t.text[1:-1])}>"))
            remote = False
    for start, end, iri in reversed(cuts):
        sparql = sparql[:start] + iri + sparql[end:]
    return sparql, len(cuts)


def has_dataset_clause(query: str) -> bool:
    """Whether a query names its own dataset (FROM or FROM NAMED, outside any group)."""
    depth = 0
    for kind, tok, _, _ in tokens(query):
        if kind == "punct" and tok == "{":
            depth += 1
        elif kind == "punct" and tok == "}":
            depth -= 1
        elif depth == 0 and kind == "word" and tok.upper() == "FROM":
            return True
    return False


def query_form(query: str) -> str | None:
    """SELECT, ASK, CONSTRUCT or DESCRIBE: the form of a query (None if none is found)."""
    for kind, tok, _, _ in tokens(query):
        if kind == "word" and tok.upper() in ("SELECT", "ASK", "CONSTRUCT", "DESCRIBE"):
            return tok.upper()
    return None


def without_dataset_clause(query: str) -> str:
    """The query with its FROM / FROM NAMED clauses removed (for a server that will not let the protocol override them)."""
    toks = list(tokens(query))
    cut: list[tuple[int, int]] = []
    depth, i = 0, 0
    while i < len(toks):
        kind, tok, start, _ = toks[i]
        if kind == "punct" and tok in "{}":
            depth += 1 if tok == "{" else -1
        elif depth == 0 and kind == "word" and tok.upper() == "FROM":
            j = i + 2 if i + 1 < len(toks) and toks[i + 1][1].upper() == "NAMED" else i + 1
            if j < len(toks):
                cut.append((start, toks[j][3]))
                i = j
        i += 1
    for start, end in reversed(cut):
        query = query[:start] + query[end:]
    return query


__all__ = ["Token", "has_dataset_clause", "iris", "query_form", "tokens", "without_dataset_clause"]
