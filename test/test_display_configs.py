"""
The RViz config and the Foxglove layouts show the node's topics with the right fields.

``config/foxglove_layout.json`` is the 3D walk's (``walk.lateral``: twelve channels, twelve
joints, the robot of ``urdf/biped.urdf``), ``config/foxglove_layout_sagittal.json`` the
sagittal walk's (nine channels, six joints).
"""

import json
import math
from pathlib import Path
import re

from biped_gait_planner.core.lateral import channels_3d
from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PATH_TOPICS = {'/gait_planner/hip_path', '/gait_planner/left_ankle_path',
               '/gait_planner/right_ankle_path'}
ODOM = '/gait_planner/odom'
NODE_TOPICS = PATH_TOPICS | {'/gait_planner/setpoints', '/gait_planner/joint_setpoints',
                             '/gait_planner/trajectory', '/diagnostics', ODOM}


@pytest.fixture(scope='module')
def rviz():
    """Return the parsed rviz/gait.rviz."""
    return yaml.safe_load((ROOT / 'rviz' / 'gait.rviz').read_text(encoding='utf-8'))


#: Each layout: (file, the walk's channels, its joints, its URDF).
LAYOUTS = {
    '3d': ('foxglove_layout.json', channels_3d(CARTESIAN_CHANNELS), JOINT_NAMES_3D,
           'biped.urdf'),
    'sagittal': ('foxglove_layout_sagittal.json', CARTESIAN_CHANNELS, JOINT_NAMES,
                 'biped_sagittal.urdf'),
}


@pytest.fixture(scope='module', params=sorted(LAYOUTS))
def layout(request):
    """Return (parsed layout, channels, joints, URDF file name) of one Foxglove layout."""
    name, channels, joints, urdf = LAYOUTS[request.param]
    text = (ROOT / 'config' / name).read_text(encoding='utf-8')
    return json.loads(text), channels, joints, urdf


@pytest.fixture(scope='module')
def foxglove(layout):
    """Return the parsed layout."""
    return layout[0]


def test_rviz_fixed_frame_robot_model_and_paths(rviz):
    manager = rviz['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'odom'
    displays = {d['Class']: [] for d in manager['Displays']}
    for display in manager['Displays']:
        displays[display['Class']].append(display)
    (model,) = displays['rviz_default_plugins/RobotModel']
    assert model['Description Source'] == 'Topic'
    assert model['Description Topic']['Value'] == '/robot_description'
    # The model is the one robot_state_publisher publishes (the launch picks the URDF of
    # walk.lateral); seen from an angle, the 3D walk's sway in y shows.
    view = manager['Views']['Current']
    assert view['Class'] == 'rviz_default_plugins/Orbit'
    assert abs(math.sin(view['Yaw'])) < 0.95 and view['Pitch'] > 0.2
    paths = displays['rviz_default_plugins/Path']
    assert {p['Topic']['Value'] for p in paths} == PATH_TOPICS
    for path in paths:
        # The node publishes the paths transient-local, once per plan.
        assert path['Topic']['Durability Policy'] == 'Transient Local'
        assert path['Topic']['Reliability Policy'] == 'Reliable'
        assert path['Enabled'] is True
    # ~/odom: the planned pelvis, reliable and volatile as the node offers it
    (odom,) = displays['rviz_default_plugins/Odometry']
    assert odom['Topic']['Value'] == ODOM and odom['Enabled'] is True
    assert odom['Topic']['Reliability Policy'] == 'Reliable'
    assert odom['Topic']['Durability Policy'] == 'Volatile'


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node['first']) + _leaves(node['second'])


def test_foxglove_layout_panels_and_topics(foxglove):
    panels = foxglove['configById']
    assert sorted(_leaves(foxglove['layout'])) == sorted(panels)
    scene = panels['3D!walk']
    assert scene['followTf'] == 'odom'
    assert set(scene['topics']) == PATH_TOPICS | {ODOM}   # the paths, and the pelvis pose
    assert scene['topics'][ODOM]['visible'] and scene['topics'][ODOM]['type'] == 'arrow'
    assert panels['DiagnosticSummary!diag']['topicToRender'] == '/diagnostics'
    # The robot: the URDF robot_state_publisher publishes, moved by the joint setpoints.
    (robot,) = [layer for layer in scene['layers'].values()
                if layer['layerId'] == 'foxglove.Urdf']
    assert robot['sourceType'] == 'topic' and robot['topic'] == '/robot_description'
    assert robot['jointStatesTopic'] == '/gait_planner/joint_setpoints' and robot['visible']
    used = set(scene['topics']) | {'/diagnostics', robot['jointStatesTopic']}
    for panel_id, panel in panels.items():
        if panel_id.startswith('Plot!'):
            used |= {p['value'].split('.')[0] for p in panel['paths']}
        if panel_id.startswith('RawMessages!'):
            used.add(panel['topicPath'].split('.')[0])
    assert used == NODE_TOPICS


def test_foxglove_plot_indices_name_the_channels(layout):
    foxglove, channels, joints, urdf = layout
    names = {'/gait_planner/setpoints': channels, '/gait_planner/joint_setpoints': joints}
    plotted = {topic: set() for topic in names}
    count = 0
    for panel_id, panel in foxglove['configById'].items():
        if not panel_id.startswith('Plot!'):
            continue
        for path in panel['paths']:
            topic, field = path['value'].split('.', 1)
            assert field.split('[')[0] in ('position', 'velocity')
            index = int(field.split('[')[1].rstrip(']'))
            assert names[topic][index] == path['label'], path
            # Samples are stamped with their planned time: plot against it.
            assert path['timestampMethod'] == 'headerStamp'
            if field.startswith('position'):
                plotted[topic].add(path['label'])
            count += 1
    assert count >= len(joints) + len(channels)
    # Every joint and every position channel of the walk is plotted (the y ones in 3D).
    assert plotted['/gait_planner/joint_setpoints'] == set(joints)
    assert plotted['/gait_planner/setpoints'] == set(channels)
    # ... and they are the revolute joints of the robot the layout shows.
    text = (ROOT / 'urdf' / urdf).read_text(encoding='utf-8')
    assert set(re.findall(r'<joint name="(\w+)" type="revolute"', text)) == set(joints)
