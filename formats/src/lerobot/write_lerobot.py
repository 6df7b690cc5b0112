"""Writes the Parquet tables and meta JSON of a LeRobot v3 dataset with pyarrow, as LeRobot does.

Input (JSON on stdin): {"root", "info", "tasks": [text], "episodes": [row dict], "meta_files": [[chunk, file,
[episode positions]]], "data_files": [{"chunk", "file", "columns": {name: [values]}}]}. The videos are already
in place (written by FFmpeg). Arrow types follow LeRobot's `get_hf_features_from_features`: a feature of shape
[1] is a plain value, shape [n] a fixed-size list of n; float32 / int64 / bool / string as the dtype says.
"""
import json
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

SCALARS = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_(),
           "string": pa.string()}


def feature_type(feature: dict) -> pa.DataType:
    value = SCALARS[feature["dtype"]]
    shape = feature["shape"]
    if shape == [1]:
        return value
    if len(shape) == 1:
        return pa.list_(value, shape[0])
    raise ValueError(f"shape {shape} not written by this fixture")


def write(path: Path, table: pa.Table) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="snappy")


def main() -> None:
    spec = json.load(sys.stdin)
    root = Path(spec["root"])
    info = spec["info"]
    features = info["features"]
    (root / "meta").mkdir(parents=True, exist_ok=True)
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    (root / "meta" / "stats.json").write_text(json.dumps({}, indent=4))

    # meta/tasks.parquet: pandas writes the task text as its index named "task" (a column of that name).
    tasks = spec["tasks"]
    write(root / "meta" / "tasks.parquet",
          pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())}))

    # Frames: one data file holds several episodes' rows.
    for data in spec["data_files"]:
        cols = data["columns"]
        names = [n for n in features if n in cols and features[n]["dtype"] != "video"]
        table = pa.table({n: pa.array(cols[n], feature_type(features[n])) for n in names})
        path = root / info["data_path"].format(chunk_index=data["chunk"], file_index=data["file"])
        write(path, table)

    # Episode tables: ints int64, timestamps float64, tasks a list of text, as LeRobot's episode metadata.
    rows = spec["episodes"]
    for chunk, file, members in spec["meta_files"]:
        part = [rows[i] for i in members]
        columns = {}
        for name in part[0]:
            values = [r[name] for r in part]
            if name == "tasks":
                typ = pa.list_(pa.string())
            elif name.endswith("_timestamp"):
                typ = pa.float64()
            else:
                typ = pa.int64()
            columns[name] = pa.array(values, typ)
        write(root / "meta" / "episodes" / f"chunk-{chunk:03d}" / f"file-{file:03d}.parquet", pa.table(columns))


if __name__ == "__main__":
    main()
