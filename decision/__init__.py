"""decision: what the wheelchair or robot does with the estimates.

* :mod:`decision.freespace`: the Bayesian Recursive freespace decision: pass when the averaged
  posterior reaches 0.8
* :mod:`decision.avoidance`: steering and speed from a binary histogram with a 0.5 m safety
  distance, and VFH+ as the baseline
* :mod:`decision.planning`: planner-facing track views, orientation-aware keep-out costmaps,
  predicted paths
* :mod:`decision.pipeline`: the end-to-end demo, tracking and scoring ROS bags, freespace from
  image files
* :mod:`decision.cli`: the ``wheelsense`` command
* :mod:`decision.report_figures`: the report's figures
"""
