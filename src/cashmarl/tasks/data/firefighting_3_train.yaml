# cashmarl team file (format: docs/teams.md)
task: firefighting
split: "train"
description: "Paper appendix table 'Firefighting training robots' (5-robot pool; robots 3-4 repeat robots 2 and 1). A training team is 3 robots drawn from the whole pool without replacement, in random order."
capabilities: [water_capacity, acceleration]
team_size: 3
pool:
  - {water_capacity: 0.3, acceleration: 1.0}  # robot 0
  - {water_capacity: 0.2, acceleration: 2.0}  # robot 1
  - {water_capacity: 0.1, acceleration: 3.0}  # robot 2
  - {water_capacity: 0.1, acceleration: 3.0}  # robot 3
  - {water_capacity: 0.2, acceleration: 2.0}  # robot 4
