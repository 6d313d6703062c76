# cashmarl team file (format: docs/teams.md)
task: mining
split: "validation"
description: "validation teams: the paper's test-team generator, seed 2026 (not the paper's test table)"
capabilities: [concrete_capacity, lumber_capacity]
team_size: 4
teams:
  # team 0
  - - {concrete_capacity: 0.18, lumber_capacity: 0.82}
    - {concrete_capacity: 0.64, lumber_capacity: 0.36}
    - {concrete_capacity: 0.47, lumber_capacity: 0.53}
    - {concrete_capacity: 0.09, lumber_capacity: 0.16}
  # team 1
  - - {concrete_capacity: 0.35, lumber_capacity: 0.65}
    - {concrete_capacity: 0.79, lumber_capacity: 0.21}
    - {concrete_capacity: 0.91, lumber_capacity: 0.09}
    - {concrete_capacity: 0.04, lumber_capacity: 0.21}
  # team 2
  - - {concrete_capacity: 0.65, lumber_capacity: 0.35}
    - {concrete_capacity: 0.3, lumber_capacity: 0.7}
    - {concrete_capacity: 0.97, lumber_capacity: 0.03}
    - {concrete_capacity: 0.23, lumber_capacity: 0.02}
  # team 3
  - - {concrete_capacity: 0.64, lumber_capacity: 0.36}
    - {concrete_capacity: 0.75, lumber_capacity: 0.25}
    - {concrete_capacity: 0.52, lumber_capacity: 0.48}
    - {concrete_capacity: 0.21, lumber_capacity: 0.04}
  # team 4
  - - {concrete_capacity: 0.45, lumber_capacity: 0.55}
    - {concrete_capacity: 0.34, lumber_capacity: 0.66}
    - {concrete_capacity: 0.28, lumber_capacity: 0.72}
    - {concrete_capacity: 0.06, lumber_capacity: 0.19}
  # team 5
  - - {concrete_capacity: 0.53, lumber_capacity: 0.47}
    - {concrete_capacity: 0.43, lumber_capacity: 0.57}
    - {concrete_capacity: 0.66, lumber_capacity: 0.34}
    - {concrete_capacity: 0.0, lumber_capacity: 0.25}
  # team 6
  - - {concrete_capacity: 0.45, lumber_capacity: 0.55}
    - {concrete_capacity: 0.37, lumber_capacity: 0.63}
    - {concrete_capacity: 0.2, lumber_capacity: 0.8}
    - {concrete_capacity: 0.15, lumber_capacity: 0.1}
  # team 7
  - - {concrete_capacity: 0.44, lumber_capacity: 0.56}
    - {concrete_capacity: 0.3, lumber_capacity: 0.7}
    - {concrete_capacity: 0.21, lumber_capacity: 0.79}
    - {concrete_capacity: 0.22, lumber_capacity: 0.03}
  # team 8
  - - {concrete_capacity: 0.8, lumber_capacity: 0.2}
    - {concrete_capacity: 0.61, lumber_capacity: 0.39}
    - {concrete_capacity: 0.35, lumber_capacity: 0.65}
    - {concrete_capacity: 0.24, lumber_capacity: 0.01}
  # team 9
  - - {concrete_capacity: 0.56, lumber_capacity: 0.44}
    - {concrete_capacity: 0.43, lumber_capacity: 0.57}
    - {concrete_capacity: 0.9, lumber_capacity: 0.1}
    - {concrete_capacity: 0.08, lumber_capacity: 0.17}
