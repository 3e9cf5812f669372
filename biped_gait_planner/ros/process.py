"""
Process tuning of the node: glibc's malloc and the garbage collector.

Many executor threads would each keep a malloc arena, and glibc's dynamic mmap threshold
keeps the planner's large temporary arrays in the heap after they are freed; the objects
loaded at start-up (modules, parameters, the first plan) live as long as the node and are
kept out of the collector's scans, which would pause answers for milliseconds.
"""

import gc

#: Allocations from this size on are mmapped, and so returned to the system when freed.
MMAP_THRESHOLD_BYTES = 256 * 1024
#: glibc's mallopt parameters.
_M_ARENA_MAX, _M_MMAP_THRESHOLD = -8, -3


def _libc():
    try:
        import ctypes
        return ctypes.CDLL('libc.so.6')
    except OSError:  # not glibc
        return None


_LIBC = _libc()


def limit_malloc_arenas(count: int = 2) -> None:
    """
    Use at most ``count`` glibc malloc arenas, and a fixed mmap threshold.

    glibc's own threshold rises after each large free, so that the plans' large temporary
    arrays (the ZMP hip fit's) came from the heap and stayed resident.
    """
    if _LIBC is not None and hasattr(_LIBC, 'mallopt'):
        _LIBC.mallopt(_M_ARENA_MAX, count)
        _LIBC.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)


def trim_heap() -> None:
    """Give the heap's free memory back to the system (glibc ``malloc_trim``)."""
    if _LIBC is not None and hasattr(_LIBC, 'malloc_trim'):
        _LIBC.malloc_trim(0)


def freeze_startup_objects() -> None:
    """Collect once, then keep every object alive now out of the collector's scans."""
    gc.collect()
    gc.freeze()
