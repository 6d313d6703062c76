"""cashmarl.evaluation: metrics beyond the env info, and reporting.

* :mod:`cashmarl.evaluation.snd` — System Neural Diversity for shared (capability-conditioned) and per-robot (INDV)
  policies, vectorised and jit-able, with NumPy reference loops.
* :mod:`cashmarl.evaluation.stats` — mean ± std over seeds, bootstrap intervals, paper-style Markdown/CSV tables,
  atomic file writes.
* :mod:`cashmarl.evaluation.plots` — learning curves with seed bands and parameter-count bar charts (PNG).

Submodules are imported explicitly (``from cashmarl.evaluation import snd``) so that importing the package stays
cheap (no JAX, SciPy or Matplotlib until used).
"""
