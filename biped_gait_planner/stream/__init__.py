"""
The walk being streamed, and the threads that carry it: no rclpy here (a test proves it).

``streamer`` publishes samples on absolute deadlines (the streaming thread); ``session`` holds
the walk state machine the plan service continues from; ``recording`` the bags' lifecycle and
their closer thread; ``finisher`` the work done after a ~/plan answer. The node (``ros/``) only
wires them to ROS: publishers are passed in as callables.
"""
