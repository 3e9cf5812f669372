"""
Check launch/gait_planner.launch.py without the launch packages (not installable from PyPI).

The file must compile, follow the Jazzy launch API (checked by running it against recording
stand-ins for launch and launch_ros that accept only the real signatures), start the node
gait_planner with config/table1.yaml from the package share, and start robot_state_publisher
only on request, with the URDF of the walk (urdf/biped.urdf when walk.lateral is true) and
joint_states remapped to /gait_planner/joint_setpoints.
"""

import ast
import importlib.util
from pathlib import Path
import re
import sys
import types

from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import GaitParams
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


class _OpaqueFunction(_Recorded):

    def __init__(self, *, function, args=None, kwargs=None):
        super().__init__(function=function, args=args, kwargs=kwargs)
        self.function, self.args = function, list(args or [])

    def run(self, configurations):
        """Run the function as launch would, with these launch configurations."""
        context = types.SimpleNamespace(launch_configurations=dict(configurations))
        return self.function(context, *self.args)


class _LogInfo(_Recorded):

    def __init__(self, *, msg):
        super().__init__(msg=msg)
        self.msg = msg


class _Shutdown(_Recorded):

    def __init__(self, *, reason='reason not given'):
        super().__init__(reason=reason)


class _PackageNotFoundError(KeyError):
    pass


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


#: Packages the stand-in ament index knows (the others raise PackageNotFoundError).
INSTALLED = {'biped_gait_planner', 'robot_state_publisher', 'rviz2'}


@pytest.fixture
def launch_file(monkeypatch):
    """Return (module, installed): the launch file run against the stand-ins."""
    installed = set(INSTALLED)
    fakes = {
        'launch': _module('launch', LaunchDescription=_LaunchDescription),
        'launch.actions': _module('launch.actions', DeclareLaunchArgument=_DeclareLaunchArgument,
                                  LogInfo=_LogInfo, OpaqueFunction=_OpaqueFunction,
                                  Shutdown=_Shutdown),
        'launch.conditions': _module('launch.conditions', IfCondition=_IfCondition),
        'launch.substitutions': _module('launch.substitutions',
                                        LaunchConfiguration=_LaunchConfiguration),
        'launch_ros': _module('launch_ros'),
        'launch_ros.actions': _module('launch_ros.actions', Node=_Node),
        'launch_ros.parameter_descriptions': _module('launch_ros.parameter_descriptions',
                                                     ParameterValue=_ParameterValue),
    }

    def share_directory(package):
        if package not in installed:
            raise _PackageNotFoundError(package)
        return str(ROOT)  # the source tree has the share layout: config/, urdf/, rviz/

    fakes['ament_index_python'] = _module('ament_index_python')
    fakes['ament_index_python.packages'] = _module(
        'ament_index_python.packages', get_package_share_directory=share_directory,
        PackageNotFoundError=_PackageNotFoundError)
    for name, module in fakes.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('gait_planner_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, installed


@pytest.fixture
def description(launch_file):
    """Return the entities of the launch description."""
    result = launch_file[0].generate_launch_description()
    assert isinstance(result, _LaunchDescription)
    return result.entities


def _started(entities, **configurations):
    """Return the nodes launch would start with these launch arguments."""
    nodes = [e for e in entities if isinstance(e, _Node)]
    logs = []
    for e in entities:
        if isinstance(e, _OpaqueFunction):
            for action in e.run(configurations):
                (nodes if isinstance(action, _Node) else logs).append(action)
    return {n.executable: n for n in nodes}, [log.msg for log in logs]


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


def test_the_launch_ends_when_gait_planner_exits(description):
    node = _nodes(description)['gait_planner']
    assert isinstance(node.kwargs['on_exit'], _Shutdown)


def test_robot_state_publisher_is_optional_and_remapped(description):
    arguments = _arguments(description)
    assert arguments['use_robot_state_publisher'].default_value == 'false'
    assert 'robot_state_publisher' not in _started(description)[0]
    nodes, logs = _started(description, use_robot_state_publisher='true')
    rsp = nodes['robot_state_publisher']
    assert rsp.package == 'robot_state_publisher' and not logs
    assert ('joint_states', '/gait_planner/joint_setpoints') in rsp.remappings
    (params,) = rsp.parameters
    value = params['robot_description']
    # table1.yaml does not set walk.lateral: the robot of the parameter's default walk
    name = 'biped.urdf' if GaitParams().walk.lateral else 'biped_sagittal.urdf'
    urdf = (ROOT / 'urdf' / name).read_text(encoding='utf-8')
    assert value.value == urdf and value.value_type is str


def _params_file(path, text):
    path.write_text(text, encoding='utf-8')
    return str(path)


@pytest.mark.parametrize('text, lateral', [
    ('gait_planner:\n  ros__parameters:\n    walk:\n      lateral: true\n', True),
    ('gait_planner:\n  ros__parameters:\n    walk.lateral: false\n', False),
    ('/**:\n  ros__parameters:\n    walk.lateral: true\n', True),
    ('/**:\n  ros__parameters:\n    walk.lateral: true\n'
     'gait_planner:\n  ros__parameters:\n    walk.lateral: false\n', False),
    ("/gait_planner:\n  ros__parameters:\n    walk.lateral: 'true'\n", True),
])
def test_robot_state_publisher_loads_the_robot_of_walk_lateral(description, tmp_path, text,
                                                               lateral):
    """walk.lateral true: urdf/biped.urdf, the twelve joints the node streams; else sagittal."""
    params_file = _params_file(tmp_path / 'params.yaml', text)
    rsp = _started(description, use_robot_state_publisher='true',
                   params_file=params_file)[0]['robot_state_publisher']
    urdf = rsp.parameters[0]['robot_description'].value
    name = 'biped.urdf' if lateral else 'biped_sagittal.urdf'
    assert urdf == (ROOT / 'urdf' / name).read_text(encoding='utf-8')
    joints = set(re.findall(r'<joint name="(\w+)" type="revolute"', urdf))
    assert joints == set(JOINT_NAMES_3D if lateral else JOINT_NAMES)


def test_a_params_file_without_walk_lateral_or_unreadable_gives_the_default_robot(
        description, tmp_path):
    default = 'biped.urdf' if GaitParams().walk.lateral else 'biped_sagittal.urdf'
    for params_file in (_params_file(tmp_path / 'other.yaml', 'other_node:\n  x: 1\n'),
                        _params_file(tmp_path / 'bad.yaml', ': : [\n'),
                        str(tmp_path / 'missing.yaml')):
        rsp = _started(description, use_robot_state_publisher='true',
                       params_file=params_file)[0]['robot_state_publisher']
        urdf = rsp.parameters[0]['robot_description'].value
        assert urdf == (ROOT / 'urdf' / default).read_text(encoding='utf-8'), params_file


def test_rviz_is_optional_with_the_package_config(description):
    arguments = _arguments(description)
    assert arguments['use_rviz'].default_value == 'false'
    assert 'rviz2' not in _started(description)[0]
    rviz = _started(description, use_rviz='true')[0]['rviz2']
    index = rviz.arguments.index('-d')
    assert Path(rviz.arguments[index + 1]) == ROOT / 'rviz' / 'gait.rviz'
    assert Path(rviz.arguments[index + 1]).is_file()


@pytest.mark.parametrize('missing, argument', [('robot_state_publisher',
                                                'use_robot_state_publisher'),
                                               ('rviz2', 'use_rviz')])
def test_a_missing_optional_package_is_said_and_nothing_else_fails(
        launch_file, missing, argument):
    module, installed = launch_file
    installed.discard(missing)
    entities = module.generate_launch_description().entities
    nodes, logs = _started(entities, use_robot_state_publisher='true', use_rviz='true')
    assert missing not in nodes and 'gait_planner' in nodes  # the rest starts as asked
    assert len(nodes) == 2
    (log,) = logs
    assert f'{argument}:=true but the package {missing} is not installed' in log
