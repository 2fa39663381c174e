"""Swan's closed loop (simulator, local maps, spatial-temporal planner or DWA, tracker) as a
gymnasium environment, one step per policy period (1 s of simulated time).

Contract (shared with the ONNX inference node, see train/README.md):
  observation  {"maps": float32 [2, 50, 50] in [0, 1] (I_s, I_p),
                "state": float32 [5] = [v_x, v_y, cos yaw, sin yaw, yaw_rate]}
  action       float32 [5] in [-1, 1] (planner; 4 for dwa), weight_i = base_i * 10^(1.5 a_i)
  reward       -10 per step, -150 / -50 for a step in contact faster / slower than 0.4 m/s,
               +50 at the goal, -1500 on early termination (controller failures, time-out)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._swan_gym import (  # noqa: F401  (re-exported)
    ACTION_DECADES,
    DWA_ACTION_LEN,
    OBS_CELLS,
    PLANNER_ACTION_LEN,
    STATE_LEN,
    Env,
    VecEnv,
)

__all__ = [
    "ACTION_DECADES",
    "OBS_CELLS",
    "STATE_LEN",
    "Env",
    "VecEnv",
    "SwanEnv",
    "SwanVectorEnv",
    "observation_space",
    "action_space",
]


def observation_space() -> spaces.Dict:
    return spaces.Dict(
        {
            "maps": spaces.Box(0.0, 1.0, (2, OBS_CELLS, OBS_CELLS), np.float32),
            "state": spaces.Box(-np.inf, np.inf, (STATE_LEN,), np.float32),
        }
    )


def action_space(controller: str) -> spaces.Box:
    n = {"planner": PLANNER_ACTION_LEN, "dwa": DWA_ACTION_LEN}.get(controller)
    if n is None:
        raise ValueError(f"unknown controller {controller!r} (planner or dwa)")
    return spaces.Box(-1.0, 1.0, (n,), np.float32)


def _env_kwargs(scene, controller, time_limit_s, max_consecutive_failures, time_out_truncates,
                perception, reward, navigation="goal", params=None,
                params_dir=None) -> dict[str, Any]:
    """`params`: ROS 2 params files read on top of the params folder's (the files the nodes
    and `swan eval` read: params/<node>.yaml, params/stack_sim.yaml), later ones winning;
    `params_dir`: that folder (default ./params, else the repository's)."""
    return dict(
        scene=scene,
        controller=controller,
        time_limit_s=float(time_limit_s),
        max_consecutive_failures=int(max_consecutive_failures),
        time_out_truncates=bool(time_out_truncates),
        perception=perception,
        reward=reward,
        navigation=navigation,
        params=[str(p) for p in (params or [])],
        params_dir=None if params_dir is None else str(params_dir),
    )


class SwanEnv(gym.Env):
    """One world. `reset(seed=s)` runs the simulator's episode of seed `s`; without a seed the
    episode seed is drawn from the env's generator (itself seeded by the first `reset(seed)`)."""

    metadata = {"render_modes": []}

    def __init__(self, scene: str = "training", controller: str = "planner",
                 time_limit_s: float = 60.0, max_consecutive_failures: int = 10,
                 time_out_truncates: bool = False, perception: str = "ground_truth",
                 reward: dict[str, float] | None = None, render_mode: str | None = None,
                 navigation: str = "goal", params: list[str] | None = None,
                 params_dir: str | None = None):
        super().__init__()
        self.controller = controller
        self.observation_space = observation_space()
        self.action_space = action_space(controller)
        self.render_mode = render_mode
        self._env = Env(**_env_kwargs(scene, controller, time_limit_s, max_consecutive_failures,
                                      time_out_truncates, perception, reward, navigation,
                                      params, params_dir))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(0, 2**62))
        maps, state = self._env.reset(int(episode_seed))
        return {"maps": maps, "state": state}, {"seed": int(episode_seed)}

    def effective_params(self) -> str:
        """Every node's effective params, as a ROS 2 params file (a run's `params.yaml`)."""
        return self._env.effective_params()

    def step(self, action):
        a = np.ascontiguousarray(np.asarray(action, dtype=np.float32).reshape(-1))
        maps, state, reward, terminated, truncated, info = self._env.step(a)
        return {"maps": maps, "state": state}, float(reward), bool(terminated), bool(truncated), info


class SwanVectorEnv(gym.vector.VectorEnv):
    """`num_envs` worlds stepped on `threads` Rust threads (the GIL released meanwhile).

    Env i runs episode seeds `seed + i`, `seed + i + n`, ... and resets itself in the step
    that ends an episode (same-step autoreset): the returned observation is then the new
    episode's first one and the ended episode's last is in `infos["final_obs"]`, flagged by
    `infos["_final_obs"]`. Other info keys are arrays over envs (`episode_return`, `outcome`,
    `seed`, `steps`, contact counters)."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int, threads: int | None = None, scene: str = "training",
                 controller: str = "planner", time_limit_s: float = 60.0,
                 max_consecutive_failures: int = 10, time_out_truncates: bool = False,
                 perception: str = "ground_truth", reward: dict[str, float] | None = None,
                 navigation: str = "goal", params: list[str] | None = None,
                 params_dir: str | None = None):
        self.num_envs = int(num_envs)
        self.controller = controller
        self.single_observation_space = observation_space()
        self.single_action_space = action_space(controller)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space,
                                                              self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._env = VecEnv(self.num_envs, int(threads or self.num_envs),
                           **_env_kwargs(scene, controller, time_limit_s,
                                         max_consecutive_failures, time_out_truncates,
                                         perception, reward, navigation, params, params_dir))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**62))
        maps, state = self._env.reset(int(seed))
        return {"maps": maps, "state": state}, {}

    def effective_params(self) -> str:
        """Every node's effective params, as a ROS 2 params file (a run's `params.yaml`)."""
        return self._env.effective_params()

    def step(self, actions):
        a = np.ascontiguousarray(np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1))
        (maps, state, rewards, terminated, truncated, infos, fmaps, fstate,
         has_final) = self._env.step(a)
        info: dict[str, Any] = {
            "final_obs": {"maps": fmaps, "state": fstate},
            "_final_obs": has_final,
        }
        for key in infos[0]:
            info[key] = np.array([i[key] for i in infos])
        return {"maps": maps, "state": state}, rewards, terminated, truncated, info
