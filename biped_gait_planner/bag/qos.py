"""QoS of a recorded topic, as offered by the publisher and stored in the bag metadata."""

from dataclasses import dataclass

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

RELIABILITIES = ('reliable', 'best_effort')
DURABILITIES = ('volatile', 'transient_local')
_ZERO = QosTime(0, 0)


@dataclass(frozen=True)
class QosSpec:
    """
    The QoS that a publisher offers, in the terms ``ros2 bag play`` re-offers.

    Parameters
    ----------
    reliability : str
        ``'reliable'`` or ``'best_effort'``.
    durability : str
        ``'volatile'`` or ``'transient_local'``.
    history_depth : int
        Depth of the keep-last history, at least 1.

    """

    reliability: str = 'reliable'
    durability: str = 'volatile'
    history_depth: int = 10

    def __post_init__(self):
        """Check the fields."""
        if self.reliability not in RELIABILITIES:
            raise ValueError(f'reliability = {self.reliability!r}: must be one of '
                             f'{", ".join(RELIABILITIES)}')
        if self.durability not in DURABILITIES:
            raise ValueError(f'durability = {self.durability!r}: must be one of '
                             f'{", ".join(DURABILITIES)}')
        if (not isinstance(self.history_depth, int) or isinstance(self.history_depth, bool)
                or self.history_depth < 1):
            raise ValueError(f'history_depth = {self.history_depth!r}: must be an integer >= 1')

    def to_rosbags(self) -> Qos:
        """Return the rosbags QoS profile (keep-last, automatic liveliness, default times)."""
        return Qos(
            history=QosHistory.KEEP_LAST,
            depth=self.history_depth,
            reliability=QosReliability[self.reliability.upper()],
            durability=QosDurability[self.durability.upper()],
            deadline=_ZERO,
            lifespan=_ZERO,
            liveliness=QosLiveliness.AUTOMATIC,
            liveliness_lease_duration=_ZERO,
            avoid_ros_namespace_conventions=False,
        )

    @classmethod
    def from_rosbags(cls, profiles) -> 'QosSpec':
        """
        Return the spec of the first rosbags profile in ``profiles`` (default if none).

        Reliability and durability that are not one of the two known values (system default,
        best available) map to ``reliable`` and ``volatile``; a depth of 0 maps to 10.

        """
        if not profiles:
            return cls()
        qos = profiles[0]
        reliability = ('best_effort' if qos.reliability == QosReliability.BEST_EFFORT
                       else 'reliable')
        durability = ('transient_local' if qos.durability == QosDurability.TRANSIENT_LOCAL
                      else 'volatile')
        depth = qos.depth if qos.depth and qos.depth > 0 else 10
        return cls(reliability, durability, int(depth))
