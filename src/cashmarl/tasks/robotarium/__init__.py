"""Robotarium tasks (MARBLER / CASH-MARBLER) in JAX: the simulator core, the SI barrier certificate, Material
Transport and Predator Capture Prey. See docs/robotarium.md."""
