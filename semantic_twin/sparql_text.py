"""SPARQL text read without a parser: its tokens outside strings, IRIs and comments, and its dataset clause."""

from __future__ import annotations

import re

_TOKEN = re.compile(r"""
    (?P<ws>\s+)
  | (?P<comment>\#[^\n]*)
  | (?P<str>\"\"\"(?:[^"\\]|\\.|"(?!""))*\"\"\"|'''(?:[^'\\]|\\.|'(?!''))*'''|"(?:[^"\\\n]|\\.)*"|'(?:[^'\\\n]|\\.)*')
  | (?P<iri><[^<>"{}|^`\\\x00-\x20]*>)
  | (?P<punct>[{};])
  | (?P<word>[^\s{};<>"'\#]+)
  | (?P<other>.)
""", re.VERBOSE | re.DOTALL)

Token = tuple[str, str, int, int]  # kind ("str", "iri", "punct", "word", "other"), text, start, end


def tokens(text: str) -> list[Token]:
    """The tokens of SPARQL text, whitespace and comments left out."""
    out = []
    for m in _TOKEN.finditer(text):
        kind = m.lastgroup or "other"
        if kind not in ("ws", "comment"):
            out.append((kind, m.group(), m.start(), m.end()))
    return out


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
    toks = tokens(query)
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
