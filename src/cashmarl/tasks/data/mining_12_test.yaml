# cashmarl team file (format: docs/teams.md)
task: mining
split: "test"
description: "Paper appendix table '12 agent Mining testing teams' (robots 9-11 are weak robots summing to 0.25)."
capabilities: [concrete_capacity, lumber_capacity]
team_size: 12
teams:
  # team 0
  - - {concrete_capacity: 0.31, lumber_capacity: 0.69}
    - {concrete_capacity: 0.75, lumber_capacity: 0.25}
    - {concrete_capacity: 0.47, lumber_capacity: 0.53}
    - {concrete_capacity: 0.7, lumber_capacity: 0.3}
    - {concrete_capacity: 0.61, lumber_capacity: 0.39}
    - {concrete_capacity: 0.62, lumber_capacity: 0.38}
    - {concrete_capacity: 0.44, lumber_capacity: 0.56}
    - {concrete_capacity: 0.43, lumber_capacity: 0.57}
    - {concrete_capacity: 0.99, lumber_capacity: 0.01}
    - {concrete_capacity: 0.11, lumber_capacity: 0.14}
    - {concrete_capacity: 0.1, lumber_capacity: 0.15}
    - {concrete_capacity: 0.1, lumber_capacity: 0.15}
  # team 1
  - - {concrete_capacity: 0.34, lumber_capacity: 0.66}
    - {concrete_capacity: 0.4, lumber_capacity: 0.6}
    - {concrete_capacity: 0.93, lumber_capacity: 0.07}
    - {concrete_capacity: 0.91, lumber_capacity: 0.09}
    - {concrete_capacity: 0.77, lumber_capacity: 0.23}
    - {concrete_capacity: 0.31, lumber_capacity: 0.69}
    - {concrete_capacity: 0.11, lumber_capacity: 0.89}
    - {concrete_capacity: 0.73, lumber_capacity: 0.27}
    - {concrete_capacity: 0.79, lumber_capacity: 0.21}
    - {concrete_capacity: 0.04, lumber_capacity: 0.21}
    - {concrete_capacity: 0.06, lumber_capacity: 0.19}
    - {concrete_capacity: 0.12, lumber_capacity: 0.13}
  # team 2
  - - {concrete_capacity: 0.74, lumber_capacity: 0.26}
    - {concrete_capacity: 0.51, lumber_capacity: 0.49}
    - {concrete_capacity: 0.48, lumber_capacity: 0.52}
    - {concrete_capacity: 0.92, lumber_capacity: 0.08}
    - {concrete_capacity: 0.06, lumber_capacity: 0.94}
    - {concrete_capacity: 0.84, lumber_capacity: 0.16}
    - {concrete_capacity: 0.37, lumber_capacity: 0.63}
    - {concrete_capacity: 0.87, lumber_capacity: 0.13}
    - {concrete_capacity: 0.47, lumber_capacity: 0.53}
    - {concrete_capacity: 0.16, lumber_capacity: 0.09}
    - {concrete_capacity: 0.02, lumber_capacity: 0.23}
    - {concrete_capacity: 0.03, lumber_capacity: 0.22}
  # team 3
  - - {concrete_capacity: 0.32, lumber_capacity: 0.68}
    - {concrete_capacity: 0.85, lumber_capacity: 0.15}
    - {concrete_capacity: 0.27, lumber_capacity: 0.73}
    - {concrete_capacity: 0.43, lumber_capacity: 0.57}
    - {concrete_capacity: 0.23, lumber_capacity: 0.77}
    - {concrete_capacity: 0.49, lumber_capacity: 0.51}
    - {concrete_capacity: 0.62, lumber_capacity: 0.38}
    - {concrete_capacity: 0.57, lumber_capacity: 0.43}
    - {concrete_capacity: 0.88, lumber_capacity: 0.12}
    - {concrete_capacity: 0.23, lumber_capacity: 0.02}
    - {concrete_capacity: 0.23, lumber_capacity: 0.02}
    - {concrete_capacity: 0.05, lumber_capacity: 0.2}
  # team 4
  - - {concrete_capacity: 0.94, lumber_capacity: 0.06}
    - {concrete_capacity: 0.98, lumber_capacity: 0.02}
    - {concrete_capacity: 0.39, lumber_capacity: 0.61}
    - {concrete_capacity: 0.3, lumber_capacity: 0.7}
    - {concrete_capacity: 0.96, lumber_capacity: 0.04}
    - {concrete_capacity: 0.82, lumber_capacity: 0.18}
    - {concrete_capacity: 0.35, lumber_capacity: 0.65}
    - {concrete_capacity: 0.9, lumber_capacity: 0.1}
    - {concrete_capacity: 0.56, lumber_capacity: 0.44}
    - {concrete_capacity: 0.13, lumber_capacity: 0.12}
    - {concrete_capacity: 0.16, lumber_capacity: 0.09}
    - {concrete_capacity: 0.01, lumber_capacity: 0.24}
  # team 5
  - - {concrete_capacity: 0.48, lumber_capacity: 0.52}
    - {concrete_capacity: 0.7, lumber_capacity: 0.3}
    - {concrete_capacity: 0.91, lumber_capacity: 0.09}
    - {concrete_capacity: 0.57, lumber_capacity: 0.43}
    - {concrete_capacity: 0.87, lumber_capacity: 0.13}
    - {concrete_capacity: 0.44, lumber_capacity: 0.56}
    - {concrete_capacity: 0.09, lumber_capacity: 0.91}
    - {concrete_capacity: 0.84, lumber_capacity: 0.16}
    - {concrete_capacity: 0.58, lumber_capacity: 0.42}
    - {concrete_capacity: 0.16, lumber_capacity: 0.09}
    - {concrete_capacity: 0.19, lumber_capacity: 0.06}
    - {concrete_capacity: 0.04, lumber_capacity: 0.21}
  # team 6
  - - {concrete_capacity: 0.08, lumber_capacity: 0.92}
    - {concrete_capacity: 0.66, lumber_capacity: 0.34}
    - {concrete_capacity: 0.73, lumber_capacity: 0.27}
    - {concrete_capacity: 0.67, lumber_capacity: 0.33}
    - {concrete_capacity: 0.33, lumber_capacity: 0.67}
    - {concrete_capacity: 0.69, lumber_capacity: 0.31}
    - {concrete_capacity: 0.09, lumber_capacity: 0.91}
    - {concrete_capacity: 0.18, lumber_capacity: 0.82}
    - {concrete_capacity: 0.79, lumber_capacity: 0.21}
    - {concrete_capacity: 0.09, lumber_capacity: 0.16}
    - {concrete_capacity: 0.12, lumber_capacity: 0.13}
    - {concrete_capacity: 0.05, lumber_capacity: 0.2}
  # team 7
  - - {concrete_capacity: 0.45, lumber_capacity: 0.55}
    - {concrete_capacity: 0.2, lumber_capacity: 0.8}
    - {concrete_capacity: 0.93, lumber_capacity: 0.07}
    - {concrete_capacity: 0.32, lumber_capacity: 0.68}
    - {concrete_capacity: 0.63, lumber_capacity: 0.37}
    - {concrete_capacity: 0.59, lumber_capacity: 0.41}
    - {concrete_capacity: 0.82, lumber_capacity: 0.18}
    - {concrete_capacity: 0.56, lumber_capacity: 0.44}
    - {concrete_capacity: 0.73, lumber_capacity: 0.27}
    - {concrete_capacity: 0.01, lumber_capacity: 0.24}
    - {concrete_capacity: 0.02, lumber_capacity: 0.23}
    - {concrete_capacity: 0.2, lumber_capacity: 0.05}
  # team 8
  - - {concrete_capacity: 0.16, lumber_capacity: 0.84}
    - {concrete_capacity: 0.55, lumber_capacity: 0.45}
    - {concrete_capacity: 0.12, lumber_capacity: 0.88}
    - {concrete_capacity: 0.54, lumber_capacity: 0.46}
    - {concrete_capacity: 0.7, lumber_capacity: 0.3}
    - {concrete_capacity: 0.4, lumber_capacity: 0.6}
    - {concrete_capacity: 0.57, lumber_capacity: 0.43}
    - {concrete_capacity: 1.0, lumber_capacity: 0.0}
    - {concrete_capacity: 0.52, lumber_capacity: 0.48}
    - {concrete_capacity: 0.05, lumber_capacity: 0.2}
    - {concrete_capacity: 0.06, lumber_capacity: 0.19}
    - {concrete_capacity: 0.01, lumber_capacity: 0.24}
  # team 9
  - - {concrete_capacity: 0.87, lumber_capacity: 0.13}
    - {concrete_capacity: 0.14, lumber_capacity: 0.86}
    - {concrete_capacity: 0.68, lumber_capacity: 0.32}
    - {concrete_capacity: 0.19, lumber_capacity: 0.81}
    - {concrete_capacity: 0.52, lumber_capacity: 0.48}
    - {concrete_capacity: 0.85, lumber_capacity: 0.15}
    - {concrete_capacity: 0.73, lumber_capacity: 0.27}
    - {concrete_capacity: 0.88, lumber_capacity: 0.12}
    - {concrete_capacity: 0.6, lumber_capacity: 0.4}
    - {concrete_capacity: 0.05, lumber_capacity: 0.2}
    - {concrete_capacity: 0.05, lumber_capacity: 0.2}
    - {concrete_capacity: 0.13, lumber_capacity: 0.12}
