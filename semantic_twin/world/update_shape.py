"""The top-level shape of a SPARQL update: its prologue and operations, found by a lexer, not a full parser.

Only the shapes that can be evaluated as "WHERE on the live store, templates instantiated aside" are
recognised (INSERT DATA, DELETE DATA, DELETE WHERE, and DELETE/INSERT … WHERE with an optional
`WITH <iri>`); anything else gives None, and the caller takes the general path. The texts handed
back are slices of the input, so the real SPARQL parser still judges every part.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from ..sparql_text import Token, tokens


@dataclass(frozen=True)
class Operation:
    """One update operation: `kind` is "insert_data", "delete_data" or "modify"; texts are group bodies."""

    kind: str
    data: str = ""  # the quads of INSERT DATA / DELETE DATA
    with_iri: str | None = None  # the WITH graph (absolute IRI), if any
    delete: str | None = None  # the DELETE template
    insert: str | None = None  # the INSERT template
    where: str = ""  # the WHERE group graph pattern, braces included


@dataclass(frozen=True)
class UpdateShape:
    """A sequence of operations, each with the prologue (BASE/PREFIX) in force where it stands."""

    operations: tuple[tuple[str, Operation], ...]


def update_shape(text: str) -> UpdateShape | None:
    """The operations of `text` if every one has a recognised shape (None: take the general path)."""
    toks = list(tokens(text))
    # Match braces once: the end token index of each "{".
    close: dict[int, int] = {}
    stack: list[int] = []
    for i, (kind, tok, _, _) in enumerate(toks):
        if kind == "punct" and tok == "{":
            stack.append(i)
        elif kind == "punct" and tok == "}":
            if not stack:
                return None
            close[stack.pop()] = i
    if stack:
        return None

    def word(i: int) -> str:
        return toks[i][1].upper() if i < len(toks) and toks[i][0] == "word" else ""

    def group(i: int) -> tuple[str, str, int] | None:
        """(body, whole, next index) of the group opening at token i."""
        if i >= len(toks) or toks[i][1] != "{" or toks[i][0] != "punct":
            return None
        j = close[i]
        return text[toks[i][3]:toks[j][2]], text[toks[i][2]:toks[j][3]], j + 1

    prologue: list[str] = []
    ops: list[tuple[str, Operation]] = []
    i, n = 0, len(toks)
    while i < n:
        while word(i) in ("BASE", "PREFIX"):
            if word(i) == "BASE" and i + 1 < n and toks[i + 1][0] == "iri":
                prologue.append(text[toks[i][2]:toks[i + 1][3]])
                i += 2
            elif word(i) == "PREFIX" and i + 2 < n and toks[i + 1][0] == "word" and toks[i + 2][0] == "iri":
                prologue.append(text[toks[i][2]:toks[i + 2][3]])
                i += 3
            else:
                return None
        if i >= n:
            break
        op, i = _operation(toks, i, word, group)
        if op is None:
            return None
        ops.append(("\n".join(prologue), op))
        if i < n:
            if toks[i][1] != ";" or toks[i][0] != "punct":
                return None
            i += 1
    return UpdateShape(tuple(ops)) if ops else None


def _operation(toks: list[Token], i: int, word: Callable[[int], str],
               group: Callable[[int], tuple[str, str, int] | None]) -> tuple[Operation | None, int]:
    """The operation starting at token i and the index after it (None: not a recognised shape)."""
    first, second = word(i), word(i + 1)
    if first in ("INSERT", "DELETE") and second == "DATA":
        g = group(i + 2)
        return (None, i) if g is None else (Operation(f"{first.lower()}_data", data=g[0]), g[2])
    if first == "DELETE" and second == "WHERE":
        g = group(i + 2)
        return (None, i) if g is None else (Operation("modify", delete=g[0], where=g[1]), g[2])
    with_iri = None
    if first == "WITH":
        if i + 1 >= len(toks) or toks[i + 1][0] != "iri":
            return None, i
        with_iri = toks[i + 1][1][1:-1]
        if not re.match(r"^[A-Za-z][A-Za-z0-9+.\-]*:", with_iri):
            return None, i  # a relative IRI: leave its resolution to the real parser
        i += 2
    delete = insert = None
    if word(i) == "DELETE":
        g = group(i + 1)
        if g is None:
            return None, i
        delete, i = g[0], g[2]
    if word(i) == "INSERT":
        g = group(i + 1)
        if g is None:
            return None, i
        insert, i = g[0], g[2]
    if (delete is None and insert is None) or word(i) != "WHERE":
        return None, i  # USING clauses, graph management and the rest take the general path
    g = group(i + 1)
    if g is None:
        return None, i
    return Operation("modify", with_iri=with_iri, delete=delete, insert=insert, where=g[1]), g[2]
