"""CasADi's C for embedded targets: options, and the passes that make it portable.

CasADi prints double literals and ``sin``/``sqrt`` even with ``casadi_real=float``
(docs/target.md): on a C28x under EABI each becomes a software double operation. The
passes here run on CasADi's text, line by line, and are tested on their own:

- ``float_pass``: ``1.5e+00`` -> ``1.5e+00f``, ``sin(`` -> ``sinf(``, default
  ``casadi_real`` float, so a float build holds no double arithmetic;
- ``unused_parameter_pass``: ``(void)p;`` for every parameter of every function
  definition, so ``-Wextra -Werror`` accepts CasADi's fixed signatures;
- ``select_pass``: a select's condition (``if_else`` prints ``(w[8]?w[23]:0)`` and
  ``(!w[8])`` on a real 0/1) compared with zero explicitly, ``(w[8]!=0?...)`` and
  ``(w[8]==0)``: the same C semantics (NaN included), but a float used as a truth value
  is an implicit float-to-bool conversion that ``-Wfloat-conversion`` refuses (clang);
- ``prefix_pass``: CasADi's helper symbols (``CASADI_PREFIX(sq)``,
  ``<file>_casadi_version``) carry the robot's name, and its helper functions
  (``casadi_sq``, ``casadi_copy``, ...) get internal linkage (``static inline``), so
  two robots' files link into one image without clashes, and a shared library calls
  ``casadi_sq`` inline instead of through the PLT.

Options (one place): ``casadi_int`` = ``int`` (16 bits on the C28x; sparsity and
work sizes here are small), header on, no main, no mex, and ``avoid_stack`` by build
(each build's description is in targets.py):

- float (the C28x build): True. Intermediates live in the caller's ``w[]`` (static,
  sized by ``NAME_SZ_W``) instead of hundreds of stack locals, because the C28x stack
  is a small RAM block.
- double (the host build: SIL, tests, benchmarks): False. Intermediates are locals, so
  the compiler keeps them in registers; through ``w[]`` every one is a store and a
  load, since ``w`` may alias the inputs and outputs (the instruction counts are in
  docs/target.md, "CasADi's C, made portable").
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Iterable
from pathlib import Path

import casadi as ca

CODEGEN_OPTIONS = {
    "with_header": True,
    "casadi_int": "int",
    "main": False,
    "mex": False,
    "indent": 2,
}

_FLOAT_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
_MATH = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sqrt", "fabs", "exp", "log",
         "tanh", "floor", "ceil", "fmin", "fmax", "pow", "fmod", "sinh", "cosh")
_MATH_CALL = re.compile(r"\b(" + "|".join(_MATH) + r")\s*\(")
_FUNC_DEF = re.compile(r"^(?!\s)(?:[\w\*]+\s+)+\**(\w+)\(([^()]*)\)\s*\{\s*$")


def _is_comment(line: str) -> bool:
    s = line.lstrip()
    return s.startswith("/*") or s.startswith("*") or s.startswith("//")


def float_pass(text: str) -> str:
    """Single-precision C: f-suffixed literals, float math calls, float casadi_real."""
    out = []
    for line in text.splitlines(keepends=True):
        if _is_comment(line) or line.lstrip().startswith("#include"):
            out.append(line)
            continue
        if line.strip() == "#define casadi_real double":
            out.append(line.replace("double", "float"))
            continue
        line = _FLOAT_LITERAL.sub(lambda m: m.group(1) + "f", line)
        line = _MATH_CALL.sub(lambda m: m.group(1) + "f(", line)
        out.append(line)
    return "".join(out)


def unused_parameter_pass(text: str) -> str:
    """Cast every parameter of a multi-line function definition to void."""
    out = []
    for line in text.splitlines(keepends=True):
        out.append(line)
        match = _FUNC_DEF.match(line)
        if not match or match.group(2).strip() in ("", "void"):
            continue
        for param in match.group(2).split(","):
            name = re.findall(r"\w+", param)[-1]
            out.append(f"  (void){name};\n")
    return "".join(out)


_PREFIX_DEFINE = re.compile(r"^(\s*#define CASADI_PREFIX\(ID\)) \w* ## ID$", re.M)
_HELPER_DEF = re.compile(r"^(casadi_real|casadi_int|void|int) (casadi_\w+)\(", re.M)


def prefix_pass(text: str, prefix: str, basename: str) -> str:
    """Give CasADi's helper symbols the robot's prefix and its helper functions
    internal linkage. CasADi names them after the file (``kernels_sq``,
    ``kernels_casadi_version``), the same for every robot."""
    text = _PREFIX_DEFINE.sub(rf"\1 {prefix}_ ## ID", text)
    text = re.sub(rf"\b{basename}_casadi_(version|int_size|real_size)\b",
                  rf"{prefix}_casadi_\1", text)
    return _HELPER_DEF.sub(r"static inline \1 \2(", text)


_TYPE_DEFINES = re.compile(r"#ifndef casadi_(real|int)\n#define casadi_\1 \w+( \w+)*\n#endif\n\n?")
_EXTERN_OPEN = "#ifdef __cplusplus\nextern \"C\" {\n#endif\n"


def header_pass(text: str, guard: str, real: str, docs: dict[str, str] | None = None) -> str:
    """A header that stands on its own: an include guard, the build's real type spelled
    out (``casadi_real`` is a macro another header may already have defined, so mixing
    the double and float headers in one file would silently give one of them the wrong
    type), and a comment before each function saying what it computes and its
    arguments in order."""
    text = _TYPE_DEFINES.sub("", text)
    text = re.sub(r"\bcasadi_real\b", real, text)
    text = re.sub(r"\bcasadi_int\b", "int", text)
    for name, doc in (docs or {}).items():
        text = re.sub(rf"^(int {name}\(const)", f"{doc}\n\\1", text, count=1, flags=re.M)
    head, sep, rest = text.partition(_EXTERN_OPEN)
    if not sep:
        return f"#ifndef {guard}\n#define {guard}\n{text}#endif /* {guard} */\n"
    return f"{head}#ifndef {guard}\n#define {guard}\n\n{sep}{rest}#endif /* {guard} */\n"


def rename_pass(text: str, prefix: str, new_prefix: str, names: Iterable[str]) -> str:
    """Every exported symbol of ``names`` (and CasADi's version symbols) from
    ``prefix`` to ``new_prefix``: the float build's kernels get names of their own, so
    the double and the float kernels link into one image."""
    alternatives = "|".join(sorted((re.escape(n) for n in names), key=len, reverse=True))
    pattern = re.compile(rf"\b{re.escape(prefix)}(?=(?:{alternatives})(?:_\w+)?\b|"
                         r"casadi_(?:version|int_size|real_size)\b)")
    return pattern.sub(new_prefix, text)


_SELECT = re.compile(r"\((w\[\d+\]|a\d+)\?")
_NOT = re.compile(r"\(!(w\[\d+\]|a\d+)\)")


def select_pass(text: str) -> str:
    """``(x?a:0)`` -> ``(x!=0?a:0)`` and ``(!x)`` -> ``(x==0)`` for CasADi's work
    variables x (module docstring)."""
    return _NOT.sub(r"(\1==0)", _SELECT.sub(r"(\1!=0?", text))


def generate_c(functions: Iterable[ca.Function], basename: str, prefix: str,
               avoid_stack: bool = False) -> tuple[str, str]:
    """CasADi C source and header text for ``functions`` (double precision), before a
    target's own passes (targets.py); ``avoid_stack``: intermediates in ``w[]``."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{basename}.c", {**CODEGEN_OPTIONS,
                                                "avoid_stack": avoid_stack})
        for fn in functions:
            cg.add(fn)
        cg.generate(str(Path(tmp)) + "/")
        source = (Path(tmp) / f"{basename}.c").read_text()
        header = (Path(tmp) / f"{basename}.h").read_text()
    source = select_pass(unused_parameter_pass(prefix_pass(source, prefix, basename)))
    header = prefix_pass(header, prefix, basename)
    return source, header


def operation_counts_from_c(source: str) -> dict[str, int]:
    """Count arithmetic in emitted C statements (after CasADi's CSE): what the target runs."""
    counts = {"mul": 0, "add": 0, "div": 0, "sqrt": 0, "trig": 0}
    for line in source.splitlines():
        s = line.strip()
        if _is_comment(s) or not re.match(r"^(w\[\d+\]|a\d+|res\[\d+\]\[\d+\])\s*=", s):
            continue
        rhs = s.split("=", 1)[1]
        counts["mul"] += len(re.findall(r"\*(?!\s*\))", rhs)) + len(re.findall(r"casadi_sq", rhs))
        counts["add"] += len(re.findall(r"(?<=[\w\)\]])\s*[+-]\s*(?=[\w\(])", rhs))
        counts["div"] += rhs.count("/")
        counts["sqrt"] += len(re.findall(r"\bsqrtf?\(", rhs))
        counts["trig"] += len(re.findall(r"\b(?:sin|cos|tan|atan2|atan|asin|acos)f?\(", rhs))
    return counts
