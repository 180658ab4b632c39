"""Leader-follower formations: the followers' references from the leader's (Li et al. 2023, sec. 3.3).

Follower i tracks a slot p_i = p_L + o_i(t) next to the leader L, where the offset o_i is

* ``frame = "world"`` (the paper: the triangle keeps its orientation): a constant world vector,
  so p_i' = p_L', p_i'' = p_L'';
* ``frame = "leader"``: o_i = R(psi_L) c_i with c_i fixed in the leader's heading frame (x ahead,
  y to port), so with S = [[0, -1], [1, 0]] and R' = psi_L' S R:

      p_i'  = p_L'  + psi_L' S R c_i
      p_i'' = p_L'' + (psi_L'' S - psi_L'^2 I) R c_i

Every follower's desired heading is the leader's. ``source = "reference"`` (the paper) takes
(p_L, psi_L) and their derivatives from the leader's reference; ``source = "measured"`` from the
leader's measured state through :class:`MeasuredLeader` (eta, eta' = R(psi) nu measured; eta''
a low-pass filtered estimate), which the simulation updates every control period.

Named shapes are laid out in the formation frame (x ahead, y to port, the leader at the origin)
with ``spacing`` the smallest distance between any two slots, the leader's included; with
``frame = "world"`` the formation frame is the leader's initial heading psi_L(0), held fixed.
``custom`` offsets are taken as given in the chosen frame (world [dx, dy], or [ahead, port]).

Modules: :mod:`.shapes` (the named shapes), :mod:`.slots` (the slots as references, the measured
leader), :mod:`.spec` (the ``[formation]`` table as a :class:`FormationSpec`, the checks that need
the fleet), :mod:`.build` (spec + the vessels' references -> the slots' references). The metrics
(formation error, settling) are outputs: :mod:`usv_mj.formation_metrics`.
"""
from __future__ import annotations

from usv_mj.formation.build import Formation, build_formation, build_references, follower_offsets, reference_pairs
from usv_mj.formation.shapes import SHAPES, shape_offsets
from usv_mj.formation.slots import FRAMES, FormationReference, MeasuredLeader, MeasuredSlot, Slot
from usv_mj.formation.spec import MAX_FOLLOWERS, SOURCES, FormationSpec, check_formation

__all__ = ["SHAPES", "FRAMES", "SOURCES", "MAX_FOLLOWERS", "shape_offsets", "follower_offsets",
           "FormationReference", "MeasuredLeader", "Slot", "MeasuredSlot", "Formation", "FormationSpec",
           "check_formation", "build_formation", "build_references", "reference_pairs"]

