# `pip install -e ".[docs]" && mkdocs serve` renders docs/ as a site.
site_name: wheelsense
docs_dir: docs
nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Concepts:
      - Conventions: concepts/conventions.md
      - Discrete Bayes filter: concepts/discrete_bayes.md
      - Kalman family: concepts/kalman.md
  - Laser world: laser_world.md
  - Detection and orientation: detection.md
  - Detection, generalisation: detection_generalisation.md
  - Tracking: tracking.md
  - Wheelchair motion (DROW): wheelchair_motion.md
  - Freespace from stereo: freespace.md
  - Planning outputs: planning.md
  - Demo and CLI: demo.md
  - API reference: api.md
  - Benchmarks: benchmarks.md
