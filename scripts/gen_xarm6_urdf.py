#!/usr/bin/env python3
"""Writes assets/robots/xarm6/xarm6.urdf: the UFACTORY xArm 6 with an xArm-Gripper-like parallel gripper.

Kinematics, joint limits, masses and centres of mass are the facts in shared/reference/xarm6-kinematics.md
(the twists keep the literal 1.5708 rad of UFACTORY's description, which the reference FK was made with).
The link geometry is the project's own: cylinders sized like the real links. Inertias are derived
from that geometry: each link's primitives (solid, uniform density) give an inertia tensor about their
common centroid, scaled to the link's mass and placed at the published centre of mass. (The published
tensors of link2 and link3 are not physical, see the facts file.)

Run from the repository root: python3 scripts/gen_xarm6_urdf.py. Standard library only.
"""
import math

# ---------------------------------------------------------------- geometry helpers


def rpy_for_z_to(d):
    """Roll-pitch-yaw (URDF, R = Rz(y) Ry(p) Rx(r)) of a rotation that takes +z to the direction d."""
    x, y, z = d
    n = math.sqrt(x * x + y * y + z * z)
    pitch = math.acos(max(-1.0, min(1.0, z / n)))
    yaw = math.atan2(y, x) if (abs(x) + abs(y)) > 1e-12 else 0.0
    return (0.0, pitch, yaw)


def rot_rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]


def cyl(radius, length, xyz=(0, 0, 0), rpy=(0, 0, 0)):
    return {"type": "cylinder", "radius": radius, "length": length, "xyz": xyz, "rpy": rpy}


def box(size, xyz=(0, 0, 0), rpy=(0, 0, 0)):
    return {"type": "box", "size": size, "xyz": xyz, "rpy": rpy}


def bone(a, b, radius):
    """A cylinder from point a to point b."""
    d = [b[k] - a[k] for k in range(3)]
    mid = tuple((a[k] + b[k]) / 2 for k in range(3))
    return cyl(radius, math.sqrt(sum(v * v for v in d)), mid, rpy_for_z_to(d))


def volume(p):
    if p["type"] == "cylinder":
        return math.pi * p["radius"] ** 2 * p["length"]
    sx, sy, sz = p["size"]
    return sx * sy * sz


def local_inertia(p, m):
    """Principal inertia (diagonal) of a primitive about its own centre, mass m."""
    if p["type"] == "cylinder":
        r, h = p["radius"], p["length"]
        ixx = m * (3 * r * r + h * h) / 12
        return [ixx, ixx, m * r * r / 2]
    sx, sy, sz = p["size"]
    return [m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12, m * (sx * sx + sy * sy) / 12]


def compound_inertia(parts, mass):
    """Inertia tensor of the primitives (uniform density, total `mass`) about their common centroid."""
    vols = [volume(p) for p in parts]
    total = sum(vols)
    masses = [mass * v / total for v in vols]
    c = [sum(m * p["xyz"][k] for m, p in zip(masses, parts)) / mass for k in range(3)]
    inertia = [[0.0] * 3 for _ in range(3)]
    for m, p in zip(masses, parts):
        R = rot_rpy(*p["rpy"])
        d = local_inertia(p, m)
        # R diag(d) R^T
        for i in range(3):
            for j in range(3):
                inertia[i][j] += sum(R[i][k] * d[k] * R[j][k] for k in range(3))
        r = [p["xyz"][k] - c[k] for k in range(3)]
        rr = sum(v * v for v in r)
        for i in range(3):
            for j in range(3):
                inertia[i][j] += m * ((rr if i == j else 0.0) - r[i] * r[j])
    return inertia


def check_physical(name, I):
    ev = [I[0][0], I[1][1], I[2][2]]
    assert ev[0] + ev[1] >= ev[2] and ev[1] + ev[2] >= ev[0] and ev[0] + ev[2] >= ev[1], name


# ---------------------------------------------------------------- the arm

TWIST = 1.5708  # UFACTORY's literal

JOINTS = [  # name, parent, child, xyz, rpy, lower, upper, velocity, effort
    ("joint1", "link_base", "link1", (0, 0, 0.267), (0, 0, 0), -6.28319, 6.28319, 3.14, 50),
    ("joint2", "link1", "link2", (0, 0, 0), (-TWIST, 0, 0), -2.059, 2.0944, 3.14, 50),
    ("joint3", "link2", "link3", (0.0535, -0.2845, 0), (0, 0, 0), -3.927, 0.19198, 3.14, 32),
    ("joint4", "link3", "link4", (0.0775, 0.3425, 0), (-TWIST, 0, 0), -6.28319, 6.28319, 3.14, 32),
    ("joint5", "link4", "link5", (0, 0, 0), (TWIST, 0, 0), -1.69297, 3.14159, 3.14, 32),
    ("joint6", "link5", "link6", (0.076, 0.097, 0), (-TWIST, 0, 0), -6.28319, 6.28319, 3.14, 20),
]

MASS = {"link_base": 2.7, "link1": 2.16, "link2": 1.71, "link3": 1.384, "link4": 1.115, "link5": 1.275,
        "link6": 0.1096}
COM = {"link_base": (0, 0, 0.09103), "link1": (-0.002, 0.02692, -0.01332), "link2": (0.03531, -0.21398, 0.03386),
       "link3": (0.06781, 0.10749, 0.01457), "link4": (-0.00021, 0.02578, -0.02538),
       "link5": (0.05428, 0.01781, 0.00543), "link6": (0, 0.00064, -0.00952)}

# Link geometry in each link's frame. Joint housings are cylinders along the joint axis (local z);
# bones join a link's joint to the next joint's origin.
GEOMETRY = {
    "link_base": [cyl(0.065, 0.2, (0, 0, 0.1))],
    "link1": [cyl(0.055, 0.075, (0, 0, -0.0375)), cyl(0.055, 0.13, (0, 0, 0), (TWIST, 0, 0))],
    "link2": [bone((0.0, -0.04, 0.0), (0.0535, -0.2845, 0.0), 0.042), cyl(0.05, 0.11, (0.0535, -0.2845, 0.0))],
    "link3": [bone((0.0, 0.03, 0.0), (0.0775, 0.30, 0.0), 0.037), cyl(0.042, 0.09, (0.0775, 0.3425, 0.0),
                                                                       (TWIST, 0, 0))],
    "link4": [cyl(0.042, 0.1, (0, 0, 0), (TWIST, 0, 0))],
    "link5": [bone((0.0, 0.0, 0.0), (0.076, 0.06, 0.0), 0.036), cyl(0.04, 0.08, (0.076, 0.097, 0.0),
                                                                    (TWIST, 0, 0))],
    "link6": [cyl(0.038, 0.02, (0, 0, -0.01))],
}

# ---------------------------------------------------------------- the gripper (xArm Gripper-like)

TCP_OFFSET = 0.172      # TCP beyond the flange along its z axis (m)
STROKE = 0.085          # full opening (m); each finger moves half of it
PAD_LEN = 0.05          # finger pad length along z (m)
PAD_TIP = TCP_OFFSET + 0.02
GRIPPER_MASS = 0.8
FINGER_MASS = 0.06
GRIPPER_GEOMETRY = [cyl(0.04, 0.03, (0, 0, 0.015)), box((0.06, 0.13, 0.09), (0, 0, 0.075))]
FINGER_GEOMETRY = [box((0.02, 0.012, PAD_TIP - 0.12), (0, 0.006, (0.12 + PAD_TIP) / 2))]


def f(v):
    return " ".join("%.9g" % x for x in v)


def geometry_xml(p):
    if p["type"] == "cylinder":
        return '<cylinder radius="%.9g" length="%.9g"/>' % (p["radius"], p["length"])
    return '<box size="%s"/>' % f(p["size"])


def link_xml(name, parts, mass, com, colour):
    I = compound_inertia(parts, mass)
    check_physical(name, I)
    out = ['  <link name="%s">' % name,
           '    <inertial>',
           '      <origin xyz="%s" rpy="0 0 0"/>' % f(com),
           '      <mass value="%.9g"/>' % mass,
           '      <inertia ixx="%.6e" ixy="%.6e" ixz="%.6e" iyy="%.6e" iyz="%.6e" izz="%.6e"/>'
           % (I[0][0], I[0][1], I[0][2], I[1][1], I[1][2], I[2][2]),
           '    </inertial>']
    for kind in ("visual", "collision"):
        for p in parts:
            out += ['    <%s>' % kind,
                    '      <origin xyz="%s" rpy="%s"/>' % (f(p["xyz"]), f(p["rpy"])),
                    '      <geometry>%s</geometry>' % geometry_xml(p)]
            if kind == "visual":
                out.append('      <material name="%s"/>' % colour)
            out.append('    </%s>' % kind)
    out.append('  </link>')
    return out


def main():
    xml = ['<?xml version="1.0"?>',
           '<!-- Generated by scripts/gen_xarm6_urdf.py; edit that script, not this file.',
           '     UFACTORY xArm 6 kinematics, limits, masses and centres of mass (see the script), the',
           '     project\'s own cylinder geometry, and inertias derived from that geometry (uniform solids',
           '     scaled to the published mass, about the published centre of mass), because the published',
           '     tensors of link2 and link3 violate the triangle inequality. Gripper: an xArm-Gripper-like',
           '     parallel gripper, 85 mm stroke, left finger actuated, right finger mimics it; `tcp` sits',
           '     0.172 m beyond the flange. -->',
           '<robot name="xarm6">',
           '  <material name="white"><color rgba="0.88 0.88 0.86 1"/></material>',
           '  <material name="grey"><color rgba="0.35 0.36 0.38 1"/></material>',
           '  <material name="black"><color rgba="0.08 0.08 0.09 1"/></material>']
    for name in ["link_base", "link1", "link2", "link3", "link4", "link5", "link6"]:
        xml += link_xml(name, GEOMETRY[name], MASS[name], COM[name], "grey" if name == "link6" else "white")
    for (name, parent, child, xyz, rpy, lo, hi, vel, eff) in JOINTS:
        xml += ['  <joint name="%s" type="revolute">' % name,
                '    <parent link="%s"/>' % parent, '    <child link="%s"/>' % child,
                '    <origin xyz="%s" rpy="%s"/>' % (f(xyz), f(rpy)),
                '    <axis xyz="0 0 1"/>',
                '    <limit lower="%.9g" upper="%.9g" velocity="%.9g" effort="%.9g"/>' % (lo, hi, vel, eff),
                '  </joint>']
    gcom = (0, 0, 0.06)
    xml += link_xml("gripper_base", GRIPPER_GEOMETRY, GRIPPER_MASS, gcom, "black")
    xml += ['  <joint name="gripper_fix" type="fixed">', '    <parent link="link6"/>',
            '    <child link="gripper_base"/>', '    <origin xyz="0 0 0" rpy="0 0 0"/>', '  </joint>']
    for side, sign in (("left", 1), ("right", -1)):
        parts = [dict(p, xyz=(p["xyz"][0], sign * p["xyz"][1], p["xyz"][2])) for p in FINGER_GEOMETRY]
        xml += link_xml("%s_finger" % side, parts, FINGER_MASS, (0, sign * 0.006, (0.12 + PAD_TIP) / 2), "grey")
        xml += ['  <joint name="%s_finger_joint" type="prismatic">' % side,
                '    <parent link="gripper_base"/>', '    <child link="%s_finger"/>' % side,
                '    <origin xyz="0 0 0" rpy="0 0 0"/>', '    <axis xyz="0 %d 0"/>' % sign,
                '    <limit lower="0" upper="%.9g" velocity="0.1" effort="50"/>' % (STROKE / 2)]
        if side == "right":
            xml.append('    <mimic joint="left_finger_joint" multiplier="1" offset="0"/>')
        xml.append('  </joint>')
    xml += ['  <link name="tcp"/>', '  <joint name="tcp_joint" type="fixed">', '    <parent link="gripper_base"/>',
            '    <child link="tcp"/>', '    <origin xyz="0 0 %.9g" rpy="0 0 0"/>' % TCP_OFFSET, '  </joint>',
            '</robot>']
    with open("assets/robots/xarm6/xarm6.urdf", "w") as fh:
        fh.write("\n".join(xml) + "\n")


main()
