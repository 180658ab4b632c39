"""A scenario's ``[formation]`` table as a typed, frozen spec, and the checks that need the fleet.

```toml
[formation]
leader = "usv0"          # the vessel whose reference (or measured state) the others follow
shape = "triangle"       # triangle, line_abreast, column, v, diamond, grid, custom
spacing = 5.0            # m, smallest distance between two slots (named shapes)
frame = "world"          # world (the paper) or leader (slots turn with the leader's heading)
source = "reference"     # reference (the paper) or measured
# custom: offsets = { usv1 = [-5.0, -5.0], usv2 = [5.0, -5.0] }
```

The followers are the vessels other than the leader that have no reference of their own.
"""
from __future__ import annotations

from typing import Literal, Sequence

from usv_mj.formation.shapes import SHAPES
from usv_mj.formation.slots import DEFAULT_FILTER_TIME, FRAMES
from usv_mj.specs import SpecError, field, join, spec

__all__ = ["SOURCES", "MAX_FOLLOWERS", "FormationSpec", "check_formation", "followers_of"]

SOURCES = ("reference", "measured")
MAX_FOLLOWERS = 100


@spec
class FormationSpec:
    """Leader-follower slots (Li et al. 2023, sec. 3.3; docs/formation.md)."""

    leader: str = field(doc="name of the leading vessel; it needs a reference")
    shape: Literal[SHAPES] = field("triangle", doc="named shape of the slots, or 'custom' (then offsets)")
    spacing: float = field(5.0, unit="m", gt=0,
                           doc="smallest distance between two slots, the leader's included (named shapes)")
    frame: Literal[FRAMES] = field("world", doc="'world': slots fixed in orientation (the paper); "
                                               "'leader': they turn with the leader's heading")
    source: Literal[SOURCES] = field("reference", doc="the leader's pose from its reference (the paper) "
                                                     "or from its measured state")
    offsets: dict[str, tuple[float, float]] | None = field(
        None, unit="m", doc="shape 'custom': one slot per follower by name, world [dx, dy] or leader [ahead, port]")
    filter_time: float = field(DEFAULT_FILTER_TIME, unit="s", gt=0,
                               doc="low-pass time constant of the measured leader's eta'' estimate")

    def check(self) -> None:
        if self.shape == "custom" and self.offsets is None:
            raise SpecError.missing("offsets", "missing; shape = 'custom' needs a table "
                                               "{ usv1 = [dx, dy], ... } [m], one slot per follower")
        if self.shape != "custom" and self.offsets is not None:
            raise SpecError("offsets", self.offsets, f"expected no offsets: only used with shape = 'custom' "
                                                     f"(shape = {self.shape!r})")


def followers_of(spec: FormationSpec, vessel_names: Sequence[str], has_reference: Sequence[bool]) -> list[int]:
    """Indices of the followers: the vessels other than the leader with no reference of their own."""
    leader = list(vessel_names).index(spec.leader)
    return [i for i, own in enumerate(has_reference) if i != leader and not own]


def check_formation(spec: FormationSpec, vessel_names: Sequence[str], has_reference: Sequence[bool] | None = None,
                    *, where: str = "formation") -> None:
    """The checks of ``spec`` that need the fleet, raising :class:`SpecError` with the key path.

    Always: the leader is one of ``vessel_names`` and every custom offset names a vessel other than
    the leader. With ``has_reference`` (per vessel: does it have a reference of its own): the leader
    has one, there are at most :data:`MAX_FOLLOWERS` followers and a custom shape gives each
    follower exactly one offset.
    """
    names = list(vessel_names)
    if spec.leader not in names:
        raise SpecError(join(where, "leader"), spec.leader, f"expected one of the vessel names {', '.join(names)}")
    if has_reference is None:
        candidates = [n for n in names if n != spec.leader]
    else:
        if len(has_reference) != len(names):
            raise ValueError(f"check_formation: {len(has_reference)} has_reference flags for {len(names)} vessels")
        if not has_reference[names.index(spec.leader)]:
            raise SpecError(join(where, "leader"), spec.leader, "expected a vessel with a reference: the leader needs one")
        candidates = [names[i] for i in followers_of(spec, names, has_reference)]
        if len(candidates) > MAX_FOLLOWERS:
            raise SpecError.missing(where, f"{len(candidates)} followers; expected at most {MAX_FOLLOWERS}")
    if spec.offsets is None:
        return
    for key in spec.offsets:
        if key not in candidates:
            raise SpecError.missing(join(where, f"offsets.{key}"),
                                    f"not a follower; expected one of {', '.join(candidates) or '(none)'}")
    if has_reference is not None:
        missing = [n for n in candidates if n not in spec.offsets]
        if missing:
            raise SpecError.missing(join(where, "offsets"), f"no offset for {missing[0]!r}; "
                                                            f"expected one [dx, dy] per follower")
