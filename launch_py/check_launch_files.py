#!/usr/bin/env python3
"""Lists what Swan's launch files start, statically (no ROS 2 needed: `ast` only).

    python3 launch_py/check_launch_files.py [FILE.launch.py ...]

Prints one JSON object per `swan_node(...)` call: the launch file, the executable, the params
files (relative to params/), the override keys with a representative value (a literal, or the
`default_value` of the `LaunchConfiguration` it names, declared in that file or in
swan_nuc_stack.py), and the remapping sources. Exits 1 with a message on anything it cannot
read statically: the launch files must keep executables and params files literal so
`nodes/swan/tests/launch_files.rs` can check them against the binaries.
"""

import ast
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
HELPERS = ['swan_nuc_stack.py']


def fail(msg):
    print(f'check_launch_files: {msg}', file=sys.stderr)
    sys.exit(1)


def declared_defaults(tree, path):
    """`DeclareLaunchArgument('name', default_value=...)` defaults (os.path.join(PARAMS, ...)
    becomes a path relative to the repository)."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'DeclareLaunchArgument':
            if not node.args or not isinstance(node.args[0], ast.Constant):
                fail(f'{path}:{node.lineno}: DeclareLaunchArgument without a literal name')
            name = node.args[0].value
            kw = {k.arg: k.value for k in node.keywords}
            if 'description' not in kw:
                fail(f'{path}:{node.lineno}: launch argument `{name}` has no description')
            out[name] = literal(kw.get('default_value'), path)
    return out


def literal(v, path):
    if v is None:
        return None
    if isinstance(v, ast.Constant):
        return v.value
    if isinstance(v, ast.Call) and ast.unparse(v.func) == 'os.path.join':
        parts = []
        for a in v.args:
            if isinstance(a, ast.Name) and a.id == 'PARAMS':
                parts.append('params')
            elif isinstance(a, ast.Name) and a.id == 'REPO':
                parts.append('.')
            elif isinstance(a, ast.Constant):
                parts.append(a.value)
            else:
                return ast.unparse(v)
        return os.path.join(*parts)
    return ast.unparse(v)


def value_of(v, defaults, path):
    if isinstance(v, ast.Constant):
        return v.value
    if isinstance(v, ast.Call) and getattr(v.func, 'id', None) == 'LaunchConfiguration':
        name = v.args[0].value
        if name not in defaults:
            fail(f'{path}:{v.lineno}: LaunchConfiguration(`{name}`) is not declared')
        return defaults[name]
    fail(f'{path}:{v.lineno}: override value `{ast.unparse(v)}` is not literal')


def dict_items(node, names, defaults, path):
    """A dict literal, `{**t, 'k': v}` with `t` a dict bound in the same function."""
    items = {}
    for k, v in zip(node.keys, node.values):
        if k is None:
            if isinstance(v, ast.Name) and v.id in names:
                items.update(names[v.id])
            else:
                fail(f'{path}:{node.lineno}: cannot expand **{ast.unparse(v)}')
        else:
            items[k.value] = value_of(v, defaults, path)
    return items


class NotStatic(Exception):
    pass


def list_items(node, names, path):
    if isinstance(node, ast.List):
        return [n for n in node.elts]
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return list_items(node.left, names, path) + list_items(node.right, names, path)
    if isinstance(node, ast.Name) and node.id in names:
        return names[node.id]
    raise NotStatic(f'{path}:{node.lineno}: cannot read list `{ast.unparse(node)}`')


def nodes_in(path, defaults):
    try:
        return _nodes_in(path, defaults)
    except NotStatic as e:
        fail(str(e))


def _nodes_in(path, defaults):
    tree = ast.parse(open(path).read(), path)
    out = []
    for fn in [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]:
        dicts, lists = {}, {}
        for st in fn.body:
            if isinstance(st, ast.Assign) and len(st.targets) == 1 and isinstance(st.targets[0], ast.Name):
                if isinstance(st.value, ast.Dict):
                    dicts[st.targets[0].id] = dict_items(st.value, dicts, defaults, path)
                elif isinstance(st.value, (ast.List, ast.BinOp)):
                    try:
                        lists[st.targets[0].id] = list_items(st.value, lists, path)
                    except NotStatic:
                        pass  # not used by a swan_node, or reported where it is
        for call in [n for n in ast.walk(fn) if isinstance(n, ast.Call)]:
            if getattr(call.func, 'id', None) != 'swan_node':
                continue
            if not call.args or not isinstance(call.args[0], ast.Constant):
                fail(f'{path}:{call.lineno}: swan_node without a literal executable')
            kw = {k.arg: k.value for k in call.keywords}
            params = []
            if 'params' in kw:
                for e in list_items(kw['params'], lists, path):
                    if not isinstance(e, ast.Constant):
                        fail(f'{path}:{call.lineno}: params file `{ast.unparse(e)}` is not literal')
                    params.append(e.value)
            overrides = {}
            if 'overrides' in kw:
                o = kw['overrides']
                if isinstance(o, ast.Name) and o.id in dicts:
                    overrides = dicts[o.id]
                elif isinstance(o, ast.Dict):
                    overrides = dict_items(o, dicts, defaults, path)
                else:
                    fail(f'{path}:{call.lineno}: overrides `{ast.unparse(o)}` is not a dict literal')
            remaps = []
            if 'remappings' in kw:
                for e in list_items(kw['remappings'], lists, path):
                    if not (isinstance(e, ast.Tuple) and len(e.elts) == 2 and isinstance(e.elts[0], ast.Constant)):
                        fail(f'{path}:{call.lineno}: remapping `{ast.unparse(e)}` is not (literal, to)')
                    remaps.append(e.elts[0].value)
            out.append({'executable': call.args[0].value, 'params': params,
                        'overrides': {k: str(v).lower() if isinstance(v, bool) else str(v)
                                      for k, v in overrides.items()},
                        'remap_from': remaps})
    return tree, out


def main():
    files = sys.argv[1:] or sorted(os.path.join(HERE, f) for f in os.listdir(HERE) if f.endswith('.launch.py'))
    if not files:
        fail('no launch files')
    helper_defaults, helper_nodes = {}, {}
    for h in HELPERS:
        p = os.path.join(HERE, h)
        helper_defaults.update(declared_defaults(ast.parse(open(p).read(), p), p))
        helper_nodes[h[:-3]] = nodes_in(p, helper_defaults)[1]
    for f in files:
        tree = ast.parse(open(f).read(), f)
        defaults = dict(helper_defaults)
        defaults.update(declared_defaults(tree, f))
        if 'bin_dir' not in defaults:
            fail(f'{f}: no `bin_dir` launch argument')
        found = nodes_in(f, defaults)[1]
        # Helpers a launch file imports contribute their nodes (they use the file's arguments).
        for imp in [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]:
            if imp.module in helper_nodes and any(a.name == 'nuc_nodes' for a in imp.names):
                found += helper_nodes[imp.module]
        if not found:
            fail(f'{f}: starts no swan_node')
        for n in found:
            n['launch_file'] = os.path.basename(f)
            print(json.dumps(n, sort_keys=True))


if __name__ == '__main__':
    main()
