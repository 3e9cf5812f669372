"""
Test isolation (SPEC 13): a test's ROS domain is claimed, not drawn at random.

Two runs of the suite on one machine once met in the same domain (random ids in 1..100); now
each domain is held with a lock file for as long as its fixture lives.
"""

import subprocess
import sys

from conftest import claim_domain, DOMAIN_LOCKS, session_domain

PROBE = """
import fcntl, sys
with open(sys.argv[1], 'w') as lock:
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        print('held')
    else:
        print('free')
"""


def _probe(domain_id):
    out = subprocess.run([sys.executable, '-c', PROBE, str(DOMAIN_LOCKS / f'{domain_id}.lock')],
                         capture_output=True, text=True, timeout=60)
    return out.stdout.strip()


def test_a_claimed_domain_is_held_from_other_processes_until_released():
    first, lock = claim_domain()
    second, other = claim_domain()
    try:
        assert first != second and 1 <= first <= 100 and 1 <= second <= 100
        assert _probe(first) == 'held' and _probe(second) == 'held'
    finally:
        lock.close()
        other.close()
    assert _probe(first) == 'free'


def test_the_session_and_the_fixtures_hold_their_domains(ros_env):
    assert _probe(session_domain()) == 'held'                     # the session's
    assert _probe(int(ros_env['ROS_DOMAIN_ID'])) == 'held'        # this test's
    assert int(ros_env['ROS_DOMAIN_ID']) != session_domain()
