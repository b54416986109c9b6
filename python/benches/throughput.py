"""Agent-steps per second of lifters.VecEnv.step (random actions, paper-6) beside the
native `lifters bench` in the same run, and the Python overhead between the two.

    python python/benches/throughput.py [--factories 64,1024,4096] [--seconds 3]

Both are medians over per-decision times of the counter RNG's random moves and the step,
observations included; the Python side also checks the actions and makes the infos dict
and the reward/truncation arrays a Gymnasium user gets. The machine
is shared and noisy: only the ratio within one run means much."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

import lifters

ROOT = Path(__file__).resolve().parents[2]


def python_rate(factories: int, seconds: float) -> float:
    env = lifters.VecEnv("paper-6", factories)
    env.step(env.random_actions(0))
    per_decision = env.num_agents * env.decision_period
    rates, start, t = [], time.perf_counter(), 1
    # As `lifters bench` times it: the counter RNG's random moves for decision t, made
    # inside the timed step.
    while time.perf_counter() - start < seconds or len(rates) < 5:
        t0 = time.perf_counter()
        env.step(env.random_actions(t))
        rates.append(per_decision / (time.perf_counter() - t0))
        t += 1
    return float(np.median(rates))


def native_rate(factories: int, seconds: float) -> float:
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    binary = os.environ.get("LIFTERS_BIN", target / "release" / "lifters")
    out = subprocess.run(
        [str(binary), "bench", "--lifters", "6", "--factories", str(factories), "--seconds", str(seconds), "--json"],
        capture_output=True, text=True, check=True,
    )
    return json.loads(out.stdout)["rows"][0]["agent_steps_per_s"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--factories", default="64,1024,4096")
    p.add_argument("--seconds", type=float, default=3.0)
    a = p.parse_args()
    print("| factories × 6 lifters | lifters bench | lifters.VecEnv.step | Python overhead |")
    print("| --- | --- | --- | --- |")
    for f in [int(x) for x in a.factories.split(",")]:
        # Interleaved, native first then Python, so that both see the same machine.
        native = native_rate(f, a.seconds)
        py = python_rate(f, a.seconds)
        print(f"| {f} | {native / 1e3:.0f} k | {py / 1e3:.0f} k | {100 * (1 - py / native):+.1f} % |", flush=True)


if __name__ == "__main__":
    main()
