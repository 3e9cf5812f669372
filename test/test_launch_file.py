"""
Check launch/gait_planner.launch.py without the launch packages (not installable from PyPI).

The file must compile, follow the Jazzy launch API (checked by running it against recording
stand-ins for launch and launch_ros that accept only the real signatures), start the node
gait_planner with config/table1.yaml from the package share, and start robot_state_publisher
only on request, with the URDF and joint_states remapped to /gait_planner/joint_setpoints.
"""

import ast
import importlib.util
from pathlib import Path
import sys
import types

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / 'launch' / 'gait_planner.launch.py'


class _Recorded:
    """A stand-in launch object that keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchDescription(_Recorded):

    def __init__(self, initial_entities=None):
        super().__init__(initial_entities)
        self.entities = list(initial_entities or [])


class _DeclareLaunchArgument(_Recorded):

    def __init__(self, name, *, default_value=None, description=None, choices=None):
        super().__init__(name, default_value=default_value, description=description)
        self.name, self.default_value = name, default_value


class _LaunchConfiguration(_Recorded):

    def __init__(self, variable_name, *, default=None):
        super().__init__(variable_name)
        self.variable_name = variable_name


class _IfCondition(_Recorded):

    def __init__(self, predicate_expression):
        super().__init__(predicate_expression)
        self.predicate = predicate_expression


class _ParameterValue(_Recorded):

    def __init__(self, value, *, value_type=None):
        super().__init__(value, value_type=value_type)
        self.value, self.value_type = value, value_type


_EXECUTE_PROCESS_KWARGS = {'output', 'condition', 'respawn', 'respawn_delay', 'emulate_tty',
                           'additional_env', 'env', 'sigterm_timeout', 'sigkill_timeout',
                           'prefix', 'shell', 'cwd', 'log_cmd', 'on_exit', 'name'}


class _Node(_Recorded):

    def __init__(self, *, executable, package=None, name=None, namespace=None,
                 exec_name=None, parameters=None, remappings=None, ros_arguments=None,
                 arguments=None, **kwargs):
        unknown = set(kwargs) - _EXECUTE_PROCESS_KWARGS
        assert not unknown, f'not arguments of launch_ros.actions.Node: {unknown}'
        super().__init__(**kwargs)
        self.package, self.executable, self.name = package, executable, name
        self.parameters = parameters or []
        self.remappings = remappings or []
        self.arguments = arguments or []
        self.condition = kwargs.get('condition')


def _module(name, **attrs):
    module = types.ModuleType(name)
    module.__dict__.update(attrs)
    return module


@pytest.fixture
def description(monkeypatch):
    """Run the launch file against the stand-ins and return its entities."""
    fakes = {
        'launch': _module('launch', LaunchDescription=_LaunchDescription),
        'launch.actions': _module('launch.actions', DeclareLaunchArgument=_DeclareLaunchArgument),
        'launch.conditions': _module('launch.conditions', IfCondition=_IfCondition),
        'launch.substitutions': _module('launch.substitutions',
                                        LaunchConfiguration=_LaunchConfiguration),
        'launch_ros': _module('launch_ros'),
        'launch_ros.actions': _module('launch_ros.actions', Node=_Node),
        'launch_ros.parameter_descriptions': _module('launch_ros.parameter_descriptions',
                                                     ParameterValue=_ParameterValue),
    }
    shares = []

    def share_directory(package):
        shares.append(package)
        return str(ROOT)  # the source tree has the share layout: config/, urdf/, rviz/

    fakes['ament_index_python'] = _module('ament_index_python')
    fakes['ament_index_python.packages'] = _module(
        'ament_index_python.packages', get_package_share_directory=share_directory)
    for name, module in fakes.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('gait_planner_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = module.generate_launch_description()
    assert isinstance(result, _LaunchDescription)
    assert shares == ['biped_gait_planner']
    return result.entities


def _nodes(entities):
    return {e.executable: e for e in entities if isinstance(e, _Node)}


def _arguments(entities):
    return {e.name: e for e in entities if isinstance(e, _DeclareLaunchArgument)}


def test_compiles_and_defines_generate_launch_description():
    tree = ast.parse(LAUNCH_FILE.read_text(encoding='utf-8'), str(LAUNCH_FILE))
    compile(tree, str(LAUNCH_FILE), 'exec')
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert {'launch', 'launch_ros.actions'} <= imported
    strings = {n.value for n in ast.walk(tree)
               if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert {'gait_planner', 'table1.yaml', 'joint_states',
            '/gait_planner/joint_setpoints', 'use_robot_state_publisher'} <= strings


def test_starts_the_node_with_table1(description):
    node = _nodes(description)['gait_planner']
    assert node.package == 'biped_gait_planner'
    assert node.name == 'gait_planner'
    assert node.condition is None
    (params,) = node.parameters
    assert isinstance(params, _LaunchConfiguration)
    argument = _arguments(description)[params.variable_name]
    assert Path(argument.default_value) == ROOT / 'config' / 'table1.yaml'
    assert Path(argument.default_value).is_file()


def test_robot_state_publisher_is_optional_and_remapped(description):
    arguments = _arguments(description)
    assert arguments['use_robot_state_publisher'].default_value == 'false'
    rsp = _nodes(description)['robot_state_publisher']
    assert rsp.package == 'robot_state_publisher'
    assert isinstance(rsp.condition, _IfCondition)
    assert rsp.condition.predicate.variable_name == 'use_robot_state_publisher'
    assert ('joint_states', '/gait_planner/joint_setpoints') in rsp.remappings
    (params,) = rsp.parameters
    value = params['robot_description']
    urdf = (ROOT / 'urdf' / 'biped_sagittal.urdf').read_text(encoding='utf-8')
    assert value.value == urdf and value.value_type is str


def test_rviz_is_optional_with_the_package_config(description):
    arguments = _arguments(description)
    assert arguments['use_rviz'].default_value == 'false'
    rviz = _nodes(description)['rviz2']
    assert rviz.condition.predicate.variable_name == 'use_rviz'
    index = rviz.arguments.index('-d')
    assert Path(rviz.arguments[index + 1]) == ROOT / 'rviz' / 'gait.rviz'
    assert Path(rviz.arguments[index + 1]).is_file()
