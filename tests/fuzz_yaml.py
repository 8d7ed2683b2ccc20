"""Hostile YAML for the loader fuzz tests: mutated shipped files and random documents.

Three kinds of input, drawn by hypothesis:
- a shipped file with one value replaced, a key deleted or a key added, at a random
  path of its tree, by a hostile value (huge and non-finite numbers, control
  characters and newlines in strings, nested lists, mappings where scalars go);
- the shipped text with characters inserted, deleted or replaced (broken YAML);
- a random YAML document, and a few classics (alias bombs, deep nesting, binary).

``FUZZ_EXAMPLES`` sets the number of examples: 400 in make test (a smoke pass, each
loader's fuzz about 12 s of the 10-minute budget), 20000 in make fuzz.
"""

from __future__ import annotations

import json
import os
import re

import yaml
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "400"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))

scalars = st.one_of(
    st.none(), st.booleans(),
    st.integers(), st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 1e-308, 5e-324, 1e9, 1e10, -0.0, 0.0, 2**63, 1e300]),
    st.text(max_size=12),
    st.sampled_from(["pi", "+pi", "2pi", "-pi/0", "pi/2\n", "90deg", "1e400", "nan", ".inf",
                     "planar3\n", "a\x00b", "x\ty", "\u202e", "rod", "point", "tip", "revolute",
                     "../../etc", "/tmp/x", "ik", "track", "circle", "gravity", "zero"]),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)


def _paths(node, path=()):
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, path + (i,))


def _set(root, path, value):
    if not path:
        return value
    node = root
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return root


def _delete(root, path):
    if not path:
        return root
    node = root
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]
    return root


@st.composite
def mutated(draw, text: str, as_json: bool = False) -> str:
    """One hostile variant of ``text`` (a shipped spec or scenario; ``as_json``: a JSON
    file such as a package's manifest, written back as JSON)."""
    dump = (lambda d: json.dumps(d)) if as_json else (
        lambda d: yaml.safe_dump(d, allow_unicode=True, sort_keys=False))
    how = draw(st.sampled_from(["replace", "replace", "delete", "add", "chars", "random"]))
    if how == "chars":
        chars = list(text)
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, max(0, len(chars) - 1)))
            op = draw(st.sampled_from(["insert", "delete", "replace"]))
            c = draw(st.sampled_from(list(":-[]{},&*!|>'\"#\n\t 0123456789.e+xyz\x00\x7f")))
            if op == "insert":
                chars.insert(i, c)
            elif op == "delete" and chars:
                del chars[i]
            elif chars:
                chars[i] = c
        return "".join(chars)
    if how == "random":
        return dump(draw(values))
    data = yaml.safe_load(text)
    paths = list(_paths(data))
    path = draw(st.sampled_from(paths))
    if how == "replace":
        data = _set(data, path, draw(values))
    elif how == "delete" and path:
        data = _delete(data, path)
    else:
        parent = draw(st.sampled_from([p for p in paths if isinstance(_get(data, p), dict)]
                                      or [()]))
        node = _get(data, parent)
        if isinstance(node, dict):
            node[draw(st.text(min_size=1, max_size=8))] = draw(values)
    return dump(data)


def _get(root, path):
    for k in path:
        root = root[k]
    return root


CLASSICS = [
    # billion laughs: nine levels of ten aliases
    "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n"
        for p, c in zip("abcdefgh", "bcdefghi", strict=True)) + "name: *i\n",
    "name: " + "[" * 5000 + "]" * 5000 + "\n",
    "name: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n",
    "\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR",
    "--- {}\n--- {}\n",
    "name: !!python/object:os.system ls\n",
    "? [a, b]\n: 1\n",
    "name: x\nname: y\n",
    "",
    "   \n",
    "- just\n- a list\n",
    "name: &n planar3\nother: *n\n",
    "name: planar3\n<<: {convention: planar}\n",
]


def located(problem: str, filename: str) -> bool:
    """``file:line: ...`` (or ``file: ...`` for whole-file problems such as size)."""
    return re.match(rf"^{re.escape(filename)}(:\d+)?: \S", problem) is not None
