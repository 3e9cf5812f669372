"""
harness: the node-process harness shared by the tests (``test/``) and the benchmarks (``bench/``).

Not part of the installed package (``setup.py`` leaves it out); ``test/conftest.py`` and the
bench scripts put the work tree on ``sys.path`` so that ``import harness`` finds it.

- :mod:`harness.node`: start the gait_planner node as its own process, an rclpy client node
  spun in the caller's process, waiting and header stamps;
- :mod:`harness.reliability`: persistent service clients, parameter messages, CPU hogs, RSS
  and stamp-gap checks;
- :mod:`harness.service_fuzz`: the seeded hostile ``~/plan`` / ``~/start`` requests;
- :mod:`harness.param_fuzz`: the seeded parameter updates and the model that predicts the
  node's answer to each.
"""
