"""
Bag helpers of the tests: the recorder helper process and the ``ros_distro`` a bag states.

Imported by ``test_bag_recorder.py``, ``test_bag_signals.py`` and ``test_bag_recover.py``.
"""

from pathlib import Path
import sqlite3
import subprocess
import sys

from mcap.reader import make_reader
import yaml

#: The helper process that records two JointState topics at 1 kHz (``bag_record_helper.py``).
HELPER = Path(__file__).with_name('bag_record_helper.py')
ROOT = Path(__file__).resolve().parents[2]


def start_helper(directory, env, *args):
    """Start the recorder helper and return (process, bag path) once it records."""
    env = dict(env)
    env['PYTHONPATH'] = str(ROOT) + (':' + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    proc = subprocess.Popen([sys.executable, str(HELPER), str(directory), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = proc.stdout.readline()
    if not line.startswith('READY '):
        proc.kill()
        raise AssertionError(f'helper did not start: {line!r} {proc.stderr.read()}')
    return proc, Path(line.split(' ', 1)[1].strip())


def stored_ros_distros(path):
    """Return every ros_distro a closed bag states: metadata.yaml and its storage file's."""
    document = yaml.safe_load((path / 'metadata.yaml').read_text())
    found = {'metadata.yaml': document['rosbag2_bagfile_information']['ros_distro']}
    for mcap_file in path.glob('*.mcap'):
        with mcap_file.open('rb') as stream:
            meta = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
        found['mcap'] = yaml.safe_load(meta['rosbag2']['serialized_metadata'])['ros_distro']
    for db3 in path.glob('*.db3'):
        with sqlite3.connect(db3) as conn:
            found['schema'] = conn.execute('SELECT ros_distro FROM schema').fetchone()[0]
            text = conn.execute('SELECT metadata FROM metadata').fetchone()[0]
        found['sqlite metadata'] = yaml.safe_load(text)['ros_distro']
    return found
