"""What every goal space shares, below the task and the agents: both size arrays by it, and
neither should pull the other's dependencies (physics, networks) in to read it."""

GOAL_SIZE = 3  # every kind's goal is a position in the scene: replay, networks and spaces use it
