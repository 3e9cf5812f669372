"""Error classes of the planning core: one per area."""

from typing import Tuple


class ParameterError(ValueError):
    """
    A parameter value breaks a rule.

    Parameters
    ----------
    name : str
        Dotted parameter name, as in the YAML file and the ROS parameter.
    value : object
        The offending value.
    rule : str
        The rule that the value breaks, in words.

    """

    def __init__(self, name: str, value: object, rule: str) -> None:
        self.name = name
        self.value = value
        self.rule = rule
        super().__init__(f'{name} = {value!r}: {rule}')

    def __reduce__(self) -> Tuple[type, Tuple[object, ...]]:
        """Return how to rebuild the error (it crosses to and from a planning process)."""
        return type(self), (self.name, self.value, self.rule)


class PlanningError(RuntimeError):
    """
    A walk cannot be planned with the given parameters and terrain.

    The message names the step (1-based swing index) and the time or the reason.
    The optional ``name`` is the parameter that would have to change.

    """

    def __init__(self, message: str, name: str | None = None, step: int | None = None,
                 time_s: float | None = None) -> None:
        self.name = name
        self.step = step
        self.time_s = time_s
        super().__init__(message)

    def __reduce__(self) -> Tuple[type, Tuple[object, ...]]:
        """Return how to rebuild the error (it crosses to and from a planning process)."""
        return type(self), (self.args[0], self.name, self.step, self.time_s)
