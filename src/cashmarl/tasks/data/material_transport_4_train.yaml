# Material Transport, 4 robots: the paper's training capability sets (Appendix "Capability Sampling Details").
# At every reset each robot draws its speed and its capacity uniformly and independently from its class's values.
task: material_transport
split: train
description: "paper capability sets: 2 fast low-capacity robots, 2 slow high-capacity robots"
capabilities: [speed, capacity]
classes:
  fast: {speed: [0.40, 0.45, 0.50, 0.55, 0.60], capacity: [4, 6, 8, 10, 12]}
  slow: {speed: [0.10, 0.15, 0.20, 0.25, 0.30], capacity: [14, 16, 18, 20, 22]}
robots: [fast, fast, slow, slow]
