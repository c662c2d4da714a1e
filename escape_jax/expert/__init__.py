"""The full-knowledge expert planner: BFS navigation (nav), where to stand (poses), ALFRED's
subgoal sequences (planner), the runs over episodes (run)."""
