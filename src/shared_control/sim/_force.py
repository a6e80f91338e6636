"""Force-state detection: one of ``FORCE_STATES`` from the hand-object contact forces.

The paper processes the finger force sensors into four states: no contact, touch, grip with
slipping, and gripping. :class:`ForceStateDetector` does the same from what the simulation (or a
real hand) measures at each step:

* the normal forces the hand exerts on the object, one 3-vector per contact point (N, any
  common frame; the normal component only, since friction tilts every force toward the slip
  direction), and
* the slip speed: how fast the object moves relative to the palm (m/s).

Rules, applied in order:

1. **no_contact**: no contact carries more than ``touch_threshold_n`` of force;
2. **slipping**: two contacts oppose each other (the angle between their force directions is
   above ``opposing_angle_deg``: the hand holds the object from opposite sides), yet the object
   moves relative to the palm faster than ``slip_speed_m_s``, whatever the force (a loose grip
   that lets the object slide is the case that needs tightening);
3. **gripping**: opposing contacts whose total force reaches ``grip_threshold_n``, and the
   object at rest in the hand;
4. **touch**: any other contact: a single contact or contacts from one side (the hand pushes
   rather than squeezes), or a squeeze weaker than ``grip_threshold_n``.

The default thresholds suit the Shadow-hand simulation (position servos of about 1 N*m/rad,
objects of 50-250 g) and are documented in ``docs/simulation.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared_control._numbers import check_number

__all__ = ["ForceReading", "ForceStateDetector"]


@dataclass(frozen=True)
class ForceReading:
    """What the detector concluded for one step, with the figures behind it.

    Attributes
    ----------
    state : str
        One of ``FORCE_STATES``.
    total_force_n : float
        Sum of the normal forces of the contacts above the touch threshold (N).
    n_contacts : int
        Number of contacts above the touch threshold.
    opposing : bool
        Whether two of those contacts push from opposite sides.
    slip_speed_m_s : float
        The slip speed given to the detector (m/s).
    """

    state: str
    total_force_n: float
    n_contacts: int
    opposing: bool
    slip_speed_m_s: float


class ForceStateDetector:
    """Classify hand-object contact into ``FORCE_STATES``.

    Parameters
    ----------
    touch_threshold_n : float, default 0.05
        A contact counts when its force exceeds this (N); below it is sensor noise or grazing.
    grip_threshold_n : float, default 1.0
        Total normal force (N) from which opposing contacts form a grip. 1 N of squeeze with a
        friction coefficient of 1 holds about 100 g against gravity.
    slip_speed_m_s : float, default 0.03
        Object speed relative to the palm (m/s) above which a grip is slipping. A held object
        jitters by well under 1 cm/s; 3 cm/s is a visible slide.
    opposing_angle_deg : float, default 100.0
        Two contacts oppose when the angle between their force directions exceeds this.
    """

    def __init__(
        self,
        touch_threshold_n: float = 0.05,
        grip_threshold_n: float = 1.0,
        slip_speed_m_s: float = 0.03,
        opposing_angle_deg: float = 100.0,
    ) -> None:
        for name, value in (("touch_threshold_n", touch_threshold_n),
                            ("grip_threshold_n", grip_threshold_n),
                            ("slip_speed_m_s", slip_speed_m_s)):
            check_number(value, name, low=0.0, low_open=True)
        if grip_threshold_n <= touch_threshold_n:
            raise ValueError(
                f"grip_threshold_n ({grip_threshold_n}) must exceed touch_threshold_n "
                f"({touch_threshold_n})"
            )
        check_number(opposing_angle_deg, "opposing_angle_deg", low=90.0, high=180.0)
        self.touch_threshold_n = float(touch_threshold_n)
        self.grip_threshold_n = float(grip_threshold_n)
        self.slip_speed_m_s = float(slip_speed_m_s)
        self.opposing_angle_deg = float(opposing_angle_deg)

    def __repr__(self) -> str:
        return (f"ForceStateDetector(touch_threshold_n={self.touch_threshold_n}, "
                f"grip_threshold_n={self.grip_threshold_n}, "
                f"slip_speed_m_s={self.slip_speed_m_s}, "
                f"opposing_angle_deg={self.opposing_angle_deg})")

    def read(self, forces: np.ndarray, slip_speed_m_s: float = 0.0) -> ForceReading:
        """Classify one step and return the figures behind the decision.

        Parameters
        ----------
        forces : array-like of shape (n_contacts, 3)
            Normal force of each contact on the object (N). An empty array means no contact.
        slip_speed_m_s : float
            Object speed relative to the palm (m/s).

        Returns
        -------
        ForceReading
        """
        f = np.asarray(forces, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(f)) or not math.isfinite(slip_speed_m_s):
            raise ValueError("contact forces and slip speed must be finite")
        mag = np.linalg.norm(f, axis=1)
        keep = mag > self.touch_threshold_n
        f, mag = f[keep], mag[keep]
        total = float(mag.sum())
        n = int(keep.sum())
        if n == 0:
            return ForceReading("no_contact", 0.0, 0, False, float(slip_speed_m_s))
        opposing = False
        if n >= 2:
            unit = f / mag[:, None]
            cos = unit @ unit.T
            opposing = bool(np.min(cos) < math.cos(math.radians(self.opposing_angle_deg)))
        if opposing and slip_speed_m_s > self.slip_speed_m_s:
            state = "slipping"  # the hand holds from opposite sides, yet the object moves
        elif opposing and total >= self.grip_threshold_n:
            state = "gripping"
        else:
            state = "touch"
        return ForceReading(state, total, n, opposing, float(slip_speed_m_s))

    def classify(self, forces: np.ndarray, slip_speed_m_s: float = 0.0) -> str:
        """The force state name for one step (see :meth:`read`)."""
        return self.read(forces, slip_speed_m_s).state
