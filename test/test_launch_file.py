"""
Check launch/gait_planner.launch.py without the launch packages (not installable from PyPI).

Stand-ins of launch and launch_ros accept only the real Jazzy signatures and behave as launch
3.4 and launch_ros 0.26 do here: substitutions performed in the context; DeclareLaunchArgument
``choices``; an exception in an entity or an event handler (OpaqueFunction, on_exit) logged
as ``Caught exception in launch ...``, then shutdown (SIGINT to the processes) and exit code 1
(``LaunchService.run_async``); a missing params file skipped with a WARNING; dicts of
parameters after the files (later wins).
"""

import ast
import importlib.util
import inspect
import itertools
import os
from pathlib import Path
import re
import sys
import types

from biped_gait_planner.core.legs import JOINT_NAMES
from biped_gait_planner.core.legs3d import JOINT_NAMES_3D
from biped_gait_planner.core.params import GaitParams
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / 'launch' / 'gait_planner.launch.py'
TABLE1 = ROOT / 'config' / 'table1.yaml'
CAUGHT = '[ERROR] [launch]: Caught exception in launch (see debug for traceback): '
_pids = itertools.count(4242)
URDF = {lateral: (ROOT / 'urdf' / name).read_text(encoding='utf-8')
        for lateral, name in ((True, 'biped.urdf'), (False, 'biped_sagittal.urdf'))}


class _Recorded:
    """A stand-in launch object that keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


_Substitution = type('Substitution', (_Recorded,), {})


def _perform(context, value):
    """Perform a substitution, or a list of them and strings, as launch does."""
    if isinstance(value, (list, tuple)):
        return ''.join(_perform(context, v) for v in value)
    return value.perform(context) if isinstance(value, _Substitution) else str(value)


class _LaunchConfiguration(_Substitution):

    def __init__(self, variable_name, *, default=None):
        super().__init__(variable_name)
        self.variable_name, self.default = variable_name, default

    def perform(self, context):
        value = context.launch_configurations.get(self.variable_name, self.default)
        if value is None:
            raise RuntimeError(f"launch configuration '{self.variable_name}' does not exist")
        return _perform(context, value)


class _LaunchDescription(_Recorded):

    def __init__(self, initial_entities=None, *, deprecated_reason=None):
        super().__init__(initial_entities)
        self.entities = list(initial_entities or [])


_Action = type('Action', (_Recorded,), {})


class _DeclareLaunchArgument(_Action):

    def __init__(self, name, *, default_value=None, description=None, choices=None, **kwargs):
        super().__init__(**kwargs)
        if choices is not None:
            if len(choices) == 0:
                raise RuntimeError('Provided choices arg is empty. Use None to ignore the '
                                   'choice list.')
            if default_value is not None and not isinstance(default_value, (
                    _Substitution, list)) and default_value not in choices:
                raise RuntimeError(f'Provided default_value "{default_value}" is not in '
                                   f'provided choices "{choices}".')
        self.name, self.default_value, self.choices = name, default_value, choices
        self.description = description

    def execute(self, context):
        configurations = context.launch_configurations
        if self.name not in configurations:
            if self.default_value is None:
                raise RuntimeError(f'Required launch argument "{self.name}" was not provided.')
            configurations[self.name] = _perform(context, self.default_value)
        value = configurations[self.name]
        if self.choices is not None and value not in self.choices:
            message = (f'Argument "{self.name}" provided value "{value}" is not valid. Valid '
                       f'options are: {self.choices}')
            context.log('ERROR', 'launch.actions.declare_launch_argument', message)
            raise RuntimeError(message)


class _OpaqueFunction(_Action):

    def __init__(self, *, function, args=None, kwargs=None):
        super().__init__()
        assert callable(function) and (kwargs is None or isinstance(kwargs, dict))
        self.function, self.fargs, self.fkwargs = function, list(args or []), kwargs or {}

    def execute(self, context):
        return self.function(context, *self.fargs, **self.fkwargs)


class _LogInfo(_Action):

    def __init__(self, *, msg, **kwargs):
        super().__init__(**kwargs)
        self.msg = msg

    def execute(self, context):
        context.log('INFO', 'launch.user', _perform(context, self.msg))


class _Shutdown(_Action):

    def __init__(self, *, reason='reason not given', **kwargs):
        super().__init__(**kwargs)
        self.reason = reason

    def execute(self, context):
        if isinstance(context.event, _ProcessExited):
            context.log('INFO', 'launch', f'process[{context.event.process_name}] was required: '
                                          'shutting down launched system')
        context.shutdown(self.reason)


class _RegisterEventHandler(_Action):

    def __init__(self, event_handler, **kwargs):
        super().__init__(**kwargs)
        self.event_handler = event_handler

    def execute(self, context):
        context.handlers.append(self.event_handler)


class _OnProcessIO(_Recorded):

    def __init__(self, *, target_action=None, on_stdin=None, on_stdout=None, on_stderr=None,
                 **kwargs):
        if not isinstance(target_action, (_Node, type(None))):
            raise TypeError("OnProcessIO requires an 'ExecuteProcess' action as the target")
        super().__init__(**kwargs)
        self.target_action, self.on_stderr = target_action, on_stderr


_ProcessExited = type('ProcessExited', (types.SimpleNamespace,), {})  # the real fields
_ProcessIO = type('ProcessIO', (types.SimpleNamespace,), {})
_PackageNotFoundError = type('PackageNotFoundError', (KeyError,), {})


class _ParameterValue(_Recorded):

    def __init__(self, value, *, value_type=None):
        super().__init__(value, value_type=value_type)
        self.value, self.value_type = value, value_type


_EXECUTE_PROCESS_KWARGS = {'output', 'condition', 'respawn', 'respawn_delay', 'emulate_tty',
                           'additional_env', 'env', 'sigterm_timeout', 'sigkill_timeout',
                           'prefix', 'shell', 'cwd', 'log_cmd', 'on_exit', 'name',
                           'cached_output', 'output_format'}
_PARAMETER_TYPES = (float, int, str, bool, list, tuple, dict, _ParameterValue, _Substitution)


class _Node(_Action):

    def __init__(self, *, executable, package=None, name=None, namespace=None,
                 exec_name=None, parameters=None, remappings=None, ros_arguments=None,
                 arguments=None, **kwargs):
        unknown = set(kwargs) - _EXECUTE_PROCESS_KWARGS
        assert not unknown, f'not arguments of launch_ros.actions.Node: {unknown}'
        on_exit = kwargs.get('on_exit')  # actions, or called as on_exit(event, context)
        assert not callable(on_exit) or inspect.signature(on_exit).bind(None, None)
        assert callable(on_exit) or isinstance(on_exit, (_Action, list, type(None)))
        for entry in parameters or []:
            assert all(isinstance(v, _PARAMETER_TYPES) for v in entry.values()) if isinstance(
                entry, dict) else isinstance(entry, (str, Path, _Substitution, list)), entry
        super().__init__(**kwargs)
        self.package, self.executable, self.name = package, executable, name
        self.parameters, self.remappings = parameters or [], remappings or []
        self.arguments, self.condition = arguments or [], kwargs.get('condition')
        self.ros_parameters, self.process_name, self.pid = {}, None, None

    def execute(self, context):
        """Evaluate the parameters as launch_ros does and start the process."""
        if context.is_shutdown:
            return
        for entry in self.parameters:
            if isinstance(entry, dict):
                self.ros_parameters.update(_flat_values(entry))
                continue
            path = _perform(context, entry)
            if not os.path.isfile(path):
                context.log('WARNING', 'launch_ros.actions.node',
                            f'Parameter file path is not a file: {path}')
                continue
            with open(path, encoding='utf-8') as stream:
                data = yaml.safe_load(stream)
            for key in ('/**', f'/{self.name}', self.name):  # rcl: the node's sections
                section = data.get(key) or {}
                self.ros_parameters.update(_flat_values(section.get('ros__parameters', {})))
        context.count += 1
        self.process_name, self.pid = f'{self.executable}-{context.count}', next(_pids)
        context.log('INFO', self.process_name, f'process started with pid [{self.pid}]')
        context.running.append(self)
        context.started.append(self)


def _flat_values(mapping, prefix=''):
    out = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(_flat_values(value, f'{prefix}{key}.'))
        elif isinstance(value, _ParameterValue):
            out[f'{prefix}{key}'] = (value.value_type or (lambda v: v))(value.value)
        else:
            out[f'{prefix}{key}'] = value
    return out


class _Context:
    """The launch context and service: visits entities, handles events, logs, shuts down."""

    def __init__(self, arguments):
        self.launch_configurations = dict(arguments)
        self.lines, self.handlers, self.running, self.started = [], [], [], []
        self.event, self.is_shutdown, self.reason, self.count = None, False, None, 0

    def log(self, level, logger, message):
        self.lines.append(f'[{level}] [{logger}]: {message}')

    def visit(self, entity):
        if isinstance(entity, (list, tuple)):
            for item in entity:
                self.visit(item)
        elif isinstance(entity, _LaunchDescription):
            self.visit(entity.entities)
        elif entity is not None:
            assert isinstance(entity, _Action), f'expected a LaunchDescriptionEntity: {entity}'
            self.visit(entity.execute(self))

    def shutdown(self, reason):
        if not self.is_shutdown:
            self.is_shutdown, self.reason = True, reason

    def process_exit(self, node, code, stderr):
        """Let the process of ``node`` write ``stderr`` (in chunks of 7 bytes) and exit."""
        fields = {'action': node, 'process_name': node.process_name, 'pid': node.pid,
                  'cmd': [node.executable], 'cwd': None, 'env': None}
        data = stderr.encode()
        for handler in self.handlers:
            if isinstance(handler, _OnProcessIO) and handler.target_action in (None, node) \
                    and handler.on_stderr is not None:
                for i in range(0, len(data), 7):
                    handler.on_stderr(_ProcessIO(text=data[i:i + 7], from_stderr=True,
                                                 **fields))
        self.lines += [f'[{node.process_name}] {line}' for line in stderr.splitlines()]
        self.running.remove(node)
        if code == 0:
            self.log('INFO', node.process_name, f'process has finished cleanly [pid {node.pid}]')
        else:
            self.log('ERROR', node.process_name, f'process has died [pid {node.pid}, exit code '
                                                 f"{code}, cmd '{node.executable}'].")
        self.event = _ProcessExited(returncode=code, **fields)
        on_exit = node.kwargs.get('on_exit')
        self.visit(on_exit(self.event, self) if callable(on_exit) else on_exit)


def _launch(entities, exits=None, stderr=None, **arguments):
    """Run the launch with these arguments; the processes in ``exits`` exit with that code."""
    context, result = _Context(arguments), types.SimpleNamespace(rc=0)

    def run(step, *args):
        try:
            step(*args)
        except Exception as exc:  # noqa: B902 - LaunchService.run_async catches them all
            context.lines.append(CAUGHT + str(exc))
            context.shutdown(str(exc))
            result.rc = 1
    run(context.visit, _LaunchDescription(entities))
    for node in list(context.running):
        if node.executable in (exits or {}) and node in context.running:
            run(context.process_exit, node, exits[node.executable],
                (stderr or {}).get(node.executable, ''))
    if context.is_shutdown:
        for node in list(context.running):
            context.log('INFO', node.process_name,
                        f"sending signal 'SIGINT' to process[{node.process_name}]")
            context.process_exit(node, 0, '')
    result.lines, result.reason, result.nodes = context.lines, context.reason, {
        n.executable: n for n in context.started}
    result.logs = [line.split(': ', 1)[1] for line in context.lines
                   if line.startswith('[INFO] [launch.user]')]
    return result


def _module(name, **attrs):
    module = types.ModuleType(name)
    module.__dict__.update(attrs)
    return module


@pytest.fixture
def launch_file(monkeypatch):
    """Return (module, installed): the launch file run against the stand-ins."""
    installed = {'biped_gait_planner', 'robot_state_publisher', 'rviz2'}  # the ament index

    def share_directory(package):
        if package not in installed:
            raise _PackageNotFoundError(package)
        return str(ROOT)  # the source tree has the share layout: config/, urdf/, rviz/
    fakes = {
        'launch': _module('launch', LaunchDescription=_LaunchDescription),
        'launch.actions': _module('launch.actions', DeclareLaunchArgument=_DeclareLaunchArgument,
                                  LogInfo=_LogInfo, OpaqueFunction=_OpaqueFunction,
                                  RegisterEventHandler=_RegisterEventHandler,
                                  Shutdown=_Shutdown),
        'launch.event_handlers': _module('launch.event_handlers', OnProcessIO=_OnProcessIO),
        'launch.substitutions': _module('launch.substitutions',
                                        LaunchConfiguration=_LaunchConfiguration),
        'launch_ros': _module('launch_ros'),
        'launch_ros.actions': _module('launch_ros.actions', Node=_Node),
        'launch_ros.parameter_descriptions': _module('launch_ros.parameter_descriptions',
                                                     ParameterValue=_ParameterValue),
        'ament_index_python': _module('ament_index_python'),
        'ament_index_python.packages': _module(
            'ament_index_python.packages', get_package_share_directory=share_directory,
            PackageNotFoundError=_PackageNotFoundError),
    }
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


def _arguments(entities):
    return {e.name: e for e in entities if isinstance(e, _DeclareLaunchArgument)}


def _params_file(path, text):
    path.write_text(text, encoding='utf-8')
    return str(path)


def _node_file(tmp_path, body):
    """Return a params file of gait_planner with these (indented) lines."""
    return _params_file(tmp_path / 'p.yaml', 'gait_planner:\n  ros__parameters:\n' + body)


def _refused(result, message):
    """Assert the launch started nothing, exits 1 and its last line is ``message``."""
    assert result.nodes == {} and result.rc == 1
    assert result.lines[-1] == CAUGHT + message
    assert [line for line in result.lines if line.startswith('[ERROR]')] == [result.lines[-1]]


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
    result = _launch(description)
    node = result.nodes['gait_planner']
    assert result.rc == 0 and list(result.nodes) == ['gait_planner']
    assert (node.package, node.name) == ('biped_gait_planner', 'gait_planner')
    assert node.condition is None
    default = _arguments(description)['params_file'].default_value
    assert Path(default) == TABLE1 and TABLE1.is_file()
    assert [Path(p) for p in node.parameters] == [TABLE1]  # no argument given: the file alone
    assert node.ros_parameters['timing.double_support_s'] == 0.15  # Table I: T_d
    assert not [line for line in result.lines if 'WARNING' in line or 'ERROR' in line]


def test_the_launch_ends_when_gait_planner_exits(description):
    """Exit 0 (Ctrl-C, SIGTERM): a plain shutdown, ros2 launch exits 0."""
    result = _launch(description, exits={'gait_planner': 0}, use_robot_state_publisher='true')
    assert result.rc == 0 and result.reason == 'gait_planner exited'
    assert not [line for line in result.lines if line.startswith('[ERROR]')]
    assert "[INFO] [robot_state_publisher-2]: sending signal 'SIGINT'" in '\n'.join(result.lines)


def test_a_node_error_exit_ends_the_launch_with_exit_1_naming_it(description):
    """The node prints its reason on stderr and exits 2: the launch's last line names it."""
    reason = "gait_planner: record.directory = '/proc/x': cannot be written (Permission denied)"
    result = _launch(description, exits={'gait_planner': 2}, stderr={
        'gait_planner': f'[INFO] [1.0] [gait_planner]: starting\n{reason}\n'})
    message = (f'gait_planner exited with code 2: {reason} (its last line on stderr, printed '
               'above as [gait_planner-1])')
    assert result.rc == 1 and result.lines[-1] == CAUGHT + message
    assert result.lines[-3] == f'[gait_planner-1] {reason}'
    assert result.lines[-2].startswith('[ERROR] [gait_planner-1]: process has died [pid ')
    # other nodes are shut down after the error line; the exit code stays 1
    result = _launch(description, exits={'gait_planner': 2}, use_rviz='true')
    assert result.rc == 1 and 'rviz2-2' in result.lines[-1]
    assert result.lines[-3] == CAUGHT + ('gait_planner exited with code 2; its reason is on its '
                                         'stderr, printed above as [gait_planner-1] lines')
    result = _launch(description, exits={'gait_planner': -11})
    assert result.rc == 1 and 'exited with code -11 (killed by SIGSEGV)' in result.lines[-1]


def test_robot_state_publisher_is_optional_and_remapped(description):
    arguments = _arguments(description)
    assert arguments['use_robot_state_publisher'].default_value == 'false'
    assert 'robot_state_publisher' not in _launch(description).nodes
    result = _launch(description, use_robot_state_publisher='true')
    rsp = result.nodes['robot_state_publisher']
    assert rsp.package == 'robot_state_publisher' and not result.logs
    assert ('joint_states', '/gait_planner/joint_setpoints') in rsp.remappings
    (params,) = rsp.parameters
    value = params['robot_description']
    # table1.yaml does not set walk.lateral: the robot of the parameter's default walk
    assert value.value == URDF[GaitParams().walk.lateral] and value.value_type is str


@pytest.mark.parametrize('text, argument, lateral', [
    ('gait_planner:\n  ros__parameters:\n    walk:\n      lateral: true\n', '', True),
    ('gait_planner:\n  ros__parameters:\n    walk.lateral: false\n', '', False),
    ('/**:\n  ros__parameters:\n    walk.lateral: true\n', '', True),
    ('/**:\n  ros__parameters:\n    walk.lateral: true\n'
     'gait_planner:\n  ros__parameters:\n    walk.lateral: false\n', '', False),
    ('other_node:\n  ros__parameters:\n    x: 1\n', '', GaitParams().walk.lateral),  # not set
    ('gait_planner:\n  ros__parameters:\n    walk.lateral: true\n', 'false', False),
    ('gait_planner:\n  ros__parameters:\n    walk.lateral: false\n', 'true', True),
])
def test_robot_state_publisher_loads_the_robot_of_walk_lateral(description, tmp_path, text,
                                                               argument, lateral):
    """walk.lateral (the argument, else params_file) true: urdf/biped.urdf; else sagittal."""
    result = _launch(description, use_robot_state_publisher='true', **{'walk.lateral': argument},
                     params_file=_params_file(tmp_path / 'params.yaml', text))
    urdf = result.nodes['robot_state_publisher'].parameters[0]['robot_description'].value
    assert urdf == URDF[lateral]
    joints = set(re.findall(r'<joint name="(\w+)" type="revolute"', urdf))
    assert joints == set(JOINT_NAMES_3D if lateral else JOINT_NAMES)
    if argument:  # given to the node over the file
        assert result.nodes['gait_planner'].ros_parameters['walk.lateral'] is lateral


def test_parameter_arguments_reach_the_node_over_the_params_file(description, tmp_path):
    params_file = _node_file(tmp_path, '    stream:\n      rate_hz: 200.0\n'
                                       '    record.enabled: true\n')
    assert _launch(description, params_file=params_file).nodes[
        'gait_planner'].ros_parameters['stream.rate_hz'] == 200.0
    expected = {'stream.rate_hz': 50.0, 'record.enabled': False, 'record.directory': '123',
                'stream.frame_id': 'map', 'stream.autostart': False}
    result = _launch(description, params_file=params_file, **{
        'stream.rate_hz': '50.0', 'record.enabled': 'false', 'record.directory': '123',
        'stream.frame_id': 'map', 'stream.autostart': 'False'})
    params = result.nodes['gait_planner'].ros_parameters
    assert {name: params[name] for name in expected} == expected
    assert all(type(params[name]) is type(value) for name, value in expected.items())
    for argument in (_arguments(description)[name] for name in [*expected, 'walk.lateral']):
        assert argument.default_value == '' and argument.name in argument.description


@pytest.mark.parametrize('name, rule', [('does_not_exist.yaml', 'no such file'),
                                        ('.', 'is a directory')])
def test_a_missing_params_file_or_a_directory_is_refused_before_anything_starts(
        description, tmp_path, name, rule):
    path = tmp_path / name if name != '.' else tmp_path
    _refused(_launch(description, params_file=str(path), use_rviz='true'),
             f'params_file:={path}: {rule} (it must name a YAML params file)')


@pytest.mark.parametrize('text, rule', [
    (': : [\n', "not valid YAML at line 1 (expected <block end>, but found ':')"),
    ('- 1\n- 2\n', 'not a ROS params file (it must map node names to {ros__parameters: '
                   '{name: value}}, e.g. gait_planner: ros__parameters: ...)'),
    ('other_node:\n  x: 1\n', 'not a ROS params file'),
])
def test_a_params_file_that_is_not_yaml_or_not_a_ros_params_file_is_refused(
        description, tmp_path, text, rule):
    path = _params_file(tmp_path / 'bad.yaml', text)
    result = _launch(description, params_file=path)
    assert result.nodes == {} and result.rc == 1
    assert result.lines[-1].startswith(CAUGHT + f'params_file:={path}: {rule}')


@pytest.mark.parametrize('text, message', [
    ('timing:\n      double_support_s: -0.1', 'timing.double_support_s = -0.1: must be > 0'),
    ("walk.lateral: 'true'", "walk.lateral = 'true': must be a boolean (true or false)"),
    ('stream.rate_hz: 5000.0', 'stream.rate_hz = 5000.0: must be >= 1 and <= 1000'),
    ('no_such.parameter: 1', 'no_such.parameter = 1: unknown parameter'),
])
def test_a_bad_value_in_the_params_file_is_refused_naming_the_parameter(
        description, tmp_path, text, message):
    path = _node_file(tmp_path, f'    {text}\n')
    _refused(_launch(description, params_file=path), f'params_file:={path}: {message}')


def test_rviz_is_optional_with_the_package_config(description):
    """Also: a boolean argument may be True or False."""
    assert _arguments(description)['use_rviz'].default_value == 'false'
    assert 'rviz2' not in _launch(description).nodes
    result = _launch(description, use_rviz='True', use_robot_state_publisher='False')
    assert result.rc == 0 and set(result.nodes) == {'gait_planner', 'rviz2'}
    arguments = result.nodes['rviz2'].arguments
    rviz_file = Path(arguments[arguments.index('-d') + 1])
    assert rviz_file == ROOT / 'rviz' / 'gait.rviz' and rviz_file.is_file()


@pytest.mark.parametrize('arguments, message', [
    ({'use_rviz': 'maybe'}, 'use_rviz:=maybe: must be true or false (or True, False)'),
    ({'use_robot_state_publisher': 'yes'},
     'use_robot_state_publisher:=yes: must be true or false (or True, False)'),
    ({'record.enabled': '1'}, 'record.enabled:=1: must be true or false (or True, False)'),
    ({'walk.lateral': 'TRUE'}, 'walk.lateral:=TRUE: must be true or false (or True, False)'),
    ({'stream.rate_hz': 'fast'}, 'stream.rate_hz:=fast: must be a number (Hz, >= 1 and <= 1000)'),
    ({'stream.rate_hz': '5000'}, 'stream.rate_hz:=5000: must be >= 1 and <= 1000'),
    ({'stream.rate_hz': 'nan'}, 'stream.rate_hz:=nan: must be a finite number'),
    ({'stream.frame_id': ' '}, 'stream.frame_id:= : must be not empty'),
])
def test_a_bad_boolean_or_parameter_argument_is_refused_naming_it(description, arguments,
                                                                  message):
    """A boolean other than true/false, a value that does not convert or breaks a rule."""
    _refused(_launch(description, **arguments), message)


def test_a_rule_between_the_file_and_an_argument_names_both(description, tmp_path):
    path = _node_file(tmp_path, '    walk.lateral: false\n    hip.mode: offsets\n')
    assert _launch(description, params_file=path).rc == 0
    result = _launch(description, params_file=path, **{'walk.lateral': 'true'})
    assert result.nodes == {} and result.rc == 1
    assert result.lines[-1].startswith(CAUGHT + f"params_file:={path}: hip.mode = 'offsets': "
                                       'must be zmp with walk.lateral')
    assert result.lines[-1].endswith('(with walk.lateral:=true)')


def test_the_stand_ins_refuse_as_launch_does(tmp_path):
    """The model itself: choices, a failing OpaqueFunction, a missing params file of a Node."""
    with pytest.raises(RuntimeError, match='is not in provided choices'):
        _DeclareLaunchArgument('a', default_value='c', choices=['x'])
    declared = _DeclareLaunchArgument('a', default_value='x', choices=['x', 'y'])
    result = _launch([declared, _Node(executable='n')], a='z')
    message = 'Argument "a" provided value "z" is not valid. Valid options are: [\'x\', \'y\']'
    assert result.nodes == {} and result.rc == 1 and result.lines == [
        f'[ERROR] [launch.actions.declare_launch_argument]: {message}', CAUGHT + message]

    def fails(context):
        raise ValueError(f'no {_LaunchConfiguration("a").perform(context)}')
    result = _launch([_DeclareLaunchArgument('a', default_value='b'),
                      _OpaqueFunction(function=fails), _Node(executable='n')])
    assert result.nodes == {} and result.rc == 1 and result.lines == [CAUGHT + 'no b']
    node = _Node(executable='n', name='n', parameters=[str(tmp_path / 'none.yaml')])
    result = _launch([node])
    assert result.rc == 0 and node.ros_parameters == {} and result.lines[0] == (
        f'[WARNING] [launch_ros.actions.node]: Parameter file path is not a file: '
        f'{tmp_path / "none.yaml"}')
    with pytest.raises(TypeError):
        _Node(executable='n', on_exit=lambda event: None)


@pytest.mark.parametrize('missing, argument', [('robot_state_publisher',
                                                'use_robot_state_publisher'),
                                               ('rviz2', 'use_rviz')])
def test_a_missing_optional_package_is_said_and_nothing_else_fails(
        launch_file, missing, argument):
    module, installed = launch_file
    installed.discard(missing)
    entities = module.generate_launch_description().entities
    result = _launch(entities, use_robot_state_publisher='true', use_rviz='true')
    assert missing not in result.nodes and 'gait_planner' in result.nodes  # the rest starts
    assert len(result.nodes) == 2 and result.rc == 0
    (log,) = result.logs
    assert f'{argument}:=true but the package {missing} is not installed' in log
