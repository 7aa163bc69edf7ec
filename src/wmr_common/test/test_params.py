"""The parameter-file loader must give what rcl gives a node (checked against rclpy itself)."""
import textwrap

import pytest

from wmr_common.params import DOUBLE, DOUBLE_ARRAY, STRING, ConfigError, Param, load_parameter_files, validate


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


def rclpy_overrides(paths, node_name, namespace='/'):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    args = ['--ros-args']
    for path in paths:
        args += ['--params-file', path]
    context = Context()
    rclpy.init(args=args, context=context)
    try:
        node = Node(node_name, namespace=namespace, context=context)
        values = {k: p.value for k, p in node._parameter_overrides.items()}
        node.destroy_node()
        return values
    finally:
        rclpy.shutdown(context=context)


CASES = [
    ['/**:\n  ros__parameters:\n    a: 2.0\nplant:\n  ros__parameters:\n    a: 1.0\n'],
    ['plant:\n  ros__parameters:\n    a: 1.0\n/**:\n  ros__parameters:\n    a: 2.0\n'],
    ['/**:\n  ros__parameters:\n    a: 5.0\n    b: 6.0\n', 'plant:\n  ros__parameters:\n    a: 7.0\n'],
    ['plant:\n  ros__parameters:\n    a: 7.0\n', '/**:\n  ros__parameters:\n    a: 5.0\n    b: 6.0\n'],
    ['/**:\n  ros__parameters:\n    a: 2.0\nplant:\n  ros__parameters:\n    a: 1.0\n',
     '/**:\n  ros__parameters:\n    a: 5.0\n    n: {x: 1, y: [1.0, 2.0], e: []}\n'],
    ['other:\n  ros__parameters:\n    a: 9.0\n/plant:\n  ros__parameters:\n    s: hi\n'],
    # sections for a node in any namespace, and for one namespace
    ['/**:\n  ros__parameters:\n    a: 2.0\n/**/plant:\n  ros__parameters:\n    a: 1.0\n',
     'plant:\n  ros__parameters:\n    b: 3.0\n/robot1/plant:\n  ros__parameters:\n    c: 4.0\n'
     '/*/plant:\n  ros__parameters:\n    d: 5.0\n/**/other:\n  ros__parameters:\n    e: 6.0\n'],
]


@pytest.mark.parametrize('namespace', ['/', '/robot1', '/fleet/robot2'])
@pytest.mark.parametrize('texts', CASES)
def test_loader_matches_rcl_precedence(tmp_path, texts, namespace):
    paths = [write(tmp_path, f'p{i}.yaml', t) for i, t in enumerate(texts)]
    assert load_parameter_files(paths, 'plant', namespace) == rclpy_overrides(paths, 'plant', namespace)


def test_validate_refuses_unknown_wrong_type_and_range():
    schema = (Param('robot.d', DOUBLE, 0.01, 'offset', 'm', low=0.0, low_open=True),
              Param('name', STRING, 'x', 'a name', choices=('x', 'y')),
              Param('k', DOUBLE_ARRAY, [1.0, 1.0], 'gains', low=0.0, length=2))
    assert validate(schema, {'robot.d': 1}, 'n') == {'robot.d': 1.0, 'name': 'x', 'k': [1.0, 1.0]}
    with pytest.raises(ConfigError, match="'robot.dd'.*unknown"):
        validate(schema, {'robot.dd': 1.0}, 'n')
    with pytest.raises(ConfigError, match="'robot.d'.*> 0"):
        validate(schema, {'robot.d': 0.0}, 'n')
    with pytest.raises(ConfigError, match="'robot.d'.*type double"):
        validate(schema, {'robot.d': 'one'}, 'n')
    with pytest.raises(ConfigError, match="'name'.*one of"):
        validate(schema, {'name': 'z'}, 'n')
    with pytest.raises(ConfigError, match="'k'.*>= 0"):
        validate(schema, {'k': [1.0, -1.0]}, 'n')
    with pytest.raises(ConfigError, match="'k'.*2 elements"):
        validate(schema, {'k': [1.0]}, 'n')
    with pytest.raises(ConfigError, match='NaN'):
        validate(schema, {'robot.d': float('nan')}, 'n')


@pytest.mark.parametrize('content, reason', [
    (bytes(range(128, 256)), r'not a text file \(byte 0 is not UTF-8\)'),
    (b'plant:\n  ros__parameters:\n    kp: [1.0, 2.0\n',
     r"not valid YAML \(expected ',' or '\]', but got '<stream end>' at line 4, column 1\)"),
    (b'just words\n', 'a parameter file must map node names to sections'),
], ids=['binary', 'unclosed-list', 'a-string'])
def test_a_file_that_is_no_parameter_file_is_one_line_naming_it(tmp_path, content, reason):
    path = tmp_path / 'bad.yaml'
    path.write_bytes(content)
    with pytest.raises(ConfigError) as caught:
        load_parameter_files([str(path)], 'plant')
    message = str(caught.value)
    assert '\n' not in message and message.startswith(f'parameter file {path}: ')
    import re
    assert re.search(reason, message), message
