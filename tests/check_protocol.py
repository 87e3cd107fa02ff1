"""Validates protocol messages against schemas/protocol/*.json.

Reads JSON lines `{"schema": NAME, "message": {...}}` on stdin; prints one line per message that
does not match, and exits 1 if any does not. Needs `pip install jsonschema`.
"""
import json
import pathlib
import sys

import jsonschema

root = pathlib.Path(__file__).resolve().parent.parent / "schemas" / "protocol"
schemas = {p.stem: json.loads(p.read_text()) for p in root.glob("*.json")}
bad = 0
n = 0
for line in sys.stdin:
    if not line.strip():
        continue
    item = json.loads(line)
    n += 1
    schema = schemas[item["schema"]]
    jsonschema.Draft202012Validator.check_schema(schema)
    errors = list(jsonschema.Draft202012Validator(schema).iter_errors(item["message"]))
    for e in errors:
        bad += 1
        print(f"{item['schema']}: {e.message} at {list(e.path)}: {json.dumps(item['message'])[:300]}")
print(json.dumps({"checked": n, "failures": bad}), file=sys.stderr)
sys.exit(1 if bad else 0)
