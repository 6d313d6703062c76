# Predator Capture Prey, 12 robots (the paper's zero-shot team-size test): the paper's capability sets with six
# robots per class. The class split is our inference (the paper does not give it).
task: predator_capture_prey
split: train
description: "paper capability sets (HARD), 6 predators + 6 capture robots (split inferred)"
capabilities: [sensing_radius, capture_radius]
classes:
  predator: {sensing_radius: [0.20, 0.25, 0.30, 0.35, 0.40], capture_radius: [0.0]}
  capture: {sensing_radius: [0.0], capture_radius: [0.10, 0.125, 0.15, 0.175, 0.20]}
robots: [predator, predator, predator, predator, predator, predator, capture, capture, capture, capture, capture, capture]
