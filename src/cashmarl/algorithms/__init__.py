"""cashmarl.algorithms: QMIX, MAPPO and DAgger on the shared training engine (``cashmarl.training``).

Each algorithm module ends with ``ENTRY = register_algorithm(AlgorithmEntry(...))`` (its config section,
``Algorithm.build``, paper presets and paper network; :func:`cashmarl.training.config.register_algorithm`);
``cashmarl.training.config`` imports the built-in ones on demand by module name, so users never need to import them
by hand.
"""
