# cashmarl team file (format: docs/teams.md)
task: firefighting
split: "test"
description: "Paper appendix table 'Firefighting testing teams' (out-of-distribution; member order small, medium, big is kept)."
capabilities: [water_capacity, acceleration]
team_size: 3
teams:
  # team 0
  - - {water_capacity: 0.09, acceleration: 3.43}
    - {water_capacity: 0.21, acceleration: 2.94}
    - {water_capacity: 0.42, acceleration: 0.75}
  # team 1
  - - {water_capacity: 0.09, acceleration: 3.41}
    - {water_capacity: 0.21, acceleration: 3.0}
    - {water_capacity: 0.48, acceleration: 0.63}
  # team 2
  - - {water_capacity: 0.05, acceleration: 3.46}
    - {water_capacity: 0.25, acceleration: 2.76}
    - {water_capacity: 0.44, acceleration: 0.6}
  # team 3
  - - {water_capacity: 0.08, acceleration: 3.23}
    - {water_capacity: 0.23, acceleration: 2.8}
    - {water_capacity: 0.5, acceleration: 0.61}
  # team 4
  - - {water_capacity: 0.09, acceleration: 3.14}
    - {water_capacity: 0.21, acceleration: 1.16}
    - {water_capacity: 0.47, acceleration: 0.86}
  # team 5
  - - {water_capacity: 0.06, acceleration: 3.45}
    - {water_capacity: 0.24, acceleration: 2.08}
    - {water_capacity: 0.46, acceleration: 0.76}
  # team 6
  - - {water_capacity: 0.08, acceleration: 3.06}
    - {water_capacity: 0.22, acceleration: 1.08}
    - {water_capacity: 0.48, acceleration: 0.56}
  # team 7
  - - {water_capacity: 0.07, acceleration: 3.04}
    - {water_capacity: 0.23, acceleration: 2.37}
    - {water_capacity: 0.45, acceleration: 0.56}
  # team 8
  - - {water_capacity: 0.09, acceleration: 3.36}
    - {water_capacity: 0.21, acceleration: 2.2}
    - {water_capacity: 0.49, acceleration: 0.64}
  # team 9
  - - {water_capacity: 0.09, acceleration: 3.26}
    - {water_capacity: 0.21, acceleration: 2.59}
    - {water_capacity: 0.47, acceleration: 0.64}
