"""shared-control: shared control of an assistive prosthetic hand.

Layers (one subpackage each): ``hdc`` (bit-packed hypervectors), ``data`` (profiles, recordings,
synthetic twin), ``recognition`` (ADL from EMG, sub-task from accelerometer), ``intent`` (next
sub-task), ``recall`` (reactive actuation), ``control`` (the streaming controller), ``sim`` and
``hardware`` (actuation).
"""

from shared_control.errors import (
    DataFormatError,
    HardwareError,
    ModelFormatError,
    OutputExistsError,
    ProfileError,
    SharedControlError,
    UnknownLabelError,
)

__version__ = "0.1.0"

__all__ = [
    "DataFormatError",
    "HardwareError",
    "ModelFormatError",
    "OutputExistsError",
    "ProfileError",
    "SharedControlError",
    "UnknownLabelError",
    "__version__",
]
