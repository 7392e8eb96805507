"""What a collision check says: the colliding pairs (`Contact`) of a configuration or of the first colliding one of a path."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Contact:
    """One colliding pair: a robot link and a world object or another robot link."""

    link: str
    other: str
    self_collision: bool


@dataclass(frozen=True)
class CollisionReport:
    """Contacts of one configuration (or the first colliding one of a trajectory)."""

    contacts: tuple[Contact, ...] = ()
    sample: int | None = None  # trajectory sample at (or just after) the first collision
    checked_configurations: int = 1
    max_sweep_m: float = 0.0  # largest displacement between two checks of a geometry that could touch something
    pair_checks: int = 0  # exact (coal) pair tests made; the rest were excluded by their bounding volumes

    @property
    def in_collision(self) -> bool:
        """True if any pair touches."""
        return bool(self.contacts)

    @property
    def self_collision(self) -> bool:
        """True if every contact is between two robot links."""
        return bool(self.contacts) and all(c.self_collision for c in self.contacts)

    def describe(self) -> str:
        """One line, e.g. 'arm_4_link with table1, arm_5_link with table1'."""
        return ", ".join(f"{c.link} with {c.other}" for c in self.contacts) or "no contact"

    def summary(self, links: int = 3) -> str:
        """Per other body, a few links: 'arm_5_link, arm_6_link, wrist_ft_link (+7 more links) with board'."""
        by_other: dict[str, list[str]] = {}
        for c in self.contacts:
            by_other.setdefault(c.other, []).append(c.link)
        parts = []
        for other, names in by_other.items():
            more = f" (+{len(names) - links} more links)" if len(names) > links else ""
            parts.append(f"{', '.join(names[:links])}{more} with {other}")
        return "; ".join(parts) or "no contact"
