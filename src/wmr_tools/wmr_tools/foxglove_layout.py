"""The Foxglove layout of the graph, ``docs/foxglove/wmr_layout.json``, built from the
configuration with the Foxglove SDK's layout types (``foxglove.layouts``), so that it follows the
limits of ``config/robot.yaml`` and the modes of every ``config/supervisor_<NAME>.yaml``.

    python -m wmr_tools.foxglove_layout [--config DIR] [--out FILE]   # default: the docs file
    python -m wmr_tools.foxglove_layout --check                       # exit 1 if it is stale

The layout reads only what both the live view and a bag carry (the graph in the root namespace):

- 3D: ``/reference_path`` (nav_msgs/Path) and ``/odom`` (the pose of P_o as an arrow) in the
  ``odom`` frame, and the robot: a URDF layer reading ``/robot_description`` (published latched
  by the plant, so a bag holds it), its wheel joints turned by the positions of
  ``/wheel_states`` (the layer's joint-states mode: the same live and from a bag), placed by
  ``odom -> base_link`` from ``/studio_script/wmr_tf`` (a script turning ``/odom`` into a
  ``foxglove.FrameTransforms``: a bag holds no ``/tf``) and, live, the live view's ``/tf``;
- x-y plot: P_o (``/odom``) against the reference path;
- state transitions: the active mode (``/supervisor/state``, the status message);
- plots: v against +-max_speed, v omega against +-max_lateral_accel, d omega/dt against
  +-max_angular_accel, every V_i on a log scale (log10 V_i: the SDK's plot settings have no
  logarithmic axis), the wheel torques (``/wheel_states`` efforts).

Three user scripts, run by Foxglove itself, turn messages into what the panels read:
``/studio_script/wmr_motion`` (from ``/odom``: v, omega, v omega, d omega/dt between two
messages, and the limits), ``/studio_script/wmr_supervisor`` (the V_i of ``/supervisor/state``,
whose values are strings, as numbers, and their log10, floored at :data:`LOG_FLOOR`) and
``/studio_script/wmr_tf`` (the pose of ``/odom`` as a transform).
"""
from __future__ import annotations

import argparse
import json
import os
import sys

from wmr_common.params import SHARED_FILES, ConfigError, default_config_dir, load_parameter_files, validate
from wmr_common.shared import SHARED, SHARED_NAMES, Limits

DEFAULT_OUT = os.path.join('docs', 'foxglove', 'wmr_layout.json')
MOTION_TOPIC = '/studio_script/wmr_motion'
SUPERVISOR_TOPIC = '/studio_script/wmr_supervisor'
TF_SCRIPT_TOPIC = '/studio_script/wmr_tf'
ROBOT_DESCRIPTION = '/robot_description'
WHEEL_STATES = '/wheel_states'
LOG_FLOOR = 1e-12   # V_i below it (0 at the goal) plot at log10 = -12

MOTION_SCRIPT = '''// The motion of P_o from /odom as numbers, with the limits of config/robot.yaml
// (written by python -m wmr_tools.foxglove_layout).
import {{ Input }} from "./types";

export const inputs = ["/odom"];
export const output = "{topic}";

type Output = {{
  v: number; omega: number; lateral_accel: number; angular_accel: number;
  max_speed: number; min_speed: number;
  max_lateral_accel: number; min_lateral_accel: number;
  max_angular_accel: number; min_angular_accel: number;
}};

let previous: {{ t: number; omega: number }} | undefined;

export default function script(event: Input<"/odom">): Output {{
  const m = event.message;
  const t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9;
  const v = m.twist.twist.linear.x;
  const omega = m.twist.twist.angular.z;
  let angular_accel = 0;
  if (previous !== undefined && t > previous.t) {{
    angular_accel = (omega - previous.omega) / (t - previous.t);
  }}
  previous = {{ t, omega }};
  return {{
    v, omega, lateral_accel: v * omega, angular_accel,
    max_speed: {max_speed!r}, min_speed: -{max_speed!r},
    max_lateral_accel: {max_lateral_accel!r}, min_lateral_accel: -{max_lateral_accel!r},
    max_angular_accel: {max_angular_accel!r}, min_angular_accel: -{max_angular_accel!r},
  }};
}}
'''

SUPERVISOR_SCRIPT = '''// The supervisor's state (/supervisor/state, a diagnostic_msgs/DiagnosticArray whose values are
// strings) as numbers: V.<mode> for every mode, and whether the reference is held.
import {{ Input }} from "./types";

export const inputs = ["/supervisor/state"];
export const output = "{topic}";

type Output = {{ mode: string; reference_held: number; {fields} }};

export default function script(event: Input<"/supervisor/state">): Output {{
  const status = event.message.status[0];
  const out: Record<string, number | string> = {{ mode: status ? status.message : "", reference_held: 0 }};
  for (const kv of status ? status.values : []) {{
    if (kv.key.startsWith("V.")) {{
      const v = Number(kv.value);
      out["V_" + kv.key.slice(2)] = v;
      out["log10_V_" + kv.key.slice(2)] = Math.log10(Math.max(v, {floor!r}));
    }} else if (kv.key === "reference_held") {{
      out.reference_held = kv.value === "true" ? 1 : 0;
    }}
  }}
  return out as Output;
}}
'''


TF_SCRIPT = '''// The robot's pose from /odom as a transform odom -> base_link, so that the 3D panel places the
// robot's URDF (/robot_description) from a bag too, which holds no /tf
// (written by python -m wmr_tools.foxglove_layout).
import {{ Input }} from "./types";
import {{ FrameTransforms }} from "@foxglove/schemas";

export const inputs = ["/odom"];
export const output = "{topic}";

export default function script(event: Input<"/odom">): FrameTransforms {{
  const m = event.message;
  const p = m.pose.pose.position;
  const q = m.pose.pose.orientation;
  return {{
    transforms: [{{
      timestamp: {{ sec: m.header.stamp.sec, nsec: m.header.stamp.nanosec }},
      parent_frame_id: m.header.frame_id,
      child_frame_id: m.child_frame_id,
      translation: {{ x: p.x, y: p.y, z: p.z }},
      rotation: {{ x: q.x, y: q.y, z: q.z, w: q.w }},
    }}],
  }};
}}
'''


def limits_of(config_dir: str) -> Limits:
    files = [os.path.join(config_dir, f) for f in SHARED_FILES]
    return Limits.from_values(validate(SHARED, load_parameter_files(files, 'live_view'),
                                       'live_view', SHARED_NAMES))


def mode_names(config_dir: str) -> list[str]:
    """The modes of every scheme of ``config_dir``, in order of first appearance."""
    from wmr_supervisor.schemes import scheme_file, scheme_names
    names: list[str] = []
    for scheme in scheme_names(config_dir):
        raw = load_parameter_files([scheme_file(scheme, config_dir)], 'supervisor')
        names += [m for m in raw.get('automaton.modes', []) if m not in names]
    return names


def build_layout(limits: Limits, modes: list[str]):
    """The layout (a ``foxglove.layouts.Layout``)."""
    import foxglove.layouts as fl

    def plot(title, series, y_label, **kwargs):
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=value, label=label, **style) for value, label, style in series],
            y_axis_label=y_label, show_legend=True, legend_display='top', **kwargs))

    limit = {'color': '#d62728', 'line_style': 'dashed', 'line_size': 1.0}
    three_d = fl.ThreeDeePanel(title='path and robot (odom frame)', config=fl.ThreeDeeConfig(
        follow_tf='odom', follow_mode='follow-none',
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=25.0, phi=0.0,
                                            theta_offset=0.0, target=(6.0, 6.0, 0.0)),
        topics={
            '/reference_path': fl.BaseRendererPosesTopicSettings(visible=True, type='line',
                                                                 line_width=0.03),
            '/odom': fl.BaseRendererPoseTopicSettings(visible=True, type='arrow',
                                                      arrow_scale=(0.5, 0.1, 0.1)),
        },
        layers={
            'robot': fl.BaseRendererUrdfLayerSettings(
                layer_id='foxglove.Urdf', instance_id='robot', label='robot (URDF)', visible=True,
                source_type='topic', topic=ROBOT_DESCRIPTION, control_mode='jointStates',
                joint_states_topic=WHEEL_STATES, display_mode='visual', show_axis=False),
        }))
    xy = fl.PlotPanel(title='P_o (x, y) against the reference path', config=fl.PlotConfig(
        x_axis_val='custom', x_axis_label='x [m]', y_axis_label='y [m]', show_legend=True,
        legend_display='top',
        paths=[fl.PlotSeries(value='/reference_path.poses[:].pose.position.y',
                             x_value_path='/reference_path.poses[:].pose.position.x',
                             label='reference', color='#000000', line_style='dashed'),
               fl.PlotSeries(value='/odom.pose.pose.position.y',
                             x_value_path='/odom.pose.pose.position.x', label='P_o',
                             color='#1f77b4')]))
    mode = fl.StateTransitionsPanel(title='active mode', config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value='/supervisor/state.status[0].message',
                                         label='mode')]))
    speed = plot('forward speed v against its limit', [
        (f'{MOTION_TOPIC}.v', 'v', {'color': '#1f77b4'}),
        (f'{MOTION_TOPIC}.max_speed', f'+max_speed ({limits.max_speed:g} m/s)', limit),
        (f'{MOTION_TOPIC}.min_speed', '-max_speed', limit)], 'v [m/s]')
    accelerations = plot('accelerations against their limits', [
        (f'{MOTION_TOPIC}.lateral_accel', 'v omega [m/s²]', {'color': '#1f77b4'}),
        (f'{MOTION_TOPIC}.max_lateral_accel', f'±max_lateral_accel ({limits.max_lateral_accel:g})',
         limit),
        (f'{MOTION_TOPIC}.min_lateral_accel', '', limit),
        (f'{MOTION_TOPIC}.angular_accel', 'd omega/dt [rad/s²]', {'color': '#ff7f0e'}),
        (f'{MOTION_TOPIC}.max_angular_accel', f'±max_angular_accel ({limits.max_angular_accel:g})',
         {**limit, 'color': '#9467bd'}),
        (f'{MOTION_TOPIC}.min_angular_accel', '', {**limit, 'color': '#9467bd'})], 'acceleration')
    lyapunov = plot('Lyapunov functions V_i (log scale)', [
        (f'{SUPERVISOR_TOPIC}.log10_V_{m}', f'log10 V.{m}', {}) for m in modes],
        f'log10 V (floor {LOG_FLOOR:g})')
    torques = plot('wheel torques', [
        (f'{WHEEL_STATES}.effort[0]', 'tau_r [N m]', {}),
        (f'{WHEEL_STATES}.effort[1]', 'tau_l [N m]', {})], 'torque [N m]')

    def column(*items):
        return fl.SplitContainer(direction='column', items=[
            fl.SplitItem(proportion=p, content=c) for p, c in items])

    fields = ' '.join(f'V_{m}: number; log10_V_{m}: number;' for m in modes)
    limits_text = {'max_speed': limits.max_speed, 'max_lateral_accel': limits.max_lateral_accel,
                   'max_angular_accel': limits.max_angular_accel}
    return fl.Layout(
        content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(proportion=1.0, content=column((2.0, three_d), (1.5, xy), (0.5, mode))),
            fl.SplitItem(proportion=1.0, content=column((1.0, speed), (1.0, accelerations),
                                                        (1.0, lyapunov), (1.0, torques))),
        ]),
        user_scripts={
            'wmr_motion': fl.UserScript(name='wmr_motion', source_code=MOTION_SCRIPT.format(
                topic=MOTION_TOPIC, **{k: float(v) for k, v in limits_text.items()})),
            'wmr_supervisor': fl.UserScript(name='wmr_supervisor',
                                            source_code=SUPERVISOR_SCRIPT.format(
                                                topic=SUPERVISOR_TOPIC, fields=fields,
                                                floor=LOG_FLOOR)),
            'wmr_tf': fl.UserScript(name='wmr_tf', source_code=TF_SCRIPT.format(
                topic=TF_SCRIPT_TOPIC)),
        })


def layout_text(config_dir: str) -> str:
    """The layout file's text: the SDK's JSON, indented, with a final newline."""
    layout = build_layout(limits_of(config_dir), mode_names(config_dir))
    return json.dumps(json.loads(layout.to_json()), indent=2) + '\n'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='foxglove_layout', description=__doc__.split('\n\n')[0])
    parser.add_argument('--config', default=None, help='config directory (default $WMR_ROOT/config)')
    parser.add_argument('--out', default=None, help=f'layout file (default $WMR_ROOT/{DEFAULT_OUT})')
    parser.add_argument('--check', action='store_true',
                        help='only check that the file is what the configuration gives (exit 1 if not)')
    args = parser.parse_args(argv)
    config_dir = args.config or default_config_dir()
    out = args.out or os.path.join(os.path.dirname(os.path.abspath(config_dir)), DEFAULT_OUT)
    try:
        text = layout_text(config_dir)
    except ConfigError as exc:
        print(f'foxglove_layout: error: {exc}', file=sys.stderr)
        return 2
    if args.check:
        try:
            with open(out, encoding='utf-8') as f:
                current = f.read()
        except OSError:
            current = None
        if current != text:
            print(f'foxglove_layout: {out} is not the layout of {config_dir}: run '
                  'python -m wmr_tools.foxglove_layout', file=sys.stderr)
            return 1
        print(f'{out}: up to date')
        return 0
    os.makedirs(os.path.dirname(out) or '.', exist_ok=True)
    with open(out, 'w', encoding='utf-8') as f:
        f.write(text)
    print(out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
