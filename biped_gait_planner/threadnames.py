"""
Names of the package's threads as the operating system shows them.

``top -H -p PID`` and ``/proc/PID/task/*/comm`` then tell the streaming thread, the bag
writers and the planner's helpers apart. The threads are created with these names (the bag
writer's followed by its bag) and, as Python 3.11 does not pass a thread's name to the OS, each
sets it there when it starts. The benchmark reads the bag writers' CPU this way.
"""

import threading

#: The OS names of the package's long-lived threads (at most 15 characters each).
STREAM = 'gait_stream'
PREFETCH = 'gait_prefetch'
FINISHER = 'gait_finisher'
CLOSER = 'gait_closer'
BAG_WRITER = 'bag_writer'


def set_os_thread_name(name: str) -> bool:
    """
    Give the calling thread ``name`` (cut to 15 characters) in ``/proc``; False if refused.

    Parameters
    ----------
    name : str
        The name, e.g. :data:`BAG_WRITER`.

    Returns
    -------
    bool
        True when the name was set (Linux), False elsewhere or when ``/proc`` is read-only.

    """
    try:
        with open(f'/proc/self/task/{threading.get_native_id()}/comm', 'w') as comm:
            comm.write(name[:15])
        return True
    except OSError:
        return False
