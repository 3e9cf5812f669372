"""
The custom-data keys of a bag: one set, for the node, the recorder, verify and recover.

Every value is a string.  One version and one summary per bag:

================================  ===========================================================
key                               value, and who writes it
================================  ===========================================================
``gait_planner.request``          YAML of ``plan.request``; ``plan_from_request`` re-plans the
                                  identical walk from it (the node; verify requires it)
``gait_planner.walk_start_ns``    stamp of the walk's sample 0, integer ns (the node; verify
                                  requires it)
``gait_planner.rate_hz``          stream rate, e.g. ``'1000.0'`` (the node; optional for
                                  verify: with it, every stamp must lie on the grid
                                  ``start + floor(k * 1e9 / rate)``)
``gait_planner.params``           every parameter of the walk, the node-only ones
                                  (``record.max_bag_bytes``, ...) included, as a ROS params
                                  file (the node; for people: the request has the model's)
``gait_planner.walk``             the node's walk number (the node; for people)
``gait_planner.version``          package version (the recorder, at the start)
``gait_planner.summary``          JSON: the plan's summary (the node, at the start), replaced
                                  at close by the summary given to ``BagRecorder.close`` (the
                                  plan's, the walk number and how the walk ended)
``recorder``                      YAML: storage, message counts, dropped messages, error (the
                                  recorder, at close)
``recovered_from``                the bag a recovered bag was salvaged from (recover)
``recovered_messages``            messages in the recovered bag (recover)
================================  ===========================================================

Bags recorded before this module existed carry the version and the summary twice: the node's
keys above and the recorder's :data:`LEGACY_KEYS` (``package_version``, ``summary`` in YAML).
Nothing requires either, so those bags (and bags with only the legacy keys) still verify.
"""

KEY_REQUEST = 'gait_planner.request'
KEY_WALK_START = 'gait_planner.walk_start_ns'
KEY_RATE = 'gait_planner.rate_hz'
KEY_PARAMS = 'gait_planner.params'
KEY_WALK = 'gait_planner.walk'
KEY_VERSION = 'gait_planner.version'
KEY_SUMMARY = 'gait_planner.summary'
KEY_RECORDER = 'recorder'
KEY_RECOVERED_FROM = 'recovered_from'
KEY_RECOVERED_MESSAGES = 'recovered_messages'

#: The recorder's own names of the version and the summary in older bags: key -> legacy key.
LEGACY_KEYS = {KEY_VERSION: 'package_version', KEY_SUMMARY: 'summary'}
