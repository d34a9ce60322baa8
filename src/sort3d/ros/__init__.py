"""ROS 2 integration: the ``sort3d`` node (``sort3d ros``) and its round-trip benchmark.

- ``convert``: ROS-free conversions (MarkerArray object maps <-> native objects, results -> goal pose,
  route, RViz markers as plain data);
- ``core``: the live map and the query logic (``GroundingCore``), no rclpy;
- ``node``: the rclpy node (imports rclpy: import it lazily; needs ``pip install 'sort3d[ros]'``);
- ``bench``: ``sort3d bench ros`` (query published -> ``/goal_pose`` received).
"""

ROS_HINT = "the ROS 2 node needs the ros extra: pip install 'sort3d[ros]'"
