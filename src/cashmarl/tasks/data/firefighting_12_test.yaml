# cashmarl team file (format: docs/teams.md)
task: firefighting
split: "test"
description: "Paper appendix table '12 agent Firefighting testing teams' (robots 0-3 small, 4-7 medium, 8-11 big)."
capabilities: [water_capacity, acceleration]
team_size: 12
teams:
  # team 0
  - - {water_capacity: 0.04, acceleration: 3.49}
    - {water_capacity: 0.04, acceleration: 3.34}
    - {water_capacity: 0.04, acceleration: 3.33}
    - {water_capacity: 0.04, acceleration: 3.01}
    - {water_capacity: 0.1, acceleration: 2.96}
    - {water_capacity: 0.11, acceleration: 1.28}
    - {water_capacity: 0.1, acceleration: 2.97}
    - {water_capacity: 0.1, acceleration: 2.35}
    - {water_capacity: 0.23, acceleration: 0.62}
    - {water_capacity: 0.23, acceleration: 0.81}
    - {water_capacity: 0.22, acceleration: 0.52}
    - {water_capacity: 0.25, acceleration: 0.76}
  # team 1
  - - {water_capacity: 0.05, acceleration: 3.0}
    - {water_capacity: 0.04, acceleration: 3.23}
    - {water_capacity: 0.03, acceleration: 3.43}
    - {water_capacity: 0.05, acceleration: 3.35}
    - {water_capacity: 0.1, acceleration: 1.51}
    - {water_capacity: 0.11, acceleration: 1.89}
    - {water_capacity: 0.11, acceleration: 1.56}
    - {water_capacity: 0.1, acceleration: 1.97}
    - {water_capacity: 0.22, acceleration: 0.92}
    - {water_capacity: 0.24, acceleration: 0.97}
    - {water_capacity: 0.2, acceleration: 0.82}
    - {water_capacity: 0.22, acceleration: 0.64}
  # team 2
  - - {water_capacity: 0.03, acceleration: 3.04}
    - {water_capacity: 0.03, acceleration: 3.15}
    - {water_capacity: 0.04, acceleration: 3.35}
    - {water_capacity: 0.04, acceleration: 3.03}
    - {water_capacity: 0.11, acceleration: 2.5}
    - {water_capacity: 0.11, acceleration: 2.71}
    - {water_capacity: 0.1, acceleration: 1.78}
    - {water_capacity: 0.11, acceleration: 2.63}
    - {water_capacity: 0.2, acceleration: 0.52}
    - {water_capacity: 0.22, acceleration: 0.74}
    - {water_capacity: 0.21, acceleration: 0.89}
    - {water_capacity: 0.22, acceleration: 0.57}
  # team 3
  - - {water_capacity: 0.05, acceleration: 3.25}
    - {water_capacity: 0.05, acceleration: 3.47}
    - {water_capacity: 0.04, acceleration: 3.23}
    - {water_capacity: 0.04, acceleration: 3.02}
    - {water_capacity: 0.1, acceleration: 2.23}
    - {water_capacity: 0.1, acceleration: 2.06}
    - {water_capacity: 0.1, acceleration: 2.19}
    - {water_capacity: 0.1, acceleration: 2.61}
    - {water_capacity: 0.21, acceleration: 0.81}
    - {water_capacity: 0.22, acceleration: 0.76}
    - {water_capacity: 0.24, acceleration: 0.51}
    - {water_capacity: 0.24, acceleration: 0.73}
  # team 4
  - - {water_capacity: 0.03, acceleration: 3.06}
    - {water_capacity: 0.04, acceleration: 3.47}
    - {water_capacity: 0.03, acceleration: 3.44}
    - {water_capacity: 0.04, acceleration: 3.45}
    - {water_capacity: 0.11, acceleration: 1.82}
    - {water_capacity: 0.11, acceleration: 2.27}
    - {water_capacity: 0.11, acceleration: 2.76}
    - {water_capacity: 0.1, acceleration: 2.38}
    - {water_capacity: 0.21, acceleration: 0.9}
    - {water_capacity: 0.21, acceleration: 0.64}
    - {water_capacity: 0.21, acceleration: 0.9}
    - {water_capacity: 0.22, acceleration: 0.93}
  # team 5
  - - {water_capacity: 0.04, acceleration: 3.11}
    - {water_capacity: 0.04, acceleration: 3.11}
    - {water_capacity: 0.04, acceleration: 3.2}
    - {water_capacity: 0.03, acceleration: 3.33}
    - {water_capacity: 0.11, acceleration: 1.94}
    - {water_capacity: 0.1, acceleration: 1.06}
    - {water_capacity: 0.11, acceleration: 2.1}
    - {water_capacity: 0.11, acceleration: 1.17}
    - {water_capacity: 0.21, acceleration: 0.58}
    - {water_capacity: 0.24, acceleration: 0.93}
    - {water_capacity: 0.2, acceleration: 0.59}
    - {water_capacity: 0.21, acceleration: 0.52}
  # team 6
  - - {water_capacity: 0.03, acceleration: 3.35}
    - {water_capacity: 0.03, acceleration: 3.38}
    - {water_capacity: 0.04, acceleration: 3.14}
    - {water_capacity: 0.04, acceleration: 3.22}
    - {water_capacity: 0.11, acceleration: 1.05}
    - {water_capacity: 0.11, acceleration: 1.35}
    - {water_capacity: 0.1, acceleration: 2.15}
    - {water_capacity: 0.11, acceleration: 1.59}
    - {water_capacity: 0.23, acceleration: 0.8}
    - {water_capacity: 0.21, acceleration: 0.94}
    - {water_capacity: 0.2, acceleration: 0.71}
    - {water_capacity: 0.21, acceleration: 0.56}
  # team 7
  - - {water_capacity: 0.03, acceleration: 3.14}
    - {water_capacity: 0.03, acceleration: 3.43}
    - {water_capacity: 0.03, acceleration: 3.34}
    - {water_capacity: 0.03, acceleration: 3.31}
    - {water_capacity: 0.11, acceleration: 1.07}
    - {water_capacity: 0.11, acceleration: 1.21}
    - {water_capacity: 0.11, acceleration: 2.74}
    - {water_capacity: 0.11, acceleration: 1.14}
    - {water_capacity: 0.21, acceleration: 0.96}
    - {water_capacity: 0.24, acceleration: 0.98}
    - {water_capacity: 0.23, acceleration: 0.69}
    - {water_capacity: 0.23, acceleration: 0.74}
  # team 8
  - - {water_capacity: 0.04, acceleration: 3.02}
    - {water_capacity: 0.04, acceleration: 3.05}
    - {water_capacity: 0.05, acceleration: 3.16}
    - {water_capacity: 0.03, acceleration: 3.14}
    - {water_capacity: 0.1, acceleration: 2.02}
    - {water_capacity: 0.1, acceleration: 1.78}
    - {water_capacity: 0.1, acceleration: 1.24}
    - {water_capacity: 0.11, acceleration: 1.48}
    - {water_capacity: 0.21, acceleration: 0.63}
    - {water_capacity: 0.2, acceleration: 0.85}
    - {water_capacity: 0.21, acceleration: 0.64}
    - {water_capacity: 0.22, acceleration: 0.54}
  # team 9
  - - {water_capacity: 0.04, acceleration: 3.32}
    - {water_capacity: 0.04, acceleration: 3.16}
    - {water_capacity: 0.04, acceleration: 3.07}
    - {water_capacity: 0.03, acceleration: 3.11}
    - {water_capacity: 0.11, acceleration: 1.66}
    - {water_capacity: 0.1, acceleration: 1.98}
    - {water_capacity: 0.1, acceleration: 2.79}
    - {water_capacity: 0.11, acceleration: 2.61}
    - {water_capacity: 0.24, acceleration: 0.84}
    - {water_capacity: 0.21, acceleration: 0.78}
    - {water_capacity: 0.22, acceleration: 0.76}
    - {water_capacity: 0.21, acceleration: 0.55}
