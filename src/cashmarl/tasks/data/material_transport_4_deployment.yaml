# Material Transport: the paper's five hardware deployment teams (Table "Material transport deployment teams").
# The paper lists the slow robots first; here robots 0-1 are the fast robots and 2-3 the slow ones (the task's order).
task: material_transport
split: deployment
description: "paper deployment teams, robots reordered fast-first"
capabilities: [speed, capacity]
team_size: 4
teams:
  - [[0.40, 6], [0.40, 6], [0.25, 20], [0.25, 20]]
  - [[0.55, 6], [0.55, 6], [0.30, 22], [0.30, 22]]
  - [[0.55, 6], [0.55, 6], [0.20, 20], [0.20, 20]]
  - [[0.50, 12], [0.50, 12], [0.30, 16], [0.30, 16]]
  - [[0.60, 12], [0.60, 12], [0.10, 14], [0.10, 14]]
