"""The full-knowledge expert planner: BFS navigation, ALFRED's subgoal sequences, the loop."""
