"""cashmarl.algorithms: QMIX, MAPPO and DAgger on the shared training engine (``cashmarl.training``).

Each algorithm module registers its config section, builder and paper presets with
:func:`cashmarl.training.config.register_algorithm` when imported; ``cashmarl.training.config`` imports the built-in
ones on demand by module name, so users never need to import them by hand.
"""
