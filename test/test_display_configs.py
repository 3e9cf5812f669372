"""The RViz config and the Foxglove layout show the node's topics with the right fields."""

import json
from pathlib import Path

from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.walk import CARTESIAN_CHANNELS
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PATH_TOPICS = {'/gait_planner/hip_path', '/gait_planner/left_ankle_path',
               '/gait_planner/right_ankle_path'}
NODE_TOPICS = PATH_TOPICS | {'/gait_planner/setpoints', '/gait_planner/joint_setpoints',
                             '/gait_planner/trajectory', '/diagnostics'}


@pytest.fixture(scope='module')
def rviz():
    """Return the parsed rviz/gait.rviz."""
    return yaml.safe_load((ROOT / 'rviz' / 'gait.rviz').read_text(encoding='utf-8'))


@pytest.fixture(scope='module')
def foxglove():
    """Return the parsed config/foxglove_layout.json."""
    return json.loads((ROOT / 'config' / 'foxglove_layout.json').read_text(encoding='utf-8'))


def test_rviz_fixed_frame_robot_model_and_paths(rviz):
    manager = rviz['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'odom'
    displays = {d['Class']: [] for d in manager['Displays']}
    for display in manager['Displays']:
        displays[display['Class']].append(display)
    (model,) = displays['rviz_default_plugins/RobotModel']
    assert model['Description Source'] == 'Topic'
    assert model['Description Topic']['Value'] == '/robot_description'
    paths = displays['rviz_default_plugins/Path']
    assert {p['Topic']['Value'] for p in paths} == PATH_TOPICS
    for path in paths:
        # The node publishes the paths transient-local, once per plan.
        assert path['Topic']['Durability Policy'] == 'Transient Local'
        assert path['Topic']['Reliability Policy'] == 'Reliable'
        assert path['Enabled'] is True


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node['first']) + _leaves(node['second'])


def test_foxglove_layout_panels_and_topics(foxglove):
    panels = foxglove['configById']
    assert sorted(_leaves(foxglove['layout'])) == sorted(panels)
    scene = panels['3D!walk']
    assert scene['followTf'] == 'odom'
    assert set(scene['topics']) == PATH_TOPICS
    assert panels['DiagnosticSummary!diag']['topicToRender'] == '/diagnostics'
    used = set(scene['topics']) | {'/diagnostics'}
    for panel_id, panel in panels.items():
        if panel_id.startswith('Plot!'):
            used |= {p['value'].split('.')[0] for p in panel['paths']}
        if panel_id.startswith('RawMessages!'):
            used.add(panel['topicPath'].split('.')[0])
    assert used == NODE_TOPICS


def test_foxglove_plot_indices_name_the_channels(foxglove):
    names = {'/gait_planner/setpoints': CARTESIAN_CHANNELS,
             '/gait_planner/joint_setpoints': JOINT_NAMES}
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
            count += 1
    assert count >= len(JOINT_NAMES) + len(CARTESIAN_CHANNELS)
