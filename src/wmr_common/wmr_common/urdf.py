"""The robot's URDF, built from its physical data (``config/robot.yaml``, :class:`RobotParams`),
and the wheel links' transforms at given wheel angles (no rclpy).

Frames (REP 103/105, as ``conventions``): ``base_link`` sits at the axle midpoint P_o on the
ground, x forward, y to the left, z up. The links:

- ``base_link``: the chassis, a box centred over P_c (a uniform box's centre of mass is its
  centre), :data:`CHASSIS_LENGTH_PER_B` * b long, as wide as the space between the wheels, r high,
  its underside r/2 above the ground;
- ``right_wheel_link`` / ``left_wheel_link``: cylinders of radius r and width
  :data:`WHEEL_WIDTH_PER_R` * r, centred at (0, -b, r) / (0, +b, r): on the ground; joints
  ``right_wheel_joint`` / ``left_wheel_joint`` (the names of /wheel_states), continuous about +y,
  so a positive angle rolls the wheel forward (v = r (omega_r + omega_l) / 2, the plant's model);
- ``com_link``: the centre of mass P_c, d ahead of P_o (fixed joint ``com_joint``), drawn as a
  small sphere on top of the chassis.

Only r, b and d come from the robot's data; the chassis and wheel proportions are drawing
choices (the paper gives none), named here. The URDF carries no ``<inertial>``: the paper gives
M_c and J_c but not the other moments a URDF inertia needs.
"""
from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from .conventions import BASE_FRAME, LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT
from .shared import RobotParams

ROBOT_NAME = 'wmr'
RIGHT_WHEEL_LINK = 'right_wheel_link'
LEFT_WHEEL_LINK = 'left_wheel_link'
COM_LINK = 'com_link'
COM_JOINT = 'com_joint'
WHEEL_LINKS = {RIGHT_WHEEL_JOINT: RIGHT_WHEEL_LINK, LEFT_WHEEL_JOINT: LEFT_WHEEL_LINK}
# Drawing choices (not in the paper): proportions of the chassis and the wheels.
CHASSIS_LENGTH_PER_B = 2.0      # chassis length / b
WHEEL_WIDTH_PER_R = 0.5         # wheel width / r
MARKER_RADIUS_PER_R = 0.25      # radius of the P_c marker / r


def wheel_origin(robot: RobotParams, joint: str) -> tuple[float, float, float]:
    """The centre of a wheel in ``base_link`` [m]: (0, -b, r) for the right, (0, +b, r) for the
    left wheel."""
    side = {RIGHT_WHEEL_JOINT: -1.0, LEFT_WHEEL_JOINT: 1.0}[joint]
    return 0.0, side * robot.b, robot.r


def wheel_rotation(angle: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a wheel turned by ``angle`` [rad] about its axis (+y)."""
    return 0.0, math.sin(0.5 * angle), 0.0, math.cos(0.5 * angle)


def wheel_transforms(robot: RobotParams, right: float, left: float):
    """``[(parent, child, translation, rotation), ...]``: base_link -> each wheel link at the wheel
    angles ``right`` and ``left`` [rad] (the positions of /wheel_states)."""
    return [(BASE_FRAME, WHEEL_LINKS[joint], wheel_origin(robot, joint), wheel_rotation(angle))
            for joint, angle in ((RIGHT_WHEEL_JOINT, right), (LEFT_WHEEL_JOINT, left))]


def _xyz(values) -> str:
    return ' '.join(repr(float(v)) for v in values)


def robot_urdf(robot: RobotParams) -> str:
    """The URDF (an XML document) of ``robot``; see the module's docstring for its links."""
    r, b, d = robot.r, robot.b, robot.d
    wheel_width = WHEEL_WIDTH_PER_R * r
    chassis = (CHASSIS_LENGTH_PER_B * b, 2.0 * b - wheel_width, r)
    chassis_top = 1.5 * r
    marker = MARKER_RADIUS_PER_R * r

    def material(name, rgba):
        return f'<material name="{name}"><color rgba="{rgba}"/></material>'

    lines = [
        '<?xml version="1.0"?>',
        f'<!-- {ROBOT_NAME}: built by wmr_common.urdf from config/robot.yaml '
        f'(r = {r!r} m, b = {b!r} m, d = {d!r} m) -->',
        f'<robot name={quoteattr(ROBOT_NAME)}>',
        f'  <link name="{BASE_FRAME}">',
        '    <visual>',
        f'      <origin xyz="{_xyz((d, 0.0, r))}" rpy="0 0 0"/>',
        f'      <geometry><box size="{_xyz(chassis)}"/></geometry>',
        f'      {material("chassis", "0.2 0.4 0.8 0.8")}',
        '    </visual>',
        '  </link>',
    ]
    for joint in (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT):
        link = WHEEL_LINKS[joint]
        lines += [
            f'  <link name="{link}">',
            '    <visual>',
            # a URDF cylinder's axis is its z: turned onto the wheel's axis, y
            f'      <origin xyz="0 0 0" rpy="{_xyz((-0.5 * math.pi, 0.0, 0.0))}"/>',
            f'      <geometry><cylinder radius="{r!r}" length="{wheel_width!r}"/></geometry>',
            f'      {material("wheel", "0.1 0.1 0.1 1")}',
            '    </visual>',
            '  </link>',
            f'  <joint name="{joint}" type="continuous">',
            f'    <parent link="{BASE_FRAME}"/>',
            f'    <child link="{link}"/>',
            f'    <origin xyz="{_xyz(wheel_origin(robot, joint))}" rpy="0 0 0"/>',
            '    <axis xyz="0 1 0"/>',
            '  </joint>',
        ]
    lines += [
        f'  <link name="{COM_LINK}">',
        '    <visual>',
        f'      <origin xyz="{_xyz((0.0, 0.0, chassis_top + marker))}" rpy="0 0 0"/>',
        f'      <geometry><sphere radius="{marker!r}"/></geometry>',
        f'      {material("centre_of_mass", "0.9 0.1 0.1 1")}',
        '    </visual>',
        '  </link>',
        f'  <joint name="{COM_JOINT}" type="fixed">',
        f'    <parent link="{BASE_FRAME}"/>',
        f'    <child link="{COM_LINK}"/>',
        f'    <origin xyz="{_xyz((d, 0.0, 0.0))}" rpy="0 0 0"/>',
        '  </joint>',
        '</robot>',
    ]
    return '\n'.join(lines) + '\n'
