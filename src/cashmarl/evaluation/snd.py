"""System Neural Diversity (SND): the public path of :mod:`cashmarl.training.snd`.

The kernels live in the training layer because training-time evaluation logs SND too (``run.eval_snd``); this
module re-exports them unchanged, so ``from cashmarl.evaluation import snd`` keeps working.
"""

from cashmarl.training.snd import *  # noqa: F401,F403
from cashmarl.training.snd import __all__  # noqa: F401
