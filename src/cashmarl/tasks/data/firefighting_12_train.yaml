# cashmarl team file (format: docs/teams.md)
task: firefighting
split: "train"
description: "Paper appendix table '12 agent Firefighting training teams' (24-robot pool; robots 12-23 repeat robots 0-11). A training team is 12 robots drawn from the whole pool without replacement, in random order."
capabilities: [water_capacity, acceleration]
team_size: 12
pool:
  - {water_capacity: 0.07, acceleration: 2.31}  # robot 0
  - {water_capacity: 0.09, acceleration: 1.74}  # robot 1
  - {water_capacity: 0.07, acceleration: 2.63}  # robot 2
  - {water_capacity: 0.06, acceleration: 2.84}  # robot 3
  - {water_capacity: 0.06, acceleration: 1.33}  # robot 4
  - {water_capacity: 0.1, acceleration: 2.66}  # robot 5
  - {water_capacity: 0.09, acceleration: 1.89}  # robot 6
  - {water_capacity: 0.09, acceleration: 2.98}  # robot 7
  - {water_capacity: 0.15, acceleration: 2.48}  # robot 8
  - {water_capacity: 0.19, acceleration: 2.13}  # robot 9
  - {water_capacity: 0.19, acceleration: 2.56}  # robot 10
  - {water_capacity: 0.16, acceleration: 1.99}  # robot 11
  - {water_capacity: 0.07, acceleration: 2.31}  # robot 12
  - {water_capacity: 0.09, acceleration: 1.74}  # robot 13
  - {water_capacity: 0.07, acceleration: 2.63}  # robot 14
  - {water_capacity: 0.06, acceleration: 2.84}  # robot 15
  - {water_capacity: 0.06, acceleration: 1.33}  # robot 16
  - {water_capacity: 0.1, acceleration: 2.66}  # robot 17
  - {water_capacity: 0.09, acceleration: 1.89}  # robot 18
  - {water_capacity: 0.09, acceleration: 2.98}  # robot 19
  - {water_capacity: 0.15, acceleration: 2.48}  # robot 20
  - {water_capacity: 0.19, acceleration: 2.13}  # robot 21
  - {water_capacity: 0.19, acceleration: 2.56}  # robot 22
  - {water_capacity: 0.16, acceleration: 1.99}  # robot 23
