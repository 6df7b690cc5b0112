#!/usr/bin/env python3
"""Run one raap pipeline on Ray: `raap-pipeline plan`, one Ray task per shard (`write-shard`, retried), one `commit`.

    python pipelines/ray/raap_ray.py nightly.toml --shards 8 --work /shared/plans/2026-12-21 \
        [--address auto] [--num-cpus 2] [--max-retries 3] [--bin raap-pipeline]

Every worker runs the `raap-pipeline` binary on the same files (the pipeline file, its sources, the memory,
the plan folder: a shared filesystem; the dataset may be an object store). A task whose process dies or exits
non-zero is retried by Ray up to --max-retries times; a shard with a receipt is not run again, so a retried
or repeated driver never ingests a shard twice. The commit runs once, after every shard has its receipt.

Without --address the driver starts a local cluster on this machine, with no dashboard, inside a network
namespace that has only a loopback interface (`unshare -n`; `-rn` when not root): Ray 2.61's servers listen on
the node's address or every interface, and there the only address is 127.0.0.1. The shards' files are reached
as usual; an object-store dataset on another host is not, so give such pipelines a cluster (--address), or
--no-netns (then Ray listens on every interface while the driver runs).
Exit codes: those of `raap-pipeline commit` (0 committed, 65 committed with rejects, 75 not committed),
1 when a shard failed after its retries (named on stderr; nothing committed). The last stdout line is the
commit's JSON summary with a `shards` block added (attempts, seconds, where each ran).
"""
import argparse
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import ray


def run_bin(bin_path, args):
    """Runs raap-pipeline; returns (exit code, last stdout line parsed as JSON or None, stderr tail)."""
    p = subprocess.run([bin_path, *args], capture_output=True, text=True)
    last = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ""
    try:
        summary = json.loads(last) if last else None
    except json.JSONDecodeError:
        summary = None
    return p.returncode, summary, p.stderr[-2000:]


@ray.remote
def write_shard(bin_path, plan, shard, attempts_dir):
    # One marker per attempt: the driver reports how often each shard ran (a retry after a killed one shows).
    marker = Path(attempts_dir) / f"shard-{shard:04d}.{os.getpid()}.{time.time_ns()}"
    marker.touch()
    t0 = time.time()
    code, summary, err = run_bin(bin_path, ["write-shard", "--plan", plan, "--shard", str(shard)])
    if code != 0:
        raise RuntimeError(f"shard {shard}: raap-pipeline write-shard exited {code}: {err}")
    return {"shard": shard, "host": socket.gethostname(), "seconds": time.time() - t0, **(summary or {})}


def reexec_in_loopback_namespace():
    """Runs this driver again in a new network namespace with only `lo` (up): the local cluster is loopback-only."""
    unshare = ["unshare", "-n"] if os.geteuid() == 0 else ["unshare", "-rn"]
    probe = subprocess.run([*unshare, "sh", "-c", "ip link set lo up"], capture_output=True, text=True)
    if probe.returncode != 0:
        print(f"[raap-ray] cannot make a loopback-only network namespace ({' '.join(unshare)}: "
              f"{probe.stderr.strip() or probe.returncode}); start a cluster yourself and pass --address, "
              "or pass --no-netns", file=sys.stderr)
        return 1
    os.environ["RAAP_RAY_NETNS"] = "1"
    script = 'ip link set lo up && exec "$0" "$@"'
    os.execvp(unshare[0], [*unshare, "sh", "-c", script, sys.executable, os.path.abspath(__file__), *sys.argv[1:]])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("pipeline")
    ap.add_argument("--shards", type=int, required=True)
    ap.add_argument("--work", required=True, help="a new folder for the plan and the shards (shared by workers)")
    ap.add_argument("--address", help="an existing Ray cluster (e.g. auto); default: start a local one")
    ap.add_argument("--num-cpus", type=int, default=os.cpu_count(), help="local cluster only")
    ap.add_argument("--max-retries", type=int, default=3)
    ap.add_argument("--plan-id")
    ap.add_argument("--bin", default=os.environ.get("RAAP_PIPELINE_BIN", "raap-pipeline"))
    ap.add_argument("--no-commit", action="store_true", help="run the shards only (commit later yourself)")
    ap.add_argument("--no-netns", action="store_true", help="local cluster in this network namespace (see above)")
    a = ap.parse_args()
    if not a.address and not a.no_netns and os.environ.get("RAAP_RAY_NETNS") != "1":
        return reexec_in_loopback_namespace()
    t0 = time.time()

    plan_args = ["plan", a.pipeline, "--shards", str(a.shards), "--out", a.work]
    if a.plan_id:
        plan_args += ["--plan-id", a.plan_id]
    plan_file = str(Path(a.work) / "plan.json")
    if Path(plan_file).exists():
        # A driver run again after it died: same plan, finished shards are skipped by their receipts.
        print(f"[raap-ray] reusing {plan_file}", file=sys.stderr)
    else:
        code, planned, err = run_bin(a.bin, plan_args)
        if code != 0:
            print(f"[raap-ray] plan failed ({code}): {err}", file=sys.stderr)
            return code
        print(f"[raap-ray] plan {planned['plan_id']}: {planned['new_episodes']} episodes, shards {planned['shards']}",
              file=sys.stderr)
    shards = [s["index"] for s in json.loads(Path(plan_file).read_text())["shards"]]
    attempts_dir = Path(a.work) / "attempts"
    attempts_dir.mkdir(exist_ok=True)

    if a.address:
        ray.init(address=a.address)
    else:
        ray.init(num_cpus=a.num_cpus, include_dashboard=False)
    node_address = ray.nodes()[0]["NodeManagerAddress"]
    t_shards = time.time()
    task = write_shard.options(max_retries=a.max_retries, retry_exceptions=True, num_cpus=1)
    refs = {s: task.remote(a.bin, plan_file, s, str(attempts_dir)) for s in shards}
    results, failed = [], []
    for s, ref in refs.items():
        try:
            results.append(ray.get(ref))
        except Exception as e:  # the task's last attempt failed
            failed.append(f"shard {s}: {e}")
    shard_seconds = time.time() - t_shards
    ray.shutdown()
    if failed:
        print("[raap-ray] not committed, failed after retries:\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1

    if a.no_commit:
        print(json.dumps({"plan": plan_file, "shards": sorted(results, key=lambda r: r["shard"]),
                          "shard_phase_seconds": shard_seconds}))
        return 0
    code, summary, err = run_bin(a.bin, ["commit", "--plan", plan_file])
    print(err, file=sys.stderr, end="")
    if summary is None:
        print(f"[raap-ray] commit failed ({code})", file=sys.stderr)
        return code or 1
    attempts = {}
    for m in attempts_dir.iterdir():
        shard = int(m.name.split(".")[0].removeprefix("shard-"))
        attempts[shard] = attempts.get(shard, 0) + 1
    summary["ray"] = {
        "shards": [{**r, "attempts": attempts.get(r["shard"], 0)} for r in sorted(results, key=lambda r: r["shard"])],
        "shard_phase_seconds": shard_seconds,
        "driver_seconds": time.time() - t0,
        "node_address": node_address,
        "loopback_namespace": os.environ.get("RAAP_RAY_NETNS") == "1",
    }
    print(json.dumps(summary))
    return code


if __name__ == "__main__":
    sys.exit(main())
