"""
Verify many bags in one go (``biped_gait verify BAG...``): a verdict per bag, and totals.

Each bag is verified by :func:`~biped_gait_planner.bag.verify.verify_bag`, one after the
other; a bag that cannot be read or re-planned (a ``BagError``: missing, not a bag, damaged,
recorded without its plan) fails alone, with the reason, and the bags after it are still
verified.  :meth:`VerifyReport.to_mapping` is the JSON summary of ``verify --json``::

    {"passed": bool,                       # every bag passed (and there was one)
     "totals": {"bags", "passed", "failed", "errors", "samples", "values",
                "differing_values", "largest_deviation"},
     "bags": [{"bag", "path", "passed", "line", "error", "reason", "samples", "values",
               "differing_values", "largest_deviation", "largest", "first_difference",
               "samples_by_topic", "largest_by_topic"}, ...]}

``largest`` and ``first_difference`` are a :class:`~biped_gait_planner.bag.verify.Difference`
as a mapping (``topic``, ``index``, ``stamp_ns``, ``t_s``, ``channel``, ``field``,
``recorded``, ``expected``, ``deviation``) or None; a number that is not finite (the
``deviation`` of a structural difference, a NaN recorded) is None, so the summary is strict
JSON.
"""

from dataclasses import dataclass, fields
import math
from typing import Callable, Iterable, Optional

from .errors import BagError
from .verify import Difference, verify_bag, VerifyResult


def json_value(value):
    """
    Return ``value`` ready for strict JSON.

    Parameters
    ----------
    value : object
        A number, string, list or tuple (of those), or None.

    Returns
    -------
    object
        Tuples as lists, and floats that are not finite as None.

    """
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def difference_mapping(diff: Optional[Difference]) -> Optional[dict]:
    """Return a :class:`Difference` as a JSON-ready mapping of its fields (None for None)."""
    if diff is None:
        return None
    return {f.name: json_value(getattr(diff, f.name)) for f in fields(diff)}


@dataclass(frozen=True)
class BagVerdict:
    """
    One bag of :func:`verify_bags`: its comparison, or why it could not be compared.

    Attributes
    ----------
    bag : str
        The bag as it was given.
    path : str
        The bag folder (``result.path``, or the folder the error names).
    result : VerifyResult or None
        The comparison; None when the bag could not be read or re-planned.
    error : str or None
        Why the bag could not be read or re-planned (the ``BagError``'s reason), else None.

    """

    bag: str
    path: str
    result: Optional[VerifyResult] = None
    error: Optional[str] = None

    @property
    def ok(self) -> bool:
        """Return whether the bag was compared and passed."""
        return self.result is not None and self.result.ok

    def describe(self) -> str:
        """Return the bag's PASS or FAIL line, as ``biped_gait verify`` prints it."""
        if self.result is not None:
            return self.result.describe()
        return f'FAIL {self.path}: {self.error}'

    def to_mapping(self) -> dict:
        """Return the bag's entry of the JSON summary (see the module docstring)."""
        r = self.result
        if r is None:
            return {'bag': self.bag, 'path': self.path, 'passed': False,
                    'line': self.describe(), 'error': self.error, 'reason': None,
                    'samples': 0, 'values': 0, 'differing_values': 0,
                    'largest_deviation': None, 'largest': None, 'first_difference': None,
                    'samples_by_topic': {}, 'largest_by_topic': {}}
        return {'bag': self.bag, 'path': self.path, 'passed': r.ok, 'line': self.describe(),
                'error': None, 'reason': r.reason, 'samples': r.samples_compared,
                'values': r.values_compared, 'differing_values': r.differing_values,
                'largest_deviation': json_value(r.largest_deviation),
                'largest': difference_mapping(r.largest),
                'first_difference': difference_mapping(r.first_difference),
                'samples_by_topic': dict(r.samples_by_topic),
                'largest_by_topic': {k: json_value(v) for k, v in r.largest_by_topic.items()}}


@dataclass(frozen=True)
class VerifyReport:
    """
    Outcome of :func:`verify_bags`.

    Attributes
    ----------
    verdicts : tuple of BagVerdict
        One per bag, in the order given.

    """

    verdicts: tuple

    @property
    def ok(self) -> bool:
        """Return whether there was a bag and every bag passed."""
        return bool(self.verdicts) and all(v.ok for v in self.verdicts)

    def totals(self) -> dict:
        """Return the counts over all bags (the ``totals`` of the JSON summary)."""
        results = [v.result for v in self.verdicts if v.result is not None]
        passed = sum(1 for v in self.verdicts if v.ok)
        largest = max((r.largest_deviation for r in results), default=0.0)
        return {'bags': len(self.verdicts), 'passed': passed,
                'failed': len(self.verdicts) - passed,
                'errors': len(self.verdicts) - len(results),
                'samples': sum(r.samples_compared for r in results),
                'values': sum(r.values_compared for r in results),
                'differing_values': sum(r.differing_values for r in results),
                'largest_deviation': json_value(largest)}

    def to_mapping(self) -> dict:
        """Return the JSON summary: ``passed``, ``totals`` and ``bags``."""
        return {'passed': self.ok, 'totals': self.totals(),
                'bags': [v.to_mapping() for v in self.verdicts]}


def verify_bags(paths: Iterable, progress: Optional[Callable] = None) -> VerifyReport:
    """
    Verify each bag with ``verify_bag``; a bag that cannot be read fails alone.

    Parameters
    ----------
    paths : iterable of str or os.PathLike
        The bags, verified one after the other in this order.
    progress : callable, optional
        Called with each :class:`BagVerdict` as soon as its bag is done.

    Returns
    -------
    VerifyReport
        A verdict per bag; a bag whose ``verify_bag`` raised ``BagError`` has ``error`` set
        and no ``result``.  Nothing is printed.

    """
    verdicts = []
    for path in paths:
        try:
            result = verify_bag(path)
            verdict = BagVerdict(bag=str(path), path=result.path, result=result)
        except BagError as err:
            verdict = BagVerdict(bag=str(path), path=err.path, error=err.reason)
        verdicts.append(verdict)
        if progress is not None:
            progress(verdict)
    return VerifyReport(tuple(verdicts))
