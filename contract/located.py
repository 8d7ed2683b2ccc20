"""Strict YAML with located messages: the one loader of robot specs and scenarios.

Input files are the product's edge, so everything a user can get wrong becomes one
line ``file:line: key.path: what is wrong (allowed: ...)``; all problems of a file are
collected into one :class:`InputError`, so a user fixes a file in one pass.

What is refused before any value is looked at: files over ``MAX_BYTES``, text that is
not UTF-8, nesting deeper than ``MAX_DEPTH``, more than ``MAX_VALUES`` values once
aliases are expanded (a "billion laughs" file is a few lines long), more than one YAML
document, tags outside plain YAML. Duplicate keys are reported (PyYAML keeps the last
silently). A value shared through an anchor that is wrong is reported once, at the
anchor's own line.

Numbers follow YAML 1.2 (``1e-3`` is a number, not the string PyYAML 1.1 makes of it).
"""

from __future__ import annotations

import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

MAX_BYTES = 1 << 20  # 1 MiB: a 40-link spec is ~10 kB
MAX_DEPTH = 32
MAX_VALUES = 100_000
MAX_MAGNITUDE = 1e9  # beyond this no SI quantity of a manipulator makes sense
# a non-zero number below this is no quantity of a manipulator either, and its products
# underflow in the float build (FLT_MIN is 1.2e-38: 1e-300 kg or m would be 0 there)
MIN_MAGNITUDE = 1e-15
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")  # but tab and newline
_KEY_BAD = re.compile(r"[\x00-\x1f\x7f-\x9f]")
_WORD = re.compile(r"[A-Za-z0-9_]+")

Path_ = tuple  # a key path: str keys and int indices


class InputError(Exception):
    """All problems of one input file; ``problems`` holds one located line each."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 numbers: 1e-3, 1.0e4, .5 are floats."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$"),
    list("-+0123456789."))


@dataclass
class Document:
    """A parsed file: plain data plus where each key path stands."""

    data: Any
    filename: str
    text: str
    lines: dict[Path_, int] = field(default_factory=dict)
    origins: dict[Path_, int] = field(default_factory=dict)  # path -> id of its YAML node


def format_path(path: Path_) -> str:
    """links[0].mass; a key that is not a plain word is quoted: ['my key']."""
    text = ""
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
        elif _WORD.fullmatch(part):
            text += f".{part}" if text else part
        else:
            text += f"[{part[:40]!r}]"
    return text or "(top level)"


def describe(value: Any) -> str:
    """A value as a user would recognise it in their file."""
    if value is None:
        return "nothing"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return repr(shown) if _KEY_BAD.search(shown) else f"'{shown}'"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int) and abs(value) >= 10**15:
        return f"a {len(str(abs(value)))}-digit number"
    if isinstance(value, (int, float)):
        return repr(value) if abs(value) < 1e15 else f"{value:.3g}"
    return type(value).__name__


def read_bounded(path: str | Path, limit: int, what: str) -> bytes:
    """At most ``limit`` bytes of a regular file; InputError for anything else: a device
    (/dev/zero, /dev/urandom: endless), a FIFO (blocks forever), a socket, or a file
    over the limit, whatever ``stat`` says of its size (a /proc file says 0)."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError([f"{path}: no such file"]) from None
    except IsADirectoryError:
        raise InputError([f"{path}: is a directory, expected a {what} file"]) from None
    except OSError as exc:
        raise InputError([f"{path}: cannot read: {exc.strerror or exc}"]) from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputError([f"{path}: is a directory, expected a {what} file"])
        if not stat.S_ISREG(info.st_mode):
            raise InputError([f"{path}: is not a regular file (a device, FIFO or socket?): "
                              f"a {what} is a file on disk"])
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(1 << 16, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as exc:
        raise InputError([f"{path}: cannot read: {exc.strerror or exc}"]) from None
    finally:
        os.close(fd)
    if total > limit:
        raise InputError([f"{path}: more than {limit} bytes is too large for a {what} "
                          f"(limit {limit} bytes)"])
    return b"".join(chunks)


def read_text(path: str | Path, what: str) -> str:
    """The file's text; InputError (not a traceback) for missing, huge, binary or
    non-regular files."""
    path = Path(path)
    raw = read_bounded(path, MAX_BYTES, what)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise InputError([f"{path}:{line}: not UTF-8 text (a binary file?); a {what} is a "
                          "YAML text file"]) from None


def load(path: str | Path, what: str = "file") -> Document:
    return parse(read_text(path, what), str(path), what)


def parse(text: str, filename: str = "<text>", what: str = "file") -> Document:
    """Parse YAML text strictly; raises InputError with located problems."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise InputError([f"{filename}: too large for a {what} (limit {MAX_BYTES} bytes)"])
    if "\x00" in text:
        line = text[:text.index("\x00")].count("\n") + 1
        raise InputError([f"{filename}:{line}: a NUL character: a {what} is a YAML text file"])
    _check_shape(text, filename)
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
    except yaml.YAMLError as exc:
        raise InputError([_yaml_message(exc, filename)]) from None
    finally:
        loader.dispose()
    if node is None:
        raise InputError([f"{filename}:1: the file is empty (expected a {what} mapping)"])
    builder = _Builder(filename)
    data = builder.build(node, (), 0, alias=False)
    if builder.problems:
        raise InputError(builder.problems)
    return Document(data=data, filename=filename, text=text, lines=builder.lines,
                    origins=builder.origins)


def _yaml_message(exc: yaml.YAMLError, filename: str) -> str:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    where = f"{filename}:{mark.line + 1}" if mark is not None else f"{filename}:1"
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    return f"{where}: not valid YAML: {problem}"


def _check_shape(text: str, filename: str) -> None:
    """Depth and size from the event stream, before composing (which recurses)."""
    depth = count = 0
    try:
        for event in yaml.parse(text, Loader=_Loader):
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    line = event.start_mark.line + 1
                    raise InputError([f"{filename}:{line}: nested more than {MAX_DEPTH} deep "
                                      "(no spec or scenario needs that)"])
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            count += 1
            if count > 4 * MAX_VALUES:
                raise InputError([f"{filename}: more than {MAX_VALUES} values"])
    except yaml.YAMLError as exc:
        raise InputError([_yaml_message(exc, filename)]) from None


class _Builder:
    """Composed nodes -> plain data, with line numbers and a value budget."""

    def __init__(self, filename: str):
        self.filename = filename
        self.lines: dict[Path_, int] = {}
        self.origins: dict[Path_, int] = {}
        self.problems: list[str] = []
        self.values = 0
        self.seen: set[int] = set()
        self.constructor = _Loader("")

    def _error(self, node: yaml.Node, path: Path_, message: str) -> None:
        self.problems.append(f"{self.filename}:{node.start_mark.line + 1}: "
                             f"{format_path(path)}: {message}")

    def build(self, node: yaml.Node, path: Path_, depth: int, alias: bool) -> Any:
        self.values += 1
        if self.values > MAX_VALUES:
            if self.values == MAX_VALUES + 1:
                self._error(node, path, f"more than {MAX_VALUES} values once aliases are "
                                        "expanded (an alias bomb?)")
            return None
        if depth > MAX_DEPTH:
            self._error(node, path, f"nested more than {MAX_DEPTH} deep")
            return None
        # a node met again is an alias: its paths point at the anchored value's own line
        again = id(node) in self.seen
        self.seen.add(id(node))
        if again or path not in self.lines:
            self.lines[path] = node.start_mark.line + 1
        self.origins[path] = id(node)
        if isinstance(node, yaml.ScalarNode):
            try:
                return self.constructor.construct_object(node, deep=True)
            except (yaml.YAMLError, ValueError, OverflowError) as exc:
                self._error(node, path, f"cannot read this value ({exc.__class__.__name__}): "
                                        f"{getattr(exc, 'problem', None) or exc}")
                return None
        if isinstance(node, yaml.SequenceNode):
            if node.tag not in ("tag:yaml.org,2002:seq",):
                self._error(node, path, f"unsupported tag {node.tag}")
                return None
            return [self.build(item, path + (i,), depth + 1, alias or again)
                    for i, item in enumerate(node.value)]
        if node.tag not in ("tag:yaml.org,2002:map",):
            self._error(node, path, f"unsupported tag {node.tag}")
            return None
        out: dict[str, Any] = {}
        explicit: set[str] = set()
        merged: dict[str, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                self._error(key_node, path, "a key must be a plain word, not a list or mapping")
                continue
            key = key_node.value
            if key == "<<" and key_node.tag == "tag:yaml.org,2002:merge":
                sources = value_node.value if isinstance(value_node, yaml.SequenceNode) \
                    else [value_node]
                for src in sources:
                    value = self.build(src, path, depth + 1, True)
                    if isinstance(value, dict):
                        merged.update({k: v for k, v in value.items() if k not in merged})
                    else:
                        self._error(src, path, "a merge (<<) takes a mapping")
                continue
            if _KEY_BAD.search(key):
                self._error(key_node, path, f"key {key[:40]!r} contains a control character "
                                            "or line break")
                continue
            if key in explicit:
                self._error(key_node, path + (key,), "key given twice")
                continue
            explicit.add(key)
            # point at the key, not its value (an alias's value points at its anchor)
            self.lines[path + (key,)] = key_node.start_mark.line + 1
            out[key] = self.build(value_node, path + (key,), depth + 1, alias or again)
        for key, value in merged.items():
            out.setdefault(key, value)
        return out


_ANGLE = re.compile(r"^([+-]?)(?:(\d+(?:\.\d*)?|\.\d+)\s*\*?\s*)?pi(?:\s*/\s*(\d+(?:\.\d*)?))?$")
_DEGREES = re.compile(r"^([+-]?(?:\d+(?:\.\d*)?|\.\d+))\s*deg$")


@dataclass(frozen=True)
class Angle:
    """An angle: ``value`` radians, ``text`` an exact form SymPy reads (pi/2 stays pi/2).

    Why text: ``cos(pi/2)`` must vanish exactly in the symbolic model, not leave 6e-17.
    """

    value: float
    text: str


def parse_angle(value: Any) -> Angle | None:
    """The one angle grammar: a number of radians; ``[+-][k[*]]pi[/d]`` (pi, -pi/2,
    3*pi/4, 2pi, 0.5*pi); or ``[+-]x deg``. None if malformed or not finite."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            x = float(value)
        except OverflowError:
            return None
        return Angle(x, repr(x)) if math.isfinite(x) and abs(x) <= MAX_MAGNITUDE else None
    if not isinstance(value, str):
        return None
    s = value.strip()
    match = _ANGLE.match(s)
    if match:
        sign, factor, denom = match.groups()
        num = float(factor) if factor else 1.0
        den = float(denom) if denom else 1.0
        if den == 0 or not math.isfinite(num) or not math.isfinite(den) or num > MAX_MAGNITUDE:
            return None
        text = f"{'-' if sign == '-' else ''}{factor + '*' if factor else ''}pi" \
               f"{'/' + denom if denom else ''}"
        return Angle((-1 if sign == "-" else 1) * num * math.pi / den, text)
    match = _DEGREES.match(s)
    if match:
        deg = float(match.group(1))
        if not math.isfinite(deg) or abs(deg) > MAX_MAGNITUDE:
            return None
        return Angle(math.radians(deg), f"{match.group(1).lstrip('+')}deg")
    return None


ANGLE_HELP = "a number of radians, a multiple of pi ('pi/2', '-3*pi/4', '2pi') or degrees ('90deg')"


class Checker:
    """Typed, located reads of a Document: each getter reports and returns None on a
    problem, so validation goes on and every problem of the file is collected."""

    def __init__(self, doc: Document):
        self.doc = doc
        self.filename = doc.filename
        self.problems: list[str] = []
        self._reported: set[tuple[int, str]] = set()

    # -- reporting
    def line(self, path: Path_) -> int:
        probe = tuple(path)
        while probe not in self.doc.lines and probe:
            probe = probe[:-1]
        return self.doc.lines.get(probe, 1)

    def error(self, path: Path_, message: str) -> None:
        probe = tuple(path)
        while probe not in self.doc.origins and probe:
            probe = probe[:-1]
        key = (self.doc.origins.get(probe, -1), message)
        if probe in self.doc.origins and probe == tuple(path):
            if key in self._reported:  # the same shared (anchored) value, already said
                return
            self._reported.add(key)
        self.problems.append(f"{self.filename}:{self.line(path)}: {format_path(path)}: "
                             f"{message}")

    def raise_if_problems(self) -> None:
        if self.problems:
            raise InputError(self.problems)

    # -- typed getters
    def number(self, value: Any, path: Path_, *, minimum: float | None = None,
               strict: bool = False, maximum: float | None = None,
               angle: bool = False) -> float | None:
        """A finite number within [-MAX_MAGNITUDE, MAX_MAGNITUDE] (and the bounds given);
        ``angle``: also the angle grammar's 'pi/2', '90deg'."""
        if angle and isinstance(value, str):
            parsed = parse_angle(value)
            if parsed is None:
                self.error(path, f"expected {ANGLE_HELP}, got {describe(value)}")
                return None
            x = parsed.value
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            extra = f" or {ANGLE_HELP}" if angle else ""
            self.error(path, f"expected a number{extra}, got {describe(value)}")
            return None
        else:
            try:
                x = float(value)
            except OverflowError:
                x = math.inf
        if not math.isfinite(x):
            self.error(path, f"expected a finite number, got {describe(value)}")
            return None
        if minimum is not None and (x <= minimum if strict else x < minimum):
            self.error(path, f"must be {'>' if strict else '>='} {minimum:g}, got {x:g}")
            return None
        if maximum is not None and x > maximum:
            self.error(path, f"must be <= {maximum:g}, got {x:g}")
            return None
        if abs(x) > MAX_MAGNITUDE:
            self.error(path, f"{x:.3g} is out of range (|value| <= {MAX_MAGNITUDE:g}; SI "
                             "units: m, kg, s, rad)")
            return None
        if x != 0 and abs(x) < MIN_MAGNITUDE:
            self.error(path, f"{x:.3g} is too small to be a quantity (0, or |value| >= "
                             f"{MIN_MAGNITUDE:g}; SI units: m, kg, s, rad): it would be 0 in "
                             "the float build")
            return None
        return x

    def integer(self, value: Any, path: Path_, *, minimum: int | None = None,
                maximum: int | None = None) -> int | None:
        if isinstance(value, bool) or not isinstance(value, int):
            self.error(path, f"expected a whole number, got {describe(value)}")
            return None
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            self.error(path, f"must be in [{minimum}, {maximum}], got {describe(value)}")
            return None
        return value

    def vector(self, value: Any, path: Path_, size: int, **bounds) -> tuple[float, ...] | None:
        if not isinstance(value, list) or len(value) != size:
            self.error(path, f"expected a list of {size} numbers, got {describe(value)}")
            return None
        items = [self.number(v, path + (i,), **bounds) for i, v in enumerate(value)]
        return None if any(v is None for v in items) else tuple(items)  # type: ignore[misc]

    def mapping(self, value: Any, path: Path_, allowed: tuple[str, ...],
                required: tuple[str, ...] = ()) -> dict | None:
        if not isinstance(value, dict):
            self.error(path, f"expected a mapping with keys {', '.join(allowed)}, "
                             f"got {describe(value)}")
            return None
        for key in value:
            if key not in allowed:
                self.error(path + (key,), f"unknown key {describe(key)} (allowed: "
                                          f"{', '.join(allowed)})")
        for key in required:
            if key not in value:
                self.error(path + (key,), "required key is missing")
        return value

    def choice(self, value: Any, path: Path_, allowed: tuple[str, ...]) -> str | None:
        if not isinstance(value, str) or value not in allowed:
            self.error(path, f"got {describe(value)} (allowed: {', '.join(allowed)})")
            return None
        return value

    def angle(self, value: Any, path: Path_) -> Angle | None:
        parsed = parse_angle(value)
        if parsed is None:
            self.error(path, f"expected an angle: {ANGLE_HELP}, got {describe(value)}")
        return parsed

    def text(self, value: Any, path: Path_, *, max_length: int = 2000) -> str | None:
        """Free text (a description): a string without control characters."""
        if value is None:
            return ""
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = str(value)
        if not isinstance(value, str):
            self.error(path, f"expected text, got {describe(value)}")
            return None
        if _CONTROL.search(value.replace("\n", "").replace("\t", "")):
            self.error(path, "contains a control character")
            return None
        if len(value) > max_length:
            self.error(path, f"longer than {max_length} characters")
            return None
        return value


IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")


# a robot's name prefixes every C symbol of its package, joined with "_" (planar3_fk):
# CasADi refuses names with "__", so neither a double underscore nor a trailing one
ROBOT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*")
ROBOT_NAME_RULE = ("a letter, then letters, digits and single underscores, not ending in "
                   "'_', at most 32 characters (it prefixes every C symbol: planar3_fk)")


def is_robot_name(value: Any) -> bool:
    """A robot name: a C identifier of at most 32 characters with no '__' and no
    trailing '_' (``ROBOT_NAME_RULE``)."""
    return isinstance(value, str) and len(value) <= 32 and \
        ROBOT_NAME.fullmatch(value) is not None


def robot_name_from(text: str) -> str:
    """The nearest robot name to ``text`` (a URDF's robot or file name): other
    characters become '_', runs of '_' one, none at either end, a letter first."""
    s = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", text)).strip("_")
    s = s if s[:1].isalpha() else f"r{s}" if s else "robot"
    return s[:32].rstrip("_")


def is_identifier(value: Any) -> bool:
    """A C identifier of at most 32 characters (fullmatch: no trailing newline)."""
    return isinstance(value, str) and IDENTIFIER.fullmatch(value) is not None
