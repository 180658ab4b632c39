"""The MJCF of a vessel defined in TOML alone: generated from its ``[geometry]`` and ``[thrusters]``.

A ``vessel.toml`` without ``mjcf`` and ``scene`` keys (:mod:`usv_mj.vessels`) gets both generated
here, to the same contract as a hand-written vessel folder such as ``models/cybership2/``:

- a root body ``vessel`` with slide joints ``x``, ``y`` and a hinge ``yaw`` (z up) at the
  waterline, so qpos = eta = [x, y, psi] (planar_3dof);
- an explicit inertial (m, CG at [x_g, 0, 0], yaw inertia about the CG I_z - m x_g^2; roll and
  pitch from a uniform box, scaled to it), which :mod:`usv_mj.scene` overwrites from the hull
  parameters anyway;
- the visual hull ``hull_visual`` (a box; for ``visual = "capsule"`` a box between the cylinders
  ``bow_visual`` and ``stern_visual``, the capsule's plan view at the hull's height), ``colour``, a
  deck marker ``deck_visual`` on the fore half (shows the heading in video), and one collision geom
  ``hull_collision`` (box, or capsule of radius beam / 2) with the collision defaults of CyberShip
  II's MJCF;
- a site ``origin`` with the generalized-force motors ``tau_x``, ``tau_y``, ``tau_n`` (unlimited)
  and, for every thruster named in any layout, a site and a motor ``thruster_<name>`` at its
  position, thrusting along the site's x axis (the layout's direction; ``xyaxes = "d_x d_y 0 0 0 1"``
  when it is not straight ahead, as CyberShip II's bow thruster), ctrl range [f_min, f_max] over the
  layouts naming it;
- ``scene.xml``: the water plane, sky, lights and the ``top`` and ``overview`` cameras of
  CyberShip II's scene around one copy of the vessel.

The text is written here rather than with ``mujoco.MjSpec.to_xml``, which rounds every number to
6 significant digits; every number below keeps all of its digits (``repr``). The two files go to a
content-addressed cache directory (:func:`cache_root`; the hash of the text names it), written
once and never modified, so the same definition always loads the same files.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Literal

import numpy as np

from usv_mj.actuation import ThrusterLayout
from usv_mj.specs import SpecError, field, spec

__all__ = ["HullShape", "thruster_sites", "vessel_xml", "vessel6_xml", "scene_xml", "write", "cache_root"]


@spec
class HullShape:
    """``[geometry]`` of a vessel whose MJCF is generated: principal dimensions and the shapes."""

    length: float = field(unit="m", gt=0, le=1e3, doc="length overall")
    beam: float = field(unit="m", gt=0, le=1e3, doc="beam")
    height: float = field(unit="m", gt=0, le=1e3, doc="hull height, centred on the waterline")
    collision: Literal["capsule", "box"] = field(doc="shape of the collision geom hull_collision")
    visual: Literal["capsule", "box"] | None = field(None, doc="shape of the visual geom; none: as collision")
    colour: tuple[float, float, float, float] = field((0.85, 0.45, 0.15, 1.0), ge=0, le=1,
                                                      doc="RGBA of the hull's visual geom")

    def check(self) -> None:
        for key in ("collision", "visual"):
            if (getattr(self, key) or self.collision) == "capsule" and not self.length > self.beam:
                raise SpecError("beam", self.beam, f"expected a beam < length {self.length:g} m for a capsule {key}")


def _num(x: float) -> str:
    return repr(float(x))


def _nums(values) -> str:
    return " ".join(_num(v) for v in values)


def _looks(values) -> str:
    """Numbers that only shape the picture (visual sizes): 12 significant digits."""
    return " ".join(f"{float(v):.12g}" for v in values)


def thruster_sites(thrusters: dict[str, ThrusterLayout], shape: HullShape, where: str = "thrusters"):
    """``{name: (position (2,), direction (2,), f_min, f_max)}`` over every layout; a thruster
    named in two layouts must sit at one place and point one way, and every thruster on the hull."""
    sites: dict[str, tuple] = {}
    for layout_name, layout in thrusters.items():
        for i, name in enumerate(layout.names):
            key = f"{where}.{layout_name}"
            pos, d = tuple(map(float, layout.positions[i])), tuple(map(float, layout.directions[i]))
            if not name.isidentifier():
                raise SpecError(f"{key}.names[{i}]", name, "expected an identifier (the MJCF names thruster_<name>)")
            if abs(pos[0]) > shape.length / 2 or abs(pos[1]) > shape.beam / 2:
                raise SpecError(f"{key}.positions[{i}]", list(pos), f"expected a point on the hull, |x| <= "
                                f"{shape.length / 2:g} m and |y| <= {shape.beam / 2:g} m (geometry.length, beam)")
            lo, hi = float(layout.f_min[i]), float(layout.f_max[i])
            if name in sites:
                p0, d0, lo0, hi0 = sites[name]
                if (p0, d0) != (pos, d):
                    raise SpecError(f"{key}.positions[{i}]", list(pos), f"expected thruster {name!r} where the "
                                    f"other layouts have it: position {list(p0)}, direction {list(d0)}")
                lo, hi = min(lo, lo0), max(hi, hi0)
            sites[name] = (pos, d, lo, hi)
    return sites


_VESSEL = """<!-- {name}: generated by usv_mj/vessel_mjcf.py from {source} (do not edit: edit the TOML).
     Planar joints at the waterline (x, y, yaw; z up); hydrodynamics are applied by usv_mj through
     mjcb_passive (MuJoCo's fluid model is off: density 0). -->
<mujoco model="{name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" density="0" viscosity="0"/>

  <default>
    <default class="{name}">
      <joint damping="0" armature="0" frictionloss="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="1" group="3" density="0" rgba="0.8 0.2 0.2 0.3"
              condim="3" friction="0.3 0.005 0.0001" solref="0.02 1"/>
      </default>
      <default class="generalized">
        <motor ctrllimited="false"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="hull" rgba="{rgba}"/>
    <material name="deck" rgba="0.25 0.3 0.4 1"/>
  </asset>

  <worldbody>
    <body name="vessel" childclass="{name}">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="{x_g} 0 0" mass="{mass}" diaginertia="{inertia}"/>
{geoms}
      <site name="origin" pos="0 0 0" size="{site}" rgba="1 1 0 1" group="4"/>
{sites}
    </body>
  </worldbody>

  <actuator>
    <motor name="tau_x" class="generalized" site="origin" gear="1 0 0 0 0 0"/>
    <motor name="tau_y" class="generalized" site="origin" gear="0 1 0 0 0 0"/>
    <motor name="tau_n" class="generalized" site="origin" gear="0 0 0 0 0 1"/>
{motors}
  </actuator>
</mujoco>
"""


def _geom(name: str, cls: str, shape: str, length: float, beam: float, height: float, pos=(0.0, 0.0, 0.0),
          extra: str = "") -> str:
    if shape == "box":
        size = f'type="box" size="{_looks((length / 2, beam / 2, height / 2))}" pos="{_looks(pos)}"'
    else:
        half = length / 2 - beam / 2
        size = (f'type="capsule" size="{_looks((beam / 2,))}" '
                f'fromto="{_looks((pos[0] - half, pos[1], pos[2], pos[0] + half, pos[1], pos[2]))}"')
    return f'      <geom name="{name}" class="{cls}" {size}{extra}/>'


def _visual(shape: str, length: float, beam: float, height: float) -> list[str]:
    """The hull drawn: a box, or for "capsule" a stadium prism of the capsule's plan view and the
    hull's height (a box between two vertical half-beam cylinders), so the height is kept."""
    if shape == "box":
        return [_geom("hull_visual", "visual", "box", length, beam, height, extra=' material="hull"')]
    half = length / 2 - beam / 2
    ends = [f'      <geom name="{end}_visual" class="visual" type="cylinder" size="{_looks((beam / 2, height / 2))}" '
            f'pos="{_looks((x, 0.0, 0.0))}" material="hull"/>' for end, x in (("bow", half), ("stern", -half))]
    return [_geom("hull_visual", "visual", "box", 2 * half, beam, height, extra=' material="hull"'), *ends]


def _inertia(hull, shape: HullShape) -> tuple[float, float, float]:
    """Diagonal inertia about the CG: yaw I_z - m x_g^2, roll and pitch of a uniform box scaled to it."""
    izz = hull.I_z - hull.m * hull.x_g ** 2
    box = (shape.beam ** 2 + shape.height ** 2, shape.length ** 2 + shape.height ** 2, shape.length ** 2 + shape.beam ** 2)
    return (box[0] / box[2] * izz, box[1] / box[2] * izz, izz)


def vessel_xml(name: str, shape: HullShape, thrusters: dict[str, ThrusterLayout], hull, source: str = "vessel.toml") -> str:
    """The MJCF text of the vessel alone (see the module doc); ``hull`` a :class:`usv_mj.hydrodynamics.HullParams`."""
    L, B, H = shape.length, shape.beam, shape.height
    visual = shape.visual or shape.collision
    geoms = [*_visual(visual, L, B, H),
             _geom("deck_visual", "visual", "box", 0.3 * L, 0.5 * B, 0.02 * H, pos=(0.15 * L, 0.0, 0.51 * H),
                   extra=' material="deck"'),
             _geom("hull_collision", "collision", shape.collision, L, B, H)]
    size = 0.012 * max(L, B)
    sites, motors = [], []
    for thruster, (pos, d, lo, hi) in thruster_sites(thrusters, shape).items():
        frame = "" if d == (1.0, 0.0) else f' xyaxes="{_nums((d[0], d[1], 0.0, 0.0, 0.0, 1.0))}"'
        sites.append(f'      <site name="thruster_{thruster}" pos="{_nums((pos[0], pos[1], -0.4 * H))}"{frame} '
                     f'size="{_looks((size,))}" rgba="0 1 0 1" group="4"/>')
        motors.append(f'    <motor name="thruster_{thruster}" site="thruster_{thruster}" gear="1 0 0 0 0 0" '
                      f'ctrlrange="{_nums((lo, hi))}"/>')
    return _VESSEL.format(name=name, source=source, rgba=_looks(shape.colour), x_g=_num(hull.x_g), mass=_num(hull.m),
                          inertia=_nums(_inertia(hull, shape)), geoms="\n".join(geoms), site=_looks((size,)),
                          sites="\n".join(sites), motors="\n".join(motors))


_VESSEL6 = """<!-- {name}: generated by usv_mj/vessel_mjcf.py from {source} (do not edit: edit the TOML).
     6 DOF (fossen_6dof): one free joint; the body frame is Fossen's CO in FLU (FRD rotated by pi
     about x). MuJoCo integrates the rigid body only; usv_mj/coupling6.py applies everything else
     and writes the exact mass properties before compiling. The propellers carry the shaft state
     (dyntype filter, gain 0: the callback turns the shaft speed into thrust). -->
<mujoco model="{name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" density="0" viscosity="0"/>

  <default>
    <default class="{name}">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="1" group="3" density="0" rgba="0.8 0.2 0.2 0.3"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="hull" rgba="{rgba}"/>
    <material name="deck" rgba="0.25 0.3 0.4 1"/>
  </asset>

  <worldbody>
    <body name="vessel" childclass="{name}">
      <freejoint name="free"/>
      <inertial pos="{ipos}" mass="{mass}" fullinertia="{inertia}"/>
{geoms}
      <site name="origin" pos="0 0 0" size="{site}" rgba="1 1 0 1" group="4"/>
{sites}
    </body>
  </worldbody>

  <actuator>
{motors}
  </actuator>
</mujoco>
"""


def vessel6_xml(name: str, shape: HullShape, propellers, model, source: str = "vessel.toml") -> str:
    """The MJCF of a 6-DOF vessel: ``propellers`` a :class:`usv_mj.fossen6.TwinPropellers`,
    ``model`` its :class:`usv_mj.otter_model.OtterModel` (FRD, written in FLU)."""
    L, B, H = shape.length, shape.beam, shape.height
    geoms = [*_visual(shape.visual or shape.collision, L, B, H),
             _geom("deck_visual", "visual", "box", 0.3 * L, 0.5 * B, 0.02 * H, pos=(0.15 * L, 0.0, 0.51 * H),
                   extra=' material="deck"'),
             _geom("hull_collision", "collision", shape.collision, L, B, H)]
    flu = np.diag([1.0, -1.0, -1.0])
    I = flu @ model.I_g @ flu
    size = 0.012 * max(L, B)
    sites, motors = [], []
    for side, y in zip(("port", "stbd"), propellers.y):
        sites.append(f'      <site name="thruster_{side}" pos="{_nums((propellers.x, -y, -0.4 * H))}" '
                     f'size="{_looks((size,))}" rgba="0 1 0 1" group="4"/>')
        motors.append(f'    <general name="thruster_{side}" site="thruster_{side}" dyntype="filter" '
                      f'dynprm="{_num(propellers.T_n)}" gainprm="0" biasprm="0 0 0" '
                      f'ctrlrange="{_nums((propellers.n_min, propellers.n_max))}" gear="1 0 0 0 0 0"/>')
    return _VESSEL6.format(name=name, source=source, rgba=_looks(shape.colour), ipos=_nums(flu @ model.r_g),
                           mass=_num(model.m_total), inertia=_nums((I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])),
                           geoms="\n".join(geoms), site=_looks((size,)), sites="\n".join(sites),
                           motors="\n".join(motors))


_SCENE = """<!-- One {name} on calm water (generated by usv_mj/vessel_mjcf.py; the same water, sky, lights and
     cameras as models/cybership2/scene.xml). usv_mj/scene.py replaces the included vessel by the fleet. -->
<mujoco model="{name} scene">
  <include file="{name}.xml"/>

  <statistic center="0 0 0" extent="4"/>
  <visual>
    <quality shadowsize="1024" offsamples="4"/>
    <global offwidth="1920" offheight="1080" azimuth="-120" elevation="-25"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="500" fogstart="10" fogend="100" haze="0.3"/>
    <rgba fog="0.62 0.74 0.86 1" haze="0.62 0.74 0.86 1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.2 0.35" width="512" height="512"/>
    <texture name="water" type="2d" builtin="flat" rgb1="0.11 0.31 0.46" width="128" height="128" mark="random" random="0.05" markrgb="0.19 0.41 0.57"/>
    <material name="water" texture="water" texrepeat="0.125 0.125" texuniform="true" reflectance="0.15"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 50" dir="0.2 0.3 -1" directional="true" castshadow="true" diffuse="0.7 0.7 0.7"/>
    <geom name="water" type="plane" size="500 500 0.1" material="water" contype="0" conaffinity="0" group="0"/>
    <camera name="top" pos="0 0 25" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <camera name="overview" pos="-12 -12 10" xyaxes="1 -1 0 0.4 0.4 1" fovy="45"/>
  </worldbody>
</mujoco>
"""


def scene_xml(name: str) -> str:
    """``scene.xml`` around one copy of ``name.xml`` (extent 4 m, fog from 40 m to 400 m inside the
    1 km water plane, as CyberShip II's; the video's ``top`` camera fits the fleet whatever its size)."""
    return _SCENE.format(name=name)


def cache_root() -> Path:
    """Where generated vessel MJCF lives: ``$USV_MJ_CACHE``, else ``$XDG_CACHE_HOME/usv_mj`` (``~/.cache``)."""
    base = os.environ.get("USV_MJ_CACHE")
    if base:
        return Path(base) / "vessels"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "usv_mj" / "vessels"


def write(name: str, vessel: str) -> tuple[Path, Path]:
    """Store the vessel's MJCF text ``vessel`` (:func:`vessel_xml`, :func:`vessel6_xml`) and its
    scene; returns their paths (``<name>.xml``, ``scene.xml``)."""
    scene = scene_xml(name)
    digest = hashlib.sha256(f"{name}\0{vessel}\0{scene}".encode()).hexdigest()[:16]
    try:
        return _store(cache_root(), name, digest, vessel, scene)
    except OSError:  # an unwritable cache: the system's temporary directory instead
        user = getattr(os, "getuid", lambda: "user")()
        return _store(Path(tempfile.gettempdir()) / f"usv_mj-{user}" / "vessels", name, digest, vessel, scene)


def _store(root: Path, name: str, digest: str, vessel: str, scene: str) -> tuple[Path, Path]:
    folder = root / f"{name}-{digest}"
    if not (folder / "scene.xml").is_file():
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=folder.parent))
        (tmp / f"{name}.xml").write_text(vessel, encoding="utf-8")
        (tmp / "scene.xml").write_text(scene, encoding="utf-8")
        try:
            os.rename(tmp, folder)  # atomic; another process may have won the race
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
    return folder / f"{name}.xml", folder / "scene.xml"
