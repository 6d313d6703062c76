# Material Transport, 12 robots (the paper's zero-shot team-size test): the training capability sets with six
# robots per class. The class split is our inference (the paper does not give it).
task: material_transport
split: train
description: "training capability sets, 6 fast + 6 slow robots (split inferred)"
capabilities: [speed, capacity]
classes:
  fast: {speed: [0.40, 0.45, 0.50, 0.55, 0.60], capacity: [4, 6, 8, 10, 12]}
  slow: {speed: [0.10, 0.15, 0.20, 0.25, 0.30], capacity: [14, 16, 18, 20, 22]}
robots: [fast, fast, fast, fast, fast, fast, slow, slow, slow, slow, slow, slow]
