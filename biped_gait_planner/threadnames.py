"""
Names of the package's threads as the operating system shows them.

``top -H -p PID`` and ``/proc/PID/task/*/comm`` then tell the streaming thread, the bag
writers and the planner's helpers apart. The threads are created with these names (the bag
writer's followed by its bag) and, as Python 3.11 does not pass a thread's name to the OS, each
passes it there when it starts (:func:`name_os_thread`). The benchmark reads the bag writers'
CPU this way.
"""

import threading

#: The OS names of the package's long-lived threads (at most 15 characters each).
STREAM = 'gait_stream'
PREFETCH = 'gait_prefetch'
FINISHER = 'gait_finisher'
CLOSER = 'gait_closer'
BAG_WRITER = 'bag_writer'


def name_os_thread() -> bool:
    """
    Give the calling thread its Python name's first word (at most 15 characters) in ``/proc``.

    Returns
    -------
    bool
        True when the name was set (Linux), False elsewhere or when ``/proc`` is read-only.

    """
    name = threading.current_thread().name.split()[0][:15]
    try:
        with open(f'/proc/self/task/{threading.get_native_id()}/comm', 'w') as comm:
            comm.write(name)
        return True
    except OSError:
        return False
