"""Generate the UR10 + parallel-jaw gripper URDF from the published DH parameters."""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

# Universal Robots' published UR10 (CB3) parameters, standard DH convention.
DH_D = (0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922)
DH_A = (0.0, -0.612, -0.5723, 0.0, 0.0, 0.0)
DH_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
LINK_MASSES = (7.1, 12.7, 4.27, 2.0, 2.0, 0.365)
JOINT_SPEED = tuple(math.radians(v) for v in (120, 120, 180, 180, 180, 180))
JOINT_EFFORT = (330.0, 330.0, 150.0, 56.0, 56.0, 56.0)
JOINT_LIMIT = 2 * math.pi
JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")


@dataclass(frozen=True)
class GripperGeometry:
    """Sizes of our own parallel-jaw gripper, in the flange frame (z points out of the flange)."""

    palm: tuple[float, float, float] = (0.04, 0.13, 0.03)
    """Palm box size (x, y, z); it starts at the flange."""
    finger: tuple[float, float, float] = (0.022, 0.012, 0.05)
    """Finger box size (x: width, y: thickness along the closing axis, z: length)."""
    tcp: float = 0.09
    """Distance from the flange to the tool centre point (the middle of the finger pads)."""
    max_opening: float = 0.045
    """Largest finger travel from the centre line (each finger), metres."""
    finger_mass: float = 0.05
    palm_mass: float = 0.4

    @property
    def finger_centre_z(self) -> float:
        """Finger centre along flange z: the pads end 1.5 cm past the TCP."""
        return self.tcp + 0.015 - self.finger[2] / 2


GRIPPER = GripperGeometry()


def _inertia(mass: float, length: float, radius: float = 0.05, axis: str = "z") -> str:
    # Solid cylinder: enough for a position-controlled arm; exact values do not matter.
    i_axial = 0.5 * mass * radius**2
    i_perp = mass * (3 * radius**2 + length**2) / 12
    ix, iy, iz = {"x": (i_axial, i_perp, i_perp), "y": (i_perp, i_axial, i_perp),
                  "z": (i_perp, i_perp, i_axial)}[axis]
    return f'<inertia ixx="{ix:.6g}" iyy="{iy:.6g}" izz="{iz:.6g}" ixy="0" ixz="0" iyz="0"/>'


def _link(name: str, mass: float, com: tuple[float, float, float], length: float, axis: str,
          visual: str = "", collision: str = "") -> str:
    return (
        f'<link name="{name}"><inertial><origin xyz="{com[0]:.6g} {com[1]:.6g} {com[2]:.6g}"/>'
        f'<mass value="{mass:.6g}"/>{_inertia(mass, length, axis=axis)}</inertial>'
        f"{visual}{collision}</link>"
    )


def _cylinder_visual(length: float, radius: float, axis: str, color: str,
                     centre: tuple[float, float, float]) -> str:
    if length < 1e-6:
        return ""
    rpy = {"x": "0 1.5708 0", "z": "0 0 0"}[axis]
    return (
        f'<visual><origin xyz="{centre[0]:.6g} {centre[1]:.6g} {centre[2]:.6g}" rpy="{rpy}"/>'
        f'<geometry><cylinder length="{length:.6g}" radius="{radius}"/></geometry>'
        f'<material name="{color}"><color rgba="{_RGBA[color]}"/></material></visual>'
    )


_RGBA = {"arm": "0.75 0.78 0.82 1", "joint": "0.2 0.35 0.6 1", "grip": "0.25 0.25 0.25 1"}


def _box(size: tuple[float, float, float], xyz: tuple[float, float, float], color: str,
         collide: bool) -> str:
    s = f"{size[0]:.6g} {size[1]:.6g} {size[2]:.6g}"
    o = f'<origin xyz="{xyz[0]:.6g} {xyz[1]:.6g} {xyz[2]:.6g}"/>'
    vis = (f"<visual>{o}<geometry><box size=\"{s}\"/></geometry><material name=\"{color}\">"
           f'<color rgba="{_RGBA[color]}"/></material></visual>')
    col = f"<collision>{o}<geometry><box size=\"{s}\"/></geometry></collision>" if collide else ""
    return vis + col


def ur10_urdf(gripper: GripperGeometry = GRIPPER) -> str:
    """The URDF text: six revolute joints from the DH table, then palm, two fingers and a TCP link.

    Joint i rotates about z of DH frame i-1; the constant part of DH row i (Tz(d) Tx(a)
    Rx(alpha)) becomes the origin of joint i+1. Arm links carry mass and visuals only: only
    the gripper collides, which keeps the simulation cheap.
    """
    parts = ['<?xml version="1.0"?>', '<robot name="ur10_llmscaffold">']
    parts.append(_link("base_link", 4.0, (0, 0, 0.04), 0.08, "z",
                       _cylinder_visual(0.08, 0.075, "z", "joint", (0, 0, 0.04))))
    parent = "base_link"
    origin = ((0.0, 0.0, 0.0), 0.0)
    for i in range(6):
        d, a, alpha = DH_D[i], DH_A[i], DH_ALPHA[i]
        name = f"link{i + 1}"
        # Link i+1's geometry runs from its frame to the next joint: along z by d, then x by a.
        if abs(a) > 0:
            com, length, axis = (a / 2, 0.0, d), abs(a), "x"
            vis = _cylinder_visual(abs(a), 0.05 if i == 1 else 0.04, "x", "arm", com)
        else:
            com, length, axis = (0.0, 0.0, d / 2), max(d, 0.05), "z"
            vis = _cylinder_visual(d, 0.055 if i < 3 else 0.045, "z", "joint", com)
        parts.append(_link(name, LINK_MASSES[i], com, length, axis, vis))
        (ox, oy, oz), roll = origin
        parts.append(
            f'<joint name="{JOINT_NAMES[i]}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{name}"/><origin xyz="{ox:.6g} {oy:.6g} {oz:.6g}" rpy="{roll:.6g} 0 0"/>'
            f'<axis xyz="0 0 1"/><limit lower="{-JOINT_LIMIT:.6g}" upper="{JOINT_LIMIT:.6g}" '
            f'effort="{JOINT_EFFORT[i]}" velocity="{JOINT_SPEED[i]:.6g}"/></joint>'
        )
        parent, origin = name, ((a, 0.0, d), alpha)
    g = gripper
    (ox, oy, oz), _ = origin
    parts.append(_link("palm", g.palm_mass, (0, 0, g.palm[2] / 2), g.palm[2], "z",
                       _box(g.palm, (0, 0, g.palm[2] / 2), "grip", collide=True)))
    parts.append(
        f'<joint name="flange" type="fixed"><parent link="link6"/><child link="palm"/>'
        f'<origin xyz="{ox:.6g} {oy:.6g} {oz:.6g}"/></joint>'
    )
    half_t = g.finger[1] / 2
    for side, sign in (("left", 1), ("right", -1)):
        parts.append(_link(f"finger_{side}", g.finger_mass, (0, sign * half_t, g.finger_centre_z),
                           g.finger[2], "z",
                           _box(g.finger, (0, sign * half_t, g.finger_centre_z), "grip", True)))
        parts.append(
            f'<joint name="finger_{side}_joint" type="prismatic"><parent link="palm"/>'
            f'<child link="finger_{side}"/><origin xyz="0 0 0"/><axis xyz="0 {sign} 0"/>'
            f'<limit lower="0" upper="{g.max_opening}" effort="60" velocity="0.3"/></joint>'
        )
    parts.append('<link name="tcp"><inertial><mass value="0.001"/>'
                 '<inertia ixx="1e-7" iyy="1e-7" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>')
    parts.append(f'<joint name="tcp_joint" type="fixed"><parent link="palm"/><child link="tcp"/>'
                 f'<origin xyz="0 0 {g.tcp}"/></joint>')
    parts.append("</robot>")
    return "\n".join(parts)


def ur10_urdf_path(gripper: GripperGeometry = GRIPPER) -> str:
    """Write the URDF once into a cache directory (keyed by its content) and return its path."""
    text = ur10_urdf(gripper)
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    base = Path(os.environ.get("LLMSCAFFOLD_CACHE", Path(tempfile.gettempdir()) / "llmscaffold-urdf"))
    path = base / f"ur10_{digest}.urdf"
    if not path.exists():
        base.mkdir(parents=True, exist_ok=True)
        # Write then rename, so a concurrent reader never sees a half-written file.
        fd, tmp = tempfile.mkstemp(dir=base, suffix=".urdf")
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    return str(path)
