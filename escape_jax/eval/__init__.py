"""Evaluation: ALFRED's metrics (metrics.py) and the perception metrics (perception.py,
run_perception.py). Kept free of heavy imports: the CLI reads the default below to build its
help."""

# `escape eval perception` scores the first this many trajectories of a split (the README's
# perception figures were measured so).
PERCEPTION_TRAJECTORIES = 40
