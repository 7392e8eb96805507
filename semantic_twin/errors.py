"""Typed errors of the knowledge base; every rejected input raises one of these and changes nothing."""

from __future__ import annotations


class TwinError(Exception):
    """Base class of every error the knowledge base raises on purpose."""


class UnsafeInputError(TwinError):
    """An RDF/XML/Turtle document carries DOCTYPE or ENTITY declarations (billion-laughs guard)."""


class OntologyError(TwinError):
    """The ontology does not parse, or the reasoner finds it inconsistent."""


class SceneError(TwinError):
    """A scene file does not parse or describes an invalid object."""


class InvalidIdError(TwinError):
    """An object, room or home id that is not a short slug."""


class UnknownClassError(TwinError):
    """A class name that the ontology does not define."""


class UnknownHomeError(TwinError):
    """A home id with no graph in the store."""


class UnknownObjectError(TwinError):
    """An object id that does not exist in the home."""


class DuplicateHomeError(TwinError):
    """A home id that already has a graph in the store."""


class DuplicateObjectError(TwinError):
    """An object id that already exists in the home."""


class InvalidStateError(TwinError):
    """A state the object's class does not have, or a value outside the state's range."""


class InvalidGeometryError(TwinError):
    """A pose or size that is NaN, infinite, negative or absurd for a household."""


class InvalidRobotStateError(TwinError):
    """A robot state message with an unknown joint, a NaN, or a value outside the URDF limits."""


class InvalidTimeError(TwinError):
    """A time that is neither RFC 3339 nor epoch seconds, or one outside the recorded history."""


class InvalidQueryError(TwinError):
    """Malformed SPARQL, or a query/update kind that is not allowed where it was sent."""


class QueryTimeoutError(TwinError):
    """A query ran past its time limit and was cancelled."""


class StoreError(TwinError):
    """The backing triple store failed (e.g. the remote SPARQL server is unreachable)."""


class WriteConflictError(StoreError):
    """Another writer changed the graph between reading it and writing to it; nothing was written."""


class AddressInUseError(TwinError):
    """The host and port a server was asked to listen on are taken or cannot be bound."""


class InvalidCommandError(TwinError):
    """A robot command of an unknown kind, or with a malformed trajectory, goal or tolerance."""


class UnknownCommandError(UnknownObjectError):
    """A command or job id the twin does not know."""
