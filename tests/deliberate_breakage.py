#!/usr/bin/env python3
"""Deliberate breakage (the review's b1-b4): for each, apply one bug, run the tests that should
catch it (and one that should not care), print PASSED/FAILED, restore the file.
Usage: tests/deliberate_breakage.py [b1 b2 b3 b4]   (from a clean tree; about 3 minutes)."""
import subprocess, sys, os
os.chdir(os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))
env = dict(os.environ, RUST_BACKTRACE='0')
cases_all = [
  ("b1 sensor transport drops the GRF (closed-loop hash)", "sim-server/src/serve.rs",
   "            o.sensor = *sensor;\n        })?;\n        Ok(())\n    }\n\n    /// Marks the episode",
   "            o.sensor = *sensor;\n            o.sensor.grf_f_base = [[0.0; 3]; 4];\n        })?;\n        Ok(())\n    }\n\n    /// Marks the episode",
   [["cargo","test","-q","-p","quadsim-tests","--test","ipc_paths","--","trained_closed_loop_policies_give_the_same_state_hash_on_every_path"],
    ["cargo","test","-q","-p","quadsim-tests","--test","ipc_paths","--","inproc_ipc_and_runtime_give_the_same_state_hash"]]),
  ("b2 --resume silently restarts from iteration 0", "ars/src/train.rs",
   "        state.plan.iterations = plan.iterations;\n        return Ok((folder, state));",
   "        state.plan.iterations = plan.iterations;\n        let _ = state;\n        return Ok((folder, TrainState::new(plan)));",
   [["cargo","test","-q","-p","quadsim-trainer","--test","train","--","stopped_and_resumed_run_equals_an_uninterrupted_one"],
    ["cargo","test","-q","-p","quadsim-tests","--test","train_cli","--","killed_run_resumed_ends_with_the_same_theta"],
    ["cargo","test","-q","-p","quadsim-trainer","--test","train","--","theta_bytes_do_not_depend_on_worker_count"]]),
  ("b3 a late action is not held (the standing pose at every miss)", "sim-server/src/serve.rs",
   "        if switch {\n            self.held = self.stand;\n        }",
   "        self.held = self.stand;",
   [["cargo","test","-q","-p","quadsim-sim-server","--lib","--","late_actions_are_held"],
    ["cargo","test","-q","-p","quadsim-tests","--test","ipc_paths","--","realtime","--include-ignored"]]),
  ("b4 the reward pays for standing still", "sim-server/src/reward.rs",
   "    cfg.forward_weight * forward - cfg.tilt_weight",
   "    -cfg.forward_weight * forward.abs() - cfg.tilt_weight",
   [["cargo","test","-q","-p","quadsim-trainer","--test","train","--","learning_is_real"]]),
]
cases = [c for c in cases_all if c[0][:2] in sys.argv[1:]] if sys.argv[1:] else cases_all
for name, path, old, new, tests in cases:
    src = open(path).read()
    assert src.count(old) == 1, (name, path)
    open(path, 'w').write(src.replace(old, new))
    try:
        print(f"## {name} ({path})", flush=True)
        for t in tests:
            r = subprocess.run(t, env=env, capture_output=True, text=True)
            out = (r.stdout + r.stderr)
            lines = [l for l in out.splitlines() if 'panicked' in l or 'assert' in l or 'left:' in l or 'right:' in l or 'test result' in l or l.startswith('error')]
            print(f"  {' '.join(t[3:])}: {'PASSED' if r.returncode == 0 else 'FAILED'}", flush=True)
            for l in lines[:6]:
                print("     " + l[:300], flush=True)
    finally:
        open(path, 'w').write(src)
print("done", flush=True)
