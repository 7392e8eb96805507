"""The planning questions answered as plain-text tables (the demo's output)."""

from __future__ import annotations

from collections.abc import Sequence

from ..world import World


def table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A fixed-width text table."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def planning_answers(world: World, home: str) -> list[tuple[str, list[tuple[str, str]]]]:
    """The demo's planning questions and their answers as (question, [(subject, answer)])."""
    heat = [(o.id, ", ".join(a.id for a in agents)) for o, agents in world.heatable(home)]
    openable_closed = [(o.id, o.cls) for o in world.closed_openables(home)]
    fridge = [o for o in world.objects(home, cls="Fridge")]
    in_fridge = [(o.id, o.cls) for f in fridge for o in world.contents(home, f.id)]
    cup = world.get(home, "cup")
    where = [
        ("position (m)", f"x={cup.pose.x:.2f} y={cup.pose.y:.2f} z={cup.pose.z:.2f}"),
        ("stands on", cup.relations.on_top_of or "nothing"),
        ("inside", cup.relations.inside or "nothing"),
        ("room", cup.room or "unknown"),
    ]
    return [
        ("What can be heated, and with what?", heat),
        ("What is openable and closed?", openable_closed),
        ("What is in the fridge?", in_fridge),
        ("Where is the cup and what does it stand on?", where),
    ]


def planning_report(world: World, home: str) -> str:
    """All planning answers for one home as text tables."""
    parts = [f"Home {home!r}: {world.home_label(home) or ''} "
             f"({len(world.objects(home))} objects, ontology sha256 {world.ontology.content_hash[:12]})"]
    headers = {
        0: ("object", "can be heated by"),
        1: ("object", "class"),
        2: ("object", "class"),
        3: ("cup", "answer"),
    }
    for i, (question, rows) in enumerate(planning_answers(world, home)):
        parts.append(f"\n{question}\n" + table(headers[i], rows))
    return "\n".join(parts)
