# Predator Capture Prey: the paper's five hardware deployment teams (Table "Predator capture prey deployment
# teams"). The paper lists the capture robots first as (capture, sensing); here robots 0-1 are the predators and
# 2-3 the capture robots, each as (sensing_radius, capture_radius) (the task's order).
task: predator_capture_prey
split: deployment
description: "paper deployment teams, robots reordered predators-first"
capabilities: [sensing_radius, capture_radius]
team_size: 4
teams:
  - [[0.20, 0.0], [0.20, 0.0], [0.0, 0.15], [0.0, 0.15]]
  - [[0.35, 0.0], [0.35, 0.0], [0.0, 0.15], [0.0, 0.15]]
  - [[0.30, 0.0], [0.30, 0.0], [0.0, 0.125], [0.0, 0.125]]
  - [[0.40, 0.0], [0.40, 0.0], [0.0, 0.20], [0.0, 0.20]]
  - [[0.35, 0.0], [0.35, 0.0], [0.0, 0.10], [0.0, 0.10]]
