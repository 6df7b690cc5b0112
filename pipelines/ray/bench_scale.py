#!/usr/bin/env python3
"""Scale-out benchmark: one process vs the Ray driver on the same episodes, and the commit of many shards.

    python pipelines/ray/bench_scale.py --episodes DROID_RAW_ROOT --work DIR [--small 16] [--many 100] \
        [--bin target/debug/raap-pipeline]

DROID_RAW_ROOT holds DROID raw episode folders (e.g. `raap-sim generate --layout droid-raw` output's
`droid_raw/1.0.1`). Steps, each on a fresh memory and dataset under DIR:
1. `raap-pipeline run` over the first --small episodes (one process);
2. the Ray driver over the same episodes with 2 shards on a local 2-CPU cluster;
3. a plan of --many shards over the first --many episodes, every shard run by the Ray driver, and the
   commit timed alone (`commit` merges --many shard memories and commits their fragments as one version).
Prints a Markdown table, then one JSON line.
"""
import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def episodes(root: Path):
    return sorted(p.parent for p in root.rglob("trajectory.h5"))


def farm(work: Path, name: str, eps, root: Path) -> Path:
    d = work / name
    if d.exists():
        shutil.rmtree(d)
    raw = d / "droid_raw"
    for e in eps:
        shutil.copytree(e, raw / e.relative_to(root))
    f = d / "pipeline.toml"
    f.write_text('memory = "memory"\ndataset = "raap.lance"\nsegmenter = "saliency"\n\n'
                 '[[sources]]\nkind = "droid-raw"\npath = "droid_raw"\n')
    return f


def timed(cmd, env=None):
    t0 = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    dt = time.time() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))} exited {p.returncode}:\n{p.stderr[-3000:]}")
    return dt, json.loads(p.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", required=True, type=Path)
    ap.add_argument("--work", required=True, type=Path)
    ap.add_argument("--small", type=int, default=16)
    ap.add_argument("--many", type=int, default=100)
    ap.add_argument("--bin", default="target/debug/raap-pipeline")
    a = ap.parse_args()
    eps = episodes(a.episodes)
    if len(eps) < max(a.small, a.many):
        sys.exit(f"{a.episodes}: {len(eps)} episodes, need {max(a.small, a.many)}")
    a.work.mkdir(parents=True, exist_ok=True)
    binary = str(Path(a.bin).resolve())
    driver = [sys.executable, str(HERE / "raap_ray.py")]
    rows = []

    f = farm(a.work, "single", eps[: a.small], a.episodes)
    t, s = timed([binary, "run", str(f)])
    rows.append(("one process (`run`)", a.small, t, s["entries"], None))

    f = farm(a.work, "ray2", eps[: a.small], a.episodes)
    t, s = timed([*driver, str(f), "--shards", "2", "--num-cpus", "2", "--work", str(f.parent / "plan"),
                  "--bin", binary])
    rows.append(("Ray driver, 2 shards on 2 workers", a.small, t, s["entries"], s["ray"]["shard_phase_seconds"]))

    f = farm(a.work, "many", eps[: a.many], a.episodes)
    plan = f.parent / "plan"
    t_plan, _ = timed([binary, "plan", str(f), "--shards", str(a.many), "--out", str(plan)])
    # The driver reuses the plan and runs the shards only; the commit is timed alone.
    t_shards, sh = timed([*driver, str(f), "--shards", str(a.many), "--num-cpus", "2", "--work", str(plan),
                          "--bin", binary, "--no-commit"])
    t_commit, c = timed([binary, "commit", "--plan", str(plan / "plan.json")])
    rows.append((f"plan, Ray driver with {a.many} shards on 2 workers, commit", a.many, t_plan + t_shards + t_commit,
                 c["entries"], sh["shard_phase_seconds"]))

    print("| job | episodes | wall s | episodes/s | entries | shard phase s |")
    print("|---|---|---|---|---|---|")
    for name, n, t, entries, shard_s in rows:
        print(f"| {name} | {n} | {t:.1f} | {n / t:.2f} | {entries} | {'—' if shard_s is None else f'{shard_s:.1f}'} |")
    print(f"\nplan of {a.many} shards: {t_plan:.2f} s; commit of {a.many} shards' fragments (memory merge, one Lance "
          f"version, tasks, index): {t_commit:.2f} s, {c['entries']} entries, files committed as written: "
          f"{c['shard_files_committed']}")
    print(json.dumps({"rows": [dict(zip(["job", "episodes", "wall_s", "entries", "shard_phase_s"], r)) for r in rows],
                      "plan_s": t_plan, "commit_s": t_commit, "commit": c}))


if __name__ == "__main__":
    main()
