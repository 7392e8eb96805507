"""Patient-side rules: whether an appliance can heat or cool a given object, and why not."""

from __future__ import annotations

from typing import Literal

from .objects import TwinObject
from .ontology import Ontology

Mode = Literal["heat", "cool"]
_AGENT = {"heat": "Heatable", "cool": "Coolable"}
_PATIENT = {"heat": "CanBeHeated", "cool": "CanBeCooled"}
# An object set on a burner may overhang it, but its narrower side may be at most this many times the
# burner's wider side (a pot may overhang a burner, a table may not stand on one).
OVERHANG_FACTOR = 2.5
# Sizes are compared to 1 µm: 0.7 x 0.5 m is 0.35 m, whatever the float product rounds to.
FIT_TOL_M = 1e-6


def thermal_check(onto: Ontology, patient: TwinObject, agent: TwinObject, mode: Mode) -> tuple[bool, str]:
    """Whether `agent` can heat/cool `patient` under the ontology's rules, with the deciding reason."""
    verb = "heat" if mode == "heat" else "cool"
    if patient.id == agent.id:
        return False, f"{agent.id} cannot {verb} itself"
    if not onto.is_a(agent.cls, _AGENT[mode]):
        return False, f"{agent.id} is a {agent.cls}, which is not {_AGENT[mode]}"
    if not onto.is_a(patient.cls, _PATIENT[mode]):
        return False, f"{patient.id} is a {patient.cls}, which is not {_PATIENT[mode]}"
    rule = onto.thermal_rule(agent.cls)
    if rule is None:
        return False, f"{agent.id} ({agent.cls}) has no rule for accepting objects"
    if rule.accepts and not onto.is_a(patient.cls, rule.accepts):
        return False, f"rule {rule.agent_class}: accepts only {rule.accepts}; {patient.id} is a {patient.cls}"
    if patient.material in rule.excluded_materials:
        return False, f"rule {rule.agent_class}: no {patient.material} objects ({patient.id} is {patient.material})"
    if rule.placement == "inside":
        # Objects stay upright (a carton of milk is not laid on its side): only a turn about z is allowed.
        f = rule.interior_fraction
        cavity = (*sorted((agent.size.x * f, agent.size.y * f)), agent.size.z * f)
        need = (*sorted((patient.size.x, patient.size.y)), patient.size.z)
        if any(n > c + FIT_TOL_M for n, c in zip(need, cavity, strict=True)):
            return False, (f"rule {rule.agent_class}: {patient.id} ({_dims(need)} m, footprint sides sorted) does not "
                           f"fit the {_dims(cavity)} m cavity of {agent.id} ({f:g} of its size)")
    else:
        reach = OVERHANG_FACTOR * max(agent.size.x, agent.size.y)
        narrow = min(patient.size.x, patient.size.y)
        if narrow > reach + FIT_TOL_M:
            return False, (f"rule {rule.agent_class}: {patient.id} is too large to stand on {agent.id}: its narrower "
                           f"side {narrow:.3f} m is over {OVERHANG_FACTOR:g} x {agent.id}'s wider side "
                           f"{max(agent.size.x, agent.size.y):.3f} m")
    return True, f"{agent.id} ({agent.cls}) can {verb} {patient.id}: placed {rule.placement} it"


def _dims(sizes: tuple[float, ...]) -> str:
    """Sizes in metres to the millimetre (the rule compares them to the micrometre)."""
    return " x ".join(f"{d:.3f}" for d in sizes)
