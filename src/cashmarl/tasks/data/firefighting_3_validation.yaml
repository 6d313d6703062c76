# cashmarl team file (format: docs/teams.md)
task: firefighting
split: "validation"
description: "validation teams: the paper's test-team generator, seed 2026 (not the paper's test table)"
capabilities: [water_capacity, acceleration]
team_size: 3
teams:
  # team 0
  - - {water_capacity: 0.06, acceleration: 3.32}
    - {water_capacity: 0.24, acceleration: 1.93}
    - {water_capacity: 0.44, acceleration: 0.68}
  # team 1
  - - {water_capacity: 0.08, acceleration: 3.45}
    - {water_capacity: 0.22, acceleration: 1.35}
    - {water_capacity: 0.47, acceleration: 0.65}
  # team 2
  - - {water_capacity: 0.09, acceleration: 3.46}
    - {water_capacity: 0.21, acceleration: 2.27}
    - {water_capacity: 0.48, acceleration: 0.76}
  # team 3
  - - {water_capacity: 0.09, acceleration: 3.22}
    - {water_capacity: 0.21, acceleration: 1.68}
    - {water_capacity: 0.43, acceleration: 0.61}
  # team 4
  - - {water_capacity: 0.07, acceleration: 3.22}
    - {water_capacity: 0.23, acceleration: 2.33}
    - {water_capacity: 0.4, acceleration: 0.72}
  # team 5
  - - {water_capacity: 0.07, acceleration: 3.1}
    - {water_capacity: 0.23, acceleration: 2.19}
    - {water_capacity: 0.44, acceleration: 0.65}
  # team 6
  - - {water_capacity: 0.06, acceleration: 3.44}
    - {water_capacity: 0.24, acceleration: 2.59}
    - {water_capacity: 0.46, acceleration: 0.67}
  # team 7
  - - {water_capacity: 0.09, acceleration: 3.28}
    - {water_capacity: 0.21, acceleration: 1.87}
    - {water_capacity: 0.49, acceleration: 0.66}
  # team 8
  - - {water_capacity: 0.08, acceleration: 3.16}
    - {water_capacity: 0.22, acceleration: 1.52}
    - {water_capacity: 0.47, acceleration: 0.61}
  # team 9
  - - {water_capacity: 0.07, acceleration: 3.29}
    - {water_capacity: 0.23, acceleration: 1.38}
    - {water_capacity: 0.47, acceleration: 0.77}
