#!/usr/bin/env python3
"""Interop peer for shoal's LCM codec tests (driven by tests/tests/codec_*.rs).

Usage: roundtrip.py GEN_DIR

GEN_DIR holds the classes `lcm-gen --python` emitted. The script reads one JSON request per line
on stdin and writes one JSON reply per line on stdout, so one process serves a whole property
test. Values use the dynamic codec's JSON convention: structs are objects keyed by field name,
arrays are (nested) lists, integers and booleans are JSON scalars, strings are strings, byte
arrays are lists of 0..255 ints, and non-finite floats are the strings "NaN", "Infinity",
"-Infinity".

Requests (every reply has "ok"; failures carry "error"):
  {"op": "schema", "types": {TYPE: [[FIELD, FIELD_TYPE, [DIM, ...]], ...]}}
      DIM is an int (fixed size) or a string (the length member). Needed before encode/decode.
  {"op": "fingerprints", "types": [TYPE, ...]}
      -> {"fingerprints": {TYPE: "0x%016x"}} from each class's _get_packed_fingerprint().
  {"op": "encode", "type": TYPE, "value": VALUE}          -> {"hex": BYTES}
  {"op": "decode", "type": TYPE, "hex": BYTES}            -> {"value": VALUE, "trailing": N}
  {"op": "check", "type": TYPE, "value": VALUE, "hex": BYTES}
      -> {"encoded": ..., "decoded": ..., "trailing": N}: both of the above in one round trip.
"""

import importlib
import json
import math
import struct
import sys
from io import BytesIO

PRIMITIVES = {
    "int8_t", "int16_t", "int32_t", "int64_t", "byte",
    "float", "double", "boolean", "string",
}


class Peer:
    def __init__(self, gen_dir):
        sys.path.insert(0, gen_dir)
        self.schema = {}
        self.classes = {}

    def cls(self, type_name):
        c = self.classes.get(type_name)
        if c is None:
            # lcm-gen writes one module per type: package path + short name.
            module = importlib.import_module(type_name)
            c = getattr(module, type_name.rpartition(".")[2])
            self.classes[type_name] = c
        return c

    # JSON -> lcm-gen Python objects ------------------------------------------------------------
    def to_py_scalar(self, ftype, v):
        if ftype in ("float", "double"):
            if isinstance(v, str):
                return {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}[v]
            return float(v)
        if ftype == "boolean":
            if not isinstance(v, bool):
                raise TypeError("boolean field holds %r" % (v,))
            return v
        if ftype == "string":
            if not isinstance(v, str):
                raise TypeError("string field holds %r" % (v,))
            return v
        if ftype in PRIMITIVES:
            if isinstance(v, bool) or not isinstance(v, int):
                raise TypeError("%s field holds %r" % (ftype, v))
            return v
        return self.to_py_struct(ftype, v)

    def to_py_array(self, ftype, ndims, v):
        if ndims == 0:
            return self.to_py_scalar(ftype, v)
        return [self.to_py_array(ftype, ndims - 1, x) for x in v]

    def to_py_struct(self, type_name, obj):
        msg = self.cls(type_name)()
        for fname, ftype, dims in self.schema[type_name]:
            setattr(msg, fname, self.to_py_array(ftype, len(dims), obj[fname]))
        return msg

    # lcm-gen Python objects -> JSON ------------------------------------------------------------
    def from_py_scalar(self, ftype, v):
        if ftype in ("float", "double"):
            if math.isnan(v):
                return "NaN"
            if math.isinf(v):
                return "Infinity" if v > 0 else "-Infinity"
            return float(v)
        if ftype == "boolean":
            return bool(v)
        if ftype in PRIMITIVES:
            return v
        return self.from_py_struct(ftype, v)

    def from_py_array(self, ftype, ndims, v):
        if ndims == 0:
            return self.from_py_scalar(ftype, v)
        # bytes (byte arrays), tuples (numeric arrays) and map objects (boolean arrays) alike.
        return [self.from_py_array(ftype, ndims - 1, x) for x in list(v)]

    def from_py_struct(self, type_name, msg):
        return {
            fname: self.from_py_array(ftype, len(dims), getattr(msg, fname))
            for fname, ftype, dims in self.schema[type_name]
        }

    # operations --------------------------------------------------------------------------------
    def encode(self, type_name, value):
        return self.to_py_struct(type_name, value).encode().hex()

    def decode(self, type_name, hex_bytes):
        data = bytes.fromhex(hex_bytes)
        buf = BytesIO(data)
        msg = self.cls(type_name).decode(buf)
        return self.from_py_struct(type_name, msg), len(data) - buf.tell()

    def handle(self, req):
        op = req["op"]
        if op == "schema":
            self.schema.update({t: [tuple(f) for f in fields] for t, fields in req["types"].items()})
            return {"ok": True}
        if op == "fingerprints":
            out = {}
            for t in req["types"]:
                (fp,) = struct.unpack(">Q", self.cls(t)._get_packed_fingerprint())
                out[t] = "0x%016x" % fp
            return {"ok": True, "fingerprints": out}
        if op == "encode":
            return {"ok": True, "hex": self.encode(req["type"], req["value"])}
        if op == "decode":
            value, trailing = self.decode(req["type"], req["hex"])
            return {"ok": True, "value": value, "trailing": trailing}
        if op == "check":
            encoded = self.encode(req["type"], req["value"])
            decoded, trailing = self.decode(req["type"], req["hex"])
            return {"ok": True, "encoded": encoded, "decoded": decoded, "trailing": trailing}
        raise ValueError("unknown op %r" % (op,))


def main():
    if len(sys.argv) != 2:
        sys.stderr.write(__doc__)
        return 2
    import lcm  # noqa: F401  -- the venv must be the one scripts/setup.sh built

    peer = Peer(sys.argv[1])
    # Bytes in and out, UTF-8 whatever the locale; one request per b"\n"-terminated line.
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    for line in stdin:
        if not line.strip():
            continue
        try:
            reply = peer.handle(json.loads(line.decode("utf-8")))
        except Exception as e:  # reported to the Rust side, which fails the test with it
            reply = {"ok": False, "error": "%s: %s" % (type(e).__name__, e)}
        stdout.write(json.dumps(reply, allow_nan=False, ensure_ascii=False).encode("utf-8") + b"\n")
        stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
