"""Load-time checks of a scenario vessel against its dynamics (planar_3dof or otter_6dof): every
component must be one that runs on it, refused otherwise in one line naming the key
(:mod:`usv_mj.scenario` calls :func:`check_dynamics` for every ``[[vessels]]`` entry)."""
from __future__ import annotations

from usv_mj.registry import CONTROLLERS
from usv_mj.specs import SpecError

__all__ = ["check_dynamics"]

_SIX_DOF_DISTURBANCES = ("none", "current", "waves", "wind")  # wind: with the vessel file's [wind]


def check_dynamics(where, definition, actuators, controller, observer, disturbance) -> None:
    """Every component of a vessel must work with its dynamics (planar_3dof or otter_6dof)."""
    dyn, planar = definition.dynamics, ("planar_3dof",)
    if dyn not in getattr(type(actuators), "vessel_dynamics", planar):
        raise SpecError(f"{where}.actuators.kind", actuators.kind, f"expected actuators of a {dyn} vessel "
                        f"({'propellers' if dyn != 'planar_3dof' else 'generalized or thrusters'})")
    if dyn not in getattr(type(controller), "vessel_dynamics", planar):
        kinds = [k for k in CONTROLLERS.names() if dyn in getattr(CONTROLLERS.get(k).spec, "vessel_dynamics", planar)]
        raise SpecError(f"{where}.controller.kind", controller.kind, f"expected a controller kind that runs on a {dyn} "
                        f"vessel ({', '.join(kinds)}; the others need a planar hull's parameters)")
    if hasattr(controller, "check_vessel"):  # the autopilot: its thrusters and observer are this vessel's
        controller.check_vessel(f"{where}.controller", definition, actuators, observer)
    count = getattr(controller, "actuator_count", None)
    if count is not None and (actuators.kind != "propellers" or count != 2):
        raise SpecError(f"{where}.controller.propeller_speed", [list(r) for r in controller.propeller_speed[:1]],
                        f"expected rows [t, n_1, n_2] for a vessel with 2 propellers (actuators 'propellers'); "
                        f"{definition.name} has {'2 propellers' if actuators.kind == 'propellers' else 'none'}")
    if dyn == "planar_3dof":
        return
    if observer.kind != "none":
        raise SpecError(f"{where}.observer.kind", observer.kind, f"expected 'none' on a {dyn} vessel (the observers "
                        "need a planar hull's parameters)")
    for j, d in enumerate(disturbance):
        key = f"{where}.disturbance" + (f"[{j}]" if len(disturbance) > 1 else "") + ".kind"
        if d.kind not in _SIX_DOF_DISTURBANCES:
            raise SpecError(key, d.kind, f"expected one of {', '.join(_SIX_DOF_DISTURBANCES)} on a {dyn} vessel "
                            "(analytic disturbances act on planar hulls only, for now)")
        if d.kind == "wind" and definition.wind is None:
            raise SpecError(key, d.kind, f"expected no wind on vessel {definition.name!r}: its vessel file "
                            f"({definition.folder}) has no [wind] section (areas A_F, A_L, L_oa)")
