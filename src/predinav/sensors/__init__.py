"""Real range sensors: scans, their depth model, scans into contexts, log readers.

- :mod:`~predinav.sensors.scan`: :class:`RangeScan`, :class:`RangeSensorModel`,
  :class:`ScanContextParams`;
- :mod:`~predinav.sensors.adapter`: :func:`scan_to_context`;
- :mod:`~predinav.sensors.carmen`: CARMEN ``ROBOTLASER1`` lines;
- :mod:`~predinav.sensors.g2o`: g2o ``VERTEX_SE2`` / ``EDGE_SE2`` pose graphs and their optimum;
- :mod:`~predinav.sensors.rosbag`: ROS 2 ``sensor_msgs/LaserScan`` in rosbag2 (extra ``ros``);
- :mod:`~predinav.sensors.killian`: the MIT Killian Court log from ``rtb-data`` (extra ``data``).
"""

from predinav.sensors.adapter import scan_to_context
from predinav.sensors.scan import RangeScan, RangeSensorModel, ScanContextParams, ScanError

__all__ = ["RangeScan", "RangeSensorModel", "ScanContextParams", "ScanError", "scan_to_context"]
