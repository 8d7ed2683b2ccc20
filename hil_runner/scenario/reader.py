"""A scenario's tables through the shared strict Checker (``contract.located``): every
getter reports a located problem and returns NaN (or None), so that reading goes on and
every problem is collected."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from contract import located
from contract.located import Checker, describe


class Reader:
    """A scenario's tables through the shared Checker: every getter reports a located
    problem and returns NaN (or None) so that reading goes on and all are collected."""

    def __init__(self, doc: located.Document):
        self.chk = Checker(doc)
        self.data = doc.data if isinstance(doc.data, dict) else {}

    @property
    def problems(self) -> list[str]:
        return self.chk.problems

    def error(self, path: tuple, message: str) -> None:
        self.chk.error(path, message)

    def table(self, path: tuple, allowed: tuple[str, ...], required: bool = False) -> dict:
        """The mapping at ``path`` (checked for unknown keys), {} if absent or wrong."""
        node = self.data
        for k in path:
            node = node.get(k) if isinstance(node, dict) else None
            if node is None:
                if required:
                    self.error(path, "required key is missing")
                return {}
        checked = self.chk.mapping(node, path, allowed)
        return checked if checked is not None else {}

    def number(self, table: dict, key: str, path: tuple, default: Any = None,
               required: bool = False, **bounds) -> float:
        if key not in table:
            if required:
                self.error(path + (key,), "required key is missing")
                return math.nan
            if default is None:
                return math.nan
        value = table.get(key, default)
        x = self.chk.number(value, path + (key,), angle=True, **bounds)
        return math.nan if x is None else x

    def vector(self, value: Any, path: tuple, size: int) -> np.ndarray:
        v = self.chk.vector(value, path, size, angle=True)
        return np.full(size, math.nan) if v is None else np.array(v)

    def gain(self, value: Any, path: tuple, size: int, need: str,
             names: list[str] | None = None, kinds: list[str] | None = None) -> np.ndarray:
        """A size x size gain: a number (times I), a list (the diagonal), a list of rows,
        or for parameter gains a mapping of names/kinds (the diagonal). ``need``: "spd"
        (symmetric positive definite) or "psd" (symmetric positive semi-definite)."""
        out = np.full((size, size), math.nan)
        allowed = "a number, a list of diagonal entries, a list of rows"
        if isinstance(value, dict) and names is not None:
            out = np.diag(self.per_parameter(path, names, kinds or names, value))
        elif isinstance(value, (int, float, str)) and not isinstance(value, bool):
            x = self.chk.number(value, path, angle=True)
            out = (math.nan if x is None else x) * np.eye(size)
        elif isinstance(value, list) and len(value) == size and \
                all(not isinstance(r, list) for r in value):
            out = np.diag(self.vector(value, path, size))
        elif isinstance(value, list) and len(value) == size and \
                all(isinstance(r, list) and len(r) == size for r in value):
            out = np.array([self.vector(r, path + (i,), size) for i, r in enumerate(value)])
        else:
            extra = ", or a mapping of parameter names/kinds" if names is not None else ""
            self.error(path, f"expected a {size}x{size} gain ({allowed}{extra}), got "
                             f"{describe(value)}")
            return out
        if np.all(np.isfinite(out)) and size:
            if not np.allclose(out, out.T, rtol=1e-9, atol=1e-12):
                self.error(path, "must be symmetric")
            else:
                low = float(np.linalg.eigvalsh(0.5 * (out + out.T)).min())
                if need == "spd" and low <= 0:
                    self.error(path, f"must be positive definite (smallest eigenvalue "
                                     f"{low:.3g})")
                elif need == "psd" and low < -1e-12 * max(1.0, float(np.abs(out).max())):
                    self.error(path, f"must be positive semi-definite: an adaptation gain "
                                     f"cannot be negative (smallest eigenvalue {low:.3g})")
        return out

    def per_parameter(self, path: tuple, names: list[str], kinds: list[str], table: dict
                      ) -> np.ndarray:
        """Values per base parameter from {name: v} and {kind: v} (names win), 'default'."""
        known = set(names) | set(kinds) | {"default"}
        for k in table:
            if k not in known:
                old = isinstance(k, str) and re.fullmatch(r"a([0-9]+)", k) and \
                    f"p{k[1:]}" in names
                hint = f"; base parameters are named p1, p2, ... now: a{k[1:]} is p{k[1:]}" \
                    if old else ""
                self.error(path + (k,), f"unknown parameter or kind (allowed: "
                                        f"{', '.join(sorted(set(names) | set(kinds)))}, "
                                        f"default){hint}")
        out = []
        for name, kind in zip(names, kinds, strict=True):
            key = name if name in table else kind if kind in table else "default"
            if key not in table:
                self.error(path, f"no value for {name} (kind {kind}): give {name}, {kind} or "
                                 "default")
                out.append(math.nan)
            else:
                x = self.chk.number(table[key], path + (key,), angle=True)
                out.append(math.nan if x is None else x)
        return np.array(out)
