"""The URDF built from config/robot.yaml (wmr_common.urdf): its geometry against the values of
the file (read here with yaml), its joints named as /wheel_states names them, and the wheel
transforms against the rotation matrix about y written out by hand."""
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from wmr_common.params import SHARED_FILES, load_parameter_files, validate
from wmr_common.shared import SHARED, SHARED_NAMES, RobotParams
from wmr_common import urdf

ROOT = Path(__file__).resolve().parents[3]


def robot_from_config() -> RobotParams:
    files = [str(ROOT / 'config' / f) for f in SHARED_FILES]
    return RobotParams.from_values(validate(SHARED, load_parameter_files(files, 'plant'), 'plant',
                                            SHARED_NAMES))


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split()]


def test_the_geometry_is_that_of_config_robot_yaml():
    values = yaml.safe_load((ROOT / 'config' / 'robot.yaml').read_text())['/**']['ros__parameters']['robot']
    r, b, d = values['r'], values['b'], values['d']
    doc = ET.fromstring(urdf.robot_urdf(robot_from_config()))
    assert doc.tag == 'robot'
    links = {link.get('name'): link for link in doc.findall('link')}
    joints = {joint.get('name'): joint for joint in doc.findall('joint')}
    assert set(links) == {'base_link', 'right_wheel_link', 'left_wheel_link', 'com_link'}
    assert set(joints) == {'right_wheel_joint', 'left_wheel_joint', 'com_joint'}
    for name, side in (('right_wheel_joint', -1), ('left_wheel_joint', 1)):
        joint = joints[name]
        assert joint.get('type') == 'continuous'
        assert joint.find('parent').get('link') == 'base_link'
        child = joint.find('child').get('link')
        assert floats(joint.find('origin').get('xyz')) == [0.0, side * b, r]  # on the ground
        assert floats(joint.find('axis').get('xyz')) == [0.0, 1.0, 0.0]
        visual = links[child].find('visual')
        cylinder = visual.find('geometry/cylinder')
        assert float(cylinder.get('radius')) == r
        # the cylinder's axis (its z) turned onto y: roll of -pi/2
        roll, pitch, yaw = floats(visual.find('origin').get('rpy'))
        axis = np.array([[1, 0, 0], [0, math.cos(roll), -math.sin(roll)],
                         [0, math.sin(roll), math.cos(roll)]]) @ [0, 0, 1]
        assert (pitch, yaw) == (0.0, 0.0)
        np.testing.assert_allclose(np.abs(axis), [0, 1, 0], atol=1e-15)
    com = joints['com_joint']
    assert com.get('type') == 'fixed' and com.find('child').get('link') == 'com_link'
    assert floats(com.find('origin').get('xyz')) == [d, 0.0, 0.0]   # P_c, d ahead of P_o
    assert links['com_link'].find('visual/geometry/sphere') is not None
    # the chassis centred over P_c, between the wheels, clear of the ground
    chassis = links['base_link'].find('visual')
    x, y, z = floats(chassis.find('origin').get('xyz'))
    length, width, height = floats(chassis.find('geometry/box').get('size'))
    assert (x, y) == (d, 0.0)
    wheel_width = float(links['left_wheel_link'].find('visual/geometry/cylinder').get('length'))
    assert width / 2 + wheel_width / 2 == pytest.approx(b)
    assert z - height / 2 > 0


def test_a_robot_with_other_values_gets_other_geometry():
    robot = RobotParams(d=0.05, b=0.25, r=0.08)
    doc = ET.fromstring(urdf.robot_urdf(robot))
    joints = {j.get('name'): j for j in doc.findall('joint')}
    assert floats(joints['left_wheel_joint'].find('origin').get('xyz')) == [0.0, 0.25, 0.08]
    assert floats(joints['com_joint'].find('origin').get('xyz')) == [0.05, 0.0, 0.0]


def rotate(q, v):
    """v rotated by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    return 2 * u.dot(v) * u + (w * w - u.dot(u)) * np.asarray(v) + 2 * w * np.cross(u, v)


@pytest.mark.parametrize('angle', [0.0, 0.3, -1.2, 2.5, 7.0])
def test_the_wheel_transforms_turn_about_y_and_a_positive_angle_rolls_forward(angle):
    robot = robot_from_config()
    transforms = urdf.wheel_transforms(robot, angle, -angle)
    assert [(p, c) for p, c, _, _ in transforms] == [('base_link', 'right_wheel_link'),
                                                     ('base_link', 'left_wheel_link')]
    (_, _, t_right, q_right), (_, _, t_left, q_left) = transforms
    assert t_right == (0.0, -robot.b, robot.r) and t_left == (0.0, robot.b, robot.r)
    # R_y(a) = [[cos a, 0, sin a], [0, 1, 0], [-sin a, 0, cos a]]
    c, s = math.cos(angle), math.sin(angle)
    np.testing.assert_allclose(rotate(q_right, [1, 0, 0]), [c, 0, -s], atol=1e-12)
    np.testing.assert_allclose(rotate(q_right, [0, 1, 0]), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rotate(q_left, [1, 0, 0]), [c, 0, s], atol=1e-12)
    # the point touching the ground moves backward relative to the centre: the wheel rolls forward
    small = urdf.wheel_rotation(1e-3)
    assert rotate(small, [0, 0, -robot.r])[0] < 0
