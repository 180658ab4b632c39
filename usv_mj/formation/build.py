"""Formation builders: a :class:`FormationSpec` and the vessels' own references -> the followers'
slots, as (reference, vessel indices) pairs."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj.formation.shapes import rotate, shape_offsets
from usv_mj.formation.slots import FormationReference, MeasuredLeader, MeasuredSlot, Slot
from usv_mj.formation.spec import FormationSpec, check_formation, followers_of
from usv_mj.specs import parse

__all__ = ["Formation", "follower_offsets", "build_formation", "build_references"]


class Formation:
    """A scenario's formation: leader index, follower indices, the slots' reference and offsets.

    ``world_offsets`` is True when ``offsets`` are world vectors (frame ``"world"``), False when
    they are leader-frame [ahead, port] (frame ``"leader"``).
    """

    def __init__(self, leader: int, followers: np.ndarray, reference: FormationReference, source: str):
        self.leader, self.followers, self.reference, self.source = leader, followers, reference, source

    @property
    def frame(self) -> str:
        return self.reference.frame

    @property
    def offsets(self) -> np.ndarray:
        return self.reference.offsets


def follower_offsets(spec: FormationSpec, followers: list[str]) -> np.ndarray:
    """Offsets (k, 2) [m] of ``followers`` (names, in vessel order) in the formation's frame: the
    custom ones by name, or the named shape's slots in order (before any rotation)."""
    if spec.shape == "custom":
        return np.array([spec.offsets[f] for f in followers], dtype=float).reshape(len(followers), 2)
    return shape_offsets(spec.shape, len(followers), spec.spacing)


def build_formation(formation: FormationSpec | None, names: Sequence[str], references=None, *,
                    eta0=None, nu0=None, hulls=None) -> Formation | None:
    """The :class:`Formation` of ``formation`` (None without one).

    ``names``: the vessels' names; ``references``: per vessel its own built reference or None
    (followers are the vessels other than the leader with None). A ``source = "measured"`` formation
    also needs the vessels' initial ``eta0``, ``nu0`` (n, 3) and hull parameters ``hulls`` (n).
    (Shim: ``build_formation(scenario, make_reference)`` still works.)
    """
    if formation is not None and not isinstance(formation, FormationSpec):
        spec, names, references, inputs = _from_scenario(formation, names)  # shim: removed when the composition root lands
        return build_formation(spec, names, references, **inputs)
    if formation is None:
        return None
    names, has_reference = list(names), [r is not None for r in references]
    check_formation(formation, names, has_reference)
    leader = names.index(formation.leader)
    followers = np.array(followers_of(formation, names, has_reference), int)
    offsets = follower_offsets(formation, [names[i] for i in followers])
    if formation.source == "reference":
        base = references[leader]
        psi0 = float(np.asarray(base.sample(0.0))[0, 2])
    else:
        if eta0 is None or nu0 is None or hulls is None:
            raise ValueError("formation.source = 'measured': build_formation needs eta0, nu0 and hulls")
        mass = hd.mass_matrix(hd.FleetParams((hulls[leader],)))[0]
        base = MeasuredLeader(leader, eta0[leader], nu0[leader], mass=mass, filter_time=formation.filter_time)
        psi0 = float(eta0[leader][2])
    if formation.frame == "world" and formation.shape != "custom":
        offsets = rotate(np.asarray(psi0), offsets)  # named shapes face the leader's initial heading
    return Formation(leader, followers, FormationReference(base, offsets, formation.frame), formation.source)


def build_references(formation: FormationSpec | None, names: Sequence[str], references=None, *,
                     eta0=None, nu0=None, hulls=None) -> list[tuple[object, np.ndarray]]:
    """(reference, vessel indices) pairs: each vessel's own reference (in vessel order), then each
    follower's formation :class:`Slot` (sharing one vectorized :class:`FormationReference`; the
    first slot of a measured-leader formation is the :class:`MeasuredSlot` that takes the fleet's
    measured state). Arguments as :func:`build_formation`.
    (Shim: ``build_references(scenario, make_reference)`` still works.)
    """
    if formation is not None and not isinstance(formation, FormationSpec):
        spec, names, references, inputs = _from_scenario(formation, names)  # shim: removed when the composition root lands
        return build_references(spec, names, references, **inputs)
    references = list(references)
    built = build_formation(formation, names, references, eta0=eta0, nu0=nu0, hulls=hulls)
    pairs = [(r, np.array([i])) for i, r in enumerate(references) if r is not None]
    if built is not None:
        for j, i in enumerate(built.followers):
            cls = MeasuredSlot if (j == 0 and built.source == "measured") else Slot
            pairs.append((cls(built.reference, j), np.array([i])))
    return pairs


def _from_scenario(scenario, make_reference) -> tuple:
    """The typed builders' arguments from an untyped :class:`usv_mj.scenario.Scenario`."""
    # shim: removed when the composition root lands
    vessels = scenario.vessels
    spec = None if scenario.formation is None else parse(FormationSpec, scenario.formation, "formation")
    references = [None if v["reference"] is None else make_reference(v["reference"]) for v in vessels]
    measured = spec is not None and spec.source == "measured"
    hulls = [scenario.hull_params(v) for v in vessels] if measured else None
    inputs = dict(eta0=[v["eta0"] for v in vessels], nu0=[v["nu0"] for v in vessels], hulls=hulls)
    return spec, scenario.vessel_names, references, inputs
