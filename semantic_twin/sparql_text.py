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
