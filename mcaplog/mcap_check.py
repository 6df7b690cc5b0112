"""Validates a raap episode MCAP with the reference Python reader (PyPI `mcap`), as `mcap doctor` would.

usage: mcap_check.py FILE            full check: CRCs (chunks, data section, summary), summary statistics
                                     against the messages read, every message's JSON, the schemas present
       mcap_check.py --partial FILE  a cut file: stream records with CRCs until the file ends; messages read

Prints one JSON object on stdout; exit 1 (with the reason on stderr) when the file is invalid.
"""
import json
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap.records import Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk


def full(path: str) -> dict:
    # A full streaming pass first: chunk CRCs and the data-section CRC in DataEnd.
    with open(path, "rb") as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    streamed = sum(isinstance(r, Message) for r in records)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise ValueError("no summary section or no statistics")
        per_topic = Counter()
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                json.loads(message.data)
            per_topic[channel.topic] += 1
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    st = summary.statistics
    total = sum(per_topic.values())
    if st.message_count != total or streamed != total:
        raise ValueError(f"statistics say {st.message_count} messages; indexed read {total}, stream {streamed}")
    for cid, n in st.channel_message_counts.items():
        topic = summary.channels[cid].topic
        if per_topic[topic] != n:
            raise ValueError(f"statistics say {n} messages on {topic}, read {per_topic[topic]}")
    return {
        "messages": total,
        "per_topic": dict(per_topic),
        "schemas": sorted({s.name: s.encoding for s in summary.schemas.values()}.items()),
        "chunks": len(summary.chunk_indexes),
        "compression": sorted({c.compression for c in summary.chunk_indexes}),
        "metadata": metadata,
    }


def partial(path: str) -> dict:
    n, chunks, schemas, error = 0, 0, set(), None
    with open(path, "rb") as f:
        reader = StreamReader(f, validate_crcs=True, emit_chunks=True)
        try:
            for r in reader.records:
                if isinstance(r, Chunk):
                    # Decompressed and CRC-checked one at a time: a cut inside the next chunk only ends the read.
                    inner = breakup_chunk(r, validate_crc=True)
                    chunks += 1
                    n += sum(isinstance(x, Message) for x in inner)
                    schemas |= {x.name for x in inner if isinstance(x, Schema)}
                elif isinstance(r, Message):
                    n += 1
                elif isinstance(r, Schema):
                    schemas.add(r.name)
        except Exception as e:  # the cut: a short record or a truncated chunk
            error = f"{type(e).__name__}: {e}"
    return {"messages": n, "chunks": chunks, "schemas": sorted(schemas), "stopped_by": error}


def main() -> int:
    args = sys.argv[1:]
    try:
        if args[:1] == ["--partial"]:
            out = partial(args[1])
        else:
            out = full(args[0])
    except Exception as e:
        print(f"invalid MCAP: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
