# Material Transport, 12 robots: out-of-distribution capability sets (CASH-MARBLER's multi-seed evaluation
# configuration; not in the paper). Values lie outside, or between, the training sets.
task: material_transport
split: test
description: "out-of-distribution capability sets (CASH-MARBLER evaluation config; not in the paper); 6 + 6 robots (split inferred)"
capabilities: [speed, capacity]
classes:
  fast: {speed: [0.3, 0.35, 0.375, 0.625, 0.65, 0.675], capacity: [1, 2, 3, 13, 14, 15]}
  slow: {speed: [0.025, 0.05, 0.075, 0.325, 0.35, 0.375], capacity: [11, 12, 13, 23, 24, 25]}
robots: [fast, fast, fast, fast, fast, fast, slow, slow, slow, slow, slow, slow]
