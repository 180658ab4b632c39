"""Formation builders: a :class:`FormationSpec` and the vessels' own references -> the followers'
slots, as (reference, vessel indices) pairs."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj.formation.shapes import rotate, shape_offsets
from usv_mj.formation.slots import FormationReference, MeasuredLeader, MeasuredSlot, Slot
from usv_mj.formation.spec import FormationSpec, check_formation, followers_of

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
    """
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


def build_references(formation: FormationSpec | None, names: Sequence[str], references, *,
                     eta0=None, nu0=None, hulls=None) -> list[tuple[object, np.ndarray]]:
    """:func:`reference_pairs` of the :func:`build_formation` of the same arguments."""
    references = list(references)
    return reference_pairs(references, build_formation(formation, names, references, eta0=eta0, nu0=nu0, hulls=hulls))


def reference_pairs(references, formation: Formation | None) -> list[tuple[object, np.ndarray]]:
    """(reference, vessel indices) pairs: each vessel's own reference (in vessel order), then each
    follower's formation :class:`Slot` (sharing one vectorized :class:`FormationReference`; the
    first slot of a measured-leader formation is the :class:`MeasuredSlot` that takes the fleet's
    measured state)."""
    pairs = [(r, np.array([i])) for i, r in enumerate(references) if r is not None]
    if formation is not None:
        for j, i in enumerate(formation.followers):
            cls = MeasuredSlot if (j == 0 and formation.source == "measured") else Slot
            pairs.append((cls(formation.reference, j), np.array([i])))
    return pairs
