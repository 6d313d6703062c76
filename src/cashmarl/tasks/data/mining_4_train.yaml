# cashmarl team file (format: docs/teams.md)
task: mining
split: "train"
description: "Paper appendix table 'Mining training teams' (every robot's capacities sum to 0.5)."
capabilities: [concrete_capacity, lumber_capacity]
team_size: 4
teams:
  # team 0
  - - {concrete_capacity: 0.1, lumber_capacity: 0.4}
    - {concrete_capacity: 0.2, lumber_capacity: 0.3}
    - {concrete_capacity: 0.3, lumber_capacity: 0.2}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 1
  - - {concrete_capacity: 0.2, lumber_capacity: 0.3}
    - {concrete_capacity: 0.3, lumber_capacity: 0.2}
    - {concrete_capacity: 0.4, lumber_capacity: 0.1}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 2
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.1, lumber_capacity: 0.4}
    - {concrete_capacity: 0.3, lumber_capacity: 0.2}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 3
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.1, lumber_capacity: 0.4}
    - {concrete_capacity: 0.2, lumber_capacity: 0.3}
    - {concrete_capacity: 0.4, lumber_capacity: 0.1}
  # team 4
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.1, lumber_capacity: 0.4}
    - {concrete_capacity: 0.2, lumber_capacity: 0.3}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 5
  - - {concrete_capacity: 0.1, lumber_capacity: 0.4}
    - {concrete_capacity: 0.3, lumber_capacity: 0.2}
    - {concrete_capacity: 0.4, lumber_capacity: 0.1}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 6
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.2, lumber_capacity: 0.3}
    - {concrete_capacity: 0.4, lumber_capacity: 0.1}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 7
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.2, lumber_capacity: 0.3}
    - {concrete_capacity: 0.3, lumber_capacity: 0.2}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 8
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.1, lumber_capacity: 0.4}
    - {concrete_capacity: 0.4, lumber_capacity: 0.1}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 9
  - - {concrete_capacity: 0.1, lumber_capacity: 0.4}
    - {concrete_capacity: 0.2, lumber_capacity: 0.3}
    - {concrete_capacity: 0.4, lumber_capacity: 0.1}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
