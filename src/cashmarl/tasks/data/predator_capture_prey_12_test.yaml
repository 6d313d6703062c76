# Predator Capture Prey, 12 robots: out-of-distribution capability sets (CASH-MARBLER's earlier OOD experiment,
# built around its wider "ID" radii, not the paper's sets; not in the paper). Mostly outside the training sets.
task: predator_capture_prey
split: test
description: "out-of-distribution capability sets (CASH-MARBLER OOD config; not in the paper); 6 + 6 robots (split inferred)"
capabilities: [sensing_radius, capture_radius]
classes:
  predator: {sensing_radius: [0.25, 0.30, 0.35, 0.65, 0.70, 0.75], capture_radius: [0.0]}
  capture: {sensing_radius: [0.0], capture_radius: [0.05, 0.10, 0.15, 0.45, 0.50, 0.55]}
robots: [predator, predator, predator, predator, predator, predator, capture, capture, capture, capture, capture, capture]
