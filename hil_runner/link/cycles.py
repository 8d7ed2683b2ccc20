"""Cycles of a Cortex-M4 part estimated from the instructions the emulated board ran.

QEMU counts instructions, not cycles. With ``-d in_asm,exec,nochain`` it writes each
translated block's instructions and each block it executes; this module reads that
trace, cuts it into periods at each entry of the control step, and prices every
executed instruction with the Cortex-M4's published timings, on the memory system of
the part the board stands for (an STM32F405 at 168 MHz: flash with 5 wait states behind
ST's ART accelerator). The method and its assumptions are in docs/target.md
("Cycles from the instruction mix"); two figures come out:

- ``estimate``: pipeline refill P = 2 on a taken branch, loads and stores that follow a
  load or store pipelined (one cycle), instruction fetch through a 64-line I-cache with
  sequential prefetch, literal-pool loads through an 8-line D-cache, 12 cycles to enter
  an exception and 10 to leave it;
- ``bound``: the same with P = 3 and every branch target and literal-pool load missing
  its cache (5 wait states each): no real run of the same instructions costs more on
  the modelled memory system, short of a slower divide (counted at its worst, 12).
"""

from __future__ import annotations

import bisect
import re
from collections import Counter, OrderedDict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

# ARM Cortex-M4 Technical Reference Manual (r0p1), table 3-1 and the FPU's table 7-1;
# STM32F405 reference manual (RM0090): 5 wait states at 168 MHz and 2.7-3.6 V, the ART
# accelerator's 64 lines of 128 bits of instruction cache and 8 of data cache
WAIT_STATES = 5
LINE = 16  # octets of a flash line (128 bits)
I_CACHE_LINES, D_CACHE_LINES = 64, 8
ENTRY_CYCLES, EXIT_CYCLES = 12, 10
DIVIDE_WORST = 12  # SDIV/UDIV: 2-12 cycles by the operands' leading zeros
FP_SLOW = {"vdiv": 14, "vsqrt": 14}
FP_MAC = {"vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms", "vfnma", "vfnms"}
BRANCHES = {"b", "bl", "bx", "blx", "cbz", "cbnz", "tbb", "tbh"}
LOADS = {"ldr", "ldrb", "ldrh", "ldrsb", "ldrsh", "ldrex", "ldrexb", "ldrexh", "ldrt",
         "ldrbt", "ldrht"}
STORES = {"str", "strb", "strh", "strex", "strexb", "strexh", "strt", "strbt", "strht"}
CONDITIONS = ("eq", "ne", "hs", "cs", "lo", "cc", "mi", "pl", "vs", "vc", "hi", "ls", "ge",
              "lt", "gt", "le", "al")

_INSN = re.compile(r"^0x([0-9a-f]+):\s+((?:[0-9a-f]{4} ?){1,2})\s+(\S+)\s*(.*)$")
_TRACE = re.compile(r"^Trace \d+: \S+ \[([0-9a-f]+)/([0-9a-f]+)/([0-9a-f]+)/([0-9a-f]+)\]")
_REWOUND = re.compile(r"rewound execution of TB to ([0-9a-f]+)")
# a block QEMU logged and then did not run (an interrupt was pending at its start)
_STOPPED = re.compile(r"^Stopped execution of TB chain before \S+ \[([0-9a-f]+)\]")
_LITERAL = re.compile(r"\[pc(?:, #(-?(?:0x)?[0-9a-f]+))?\]")
TOP_FUNCTIONS = 24  # the summary names the functions that cost most
COUNT_MASK = 0x1FF  # QEMU's CF_COUNT_MASK: a block cut to this many instructions


@dataclass(frozen=True)
class Insn:
    """One instruction of a translated block, as QEMU's disassembler printed it."""

    addr: int
    size: int
    op: str  # the mnemonic without condition, width or data-type suffix
    args: str
    cond: bool  # a conditional branch (may fall through)

    @property
    def literal(self) -> int | None:
        """The flash address a pc-relative load reads (None: not one)."""
        if self.op not in LOADS | {"vldr", "ldrd"}:
            return None
        m = _LITERAL.search(self.args)
        if not m:
            return None
        offset = int(m.group(1), 0) if m.group(1) else 0
        return ((self.addr + 4) & ~3) + offset


def _mnemonic(text: str) -> tuple[str, bool]:
    """(base mnemonic, is a conditional branch) of ``text``: ``bne.w`` -> ('b', True),
    ``vmla.f32`` -> ('vmla', False), ``ldrsh.w`` -> ('ldrsh', False)."""
    op = text.split(".")[0]
    for c in CONDITIONS:
        if op.endswith(c) and op[:-2] in BRANCHES | {"b"}:
            return op[:-2], c != "al"
    return op, False


def parse_insn(line: str) -> Insn | None:
    """An instruction line of QEMU's in_asm log, e.g. ``0x0000426c:  4820  ldr r0, ...``."""
    m = _INSN.match(line)
    if not m:
        return None
    op, cond = _mnemonic(m.group(3))
    return Insn(int(m.group(1), 16), 2 * len(m.group(2).split()), op, m.group(4), cond)


def _registers(args: str) -> int:
    """Registers in a list such as ``{r4, r5, lr}`` or ``{s16-s31}``."""
    m = re.search(r"\{([^}]*)\}", args)
    if not m:
        return 1
    n = 0
    for part in m.group(1).split(","):
        ends = re.findall(r"\d+", part)
        n += int(ends[1]) - int(ends[0]) + 1 if "-" in part and len(ends) == 2 else 1
    return n


def _writes_pc(insn: Insn) -> bool:
    if insn.op in ("pop", "ldm", "ldmia", "ldmfd"):
        return "pc" in insn.args
    return insn.args.startswith("pc") and insn.op not in ("str", "cmp")


def execute_cycles(insn: Insn, prev: Insn | None, taken: bool, refill: int) -> int:
    """Cycles of ``insn`` at zero wait states (TRM table 3-1, FPU table 7-1): ``taken``
    says whether a branch (or a write to pc) changed the flow, ``refill`` is P."""
    op = insn.op
    p = refill if taken else 0
    if op in BRANCHES:
        return (2 if op in ("tbb", "tbh") else 1) + p
    if op in ("push", "pop", "ldm", "stm", "ldmia", "stmia", "ldmdb", "stmdb", "ldmfd",
              "stmfd", "vpush", "vpop", "vldm", "vstm", "vldmia", "vstmia", "vldmdb",
              "vstmdb"):
        return 1 + _registers(insn.args) + (p if _writes_pc(insn) else 0)
    if op in ("ldrd", "strd"):
        return 3
    if op in LOADS | STORES:
        pipelined = prev is not None and prev.op in LOADS | STORES
        return (1 if pipelined else 2) + (p if _writes_pc(insn) else 0)
    if op in ("vldr", "vstr"):
        return 2
    if op in ("mla", "mls"):
        return 2
    if op in ("sdiv", "udiv"):
        return DIVIDE_WORST
    if op in FP_SLOW:
        return FP_SLOW[op]
    if op in FP_MAC:
        return 3
    if op == "vmov" and insn.args.count(",") >= 2:  # two core registers and a double
        return 2
    return 1 + (p if _writes_pc(insn) else 0)


class _Lru:
    """A fully associative cache of flash lines, least recently used out first."""

    def __init__(self, lines: int):
        self.lines, self.held = lines, OrderedDict()

    def hit(self, line: int) -> bool:
        if line in self.held:
            self.held.move_to_end(line)
            return True
        self.held[line] = None
        if len(self.held) > self.lines:
            self.held.popitem(last=False)
        return False


@dataclass
class Cost:
    """Counts of one stretch of execution."""

    instructions: int = 0
    estimate: int = 0
    bound: int = 0
    exceptions: int = 0
    mix: Counter = field(default_factory=Counter)
    functions: Counter = field(default_factory=Counter)  # estimated cycles by function

    def add(self, other: Cost, function: str | None = None) -> None:
        self.instructions += other.instructions
        self.estimate += other.estimate
        self.bound += other.bound
        self.exceptions += other.exceptions
        self.mix.update(other.mix)
        if function is not None:
            self.functions[function] += other.estimate
        else:
            self.functions.update(other.functions)


def _kind(op: str) -> str:
    """The class an instruction is counted under in the mix."""
    if op in BRANCHES:
        return "branch"
    if op in LOADS | {"ldrd", "ldm", "ldmia", "ldmdb", "ldmfd", "pop"}:
        return "load"
    if op in STORES | {"strd", "stm", "stmia", "stmdb", "stmfd", "push"}:
        return "store"
    if op in ("vldr", "vldm", "vldmia", "vldmdb", "vpop"):
        return "fp load"
    if op in ("vstr", "vstm", "vstmia", "vstmdb", "vpush"):
        return "fp store"
    if op in FP_SLOW:
        return "fp divide, square root"
    if op in FP_MAC:
        return "fp multiply-accumulate"
    if op.startswith("v"):
        return "fp other"
    if op in ("mul", "muls", "mla", "mls", "smull", "umull", "smlal", "umlal", "sdiv",
              "udiv"):
        return "multiply, divide"
    return "alu, other"


@dataclass(frozen=True)
class Block:
    """A translated block, priced once: what does not depend on the caches' state."""

    start: int
    end: int  # the address after its last instruction
    instructions: int
    static_estimate: int  # at zero wait states, its last branch not taken
    static_bound: int
    taken_estimate: int  # more when the flow leaves it other than by falling through
    taken_bound: int
    lines: tuple[tuple[int, int], ...]  # (flash line, cycles spent in it) in order
    literals: tuple[int, ...]  # the flash lines its pc-relative loads read
    mix: tuple[tuple[str, int], ...]
    calls: int | None  # where a `bl` at its end goes (None: no bl there)


def price(insns: list[Insn]) -> Block:
    """Price a block's instructions (TRM timings; loads and stores after a load or store
    pipelined within the block)."""
    est = bnd = 0
    lines: list[list[int]] = []
    literals, mix = [], Counter()
    prev: Insn | None = None
    for insn in insns:
        cycles = execute_cycles(insn, prev, False, 0)
        est, bnd = est + cycles, bnd + cycles
        line = insn.addr // LINE
        if lines and lines[-1][0] == line:
            lines[-1][1] += cycles
        else:
            lines.append([line, cycles])
        if insn.literal is not None:
            literals.append(insn.literal // LINE)
        mix[_kind(insn.op)] += 1
        prev = insn
    last = insns[-1]
    leaves = last.op in BRANCHES or _writes_pc(last)

    def extra(p: int) -> int:
        return execute_cycles(last, None, True, p) - execute_cycles(last, None, False, p)

    calls = None
    if last.op == "bl":
        m = re.search(r"#(0x[0-9a-f]+|\d+)", last.args)
        calls = int(m.group(1), 0) if m else None
    return Block(insns[0].addr, last.addr + last.size, len(insns), est, bnd,
                 extra(2) if leaves else 0, extra(3) if leaves else 0,
                 tuple((ln, c) for ln, c in lines), tuple(literals),
                 tuple(sorted(mix.items())), calls)


class Pricer:
    """Prices executed blocks in order, keeping the caches' state between them."""

    def __init__(self) -> None:
        self.icache, self.dcache = _Lru(I_CACHE_LINES), _Lru(D_CACHE_LINES)
        self.line, self.line_cycles = -1, 0  # the flash line being executed, its cycles

    def block(self, b: Block, next_pc: int | None, entered: bool) -> Cost:
        """The cost of running ``b`` once, ``next_pc`` the block that ran after it (a
        branch at its end was taken if that is not the fall-through), ``entered``
        whether an exception entry led into it."""
        cost = Cost(instructions=b.instructions, mix=Counter(dict(b.mix)))
        est, bnd = b.static_estimate, b.static_bound
        if entered:
            cost.exceptions = 1
            est, bnd = est + ENTRY_CYCLES + EXIT_CYCLES, bnd + ENTRY_CYCLES + EXIT_CYCLES
        moved = next_pc is not None and next_pc != b.end
        if moved:
            est, bnd = est + b.taken_estimate, bnd + b.taken_bound
        # fetch: a line not in the I-cache costs its wait states, hidden behind the
        # previous line's execution when it follows it (the prefetch read it then); in
        # the bound every line reached by a jump misses
        for line, cycles in b.lines:
            if line != self.line:
                sequential = line == self.line + 1
                hit = self.icache.hit(line)
                stall = max(0, WAIT_STATES + 1 - self.line_cycles) if sequential \
                    else WAIT_STATES
                est += 0 if hit else stall
                bnd += stall if not (sequential and hit) else 0
                self.line, self.line_cycles = line, 0
            self.line_cycles += cycles
        for line in b.literals:
            est += 0 if self.dcache.hit(line) else WAIT_STATES
            bnd += WAIT_STATES
        if moved:
            self.line = -1  # the next line is a jump's target
        cost.estimate, cost.bound = est, bnd
        return cost


@dataclass
class Profile:
    """A trace cut into periods (from one entry of the control step to the next) and
    the steps within them."""

    periods: list[Cost]
    steps: list[Cost]
    unknown_blocks: int  # executions of a block the trace never showed translated

    def summary(self, part_hz: float, ts: float, skip: int = 2) -> dict:
        """Means and worsts over the periods after the first ``skip`` (boot, CONFIG)."""
        periods, steps = self.periods[skip:], self.steps[skip:]
        if not periods:
            return {}
        budget = part_hz * ts

        def stats(costs: list[Cost]) -> dict:
            total = Cost()
            for c in costs:
                total.add(c)
            n = len(costs)
            return {"instructions_mean": total.instructions / n,
                    "cycles_estimate_mean": total.estimate / n,
                    "cycles_estimate_max": max(c.estimate for c in costs),
                    "cycles_estimate_p50": _quantile(costs, 0.5),
                    "cycles_estimate_p99": _quantile(costs, 0.99),
                    "cycles_bound_mean": total.bound / n,
                    "cycles_bound_max": max(c.bound for c in costs),
                    "share_of_period_estimate_mean": total.estimate / n / budget,
                    "share_of_period_estimate_max": max(c.estimate for c in costs) / budget,
                    "share_of_period_bound_max": max(c.bound for c in costs) / budget,
                    "cycles_per_instruction": total.estimate / max(total.instructions, 1),
                    "exceptions_mean": total.exceptions / n,
                    "mix_per_period": {k: v / n for k, v in sorted(total.mix.items())},
                    "cycles_by_function": {k: v / n for k, v in
                                           total.functions.most_common(TOP_FUNCTIONS)}}

        return {"periods": len(periods), "part_hz": part_hz, "wait_states": WAIT_STATES,
                "whole_firmware": stats(periods), "step": stats(steps[:len(periods)]),
                "unknown_blocks": self.unknown_blocks,
                "method": "QEMU's executed blocks priced by the Cortex-M4 TRM's timings "
                          "on an STM32F405's flash (5 wait states, ART caches); "
                          "docs/target.md"}


def _quantile(costs: list[Cost], q: float) -> int:
    ranked = sorted(c.estimate for c in costs)
    return ranked[min(len(ranked) - 1, int(q * len(ranked)))]


def blocks(lines: Iterable[str]) -> Iterator[Block | None]:
    """The executed blocks of a QEMU ``in_asm,exec,nochain`` log, in order (None: a
    block the log never showed translated). A block rewound for an I/O access is cut
    where it was (and left out when it ran nothing: it runs again alone); a block QEMU
    stopped before it ran (to take an interrupt) is left out."""
    translated: dict[tuple[str, ...], tuple[list[Insn], Block]] = {}
    pending: list[Insn] | None = None
    current: Block | None = None
    insns: list[Insn] = []
    started = False
    for line in lines:
        if line.startswith("Trace "):
            m = _TRACE.match(line)
            if not m:
                continue
            if started:
                yield current
            started = True
            key = m.groups()
            if pending:
                translated[key] = (pending, price(pending))
            pending = None
            insns, current = translated.get(key, ([], None))
            count = int(m.group(4), 16) & COUNT_MASK
            if current is not None and count and count < len(insns):
                insns = insns[:count]
                current = price(insns)
        elif line.startswith("0x"):
            insn = parse_insn(line)
            if insn is not None and pending is not None:
                pending.append(insn)
        elif line.startswith("IN:"):
            pending = []
        elif line.startswith("Stopped execution") and started:
            m = _STOPPED.match(line)
            if m and (current is None or current.start == int(m.group(1), 16)):
                current, started = None, False  # it never ran: the interrupt came first
        elif "rewound" in line and current is not None:
            m = _REWOUND.search(line)
            if m:
                at = int(m.group(1), 16)
                insns = [i for i in insns if i.addr < at]
                current = price(insns) if insns else None
                started = bool(insns)
    if started:
        yield current


def profile(lines: Iterable[str], step_addr: int, handlers: set[int],
            functions: dict[int, str] | None = None) -> Profile:
    """Cut the trace into periods at each entry of the step (``step_addr``), and price
    the periods and the steps (from entry to the return after the call). ``handlers``
    are the exception handlers' entry points (from the vector table); ``functions``
    (start address: name) attributes each block's cycles to its function."""
    starts = sorted(functions or {})
    names = [functions[a] for a in starts] if functions else []

    def function_of(addr: int) -> str | None:
        i = bisect.bisect_right(starts, addr) - 1
        return names[i] if i >= 0 else None

    pricer = Pricer()
    periods: list[Cost] = []
    steps: list[Cost] = []
    period: Cost | None = None
    step: Cost | None = None
    returns: set[int] = set()
    unknown = 0
    it = blocks(lines)
    block = next(it, None)
    while True:
        following = next(it, None)
        if block is None:
            if following is None:
                break
            unknown += 1
            block = following
            continue
        next_pc = following.start if following else None
        if block.start == step_addr:
            if period is not None:
                periods.append(period)
            period, step = Cost(), Cost()
        elif step is not None and block.start in returns:
            steps.append(step)
            step = None
        cost = pricer.block(block, next_pc, entered=block.start in handlers)
        where = function_of(block.start)
        for open_ in (period, step):
            if open_ is not None:
                open_.add(cost, where)
        if block.calls == step_addr:  # the step returns after this block
            returns.add(block.end)
        if following is None:
            break
        block = following
    return Profile(periods, steps, unknown)


def of_image(lines: Iterable[str], elf: str, step_symbol: str) -> Profile:
    """The profile of a trace of ``elf``: the step's entry and the exception handlers
    (every vector but the reset's) found from the image's own symbols."""
    from .stack_bound import RESET, symbols, vectors

    funcs, table = symbols(Path(elf))
    by_name = {name: addr for addr, name in funcs.items()}
    if step_symbol not in by_name:
        raise ValueError(f"{elf} has no function {step_symbol}")
    handlers = {by_name[name] for slot, name in vectors(Path(elf), funcs, table).items()
                if slot != RESET and name in by_name}
    return profile(lines, by_name[step_symbol], handlers, funcs)


def main(argv: list[str] | None = None) -> None:
    """Read a trace (a file or the FIFO QEMU writes) and print its summary as JSON:
    ``python -m hil_runner.link.cycles TRACE ELF STEP_SYMBOL TS PART_HZ``."""
    import json
    import sys

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 5:
        sys.exit(main.__doc__)
    trace, elf, symbol, ts, part_hz = args
    with open(trace, errors="replace") as f:
        prof = of_image(f, elf, symbol)
    print(json.dumps(prof.summary(float(part_hz), float(ts))))


if __name__ == "__main__":
    main()
