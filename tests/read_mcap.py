#!/usr/bin/env python3
"""Reads an MCAP log with the reference Python reader (mcap==1.6.0), CRCs checked.

    read_mcap.py LOG.mcap            whole-file read through the summary; prints JSON stats
    read_mcap.py --stream LOG.mcap   record-by-record stream read (for files cut off by a crash):
                                     counts messages until the first unreadable record
    read_mcap.py --validate LOG.mcap SCHEMA_DIR   also validates every JSON message against the
                                     JSON schema of its channel (jsonschema)
    read_mcap.py --best LOG.mcap     the most intact messages this reader gets from a damaged
                                     file: the larger of a stream read up to the first error and
                                     a chunk-by-chunk read through the summary's chunk index
                                     (each chunk on its own, CRCs checked, bad chunks skipped)
"""
import io
import json
import sys

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Message


def whole(path, schema_dir=None):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        topics = sorted({c.topic for c in summary.channels.values()})
        schemas = sorted({s.name for s in summary.schemas.values()})
        counts = {}
        validators = {}
        if schema_dir:
            import jsonschema
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            doc = json.loads(message.data)
            if schema_dir:
                v = validators.get(schema.name)
                if v is None:
                    with open(f"{schema_dir}/{schema.name}.json") as sf:
                        ours = json.load(sf)
                    assert json.loads(schema.data) == ours, f"{schema.name}: the schema in the log differs from {schema_dir}"
                    v = validators[schema.name] = jsonschema.Draft202012Validator(ours)
                v.validate(doc)
        meta = [m.name for m in reader.iter_metadata()]
        print(json.dumps({"topics": topics, "schemas": schemas, "counts": counts, "metadata": meta}))


def stream(path):
    n = 0
    error = None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True).records:
                if isinstance(record, Message):
                    n += 1
        except Exception as e:  # the end of a crashed file
            error = f"{type(e).__name__}: {e}"
    print(json.dumps({"messages": n, "error": error}))


MAGIC = b"\x89MCAP0\r\n"


def count_stream(data):
    n = 0
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=False, emit_chunks=False, validate_crcs=True).records:
            if isinstance(record, Message):
                n += 1
    except Exception:
        pass
    return n


def best(path):
    data = open(path, "rb").read()
    streamed = count_stream(data)
    indexed = 0
    try:
        summary = make_reader(io.BytesIO(data), validate_crcs=True).get_summary()
        for ci in summary.chunk_indexes if summary else []:
            start = ci.chunk_start_offset
            indexed += count_stream(MAGIC + data[start:start + ci.chunk_length])
    except Exception:
        pass
    print(json.dumps({"messages": max(streamed, indexed), "streamed": streamed, "indexed": indexed}))


if __name__ == "__main__":
    if sys.argv[1] == "--best":
        best(sys.argv[2])
        sys.exit(0)
    if sys.argv[1] == "--stream":
        stream(sys.argv[2])
    elif sys.argv[1] == "--validate":
        whole(sys.argv[2], sys.argv[3])
    else:
        whole(sys.argv[1])
