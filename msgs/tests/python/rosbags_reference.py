#!/usr/bin/env python3
"""Independent reference for swan-msgs: encodes messages and generates definitions with
rosbags' ROS 2 Jazzy typestore.

Usage: rosbags_reference.py REQUEST.json RESPONSE.json

REQUEST: {"definitions": ["pkg/msg/Type", ...],
          "samples": [{"type": "pkg/msg/Type", "value": {field: value, ...}}, ...]}
RESPONSE: {"definitions": {"pkg/msg/Type": text}, "cdr": [hex, ...]}

swan_msgs are registered from msgs/msg/*.msg and people_msgs from
msgs/vendor/people_msgs/msg/*.msg, read here directly (not through the Rust table), so the
check covers the Rust side's normalisation of those files too. Values arrive as JSON
(field names as in the .msg); primitive sequences become numpy arrays of the field's dtype,
which is what rosbags' serializer expects.
"""

import json
import sys
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

MSGS_DIR = Path(__file__).resolve().parents[2]

DTYPES = {
    'bool': np.bool_,
    'byte': np.uint8,
    'char': np.uint8,
    'int8': np.int8,
    'uint8': np.uint8,
    'int16': np.int16,
    'uint16': np.uint16,
    'int32': np.int32,
    'uint32': np.uint32,
    'int64': np.int64,
    'uint64': np.uint64,
    'float32': np.float32,
    'float64': np.float64,
}


def make_typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for package, folder in (
        ('swan_msgs', MSGS_DIR / 'msg'),
        ('people_msgs', MSGS_DIR / 'vendor' / 'people_msgs' / 'msg'),
    ):
        files = sorted(folder.glob('*.msg'))
        if not files:
            raise SystemExit(f'no .msg files in {folder}')
        for path in files:
            types.update(get_types_from_msg(path.read_text(), f'{package}/msg/{path.stem}'))
    store.register(types)
    return store


def build(store, typename, value):
    """The rosbags message object of `typename` holding the JSON `value`."""
    _consts, fields = store.fielddefs[typename]
    cls = store.types[typename]
    kwargs = {}
    for name, desc in fields:
        if name not in value:
            raise KeyError(f'{typename}: field {name!r} missing from the sample')
        kwargs[name] = build_field(store, desc, value[name])
    extra = set(value) - {name for name, _ in fields}
    if extra:
        raise KeyError(f'{typename}: fields {sorted(extra)} not in the definition')
    return cls(**kwargs)


def build_field(store, desc, value):
    kind, args = desc
    if kind == Nodetype.BASE:
        return value
    if kind == Nodetype.NAME:
        return build(store, args, value)
    (subkind, subargs), _count = args
    if subkind == Nodetype.BASE:
        base = subargs[0]
        if base in DTYPES:
            return np.array(value, dtype=DTYPES[base])
        return list(value)
    return [build(store, subargs, v) for v in value]


def main():
    request_path, response_path = sys.argv[1], sys.argv[2]
    request = json.loads(Path(request_path).read_text())
    store = make_typestore()
    definitions = {
        name: store.generate_msgdef(name, ros_version=2)[0] for name in request['definitions']
    }
    cdr = []
    for sample in request['samples']:
        msg = build(store, sample['type'], sample['value'])
        cdr.append(bytes(store.serialize_cdr(msg, sample['type'])).hex())
    Path(response_path).write_text(json.dumps({'definitions': definitions, 'cdr': cdr}))


if __name__ == '__main__':
    main()
