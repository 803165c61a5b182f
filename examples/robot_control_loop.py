"""Drive a robot with an exported ONNX policy in the crowd-replay environment, at 2.5 Hz.

Only numpy, onnxruntime, gymnasium and deepmotion's simulator are needed (no PyTorch)::

    deepmotion export --checkpoint runs/deepmotion_lstm/best.pt --onnx policy.onnx
    python examples/robot_control_loop.py --onnx policy.onnx                 # synthetic scene
    python examples/robot_control_loop.py --onnx policy.onnx --scene data/seq_eth --person 42 --realtime

Each step: the environment's (2, 721) state goes into the network, the heading is the centre of
the most likely 1-degree bin, the speed is clipped at 0, and for the LSTM network the recurrent
state comes back out and goes in again at the next step. ``--realtime`` sleeps so that every
step takes the dataset's 0.4 s, as on a robot whose LiDAR runs at 2.5 Hz.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium
import numpy as np
import onnxruntime

import deepmotion.envs  # noqa: F401  (registers deepmotion/CrowdReplay-v0)
from deepmotion.data.synthetic import write_synthetic_scene
from deepmotion.models.detour import DETOUR_METHODS, detour_state
from deepmotion.simulator.config import SimConfig


class OnnxController:
    """An exported deepmotion network: ``act(state) -> (heading_deg, speed_mps)``. A
    ``deepmotion_plus`` file runs behind its detour round walls (``detour_state``: numpy and
    scipy), as ``deepmotion evaluate`` drives it; ``lidar_range_m`` is the LiDAR's range."""

    def __init__(self, path: str, lidar_range_m: float):
        self.session = onnxruntime.InferenceSession(path, providers=["CPUExecutionProvider"])
        method = self.session.get_modelmeta().custom_metadata_map.get("method", "")
        self.detour = method in DETOUR_METHODS
        self.lidar_range_m = lidar_range_m
        inputs = {i.name: i for i in self.session.get_inputs()}
        hidden = inputs.get("hidden")
        self.hidden_shape = None if hidden is None else tuple(hidden.shape[1:])
        self.reset()

    def reset(self) -> None:
        """Zero recurrent state at the start of an episode."""
        self.hidden = (
            None if self.hidden_shape is None else np.zeros((1, *self.hidden_shape), np.float32)
        )

    def act(self, state: np.ndarray) -> tuple[float, float]:
        batch = state[None].astype(np.float32)
        if self.detour:
            batch, _ = detour_state(batch, self.lidar_range_m)
        feeds = {"state": batch}
        if self.hidden is not None:
            feeds["hidden"] = self.hidden
        outputs = self.session.run(None, feeds)
        logits, speed = outputs[0], outputs[1]
        if self.hidden is not None:
            self.hidden = outputs[2]
        return float(np.argmax(logits[0]) + 0.5), max(float(speed[0]), 0.0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--onnx", required=True, help="a policy from 'deepmotion export'")
    parser.add_argument("--scene", help="a scene folder in the EWAP layout (default: synthetic)")
    parser.add_argument("--person", type=int, help="the person to replace (default: random)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-steps", type=int, default=400)
    parser.add_argument("--realtime", action="store_true", help="keep 0.4 s per step")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        scene = args.scene or write_synthetic_scene(Path(tmp) / "synthetic", seed=args.seed)
        config = SimConfig(max_steps=args.max_steps)
        env = gymnasium.make(
            "deepmotion/CrowdReplay-v0", scene=str(scene), observation="state", config=config
        )
        controller = OnnxController(args.onnx, config.lidar_range_m)
        dt_s = env.unwrapped.scene.dt_s  # 0.4 s: the dataset's 2.5 Hz
        options = None if args.person is None else {"person_id": args.person}
        state, info = env.reset(seed=args.seed, options=options)
        controller.reset()
        compute_s, steps = [], 0
        terminated = truncated = False
        next_tick = time.monotonic()
        while not (terminated or truncated):
            start = time.perf_counter()
            heading_deg, speed_mps = controller.act(state)
            compute_s.append(time.perf_counter() - start)
            state, _, terminated, truncated, info = env.step(
                np.array([heading_deg % 360.0, speed_mps], np.float32)
            )
            steps += 1
            if args.realtime:
                next_tick += dt_s
                time.sleep(max(0.0, next_tick - time.monotonic()))
        env.close()
    end = "goal" if terminated else "timeout"
    print(
        f"person {info['person_id']}: {end} after {steps} steps ({steps * dt_s:.1f} s), "
        f"{info['contacts']} contacts, {info['wall_contacts']} wall contacts, "
        f"{info['distance_to_goal_m']:.2f} m from the goal; "
        f"policy {1000 * float(np.median(compute_s)):.2f} ms per step (median)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
