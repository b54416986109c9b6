"""Shared fixtures: the repository's paths and the `lifters` command line beside the
extension (built by `cargo test --release` or `cargo build --release`)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ONE_BAY = ROOT / "configs" / "one-bay.toml"


def lifters_bin() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    path = Path(os.environ.get("LIFTERS_BIN", target / "release" / "lifters"))
    if not path.exists():
        pytest.fail(f"no lifters binary at {path}: run `cargo build --release` first (or set LIFTERS_BIN)")
    return path


def cli(*args: str) -> str:
    out = subprocess.run([str(lifters_bin()), *args], capture_output=True, text=True)
    assert out.returncode == 0, f"lifters {' '.join(args)}: {out.stderr}"
    return out.stdout


def cli_json(*args: str) -> dict:
    return json.loads(cli(*args, "--json"))


def random_rollout(env, decisions: int):
    """Steps `env` under the command line's random moves; returns the per-decision rewards."""
    rewards = []
    for t in range(decisions):
        _, r, _, _, _ = env.step(env.random_actions(t))
        rewards.append(r.copy())
    return rewards
