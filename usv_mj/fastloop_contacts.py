"""The compiled blocks' contact check: has the set of touching body pairs changed?

:class:`usv_mj.monitors.ContactMonitor` records an event when a pair of bodies starts touching
and forgets a pair when it stops; between those instants it has nothing to do. The blocks
(:func:`usv_mj.fastloop.control_loop`, :func:`usv_mj.fastloop_plant.plant_block`,
:func:`usv_mj.fastloop_plant6.otter_block`) therefore return to Python after a period's physics
only when :func:`contacts_changed` says the pairs MuJoCo reports now (``mjData.contact[:ncon]``,
each geom mapped to its body, as the monitor does) differ from the monitor's, instead of after
every period with a contact: a hull scraping along another for 1 s was 1,000 returns at 1 kHz
(head_on: 1,203 in 20 s), now it is two (touch, release).

``con`` = (``where`` (4,) int64: the address of ``contact[0].geom1``, of ``contact[0].geom2``,
``sizeof(mjContact)``, ``nbody``; ``geom_body`` (ngeom,) int32 ``model.geom_bodyid``;
``touching`` (K,) int64 the monitor's pairs as codes ``lo * nbody + hi``, ``count`` (1,) int64
how many; ``scratch`` (K,) int64), built by :meth:`ContactMonitor.block_args`. ``where[0] == 0``
(the address is not known yet: MuJoCo's contact array is read from Python only while it holds a
contact) or more than K pairs in either set make every contact a change (the monitor decides).
MuJoCo keeps ``mjData.contact`` at one address for the life of an mjData (the start of its
arena); ``tests/test_fastloop_contacts.py`` checks that over steps and resets.
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.coupling import _as_pointer


@numba.njit(inline="always")
def _i32(address, length):
    """``length`` int32 at ``address`` (usv_mj.fastloop re-exports it)."""
    return numba.carray(_as_pointer(address), (length,), dtype=np.int32)


@numba.njit(cache=True)
def contacts_changed(con, ncon) -> bool:
    """Whether the touching body pairs of ``ncon`` contacts differ from the monitor's (``con``)."""
    where, geom_body, touching, count, scratch = con
    held = count[0]
    if ncon == 0:
        return held > 0
    if where[0] == 0 or held > touching.shape[0]:
        return True
    nbody, m = where[3], 0
    for c in range(ncon):
        b1 = geom_body[_i32(where[0] + c * where[2], 1)[0]]
        b2 = geom_body[_i32(where[1] + c * where[2], 1)[0]]
        code = min(b1, b2) * nbody + max(b1, b2)
        seen = False
        for q in range(m):
            if scratch[q] == code:
                seen = True
                break
        if not seen:
            if m == scratch.shape[0]:
                return True
            scratch[m] = code
            m += 1
    if m != held:
        return True
    for q in range(m):
        found = False
        for p in range(held):
            if touching[p] == scratch[q]:
                found = True
                break
        if not found:
            return True
    return False
