"""Layer 2: short-term intent prediction with one dynamic Bayesian network per ADL.

:class:`IntentModel` predicts the sub-task the user is about to do from the previous one and the
binary EMG indicator (the paper's Sec. III-C, Fig. 1b); see ``docs/intent.md``.
"""

from shared_control.intent._model import IntentModel

__all__ = ["IntentModel"]
