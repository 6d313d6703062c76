# Predator Capture Prey, 4 robots: the paper's capability sets (CASH-MARBLER's "HARD" sets; Appendix "Capability
# Sampling Details"). Predators sense but cannot capture; capture robots capture but cannot sense.
task: predator_capture_prey
split: train
description: "paper capability sets (HARD): 2 predators (sensing), 2 capture robots"
capabilities: [sensing_radius, capture_radius]
classes:
  predator: {sensing_radius: [0.20, 0.25, 0.30, 0.35, 0.40], capture_radius: [0.0]}
  capture: {sensing_radius: [0.0], capture_radius: [0.10, 0.125, 0.15, 0.175, 0.20]}
robots: [predator, predator, capture, capture]
