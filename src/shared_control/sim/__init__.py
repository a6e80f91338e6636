"""Simulation layer: a MuJoCo Shadow-hand scene with force feedback, as a gymnasium environment.

Importing this package registers ``shared_control/ShadowHandADL-v0``, and on a headless Linux
machine with ``MUJOCO_GL`` unset it picks an offscreen OpenGL backend (EGL, else OSMesa) before
``mujoco`` is imported, so that rendering works with no environment variables::

    import gymnasium, shared_control.sim
    env = gymnasium.make("shared_control/ShadowHandADL-v0", render_mode="rgb_array")
    obs, info = env.reset(seed=0, options={"adl": "drink_from_cup"})
    obs, reward, terminated, truncated, info = env.step("hook_grip")   # or a (21,) array
    image = env.render()

Modules: :mod:`shared_control.sim.episode` (the closed loop: :func:`run_episode`,
:class:`EpisodeResult`, :class:`OracleController`, the :class:`ClosedLoopEnv` wrapper),
:mod:`shared_control.sim.video` (:func:`simulate_trial`, :func:`record_video`, recorders),
:mod:`shared_control.sim.pictures` (contact sheet of the actuations, filmstrips). See
``docs/simulation.md`` for the scene, the cameras, the postures, the force states and the
closed-loop protocol.
"""

from __future__ import annotations

from shared_control.sim._gl import select_backend

select_backend()  # before anything imports mujoco

import gymnasium  # noqa: E402

from shared_control.sim._env import (  # noqa: E402
    ACTUATIONS,
    CAMERAS,
    ENV_ID,
    LIFT_HEIGHT_M,
    MAX_EPISODE_STEPS,
    REACH_GAP_M,
    ShadowHandADLEnv,
)
from shared_control.sim._force import ForceReading, ForceStateDetector  # noqa: E402
from shared_control.sim._postures import (  # noqa: E402
    ACTUATOR_NAMES,
    POSTURE_DOCS,
    POSTURES,
    RAMP_S,
    shadow_targets,
)
from shared_control.sim._scene import OBJECTS, TABLE_TOP_Z, object_for_adl  # noqa: E402
from shared_control.sim.episode import (  # noqa: E402
    ClosedLoopEnv,
    EpisodePlan,
    EpisodeResult,
    FrameDecision,
    FrameTruth,
    OracleController,
    run_episode,
)
from shared_control.sim.pictures import (  # noqa: E402
    render_actuations,
    render_contact_sheet,
    render_filmstrip,
)
from shared_control.sim.video import (  # noqa: E402
    FrameRecorder,
    VideoRecorder,
    record_video,
    simulate_trial,
)

__all__ = [
    "ACTUATIONS",
    "ACTUATOR_NAMES",
    "CAMERAS",
    "ENV_ID",
    "LIFT_HEIGHT_M",
    "MAX_EPISODE_STEPS",
    "OBJECTS",
    "POSTURES",
    "POSTURE_DOCS",
    "RAMP_S",
    "REACH_GAP_M",
    "TABLE_TOP_Z",
    "ClosedLoopEnv",
    "EpisodePlan",
    "EpisodeResult",
    "ForceReading",
    "ForceStateDetector",
    "FrameDecision",
    "FrameRecorder",
    "FrameTruth",
    "OracleController",
    "ShadowHandADLEnv",
    "VideoRecorder",
    "object_for_adl",
    "record_video",
    "render_actuations",
    "render_contact_sheet",
    "render_filmstrip",
    "run_episode",
    "select_backend",
    "shadow_targets",
    "simulate_trial",
]

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="shared_control.sim._env:ShadowHandADLEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
