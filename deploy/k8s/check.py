"""Offline checks of deploy/k8s/*.yaml; run by deploy/k8s/check (which sets up kubernetes-validate).

1. Every document parses and passes the Kubernetes JSON schemas (strict: unknown fields are
   errors) of the oldest and the newest version we claim.
2. The things a user needs are wired: an Indexed Job whose pod k runs `--shard k/N` from
   $JOB_COMPLETION_INDEX with N = completions, its retries per index, resources, a memory-backed
   /dev/shm, the results volume shared with the merge Job.
3. With --bin DIR (the quadsim binaries), the pods' own scripts run on this machine as the
   kubelet would run them (sh -c ARGS with the container's env; JOB_COMPLETION_INDEX=k), on a
   small evaluation, then the merge Job's script, and the merged files are compared with an
   unsharded run's, byte for byte.
"""

import argparse
import filecmp
import os
import re
import subprocess
import sys
import tempfile
import time

import yaml
import kubernetes_validate

OLDEST = "1.29"  # backoffLimitPerIndex (beta, on by default; GA in 1.33)

failures = []


def check(cond, what):
    if cond:
        print(f"  ok: {what}")
    else:
        print(f"  FAILED: {what}")
        failures.append(what)
    return cond


def env_of(container):
    return {e["name"]: e.get("value") for e in container.get("env", [])}


def quantity_cpu(q):
    q = str(q)
    return float(q[:-1]) / 1000 if q.endswith("m") else float(q)


def script_of(container):
    cmd = container.get("command", [])
    args = container.get("args", [])
    if cmd[:2] == ["/bin/sh", "-c"] and len(args) == 1:
        return args[0]
    return None


def mount_volume(spec, container, path):
    """The pod volume mounted at `path` in `container`, or None."""
    for m in container.get("volumeMounts", []):
        if m["mountPath"] == path:
            for v in spec.get("volumes", []):
                if v["name"] == m["name"]:
                    return v
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="+")
    ap.add_argument("--bin", help="folder of trainer, sim-server, policy-runtime: run the pod scripts")
    ap.add_argument("--policy", help="policy file for the local run (default: the manifest's, if it exists)")
    a = ap.parse_args()

    versions = [OLDEST, kubernetes_validate.utils.major_minor(kubernetes_validate.utils.latest_version())]
    docs = []
    print(f"schemas (strict), Kubernetes {' and '.join(versions)}:")
    for f in a.files:
        with open(f) as fh:
            for d in yaml.safe_load_all(fh):
                if d is None:
                    continue
                name = f"{os.path.basename(f)}: {d.get('kind')}/{d.get('metadata', {}).get('name')}"
                for v in versions:
                    try:
                        kubernetes_validate.validate(d, v, strict=True)
                        ok, why = True, ""
                    except kubernetes_validate.ValidationError as e:
                        ok, why = False, f" ({'.'.join(str(p) for p in e.path)}: {e.message})"
                    except Exception as e:  # schema not found, bad version
                        ok, why = False, f" ({getattr(e, 'message', e)})"
                    check(ok, f"{name} valid against {v}{why}")
                docs.append((f, d))

    jobs = [d for _, d in docs if d.get("kind") == "Job"]
    evals = [j for j in jobs if j["spec"].get("completionMode") == "Indexed"]
    merges = [j for j in jobs if j["spec"].get("completionMode") != "Indexed"]
    pvcs = {d["metadata"]["name"] for _, d in docs if d.get("kind") == "PersistentVolumeClaim"}
    print("wiring:")
    if not check(len(evals) == 1, "one Indexed Job (the shards)") or not check(len(merges) == 1, "one merge Job"):
        return
    ev, mg = evals[0], merges[0]
    es, ms = ev["spec"], mg["spec"]
    epod, mpod = es["template"]["spec"], ms["template"]["spec"]
    ec, mc = epod["containers"][0], mpod["containers"][0]
    eenv, menv = env_of(ec), env_of(mc)
    escript, mscript = script_of(ec), script_of(mc)

    shards = int(eenv.get("SHARDS") or 0)
    check(es.get("completions") == shards and shards > 0, f"completions ({es.get('completions')}) = SHARDS ({shards})")
    check(1 <= es.get("parallelism", 1) <= es.get("completions", 0), f"1 <= parallelism ({es.get('parallelism')}) <= completions")
    check(es.get("backoffLimitPerIndex", 0) >= 1, f"failed shards are retried per index (backoffLimitPerIndex {es.get('backoffLimitPerIndex')})")
    if "backoffLimitPerIndex" in es or "podFailurePolicy" in es:
        check(epod.get("restartPolicy") == "Never", "restartPolicy Never (required by backoffLimitPerIndex and podFailurePolicy)")
    check(bool(ec.get("image")) and ec.get("image") == mc.get("image"), f"both Jobs run one image ({ec.get('image')})")
    if check(escript is not None, "the shard pod runs /bin/sh -c SCRIPT") and escript:
        idx = r"(\$\{JOB_COMPLETION_INDEX\}|\$JOB_COMPLETION_INDEX|\$\(JOB_COMPLETION_INDEX\))"
        n = r"(\$\{SHARDS\}|\$SHARDS|\$\(SHARDS\))"
        check(re.search(r'--shard\s+"?' + idx + "/" + n + '"?', escript), "the script passes --shard $JOB_COMPLETION_INDEX/$SHARDS")
        check(re.search(r"trainer eval", escript) and "--out" in escript, "the script runs trainer eval --out")
        for var in ["EXPERIMENT", "POLICY", "EPISODES", "SEED", "WORKERS", "RESULTS"]:
            check(var in eenv and "$" + var in escript, f"env {var} is set and used ({eenv.get(var)})")
    ignored = [r for r in es.get("podFailurePolicy", {}).get("rules", []) if r.get("action") == "Ignore"]
    check(any(c.get("type") == "DisruptionTarget" and c.get("status") == "True"
              for r in ignored for c in r.get("onPodConditions", [])),
          "evicted or preempted pods do not count as failures (podFailurePolicy Ignore on DisruptionTarget)")
    res = ec.get("resources", {})
    req, lim = res.get("requests", {}), res.get("limits", {})
    check("cpu" in req and "memory" in req, f"shard pods request cpu and memory ({req})")
    check("memory" in lim, f"shard pods have a memory limit ({lim})")
    if "cpu" in req and eenv.get("WORKERS"):
        check(int(eenv["WORKERS"]) <= max(1, quantity_cpu(req["cpu"])), f"WORKERS ({eenv['WORKERS']}) <= requested CPUs ({req['cpu']})")
    shm = mount_volume(epod, ec, "/dev/shm")
    check(shm is not None and shm.get("emptyDir", {}).get("medium") == "Memory", "/dev/shm is a memory-backed emptyDir")
    results = eenv.get("RESULTS", "")
    rv, mv = mount_volume(epod, ec, results), mount_volume(mpod, mc, menv.get("RESULTS", ""))
    claim = (rv or {}).get("persistentVolumeClaim", {}).get("claimName")
    check(claim is not None, f"RESULTS ({results}) is a mounted PersistentVolumeClaim ({claim})")
    check(mv is not None and mv.get("persistentVolumeClaim", {}).get("claimName") == claim, "the merge Job mounts the same claim at its RESULTS")
    check(claim in pvcs, f"the claim {claim} is defined (results-pvc.yaml)")
    check(menv.get("EXPERIMENT") == eenv.get("EXPERIMENT") and menv.get("RESULTS") == eenv.get("RESULTS"), "the merge Job has the shards' EXPERIMENT and RESULTS")
    check(mscript is not None and "trainer merge" in (mscript or ""), "the merge Job runs trainer merge")
    check(ms.get("template", {}).get("spec", {}).get("restartPolicy") in ("Never", "OnFailure"), "the merge Job's restartPolicy")

    if a.bin and not failures:
        run_locally(a, eenv, escript, menv, mscript)


def run_locally(a, eenv, escript, menv, mscript):
    """The pods' scripts on this machine: 3 shards of a 6-episode evaluation, merged, compared."""
    shards, episodes, max_steps = 3, 6, 300
    policy = a.policy or eenv["POLICY"]
    print(f"the pod scripts, run here (sh -c, {shards} shards of {episodes} episodes, max {max_steps} steps, {policy}):")
    path = os.path.abspath(a.bin) + os.pathsep + os.environ.get("PATH", "")
    with tempfile.TemporaryDirectory(prefix="quadsim-k8s-check.") as t:
        t0 = time.time()
        base = dict(os.environ, PATH=path, RUST_BACKTRACE="0")
        over = dict(RESULTS=t + "/results", POLICY=policy, EPISODES=str(episodes), MAX_STEPS=str(max_steps),
                    SHARDS=str(shards))
        # One pod at a time, each with the manifest's WORKERS, index order reversed.
        for k in reversed(range(shards)):
            env = dict(base, **{**eenv, **over}, JOB_COMPLETION_INDEX=str(k))
            p = subprocess.run(["/bin/sh", "-c", escript], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
            if not check(p.returncode == 0, f"shard pod {k} exits 0"):
                print(p.stdout)
                return
        menv2 = dict(base, **{**menv, "RESULTS": over["RESULTS"]})
        m = subprocess.run(["/bin/sh", "-c", mscript], env=menv2, capture_output=True, text=True)
        if not check(m.returncode == 0, "the merge pod exits 0"):
            print(m.stdout, m.stderr)
            return
        whole = t + "/whole"
        u = subprocess.run(["trainer", "eval", eenv["EXPERIMENT"], "--policy", policy, "--episodes", str(episodes),
                            "--max-steps", str(max_steps), "--seed", eenv["SEED"], "--workers", "2", "--out", whole],
                           env=base, capture_output=True, text=True)
        if not check(u.returncode == 0, "the unsharded trainer eval exits 0"):
            print(u.stderr)
            return
        merged = f"{over['RESULTS']}/{eenv['EXPERIMENT']}/merged"
        files = ["summary.json", "episodes.jsonl"]
        if os.path.isdir(whole + "/open-loop"):
            files += ["open-loop/summary.json", "open-loop/episodes.jsonl"]
        for f in files:
            check(os.path.exists(f"{merged}/{f}") and filecmp.cmp(f"{whole}/{f}", f"{merged}/{f}", shallow=False),
                  f"merged {f} = unsharded {f}, byte for byte")
        # The merge Job fails, naming the gap, when a shard is missing (e.g. an index that
        # used up its retries): no partial table.
        shard1 = f"{over['RESULTS']}/{eenv['EXPERIMENT']}/shard-1"
        os.rename(shard1, t + "/shard-1-removed")  # out of the shard-* glob
        g = subprocess.run(["/bin/sh", "-c", mscript], env=menv2, capture_output=True, text=True)
        check(g.returncode != 0 and "missing" in g.stderr.lower(),
              f"the merge pod fails on a missing shard (exit {g.returncode}: {g.stderr.strip().splitlines()[-1:]})")
        check(not os.path.exists(f"{merged}/summary.json"), "and leaves no merged summary")
        print(f"  ({time.time() - t0:.1f} s)")
        print("  " + m.stdout.rstrip().replace("\n", "\n  "))
    subprocess.run(["sim-server", "instances", "--clean"], env=dict(os.environ, PATH=path), capture_output=True)


if __name__ == "__main__":
    main()
    if failures:
        print(f"k8s check: {len(failures)} checks failed")
        print("k8s-check: 0 passed, 1 failed")
        sys.exit(1)
