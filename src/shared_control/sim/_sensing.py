"""What the simulated hand senses: hand-object contacts, the force state, the object's pose.

:class:`ContactSensing` is the part of :class:`~shared_control.sim._env.ShadowHandADLEnv` that
reads the simulation after every step: the normal forces of the hand-object contacts, whether
the object also touches the table, its speed relative to the palm, the force state of the last
window (the most severe one, in the order no_contact < touch < gripping < slipping), the
observation and the ``info`` dict. It uses the environment's ``model``, ``data``, ``scene``,
``detector`` and per-episode fields set by ``reset``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import mujoco
import numpy as np

from shared_control.data import FORCE_STATES
from shared_control.sim._scene import TABLE_TOP_Z

__all__ = ["LIFT_HEIGHT_M", "ContactSensing"]

#: An object counts as lifted when its base is this far above the table top (m), it touches the
#: hand and it touches nothing else (a toppled object lying on its side is not lifted).
LIFT_HEIGHT_M = 0.03
#: Severity order used to merge the force states of one window (slipping needs action first).
_BY_SEVERITY = ("no_contact", "touch", "gripping", "slipping")
_SEVERITY = {s: k for k, s in enumerate(_BY_SEVERITY)}


class ContactSensing:
    """Contact, force-state and pose readings of the Shadow-hand environment (a mixin)."""

    def _palm_surface_y(self) -> float:
        g = self.data.geom("robot0:C_palm0")
        size = self.model.geom("robot0:C_palm0").size
        return float((g.xpos - g.xmat.reshape(3, 3)[:, 1] * size[1])[1])

    def _palm_center(self) -> np.ndarray:
        return self.data.geom("robot0:C_palm0").xpos.copy()

    def _object_rel(self) -> tuple[np.ndarray, np.ndarray]:
        """Grasp-site position and orientation of the object in the palm frame."""
        d = self.data
        pb = self.scene.palm_body
        rot = d.xmat[pb].reshape(3, 3)
        pos = rot.T @ (d.site_xpos[self._grasp_site] - d.xpos[pb])
        q = np.empty(4)
        qinv = np.empty(4)
        mujoco.mju_negQuat(qinv, d.xquat[pb])
        mujoco.mju_mulQuat(q, qinv, d.xquat[self.scene.object_bodies[self._object]])
        if q[0] < 0:
            q = -q
        return pos, q

    def contact_forces(self) -> np.ndarray:
        """Normal forces of the hand-object contacts on the object, (n_contacts, 3), N, world."""
        m, d = self.model, self.data
        n = d.ncon
        if n == 0:
            self._on_support = False
            return np.zeros((0, 3))
        geom = d.contact.geom[:n]
        k = self._object_k
        obj1 = self._geom_object[geom[:, 0]] == k
        obj2 = self._geom_object[geom[:, 1]] == k
        hand1 = self._is_hand_geom[geom[:, 0]]
        hand2 = self._is_hand_geom[geom[:, 1]]
        sel = np.flatnonzero((obj1 & hand2) | (obj2 & hand1))
        # Held objects touch the hand and nothing of the world (table, floor).
        other = np.where(obj1, geom[:, 1], geom[:, 0])
        self._on_support = bool(np.any((obj1 | obj2) & ~self._is_hand_geom[other]))
        out = np.zeros((len(sel), 3))
        buf = np.zeros(6)
        frames = d.contact.frame[:n]
        for row, i in enumerate(sel):
            mujoco.mj_contactForce(m, d, int(i), buf)
            # Normal component only: friction would tilt every force toward the slip direction
            # and hide that the contacts squeeze from opposite sides. It acts on geom2.
            f = buf[0] * frames[i, :3]
            out[row] = f if obj2[i] else -f
        return out

    def _observe_contacts(self, first: bool = False) -> None:
        self._rel = self._object_rel()  # the observation of this step reuses it
        pos = self._rel[0]
        if first or self._last_rel is None:
            slip = 0.0
        else:
            slip = float(np.linalg.norm(pos - self._last_rel)) / self.control_dt_s
        self._last_rel = pos
        reading = self.detector.read(self.contact_forces(), slip)
        if reading.state == "slipping" and self._on_support:
            # The object still stands on the table: it moves because the closing fingers push
            # it into place, it is not sliding out of a grip (which needs it to hang in the
            # hand). Reporting a slip here made the profile tighten a grip that had not yet
            # formed, which squeezed objects out of the hand.
            grip = reading.total_force_n >= self.detector.grip_threshold_n
            reading = replace(reading, state="gripping" if grip else "touch")
        self._reading = reading
        self._recent.append(_SEVERITY[self._reading.state])
        del self._recent[: -self._window]
        self._state = _BY_SEVERITY[max(self._recent)]
        if self._is_lifted():
            if self._lifted_since is None:
                self._lifted_since = self.time_s
        else:
            self._lifted_since = None

    def _is_lifted(self) -> bool:
        """Held up by the hand: base above LIFT_HEIGHT_M, touching the hand and nothing else."""
        return (self._object_height() > LIFT_HEIGHT_M and self._reading.n_contacts > 0
                and not self._on_support)

    def _object_height(self) -> float:
        adr = self.scene.object_qpos[self._object]
        return float(self.data.qpos[adr + 2] - TABLE_TOP_Z)

    @property
    def object_in_hand(self) -> bool:
        """Whether the object touches the hand (a contact above the touch threshold)."""
        return self._reading.n_contacts > 0

    @property
    def object_supported(self) -> bool:
        """Whether the object touches anything but the hand (the table, the floor)."""
        return self._on_support

    @property
    def object_height_m(self) -> float:
        """Height of the object's base above the table top (m)."""
        return self._object_height()

    @property
    def force_state(self) -> str:
        """The force state reported at the last step (most severe over ``force_window_s``)."""
        return self._state

    def _obs(self) -> dict[str, Any]:
        d = self.data
        pos, quat = self._rel
        return {
            "qpos": d.qpos[self._hand_qpos].astype(np.float64),
            "qvel": d.qvel[self._hand_dof].astype(np.float64),
            "touch": np.maximum(d.sensordata[self.scene.touch_sensors], 0.0).astype(np.float64),
            "object_pos": pos.astype(np.float64),
            "object_quat": np.clip(quat, -1.0, 1.0).astype(np.float64),
            "contact_force": np.array([self._reading.total_force_n], dtype=np.float64),
            "force_state": int(FORCE_STATES.index(self._state)),
        }

    def _info(self) -> dict[str, Any]:
        r = self._reading
        height = self._object_height()
        lifted_s = 0.0 if self._lifted_since is None else self.time_s - self._lifted_since
        return {
            "force_state": self._state,
            "raw_force_state": r.state,
            "contact_force_n": r.total_force_n,
            "n_contacts": r.n_contacts,
            "opposing": r.opposing,
            "slip_speed_m_s": r.slip_speed_m_s,
            "object": self._object,
            "adl": self._adl,
            "object_height_m": height,
            "lifted": self._is_lifted(),
            "lifted_for_s": lifted_s,
            "object_fixed": bool(getattr(self, "_caught", False)),
            "actuation": self._drive.actuation,
            "time_s": self.time_s,
        }

