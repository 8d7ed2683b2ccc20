"""A static bound on a Cortex-M image's stack, from the linked image itself.

The painted stack's high-water mark (STATS ``stack_used``) is one run's sample: it says
what was used, not what could be. This reads the image's disassembly (arm-none-eabi-
objdump, so the library's code, memcpy and the division helpers, is counted as the
firmware's own) and bounds the deepest the stack can go:

- each function's frame: every instruction that lowers sp by a constant (``push``,
  ``stmdb sp!``, ``vpush``, ``sub sp, #k``, a pre-indexed store to sp with write-back),
  summed over the function (a frame pushed on two paths counts twice: safe);
- the call graph: ``bl``/``blx`` to a label, and a branch to another function's first
  instruction (a tail call, counted as a call: safe); an indirect call or an sp lowered
  by a register makes the bound unknown, and so does recursion;
- the roots from the vector table: Reset_Handler (the background loop), the handlers of
  priority 0 (every IRQ, SysTick and the configurable faults: the firmware sets no
  priorities, so none preempts another), HardFault (-1) and NMI (-2), each of which can
  preempt the levels below it. Each preemption stacks an exception frame, with the FPU
  on the extended one: 26 words, plus 4 octets of alignment.

bound = the background's deepest path + the deepest priority-0 handler + HardFault's +
NMI's, each handler with its frame.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

EXCEPTION_FRAME = 26 * 4 + 4  # the FP extended frame and its alignment word, octets
# vector slots: 1 reset, 2 NMI, 3 HardFault, 4-6 MemManage, BusFault, UsageFault, 11 SVC,
# 12 DebugMon, 14 PendSV, 15 SysTick, 16+ IRQs
RESET, NMI, HARD_FAULT = 1, 2, 3

_FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_INSN = re.compile(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$")
_TARGET = re.compile(r"^([0-9a-f]+) <([^>+]+)(\+0x[0-9a-f]+)?>")
_REGS = re.compile(r"\{([^}]*)\}")


@dataclass
class Function:
    name: str
    frame: int = 0  # octets this function lowers sp by
    calls: set[str] = field(default_factory=set)
    unknown: str = ""  # why its depth is not bounded ("": it is)


@dataclass
class StackBound:
    """The bound and the paths that make it; ``unknown`` says why there is none."""

    octets: int | None
    paths: dict[str, tuple[int, list[str]]]  # part: (octets, the path's functions)
    unknown: str = ""

    def summary(self) -> dict:
        return {"stack_bound_octets": self.octets,
                "stack_bound_paths": {k: {"octets": v[0], "path": v[1]}
                                      for k, v in self.paths.items()},
                **({"stack_bound_unknown": self.unknown} if self.unknown else {})}


def _count_regs(text: str) -> int:
    """Octets of a register list: r4, lr (4 each), d8-d9 (8 each), s16-s17 (4 each)."""
    m = _REGS.search(text)
    if not m:
        return 0
    total = 0
    for part in m.group(1).split(","):
        part = part.strip()
        size = 8 if part.startswith("d") else 4
        if "-" in part:
            a, b = part.split("-")
            total += size * (int(b[1:]) - int(a[1:]) + 1)
        elif part:
            total += size
    return total


def _lowers_sp(op: str, args: str) -> int | str:
    """Octets an instruction lowers sp by (0: none), or why it cannot be known."""
    base = op.split(".")[0]
    if base in ("push", "vpush") or (base in ("stmdb", "stmfd", "vstmdb") and
                                     args.startswith("sp!")):
        return _count_regs(args)
    if base in ("sub", "subw") and re.match(r"sp,\s*(sp,\s*)?#", args):
        return int(re.search(r"#(\d+)", args).group(1))
    if base in ("sub", "subw") and args.startswith("sp,"):
        return f"sp lowered by a register ({op} {args})"
    m = re.search(r"\[sp, #-(\d+)\]!", args)
    if m and base.startswith(("str", "vstr")):
        return int(m.group(1))
    return 0


def parse(disassembly: str) -> dict[str, Function]:
    """Functions, their frames and their callees from ``objdump -d`` of the image."""
    funcs: dict[str, Function] = {}
    cur: Function | None = None
    lines = disassembly.splitlines()
    # a branch's target by its address: objdump may name an address after an absolute
    # symbol of the same value (STACK_SIZE = 0x4000 where a function starts at 0x4000)
    starts = {int(m.group(1), 16): m.group(2) for m in map(_FUNC.match, lines) if m}
    for line in lines:
        m = _FUNC.match(line)
        if m:
            cur = funcs.setdefault(m.group(2), Function(m.group(2)))
            continue
        m = _INSN.match(line)
        if not m or cur is None:
            continue
        op, args = m.group(2), m.group(3).split("@")[0].strip()
        if op.startswith("."):  # literal pools and data
            continue
        lowered = _lowers_sp(op, args)
        if isinstance(lowered, str):
            cur.unknown = lowered
        else:
            cur.frame += lowered
        base = op.split(".")[0]
        if base in ("bl", "blx"):
            t = _TARGET.match(args)
            if t:
                cur.calls.add(starts.get(int(t.group(1), 16), t.group(2)))
            else:
                cur.unknown = f"an indirect call ({op} {args})"
        elif base.startswith("b") and base not in ("bic", "bics", "bfi", "bfc", "bkpt"):
            t = _TARGET.match(args)
            callee = starts.get(int(t.group(1), 16)) if t else None
            if callee is not None and callee != cur.name:
                cur.calls.add(callee)  # a tail call: a branch to another function's start
            elif base == "bx" and args != "lr":
                cur.unknown = f"an indirect branch ({op} {args})"
    return funcs


def deepest(funcs: dict[str, Function], root: str) -> tuple[int, list[str], str]:
    """The deepest path from ``root``: its octets, its functions, and why it is unknown
    ("" when bounded). Memoised depth-first search; a cycle is recursion."""
    memo: dict[str, tuple[int, list[str], str]] = {}
    on_path: set[str] = set()

    def visit(name: str) -> tuple[int, list[str], str]:
        if name in memo:
            return memo[name]
        f = funcs.get(name)
        if f is None:
            return 0, [name], f"{name} is not in the image"
        if name in on_path:
            return 0, [name], f"recursion through {name}"
        on_path.add(name)
        best: tuple[int, list[str], str] = (0, [], "")
        why = f.unknown and f"{name}: {f.unknown}"
        for callee in sorted(f.calls):
            d, path, w = visit(callee)
            why = why or w
            if d > best[0]:
                best = (d, path, w)
        on_path.discard(name)
        memo[name] = (f.frame + best[0], [name, *best[1]], why)
        return memo[name]

    return visit(root)


def vectors(elf: Path, symbols: dict[int, str], start: int) -> dict[int, str]:
    """Vector slot -> handler name, read from the image's vector table at ``start`` (the
    ``vectors`` object at the start of its flash: 0 on the MPS2, 0x08000000 on an
    STM32)."""
    dump = _run(["arm-none-eabi-objdump", "-s", "-j", ".text", f"--start-address={start:#x}",
                 f"--stop-address={start + 0x400:#x}", str(elf)])
    words: list[int] = []
    for line in dump.splitlines():
        m = re.match(r"^\s*([0-9a-f]{4,8}) ((?:[0-9a-f]{8} ?){1,4})", line)
        if m:
            for w in m.group(2).split():
                words.append(int.from_bytes(bytes.fromhex(w), "little"))
    out = {}
    for slot, word in enumerate(words[1:], start=1):
        name = symbols.get(word & ~1)
        if not name:
            if word == 0:
                continue
            break  # past the table
        out[slot] = name
    return out


def _run(args: list[str]) -> str:
    return subprocess.run(args, capture_output=True, text=True, check=True).stdout


def symbols(elf: Path) -> tuple[dict[int, str], int]:
    """The image's functions by address (Thumb bit cleared), and where its vector table
    is (0 where it has none by that name)."""
    funcs, table = {}, 0
    for line in _run(["arm-none-eabi-nm", str(elf)]).splitlines():
        parts = line.split()
        if len(parts) != 3:
            continue
        if parts[2] == "vectors":  # in .text: nm marks it as code
            table = int(parts[0], 16)
        if parts[1] in "tTwW":
            funcs.setdefault(int(parts[0], 16) & ~1, parts[2])
    return funcs, table


def bound(elf: Path) -> StackBound | None:
    """The image's static stack bound (None when the cross tools are not installed)."""
    if not shutil.which("arm-none-eabi-objdump") or not shutil.which("arm-none-eabi-nm"):
        return None
    funcs = parse(_run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)]))
    table = vectors(elf, *symbols(elf))
    # a naked handler's branch is in its asm: objdump shows it as a tail call, as any
    paths: dict[str, tuple[int, list[str]]] = {}
    unknown = ""

    def part(label: str, slots: list[int], frame: int) -> int:
        nonlocal unknown
        best = (0, [])
        for slot in slots:
            name = table.get(slot)
            if name is None:
                continue
            d, path, why = deepest(funcs, name)
            unknown = unknown or why
            if d + frame > best[0] or not best[1]:
                best = (d + frame, path)
        if best[1]:
            paths[label] = best
        return best[0]

    level0 = [s for s in table if s not in (RESET, NMI, HARD_FAULT)]
    total = (part("background", [RESET], 0)
             + part("priority 0 handler", level0, EXCEPTION_FRAME)
             + part("HardFault", [HARD_FAULT], EXCEPTION_FRAME)
             + part("NMI", [NMI], EXCEPTION_FRAME))
    if RESET not in table:
        unknown = unknown or "no Reset_Handler in the vector table"
    return StackBound(None if unknown else total, paths, unknown)
