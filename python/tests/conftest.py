"""Shared fixtures: the repository, the trained policy files, the `trainer` binary."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
POLICIES = REPO / "docs" / "reproduction" / "policies"


def _find_trainer() -> Path:
    """$QUADSIM_TRAINER, else the newest target/{debug,release}/trainer, else `cargo build`."""
    env = os.environ.get("QUADSIM_TRAINER")
    if env:
        p = Path(env)
        if not p.is_file():
            raise FileNotFoundError(f"QUADSIM_TRAINER={env} is not a file")
        return p
    found = [REPO / "target" / p / "trainer" for p in ("debug", "release")]
    found = [p for p in found if p.is_file()]
    if found:
        return max(found, key=lambda p: p.stat().st_mtime)
    subprocess.run(
        ["cargo", "build", "--quiet", "-p", "quadsim-trainer", "--bin", "trainer"],
        cwd=REPO, check=True,
    )
    return REPO / "target" / "debug" / "trainer"


@pytest.fixture(scope="session")
def trainer() -> Path:
    return _find_trainer()


@pytest.fixture(scope="session")
def rollout(trainer):
    """`trainer rollout --via inproc --json` with the given arguments, as a dict."""

    def run(*args: str) -> dict:
        out = subprocess.run(
            [str(trainer), "rollout", "--via", "inproc", "--json", *args],
            check=True, capture_output=True, text=True,
        )
        return json.loads(out.stdout)

    return run
