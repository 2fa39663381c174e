#!/usr/bin/env python3
"""Checks swan_msgs' .msg files with ROS 2's own rosidl_adapter: each parses, and converts to
the .idl that rosidl_generate_interfaces feeds every code generator (the first step of
`colcon build`). Prints one line per message: `CHECKED Name field_count constant_count` (rosidl prints
its own progress lines too).

Usage: rosidl_check.py MSG_DIR
"""

import sys
import tempfile
from pathlib import Path

from rosidl_adapter.msg import convert_msg_to_idl
from rosidl_adapter.parser import parse_message_string


def main():
    msg_dir = Path(sys.argv[1]).resolve()
    files = sorted(msg_dir.glob('*.msg'))
    if not files:
        raise SystemExit(f'no .msg files in {msg_dir}')
    with tempfile.TemporaryDirectory() as out:
        for path in files:
            spec = parse_message_string('swan_msgs', path.stem, path.read_text())
            idl = convert_msg_to_idl(msg_dir.parent, 'swan_msgs', Path('msg') / path.name, Path(out))
            if not idl.exists() or f'struct {path.stem}' not in idl.read_text():
                raise SystemExit(f'{path.name}: no IDL struct generated')
            print('CHECKED', path.stem, len(spec.fields), len(spec.constants))


if __name__ == '__main__':
    main()
