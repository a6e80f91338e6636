"""shared-control: shared control of an assistive prosthetic hand.

Layers (one subpackage each): ``hdc`` (bit-packed hypervectors), ``data`` (profiles, recordings,
synthetic twin), ``recognition`` (ADL from EMG, sub-task from accelerometer), ``intent`` (next
sub-task), ``recall`` (reactive actuation), ``control`` (the streaming controller), ``sim`` and
``hardware`` (actuation).
"""

from shared_control import errors
from shared_control.errors import *  # noqa: F403  (the exception types are the package's API)

__version__ = "0.1.0"

__all__ = [*errors.__all__, "__version__"]
