# cashmarl team file (format: docs/teams.md)
task: mining
split: "test"
description: "Paper appendix table 'Mining testing teams' (out-of-distribution: robots 0-2 sum to 1.0, robot 3 is a weak robot summing to 0.25)."
capabilities: [concrete_capacity, lumber_capacity]
team_size: 4
teams:
  # team 0
  - - {concrete_capacity: 0.72, lumber_capacity: 0.28}
    - {concrete_capacity: 0.98, lumber_capacity: 0.02}
    - {concrete_capacity: 0.17, lumber_capacity: 0.83}
    - {concrete_capacity: 0.12, lumber_capacity: 0.13}
  # team 1
  - - {concrete_capacity: 0.63, lumber_capacity: 0.37}
    - {concrete_capacity: 0.88, lumber_capacity: 0.12}
    - {concrete_capacity: 0.56, lumber_capacity: 0.44}
    - {concrete_capacity: 0.17, lumber_capacity: 0.08}
  # team 2
  - - {concrete_capacity: 0.04, lumber_capacity: 0.96}
    - {concrete_capacity: 0.24, lumber_capacity: 0.76}
    - {concrete_capacity: 0.29, lumber_capacity: 0.71}
    - {concrete_capacity: 0.25, lumber_capacity: 0.0}
  # team 3
  - - {concrete_capacity: 0.01, lumber_capacity: 0.99}
    - {concrete_capacity: 0.56, lumber_capacity: 0.44}
    - {concrete_capacity: 0.18, lumber_capacity: 0.82}
    - {concrete_capacity: 0.05, lumber_capacity: 0.2}
  # team 4
  - - {concrete_capacity: 0.26, lumber_capacity: 0.74}
    - {concrete_capacity: 0.65, lumber_capacity: 0.35}
    - {concrete_capacity: 0.95, lumber_capacity: 0.05}
    - {concrete_capacity: 0.16, lumber_capacity: 0.09}
  # team 5
  - - {concrete_capacity: 0.37, lumber_capacity: 0.63}
    - {concrete_capacity: 0.52, lumber_capacity: 0.48}
    - {concrete_capacity: 0.77, lumber_capacity: 0.23}
    - {concrete_capacity: 0.04, lumber_capacity: 0.21}
  # team 6
  - - {concrete_capacity: 0.41, lumber_capacity: 0.59}
    - {concrete_capacity: 0.96, lumber_capacity: 0.04}
    - {concrete_capacity: 0.12, lumber_capacity: 0.88}
    - {concrete_capacity: 0.05, lumber_capacity: 0.2}
  # team 7
  - - {concrete_capacity: 0.86, lumber_capacity: 0.14}
    - {concrete_capacity: 0.97, lumber_capacity: 0.03}
    - {concrete_capacity: 0.38, lumber_capacity: 0.62}
    - {concrete_capacity: 0.12, lumber_capacity: 0.13}
  # team 8
  - - {concrete_capacity: 0.68, lumber_capacity: 0.32}
    - {concrete_capacity: 0.87, lumber_capacity: 0.13}
    - {concrete_capacity: 0.73, lumber_capacity: 0.27}
    - {concrete_capacity: 0.15, lumber_capacity: 0.1}
  # team 9
  - - {concrete_capacity: 0.4, lumber_capacity: 0.6}
    - {concrete_capacity: 0.41, lumber_capacity: 0.59}
    - {concrete_capacity: 0.54, lumber_capacity: 0.46}
    - {concrete_capacity: 0.02, lumber_capacity: 0.23}
