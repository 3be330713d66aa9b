"""python/examples/ars.py trains (tiny sizes here) and writes a policy file whose episode
`trainer rollout` replays to the state hash the example printed."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import REPO


def test_ars_example_writes_a_policy_trainer_rollout_replays(rollout, tmp_path):
    out = tmp_path / "ars.json"
    run = subprocess.run(
        [sys.executable, str(REPO / "python" / "examples" / "ars.py"), "--iterations", "2",
         "--directions", "2", "--top", "2", "--steps", "100", "--out", str(out)],
        check=True, capture_output=True, text=True, cwd=tmp_path,
    )
    assert "iteration 1: eval return/step" in run.stdout
    m = re.search(r"ends in state hash ([0-9a-f]{16})", run.stdout)
    assert m, run.stdout
    want = rollout("--policy", str(out), "--seed", "10000", "--steps", "100", "--terrain", "rough:0.06")
    assert want["state_hash"] == m.group(1)
