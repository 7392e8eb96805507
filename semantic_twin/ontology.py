"""The household ontology as the world model sees it: classes, inferred hierarchy, states and rules."""

from __future__ import annotations

import hashlib
import importlib.resources
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pyoxigraph as ox

from . import reasoning
from .errors import InvalidStateError, OntologyError, UnknownClassError
from .rdfsafe import parse_triples, rdf_format

Term = ox.NamedNode | ox.BlankNode | ox.Literal | ox.Triple  # what a triple's object can be
H = "https://w3id.org/semantic-twin/household#"
ONTOLOGY_IRI = "https://w3id.org/semantic-twin/household"
RDF_TYPE = "http://www.w3.org/1999/02/22-rdf-syntax-ns#type"
RDFS = "http://www.w3.org/2000/01/rdf-schema#"
OWL = "http://www.w3.org/2002/07/owl#"
XSD = "http://www.w3.org/2001/XMLSchema#"

ATTRIBUTES = (
    "Pickable", "Moveable", "Heatable", "Coolable", "Receptacle",
    "Toggleable", "Openable", "Sliceable", "Fillable",
)
# Beyond the paper's nine: states need a class to live on, and the patient side must be queryable.
EXTRA_AFFORDANCES = ("Dirtyable", "Cookable", "CanBeHeated", "CanBeCooled")

BOOLEAN_STATES = ("isOpen", "isToggledOn", "isFilled", "isSliced", "isDirty", "isCooked", "isPickedUp")
ENUM_STATES = {"temperature": "TemperatureValue", "fillLiquid": "Liquid"}
FLOAT_STATES = {"openness": (0.0, 1.0)}
STATE_NAMES = BOOLEAN_STATES + tuple(ENUM_STATES) + tuple(FLOAT_STATES)

StateValue = bool | float | str


def to_ntriples(triples: Iterable[ox.Triple]) -> bytes:
    """N-Triples serialisation of some triples."""
    return ox.serialize(triples, format=ox.RdfFormat.N_TRIPLES) or b""


@dataclass(frozen=True)
class ThermalRule:
    """How a heating or cooling appliance class accepts patients (read from the ontology's annotations)."""

    agent_class: str
    accepts: str | None  # patients must be of this class
    placement: str  # "inside" or "onTopOf"
    excluded_materials: frozenset[str]
    interior_fraction: float  # share of the outer box usable as a cavity, per axis


class Ontology:
    """The classified TBox: named classes, their inferred ancestors, state domains and thermal rules."""

    def __init__(self, data: bytes, *, source: str, fmt: ox.RdfFormat = ox.RdfFormat.TURTLE,
                 cache_dir: Path | None = None) -> None:
        try:
            triples = [t for t in parse_triples(data, fmt, source)]
        except SyntaxError as exc:
            raise OntologyError(f"{source}: {exc}") from exc
        self.source = source
        self.triples: list[ox.Triple] = [ox.Triple(t.subject, t.predicate, t.object) for t in triples]
        self.content_hash = hashlib.sha256(data).hexdigest()
        by_pred: dict[str, list[ox.Triple]] = defaultdict(list)
        for t in self.triples:
            by_pred[t.predicate.value].append(t)
        self._by_pred = by_pred
        declared = {
            t.subject.value[len(H):]
            for t in by_pred[RDF_TYPE]
            if t.object.value == OWL + "Class" and isinstance(t.subject, ox.NamedNode) and t.subject.value.startswith(H)
        }
        if not set(ATTRIBUTES) <= declared:
            missing = sorted(set(ATTRIBUTES) - declared)
            raise OntologyError(f"{source}: attribute classes missing: {', '.join(missing)}")
        ancestors = reasoning.classify(to_ntriples(self.triples), H, self.content_hash, cache_dir)
        self.ancestors: dict[str, frozenset[str]] = {c: frozenset(a) | {c} for c, a in ancestors.items() if c in declared}
        for c in declared - self.ancestors.keys():
            self.ancestors[c] = frozenset({c})
        descendants: dict[str, set[str]] = defaultdict(set)
        for c, anc in self.ancestors.items():
            for a in anc:
                descendants[a].add(c)
        self.descendants: dict[str, frozenset[str]] = {c: frozenset(descendants[c]) for c in self.ancestors}
        self.state_domains = self._state_domains()
        self.enums = {state: self._individuals_of(cls) for state, cls in ENUM_STATES.items()}
        self.materials = self._individuals_of("Material")
        self.thor_types = {
            t.object.value: t.subject.value[len(H):]
            for t in by_pred[H + "thorObjectType"]
            if t.subject.value.startswith(H)
        }
        self.thermal_rules = self._thermal_rules()
        self._rule_cache: dict[str, ThermalRule | None] = {}

    @classmethod
    def bundled(cls, cache_dir: Path | None = None) -> Ontology:
        """The household ontology shipped with the package."""
        path = importlib.resources.files("ontology") / "household.ttl"
        return cls(path.read_bytes(), source="household.ttl", cache_dir=cache_dir)

    @classmethod
    def from_file(cls, path: Path, cache_dir: Path | None = None) -> Ontology:
        """An ontology read from a Turtle, N-Triples or RDF/XML file."""
        try:
            data = Path(path).read_bytes()
        except OSError as exc:
            raise OntologyError(f"{path}: {exc}") from exc
        return cls(data, source=str(path), fmt=rdf_format(Path(path)), cache_dir=cache_dir)

    # --- classes -------------------------------------------------------------------------------
    @property
    def classes(self) -> frozenset[str]:
        """Local names of every named class."""
        return frozenset(self.ancestors)

    def check_class(self, name: str) -> str:
        """Return `name` if it is a household object class, else raise UnknownClassError."""
        if name not in self.ancestors or "HouseholdObject" not in self.ancestors[name] and name != "HouseholdObject":
            raise UnknownClassError(f"unknown class {name!r}: not a household object class of the ontology")
        return name

    def closure(self, name: str) -> frozenset[str]:
        """Every named class an instance of `name` belongs to, inferred ones included."""
        self.check_class(name)
        return self.ancestors[name]

    def is_a(self, name: str, ancestor: str) -> bool:
        """Whether `name` is `ancestor` or one of its (inferred) subclasses."""
        return ancestor in self.ancestors.get(name, ())

    def affordances(self, name: str) -> list[str]:
        """The functional attributes (the nine plus the extra state-bearing ones) of a class."""
        anc = self.ancestors.get(name, frozenset())
        return [a for a in ATTRIBUTES + EXTRA_AFFORDANCES if a in anc]

    # --- states --------------------------------------------------------------------------------
    def _state_domains(self) -> dict[str, str]:
        domains = {}
        for t in self._by_pred[RDFS + "domain"]:
            prop = t.subject.value
            if prop.startswith(H) and prop[len(H):] in STATE_NAMES:
                domains[prop[len(H):]] = t.object.value[len(H):]
        missing = [s for s in STATE_NAMES if s not in domains]
        if missing:
            raise OntologyError(f"{self.source}: state properties without rdfs:domain: {', '.join(missing)}")
        return domains

    def _individuals_of(self, cls: str) -> frozenset[str]:
        return frozenset(
            t.subject.value[len(H):]
            for t in self._by_pred[RDF_TYPE]
            if t.object.value == H + cls and t.subject.value.startswith(H)
        )

    def check_state(self, cls: str, name: str, value: object) -> StateValue:
        """Validate one state of an object of class `cls`; return the normalised value."""
        if name in self.state_domains and not self.is_a(cls, self.state_domains[name]):
            domain = self.state_domains[name]
            raise InvalidStateError(f"state {name!r} needs a {domain}; a {cls} is not {domain}")
        return self.check_state_value(name, value)

    def check_state_value(self, name: str, value: object) -> StateValue:
        """Validate a value of the state `name` (of any class); return the normalised value."""
        if name not in STATE_NAMES:
            raise InvalidStateError(f"unknown state {name!r}; known states: {', '.join(STATE_NAMES)}")
        if name in BOOLEAN_STATES:
            if not isinstance(value, bool):
                raise InvalidStateError(f"state {name!r} takes true or false, not {value!r}")
            return value
        if name in FLOAT_STATES:
            lo, hi = FLOAT_STATES[name]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= float(value) <= hi:
                raise InvalidStateError(f"state {name!r} takes a number in [{lo}, {hi}], not {value!r}")
            return float(value)
        allowed = self.enums[name]
        if value not in allowed:
            raise InvalidStateError(f"state {name!r} takes one of {', '.join(sorted(allowed))}, not {value!r}")
        return str(value)

    def check_material(self, value: str) -> str:
        """Validate a material name against the ontology's Material individuals."""
        if value not in self.materials:
            raise InvalidStateError(f"unknown material {value!r}; known: {', '.join(sorted(self.materials))}")
        return value

    # --- thermal rules -------------------------------------------------------------------------
    def _annotation(self, prop: str) -> dict[str, list[Term]]:
        out: dict[str, list[Term]] = defaultdict(list)
        for t in self._by_pred[H + prop]:
            if t.subject.value.startswith(H):
                out[t.subject.value[len(H):]].append(t.object)
        return out

    def _thermal_rules(self) -> dict[str, ThermalRule]:
        accepts = self._annotation("acceptsPatient")
        placement = self._annotation("patientPlacement")
        excludes = self._annotation("excludesMaterial")
        fraction = self._annotation("interiorFraction")
        rules = {}
        for agent in set(placement) | set(accepts):
            where = placement.get(agent)
            rules[agent] = ThermalRule(
                agent_class=agent,
                accepts=accepts[agent][0].value[len(H):] if agent in accepts else None,
                placement=_local(where[0].value) if where else "inside",
                excluded_materials=frozenset(_local(m.value) for m in excludes.get(agent, [])),
                interior_fraction=float(fraction[agent][0].value) if agent in fraction else 1.0,
            )
        return rules

    def thermal_rule(self, cls: str) -> ThermalRule | None:
        """The most specific thermal rule that applies to an appliance class, if any."""
        try:
            return self._rule_cache[cls]
        except KeyError:
            rule = self._rule_cache[cls] = self._find_thermal_rule(cls)
            return rule

    def _find_thermal_rule(self, cls: str) -> ThermalRule | None:
        best: ThermalRule | None = None
        for agent, rule in self.thermal_rules.items():
            if self.is_a(cls, agent) and (best is None or self.is_a(agent, best.agent_class)):
                best = rule
        return best


def _local(iri: str) -> str:
    """The local name of an IRI (after '#' or the last '/'), or a plain literal's text."""
    for sep in ("#", "/"):
        if sep in iri:
            return iri.rsplit(sep, 1)[1]
    return iri
