#!/usr/bin/env python3
"""Read a quadsim Rerun recording back with rerun-sdk's dataframe API and check it.

    python python/readback.py FILE.rrd --steps 500 --base-xyz X,Y,Z [--ball] [--realtime MISSES] [--json]

Checks, each printed as `ok`/`FAIL`:
  * the file holds one recording of application `quadsim` (and a blueprint);
  * the entity paths: world, terrain, base, the 12 joints' child links (hip, upper, lower of
    FL, FR, BL, BR), the 4 feet with their GRF arrows and targets, every plot entity;
  * the `step` timeline has exactly `--steps` distinct steps, 0 … steps-1, for the base pose
    and each scalar entity;
  * the base translation at the last step equals `--base-xyz` rounded to f32, bit for bit
    (Rerun stores translations as f32; the f64 input is rounded to nearest, as Rust's `as f32`);
  * the recording properties carry the seed and scenario;
  * with --realtime MISSES (a realtime trace's recording): no actions or foot targets, and the
    deadline-miss series has a value on every step, MISSES of them 1, beside the servo-target
    lane and its text log.

Exit status 0 if every check passed, 1 otherwise, 2 for bad arguments or an unreadable file.
Needs rerun-sdk (0.36.3 writes what this crate pins; 0.41 reads it too), pyarrow, numpy and
datafusion (`pip install rerun-sdk==0.36.3 numpy pyarrow datafusion==54.0.0`).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import pyarrow as pa
import rerun as rr

try:  # rerun-sdk >= 0.41
    from rerun.chunk import RrdReader
except ImportError:  # rerun-sdk 0.36 … 0.40
    from rerun.experimental import RrdReader

FEET = ["FL", "FR", "BL", "BR"]
JOINT_CHILD_LINKS = [f"{f}_{part}" for f in FEET for part in ("hip", "upper", "lower")]
PLOTS = [
    "/plots/attitude",
    "/plots/base_height",
    "/plots/distance",
    "/plots/reward",
    "/plots/grf_norm",
    "/plots/contact",
    "/plots/actions",
]
BASE = "/world/robot/base"
TRANSLATION = f"{BASE}:Transform3D:translation"


REALTIME_PLOTS = ["/plots/deadline_miss", "/plots/servo_targets", "/plots/deadline_log"]


def plots(realtime: bool) -> list[str]:
    """The plot entities: a realtime recording has no actions (its policy ran elsewhere)."""
    return [p for p in PLOTS if p != "/plots/actions"] if realtime else PLOTS


def expected_entities(ball: bool, realtime: bool) -> list[str]:
    paths = ["/world", "/world/terrain", BASE, "/description"]
    paths += [f"/world/robot/{link}" for link in JOINT_CHILD_LINKS]
    for f in FEET:
        paths += [f"/world/feet/{f}", f"/world/feet/{f}/grf"]
        if not realtime:
            paths.append(f"/world/feet/{f}/target")
        paths += [f"/plots/contact_state/{f}"]
    paths += plots(realtime)
    if realtime:
        paths += REALTIME_PLOTS
    if ball:
        paths.append("/world/ball")
    return paths


class Checks:
    def __init__(self) -> None:
        self.results: list[dict] = []

    def check(self, name: str, ok: bool, detail: str = "") -> bool:
        self.results.append({"check": name, "ok": bool(ok), "detail": detail})
        print(f"{'ok  ' if ok else 'FAIL'} {name}{': ' + detail if detail else ''}")
        return ok

    @property
    def passed(self) -> bool:
        return all(r["ok"] for r in self.results)


def parse_xyz(text: str) -> np.ndarray:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError("expected X,Y,Z")
    # float() parses Rust's `{:?}` output exactly (shortest round-trip repr).
    return np.array([float(p) for p in parts], dtype=np.float64)


def step_table(store, entity: str, columns: list[str] | None = None) -> pa.Table:
    """The dataframe of one entity on the `step` timeline, one row per logged step."""
    df = store.reader(index="step", contents=entity)
    table = df.to_arrow_table()
    if columns is not None:
        table = table.select(["step", *columns])
    return table.sort_by("step")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rrd")
    ap.add_argument("--steps", type=int, required=True, help="expected number of control steps")
    ap.add_argument("--base-xyz", type=parse_xyz, required=True, help="base translation at the last step (m, f64)")
    ap.add_argument("--ball", action="store_true", help="expect a /world/ball entity")
    ap.add_argument("--seed", type=int, default=None, help="expected seed property")
    ap.add_argument("--realtime", type=int, default=None, metavar="MISSES",
                    help="a realtime trace's recording with this many deadline misses")
    ap.add_argument("--json", action="store_true", help="print a JSON summary at the end")
    args = ap.parse_args()

    c = Checks()
    print(f"rerun-sdk {rr.__version__}, reading {args.rrd}")
    try:
        reader = RrdReader(args.rrd)
        recordings = reader.recordings()
        blueprints = reader.blueprints()
    except Exception as e:  # noqa: BLE001 - report any reader failure as unreadable
        print(f"FAIL cannot read {args.rrd}: {e}")
        return 2

    c.check("one recording", len(recordings) == 1, f"{len(recordings)} recording(s), {len(blueprints)} blueprint(s)")
    if not recordings:
        return 1
    entry = recordings[0]
    app_id = getattr(entry, "application_id", None)
    if app_id is not None:
        c.check("application id", app_id == "quadsim", repr(app_id))
    c.check("blueprint stored", len(blueprints) >= 1, f"{len(blueprints)}")

    # The whole recording as a ChunkStore; `.reader()` is the dataframe query (DataFusion).
    store = reader.stream(store=entry).collect()
    schema = store.schema()
    entities = sorted(set(schema.entity_paths()))
    print(f"     {len(entities)} entity paths: {' '.join(entities)}")
    realtime = args.realtime is not None
    missing = [p for p in expected_entities(args.ball, realtime) if p not in entities]
    c.check("entity paths", not missing, "all expected present" if not missing else f"missing {missing}")
    links = [p for p in entities if p.startswith("/world/robot/") and p.count("/") == 3]
    c.check("12 joint child links", all(f"/world/robot/{l}" in links for l in JOINT_CHILD_LINKS), f"{len(links)} link entities")

    timelines = [col.name for col in schema.index_columns()]
    c.check("timelines", {"step", "sim_time"} <= set(timelines), f"{timelines}")

    base = step_table(store, BASE, [TRANSLATION])
    steps = base.column("step").to_numpy()
    n = len(np.unique(steps))
    c.check(
        "steps of base pose",
        n == args.steps and steps.min() == 0 and steps.max() == args.steps - 1,
        f"{n} distinct steps, {steps.min()} … {steps.max()}",
    )
    for ent in plots(realtime):
        t = step_table(store, ent)
        m = len(np.unique(t.column("step").to_numpy()))
        c.check(f"steps of {ent}", m == args.steps, f"{m}")

    last = base.column(TRANSLATION)[base.num_rows - 1].as_py()
    # A batch of one translation: [[x, y, z]] (or [x, y, z] in flattened layouts).
    got = np.array(last[0] if isinstance(last[0], list) else last, dtype=np.float32)
    want = args.base_xyz.astype(np.float32)
    same_bits = np.array_equal(got.view(np.uint32), want.view(np.uint32))
    c.check(
        "base position at last step (f32 bits)",
        same_bits,
        f"read {got.tolist()} want {want.tolist()} (f64 {args.base_xyz.tolist()}), "
        f"max |f32 - f64| = {np.max(np.abs(got.astype(np.float64) - args.base_xyz)):.3g} m",
    )

    if realtime:
        absent = [p for p in entities if p == "/plots/actions" or p.endswith("/target")]
        c.check("no actions or foot targets", not absent, f"{absent}" if absent else "none")
        miss = step_table(store, "/plots/deadline_miss")
        col = next(name for name in miss.column_names if name.endswith(":scalars"))
        values = [v[0] for v in miss.column(col).to_pylist()]
        c.check("deadline miss on every step", miss.num_rows == args.steps, f"{miss.num_rows}")
        c.check(
            "deadline misses",
            sum(values) == args.realtime and set(values) <= {0.0, 1.0},
            f"{sum(values):g} steps at 1, want {args.realtime}",
        )
    else:
        actions = step_table(store, "/plots/actions")
        scalar_col = next(name for name in actions.column_names if name.endswith(":scalars"))
        a_last = actions.column(scalar_col)[actions.num_rows - 1].as_py()
        c.check("14 actions per step", len(a_last) == 14, f"{len(a_last)} values at the last step")

    # Recording properties (static, under /__properties).
    props = store.reader(index=None, contents="/__properties/**").to_arrow_table()
    seed_cols = [n for n in props.column_names if n.endswith(":seed")]
    scen_cols = [n for n in props.column_names if n.endswith(":scenario")]
    seed = props.column(seed_cols[0])[0].as_py() if seed_cols else None
    seed = seed[0] if isinstance(seed, list) else seed
    scenario = props.column(scen_cols[0])[0].as_py() if scen_cols else None
    scenario = scenario[0] if isinstance(scenario, list) else scenario
    ok = seed is not None and scenario and (args.seed is None or seed == args.seed)
    c.check("recording properties", bool(ok), f"seed={seed} scenario={scenario}")

    print("PASS" if c.passed else "FAILED")
    if args.json:
        print(json.dumps({"passed": c.passed, "checks": c.results}))
    return 0 if c.passed else 1


if __name__ == "__main__":
    sys.exit(main())
