"""Error classes of the bag area: one family, rooted at :class:`BagError`."""


class BagError(RuntimeError):
    """
    A bag cannot be written, read, verified, recovered or replayed.

    Parameters
    ----------
    path : str or os.PathLike
        The bag, or the folder of the bags, that the error is about.
    reason : str
        What went wrong, in words.

    """

    def __init__(self, path, reason):
        self.path = str(path)
        self.reason = reason
        super().__init__(f'{self.path}: {reason}')


class RecordError(BagError):
    """A bag cannot be created or written (folder, disk, size limit, message)."""


class BagReadError(BagError):
    """A bag cannot be opened or read (missing, not a bag, truncated, unknown type)."""
