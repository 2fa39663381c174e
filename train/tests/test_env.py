"""swan_gym: gymnasium's env checker, determinism, the vector env's autoreset, bad actions.

Runs with `python -m pytest train/tests` once the extension is built (tools/test-train-env.sh)."""

import os
import tempfile
import unittest

import numpy as np
from gymnasium.utils.env_checker import check_env

import swan_gym


def short_env(**kw):
    return swan_gym.SwanEnv(time_limit_s=kw.pop("time_limit_s", 5.0), **kw)


class SwanEnvTest(unittest.TestCase):
    def test_check_env(self):
        for controller in ("planner", "dwa"):
            env = short_env(controller=controller)
            check_env(env, skip_render_check=True)
            self.assertEqual(env.action_space.shape, (5,) if controller == "planner" else (4,))

    def test_generated_worlds(self):
        env = short_env(scene="procgen")
        check_env(env, skip_render_check=True)
        # Episodes differ by seed and repeat exactly (the maps after the first step: the
        # reset's come before any scan). Which world each seed draws is tested in Rust
        # (nodes/eval/tests/rl.rs); here, that the scene name reaches it.
        def after_one_step(seed):
            env.reset(seed=seed)
            return env.step(np.zeros(5, np.float32))[0]["maps"]

        first = [after_one_step(s) for s in range(1, 7)]
        self.assertGreater(len({m.tobytes() for m in first}), 1)
        np.testing.assert_array_equal(after_one_step(1), first[0])
        with self.assertRaises(ValueError):
            short_env(scene="procgen:castle")

    def test_params_files_and_route_navigation_reach_the_stack(self):
        # The files `swan eval --params` takes: later ones win, and the run can record them.
        with tempfile.TemporaryDirectory() as d:
            mine = os.path.join(d, "mine.yaml")
            with open(mine, "w") as f:
                f.write("st_planner:\n  ros__parameters:\n    rate_hz: 5.0\n")
            env = short_env(params=[mine], navigation="route")
            text = env.effective_params()
            self.assertIn("mine.yaml", text)
            self.assertIn("rate_hz: 5.0", text)
            env.reset(seed=1)
            obs, _, _, _, info = env.step(np.zeros(5, np.float32))
            self.assertEqual(obs["maps"].shape, (2, 50, 50))
            vec = swan_gym.SwanVectorEnv(2, 1, time_limit_s=5.0, params=[mine])
            self.assertIn("rate_hz: 5.0", vec.effective_params())
            bad = os.path.join(d, "bad.yaml")
            with open(bad, "w") as f:
                f.write("st_planner:\n  ros__parameters:\n    no_such_key: 1\n")
            with self.assertRaisesRegex(ValueError, "no_such_key"):
                short_env(params=[bad])
        with self.assertRaisesRegex(ValueError, "navigation"):
            short_env(navigation="teleport")

    def test_observation_and_reward_contract(self):
        env = short_env(time_limit_s=3.0)
        obs, info = env.reset(seed=3)
        self.assertEqual(obs["maps"].shape, (2, 50, 50))
        self.assertEqual(obs["maps"].dtype, np.float32)
        self.assertEqual(obs["state"].shape, (5,))
        self.assertTrue(np.all((obs["maps"] >= 0) & (obs["maps"] <= 1)))
        # cos^2 + sin^2 of the yaw
        self.assertAlmostEqual(float(obs["state"][2] ** 2 + obs["state"][3] ** 2), 1.0, places=5)
        total = 0.0
        for _ in range(3):
            obs, r, term, trunc, info = env.step(np.zeros(5, np.float32))
            total += r
        self.assertTrue(term)
        self.assertEqual(info["outcome"], "time_out")
        self.assertLessEqual(r, -1510.0)
        self.assertAlmostEqual(info["episode_return"], total)
        with self.assertRaises(RuntimeError):
            env.step(np.zeros(5, np.float32))

    def test_same_seed_same_episode(self):
        def run(seed):
            env = short_env()
            obs, _ = env.reset(seed=seed)
            out = [obs["maps"].sum(), *obs["state"]]
            rng = np.random.default_rng(0)
            for _ in range(3):
                obs, r, *_ = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
                out += [r, obs["maps"].sum(), *obs["state"]]
            return np.array(out)

        np.testing.assert_array_equal(run(7), run(7))
        self.assertFalse(np.array_equal(run(7), run(8)))

    def test_bad_actions(self):
        env = short_env()
        env.reset(seed=0)
        with self.assertRaises(ValueError):
            env.step(np.zeros(4, np.float32))
        with self.assertRaises(ValueError):
            env.step(np.array([0, np.nan, 0, 0, 0], np.float32))
        with self.assertRaises(ValueError):
            swan_gym.SwanEnv(controller="mpc")
        with self.assertRaises(ValueError):
            swan_gym.SwanEnv(scene="nowhere")


class VectorEnvTest(unittest.TestCase):
    def rollout(self, threads):
        env = swan_gym.SwanVectorEnv(3, threads, time_limit_s=3.0)
        obs, _ = env.reset(seed=20)
        rows = [obs["maps"].sum(axis=(1, 2, 3))]
        finals = 0
        for k in range(4):
            a = np.full((3, 5), (k % 3 - 1) * 0.5, np.float32)
            obs, r, term, trunc, info = env.step(a)
            rows += [r, obs["state"][:, 0], info["seed"].astype(float)]
            finals += int(info["_final_obs"].sum())
            self.assertEqual(info["final_obs"]["maps"].shape, (3, 2, 50, 50))
        return np.concatenate(rows), finals

    def test_deterministic_and_thread_independent(self):
        a, finals = self.rollout(1)
        b, _ = self.rollout(3)
        np.testing.assert_array_equal(a, b)
        self.assertGreaterEqual(finals, 3, "every env times out at 3 s and resets")

    def test_spaces(self):
        env = swan_gym.SwanVectorEnv(2, 2, controller="dwa")
        self.assertEqual(env.action_space.shape, (2, 4))
        self.assertEqual(env.observation_space["maps"].shape, (2, 2, 50, 50))


if __name__ == "__main__":
    unittest.main()
