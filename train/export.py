#!/usr/bin/env python3
"""Exports a trained policy (ppo.py checkpoint) to ONNX for the weight-policy node.

Contract (opset 17): inputs `maps` float32 [N, 2, 50, 50] and `state` float32 [N, 5],
output `action` float32 [N, 5] (planner) or [N, 4] (dwa): the actor mean, before the
clamping to [-1, 1] that PlannerWeights::from_action / DwaWeights::from_action do; dynamic
batch axis N; batch norm in eval mode. metadata_props: swan.contract = "1",
swan.controller = "planner" | "dwa", swan.action_decades = "1.5".

Beside the model it writes `<model>.reference.json`: observations taken from the env (maps
as flat lists, state) and the torch outputs for them, so the Rust side can check ONNX
Runtime against torch without torch. It runs ONNX Runtime on the same inputs and prints the
largest absolute difference (and fails above --tolerance).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ppo import MeanOnly, Policy  # noqa: E402

OPSET = 17


def reference_observations(controller: str, scene: str, count: int, seed: int, policy):
    """`count` observations from real episodes: starts of episodes and later steps under the
    policy's mean action, so the maps hold obstacles, people and a previous plan."""
    import swan_gym

    env = swan_gym.SwanEnv(scene=scene, controller=controller)
    maps, states = [], []
    episode = 0
    while len(maps) < count:
        obs, _ = env.reset(seed=seed + episode)
        episode += 1
        for step in range(8):
            if step in (0, 3, 7):
                maps.append(obs["maps"].copy())
                states.append(obs["state"].copy())
                if len(maps) >= count:
                    break
            with torch.no_grad():
                a = policy(torch.as_tensor(obs["maps"][None]), torch.as_tensor(obs["state"][None]))
            obs, _, term, trunc, _ = env.step(a[0].numpy())
            if term or trunc:
                break
    return np.stack(maps).astype(np.float32), np.stack(states).astype(np.float32)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", type=Path, help="a ppo.py checkpoint (e.g. RUN/checkpoint.pt)")
    p.add_argument("--out", type=Path, required=True, help="the .onnx file to write")
    p.add_argument("--scene", default="training", help="scene the reference observations come from")
    p.add_argument("--reference-count", type=int, default=8)
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--tolerance", type=float, default=1e-4)
    args = p.parse_args(argv)

    import onnx
    import onnxruntime as ort

    ck = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    controller = ck["controller"]
    policy = Policy(ck["action_len"])
    policy.load_state_dict(ck["model"])
    policy.eval()
    model = MeanOnly(policy).eval()

    maps, state = reference_observations(controller, args.scene, args.reference_count, args.seed, model)
    with torch.no_grad():
        expected = model(torch.as_tensor(maps), torch.as_tensor(state)).numpy()

    args.out.parent.mkdir(parents=True, exist_ok=True)
    dummy = (torch.as_tensor(maps[:2]), torch.as_tensor(state[:2]))
    export_kw = dict(input_names=["maps", "state"], output_names=["action"], opset_version=OPSET,
                     dynamic_axes={"maps": {0: "N"}, "state": {0: "N"}, "action": {0: "N"}})
    try:
        # The TorchScript exporter: a plain, small graph for these ops.
        torch.onnx.export(model, dummy, str(args.out), dynamo=False, **export_kw)
    except TypeError:
        torch.onnx.export(model, dummy, str(args.out), **export_kw)
    m = onnx.load(str(args.out))
    del m.metadata_props[:]
    for k, v in {"swan.contract": "1", "swan.controller": controller,
                 "swan.action_decades": "1.5"}.items():
        prop = m.metadata_props.add()
        prop.key, prop.value = k, v
    onnx.checker.check_model(m)
    onnx.save(m, str(args.out))

    sess = ort.InferenceSession(str(args.out), providers=["CPUExecutionProvider"])
    got = sess.run(["action"], {"maps": maps, "state": state})[0]
    diff = float(np.max(np.abs(got - expected)))
    single = sess.run(["action"], {"maps": maps[:1], "state": state[:1]})[0]
    diff_single = float(np.max(np.abs(single - expected[:1])))
    print(f"onnxruntime vs torch: max abs diff {diff:.3g} (batch {len(maps)}), "
          f"{diff_single:.3g} (batch 1); opset {OPSET}; output shape {list(got.shape)}")

    ref_path = args.out.with_suffix(".reference.json")  # policy.onnx -> policy.reference.json
    ref = {
        "contract": "1",
        "controller": controller,
        "opset": OPSET,
        "inputs": {"maps_shape": [2, 50, 50], "state_len": 5},
        "tolerance": args.tolerance,
        "cases": [{"maps": maps[i].reshape(-1).tolist(), "state": state[i].tolist(),
                   "action": expected[i].tolist()} for i in range(len(maps))],
    }
    ref_path.write_text(json.dumps(ref))
    print(f"wrote {args.out} and {ref_path}")
    if max(diff, diff_single) > args.tolerance:
        sys.exit(f"onnxruntime differs from torch by {max(diff, diff_single)} > {args.tolerance}")


if __name__ == "__main__":
    main()
