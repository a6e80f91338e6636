"""One module per paper figure; each returns plain data and can plot it.

``recognition`` (Figs. 3a, 3b), ``intent`` (Fig. 4a), ``capacity`` (Fig. 5), ``integration``
(Fig. 4b and error correction), ``closed_loop`` (simulation), and ``pipeline`` / ``report`` /
``summary`` (the main job and its report). Only the command line imports this package.
"""

__all__: list[str] = []
