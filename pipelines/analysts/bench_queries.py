#!/usr/bin/env python3
"""The Lance half of `raap-pipeline bench`: build each vector index kind on the bench dataset through pylance
and time the filtered `nearest` queries (prefilter=True) at 1% (one task) and 100% selectivity.

    bench_queries.py REQUEST.json   (written by `raap-pipeline bench`)

Prints {"exact": {"1%": ids, "100%": ids}, "runs": [{"engine", "build_s", "1%": {"ids", "seconds"}, "100%":
{...}}, ...]}: the exact top-k by brute force over the dataset's own vectors, and each engine's answers; the Rust
side computes recall@k against the exact lists.
"""
import json
import math
import sys
import time

import lance
import numpy as np


def run_queries(ds, queries, task_keys, k, nprobes, per_task):
    ids, secs = [], []
    for q, t in zip(queries, task_keys):
        kw = {}
        if per_task:
            kw = {"filter": f"task_key = '{t}'", "prefilter": True}
        t0 = time.perf_counter()
        tab = ds.to_table(
            columns=["entry_id"],
            nearest={"column": "embedding", "q": q, "k": k, "metric": "cosine", "nprobes": nprobes},
            **kw,
        )
        secs.append(time.perf_counter() - t0)
        ids.append(tab.column("entry_id").to_pylist())
    return {"ids": ids, "seconds": secs}


def exact_top_k(ds, queries, task_keys, k):
    """Brute-force cosine top-k (vectors are unit length: cosine = dot), per task and over everything."""
    tab = ds.to_table(columns=["entry_id", "task_key", "embedding"])
    ids = np.asarray(tab.column("entry_id").to_pylist())
    keys = np.asarray(tab.column("task_key").to_pylist())
    mat = np.stack(tab.column("embedding").to_numpy(zero_copy_only=False)).astype(np.float32)
    scores = np.stack(queries) @ mat.T
    one, every = [], []
    for row, t in zip(scores, task_keys):
        every.append(ids[np.argsort(-row)[:k]].tolist())
        masked = np.where(keys == t, row, -np.inf)
        one.append(ids[np.argsort(-masked)[:k]].tolist())
    return {"1%": one, "100%": every}


def main() -> int:
    req = json.load(open(sys.argv[1]))
    queries = [np.asarray(q, dtype=np.float32) for q in req["queries"]]
    keys, k, nprobes, rows = req["task_keys"], req["k"], req["nprobes"], req["rows"]
    ds = lance.dataset(req["uri"])
    # Same partition rule as raap-pipeline's own index build (~sqrt(n)).
    parts = max(1, min(int(math.sqrt(rows)), max(1, rows // 256)))
    exact = exact_top_k(ds, queries, keys, k)
    runs = []
    runs.append({"engine": "pylance flat (no vector index)",
                 "1%": run_queries(ds, queries, keys, k, nprobes, True),
                 "100%": run_queries(ds, queries, keys, k, nprobes, False)})
    kinds = [
        ("pylance IVF_PQ", dict(index_type="IVF_PQ", num_partitions=parts, num_sub_vectors=48)),
        ("pylance IVF_HNSW_SQ", dict(index_type="IVF_HNSW_SQ", num_partitions=max(1, parts // 4))),
    ]
    for name, params in kinds:
        t0 = time.perf_counter()
        ds.create_index("embedding", metric="cosine", replace=True, name="bench_embedding_idx", **params)
        build = time.perf_counter() - t0
        ds = lance.dataset(req["uri"])
        runs.append({"engine": f"{name} (nprobes {nprobes})", "build_s": build,
                     "1%": run_queries(ds, queries, keys, k, nprobes, True),
                     "100%": run_queries(ds, queries, keys, k, nprobes, False)})
    print(json.dumps({"exact": exact, "runs": runs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
