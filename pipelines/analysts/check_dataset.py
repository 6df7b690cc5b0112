#!/usr/bin/env python3
"""What an analyst does with a published raap dataset, as one JSON report (the Rust tests compare it).

    check_dataset.py REQUEST.json

REQUEST: {"uri": ..., "storage_options": {...}, "vector": [...], "task_keys": [...], "k": 10,
          "first_version": 1}
Prints: rows, sorted entry_ids, per-task counts from DuckDB, pylance's and lancedb's filtered top-k with
prefilter=True, the entry_ids of `first_version`, the version list and the schema metadata keys.
"""
import json
import sys

import duckdb
import lance
import lancedb
import numpy as np


def quoted(keys):
    return ", ".join("'" + k.replace("'", "''") + "'" for k in keys)


def main() -> int:
    req = json.load(open(sys.argv[1]))
    opts = req.get("storage_options") or None
    ds = lance.dataset(req["uri"], storage_options=opts)
    out = {
        "rows": ds.count_rows(),
        "data_storage_version": ds.data_storage_version,
        "entry_ids": sorted(ds.to_table(columns=["entry_id"]).column("entry_id").to_pylist()),
        "schema_metadata_keys": sorted(k.decode() for k in (ds.schema.metadata or {})),
        # One entry per index segment: a publish that extends an index adds a delta segment.
        "indices": sorted({i["name"] for i in ds.list_indices()}),
        "versions": [v["version"] for v in ds.versions()],
    }
    # DuckDB scans the Lance dataset through its Arrow interface.
    per_task = duckdb.sql("select task_key, count(*) as n from ds group by task_key order by task_key").fetchall()
    out["per_task"] = {k: n for k, n in per_task}

    q = np.asarray(req["vector"], dtype=np.float32)
    where = f"task_key IN ({quoted(req['task_keys'])})"
    # prefilter=True: filter first, then the k nearest of what is left. Without it Lance takes the k nearest of
    # the whole table and filters those, returning fewer than k rows when other tasks are closer.
    hits = ds.to_table(
        columns=["entry_id", "task_key"],
        nearest={"column": "embedding", "q": q, "k": req["k"], "metric": "cosine"},
        filter=where,
        prefilter=True,
    )
    out["nearest"] = hits.column("entry_id").to_pylist()
    out["nearest_distance"] = hits.column("_distance").to_pylist()

    if not opts:
        # lancedb opens the folder holding the dataset as a database and the dataset as a table.
        import os
        db = lancedb.connect(os.path.dirname(req["uri"]))
        table = db.open_table(os.path.basename(req["uri"]).removesuffix(".lance"))
        lhits = table.search(q, vector_column_name="embedding").distance_type("cosine").where(where, prefilter=True)
        out["lancedb_nearest"] = lhits.limit(req["k"]).to_arrow().column("entry_id").to_pylist()

    if req.get("first_version"):
        first = lance.dataset(req["uri"], version=req["first_version"], storage_options=opts)
        out["first_version_ids"] = sorted(first.to_table(columns=["entry_id"]).column("entry_id").to_pylist())
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
