"""perception: from laser scans and stereo pairs to detections with calibrated probabilities.

* :mod:`perception.scan`: :class:`~perception.scan.LaserScan` (as ``sensor_msgs/LaserScan``)
  and simulated scanner presets with their noise models
* :mod:`perception.io`: ROS1 / ROS2 / MCAP bags: scans, pose arrays, leg_tracker people;
  writing simulated runs
* :mod:`perception.poses`: the sensor's pose at each scan from a bag's ``/tf`` or odometry
* :mod:`perception.simulation`: a ray-cast 2D laser world with wheelchairs, people and
  scenarios
* :mod:`perception.segmentation`: line (wall) removal, DBSCAN, a jump-distance baseline
* :mod:`perception.features`: the paper's 100x100 raster and geometric cluster features
* :mod:`perception.classifiers`: the paper's models, calibration, evaluation, safe
  persistence, training the shipped models
* :mod:`perception.datasets`: labelled cluster datasets from simulated scans
* :mod:`perception.pipeline`: :class:`~perception.pipeline.LaserDetector`: scan -> detections
* :mod:`perception.stereo`: SAD disparity, 3D point map, 2D distance map, gap measurement
* :mod:`perception.stereo_render`: synthetic rectified stereo pairs of doorways, with ground
  truth

``LaserDetector.default()`` loads the shipped wheelchair models (``"leg"`` the leg models).
"""
