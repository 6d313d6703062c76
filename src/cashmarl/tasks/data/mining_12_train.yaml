# cashmarl team file (format: docs/teams.md)
task: mining
split: "train"
description: "Paper appendix table '12 agent Mining training teams'."
capabilities: [concrete_capacity, lumber_capacity]
team_size: 12
teams:
  # team 0
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.06, lumber_capacity: 0.44}
    - {concrete_capacity: 0.09, lumber_capacity: 0.41}
    - {concrete_capacity: 0.18, lumber_capacity: 0.32}
    - {concrete_capacity: 0.21, lumber_capacity: 0.29}
    - {concrete_capacity: 0.24, lumber_capacity: 0.26}
    - {concrete_capacity: 0.26, lumber_capacity: 0.24}
    - {concrete_capacity: 0.29, lumber_capacity: 0.21}
    - {concrete_capacity: 0.32, lumber_capacity: 0.18}
    - {concrete_capacity: 0.35, lumber_capacity: 0.15}
    - {concrete_capacity: 0.38, lumber_capacity: 0.12}
    - {concrete_capacity: 0.41, lumber_capacity: 0.09}
  # team 1
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.03, lumber_capacity: 0.47}
    - {concrete_capacity: 0.06, lumber_capacity: 0.44}
    - {concrete_capacity: 0.09, lumber_capacity: 0.41}
    - {concrete_capacity: 0.12, lumber_capacity: 0.38}
    - {concrete_capacity: 0.21, lumber_capacity: 0.29}
    - {concrete_capacity: 0.29, lumber_capacity: 0.21}
    - {concrete_capacity: 0.32, lumber_capacity: 0.18}
    - {concrete_capacity: 0.35, lumber_capacity: 0.15}
    - {concrete_capacity: 0.44, lumber_capacity: 0.06}
    - {concrete_capacity: 0.47, lumber_capacity: 0.03}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 2
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.03, lumber_capacity: 0.47}
    - {concrete_capacity: 0.12, lumber_capacity: 0.38}
    - {concrete_capacity: 0.18, lumber_capacity: 0.32}
    - {concrete_capacity: 0.26, lumber_capacity: 0.24}
    - {concrete_capacity: 0.29, lumber_capacity: 0.21}
    - {concrete_capacity: 0.32, lumber_capacity: 0.18}
    - {concrete_capacity: 0.35, lumber_capacity: 0.15}
    - {concrete_capacity: 0.38, lumber_capacity: 0.12}
    - {concrete_capacity: 0.41, lumber_capacity: 0.09}
    - {concrete_capacity: 0.44, lumber_capacity: 0.06}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 3
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.09, lumber_capacity: 0.41}
    - {concrete_capacity: 0.15, lumber_capacity: 0.35}
    - {concrete_capacity: 0.18, lumber_capacity: 0.32}
    - {concrete_capacity: 0.21, lumber_capacity: 0.29}
    - {concrete_capacity: 0.24, lumber_capacity: 0.26}
    - {concrete_capacity: 0.26, lumber_capacity: 0.24}
    - {concrete_capacity: 0.29, lumber_capacity: 0.21}
    - {concrete_capacity: 0.41, lumber_capacity: 0.09}
    - {concrete_capacity: 0.44, lumber_capacity: 0.06}
    - {concrete_capacity: 0.47, lumber_capacity: 0.03}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 4
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.09, lumber_capacity: 0.41}
    - {concrete_capacity: 0.12, lumber_capacity: 0.38}
    - {concrete_capacity: 0.15, lumber_capacity: 0.35}
    - {concrete_capacity: 0.18, lumber_capacity: 0.32}
    - {concrete_capacity: 0.24, lumber_capacity: 0.26}
    - {concrete_capacity: 0.32, lumber_capacity: 0.18}
    - {concrete_capacity: 0.38, lumber_capacity: 0.12}
    - {concrete_capacity: 0.41, lumber_capacity: 0.09}
    - {concrete_capacity: 0.44, lumber_capacity: 0.06}
    - {concrete_capacity: 0.47, lumber_capacity: 0.03}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 5
  - - {concrete_capacity: 0.06, lumber_capacity: 0.44}
    - {concrete_capacity: 0.09, lumber_capacity: 0.41}
    - {concrete_capacity: 0.12, lumber_capacity: 0.38}
    - {concrete_capacity: 0.15, lumber_capacity: 0.35}
    - {concrete_capacity: 0.18, lumber_capacity: 0.32}
    - {concrete_capacity: 0.24, lumber_capacity: 0.26}
    - {concrete_capacity: 0.26, lumber_capacity: 0.24}
    - {concrete_capacity: 0.32, lumber_capacity: 0.18}
    - {concrete_capacity: 0.35, lumber_capacity: 0.15}
    - {concrete_capacity: 0.38, lumber_capacity: 0.12}
    - {concrete_capacity: 0.44, lumber_capacity: 0.06}
    - {concrete_capacity: 0.47, lumber_capacity: 0.03}
  # team 6
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.03, lumber_capacity: 0.47}
    - {concrete_capacity: 0.06, lumber_capacity: 0.44}
    - {concrete_capacity: 0.15, lumber_capacity: 0.35}
    - {concrete_capacity: 0.18, lumber_capacity: 0.32}
    - {concrete_capacity: 0.21, lumber_capacity: 0.29}
    - {concrete_capacity: 0.26, lumber_capacity: 0.24}
    - {concrete_capacity: 0.29, lumber_capacity: 0.21}
    - {concrete_capacity: 0.35, lumber_capacity: 0.15}
    - {concrete_capacity: 0.41, lumber_capacity: 0.09}
    - {concrete_capacity: 0.47, lumber_capacity: 0.03}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 7
  - - {concrete_capacity: 0.06, lumber_capacity: 0.44}
    - {concrete_capacity: 0.09, lumber_capacity: 0.41}
    - {concrete_capacity: 0.12, lumber_capacity: 0.38}
    - {concrete_capacity: 0.15, lumber_capacity: 0.35}
    - {concrete_capacity: 0.21, lumber_capacity: 0.29}
    - {concrete_capacity: 0.26, lumber_capacity: 0.24}
    - {concrete_capacity: 0.29, lumber_capacity: 0.21}
    - {concrete_capacity: 0.35, lumber_capacity: 0.15}
    - {concrete_capacity: 0.38, lumber_capacity: 0.12}
    - {concrete_capacity: 0.41, lumber_capacity: 0.09}
    - {concrete_capacity: 0.47, lumber_capacity: 0.03}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 8
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.03, lumber_capacity: 0.47}
    - {concrete_capacity: 0.09, lumber_capacity: 0.41}
    - {concrete_capacity: 0.12, lumber_capacity: 0.38}
    - {concrete_capacity: 0.18, lumber_capacity: 0.32}
    - {concrete_capacity: 0.24, lumber_capacity: 0.26}
    - {concrete_capacity: 0.26, lumber_capacity: 0.24}
    - {concrete_capacity: 0.35, lumber_capacity: 0.15}
    - {concrete_capacity: 0.41, lumber_capacity: 0.09}
    - {concrete_capacity: 0.44, lumber_capacity: 0.06}
    - {concrete_capacity: 0.47, lumber_capacity: 0.03}
    - {concrete_capacity: 0.5, lumber_capacity: 0.0}
  # team 9
  - - {concrete_capacity: 0.0, lumber_capacity: 0.5}
    - {concrete_capacity: 0.03, lumber_capacity: 0.47}
    - {concrete_capacity: 0.06, lumber_capacity: 0.44}
    - {concrete_capacity: 0.09, lumber_capacity: 0.41}
    - {concrete_capacity: 0.18, lumber_capacity: 0.32}
    - {concrete_capacity: 0.21, lumber_capacity: 0.29}
    - {concrete_capacity: 0.26, lumber_capacity: 0.24}
    - {concrete_capacity: 0.29, lumber_capacity: 0.21}
    - {concrete_capacity: 0.32, lumber_capacity: 0.18}
    - {concrete_capacity: 0.35, lumber_capacity: 0.15}
    - {concrete_capacity: 0.41, lumber_capacity: 0.09}
    - {concrete_capacity: 0.47, lumber_capacity: 0.03}
