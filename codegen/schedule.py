"""The statements of a CasADi kernel in an order that keeps fewer values live at once.

CasADi writes a kernel's scalar operations in the depth-first order it sorted them in: a value shared by several
outputs stays live from the first of them to the last, and a law kernel keeps a hundred values or more live at a
time. x86-64 has 16 floating-point registers (a Cortex-M4F 32 single ones), and the compiler does not reorder a
thousand-statement block to fit: it spills, and the spill stores and reloads were about a quarter of the law's
instructions. Reordered here, every statement is the one CasADi wrote, computing the same value from the same
operands, so the results are the same bits; only the order and the local variables' names change.

The order is a list schedule: constants first (the compiler folds them, they hold no register), then at each step,
of the statements whose operands are computed, the one that ends the most values' lives for the fewest it starts,
and among those the one whose operands were computed most recently. A last pass moves each value down to just
before its first use where that lengthens no operand's life.

Bodies of more than MAX_STATEMENTS statements keep CasADi's order: arm-none-eabi-gcc -Os took over twenty minutes on
a 12-cable platform's reordered 28,000-statement kernel, where its whole file in CasADi's order takes 83 s (and such
kernels are straight-line code of the rare paths, the distribution and the interval, of a robot that large).

A body is reordered only if every line has the form CasADi writes (declarations, `aN=expr;`, `res[i][j]=aN;`,
`return 0;`); any other (a loop, a call writing into the work vector) leaves it as it is. The reordering moves
reads of the inputs past writes of the outputs and back, which CasADi's own order does too: the C API never passes
a kernel an output that overlaps one of its inputs."""
from __future__ import annotations

import heapq
import re
from dataclasses import dataclass

_DEF = re.compile(r"^  (a\d+)=(.*);$")
_STORE = re.compile(r"^  (res\[\d+\]\[\d+\])=(.*);$")
_DECL = re.compile(r"^  casadi_real a\d+(, a\d+)*;$")
_LOCAL = re.compile(r"\ba\d+\b")
_HEAD = re.compile(r"^static int casadi_f\d+\(.*\) \{$")
_VOID = "  (void)arg; (void)res; (void)iw; (void)w; (void)mem;"
_DECL_ROW = 12  # names per declaration line, as CasADi writes them
MAX_STATEMENTS = 5000  # the shipped robots' largest kernel body: 2,727 (spatial8's law)


@dataclass(frozen=True)
class Statement:
    target: str | None       # the output element a store writes (res[i][j]); None for a value
    expr: str                # the right-hand side with its operands as {0}, {1}, ...
    operands: tuple[int, ...]  # the statements whose values it reads

    @property
    def constant(self) -> bool:
        """A value of no operand that is not an input read: a literal, which the compiler folds."""
        return self.target is None and not self.operands and not self.expr.startswith("arg[")


def parse(body: str) -> tuple[str, list[Statement]] | None:
    """(signature line, statements as a graph of values) of a kernel's body, or None where a line is not of the
    form reorder() handles."""
    lines = body.split("\n")
    if len(lines) < 3 or not _HEAD.match(lines[0]) or lines[1] != _VOID or lines[-1] != "  return 0;":
        return None
    at = 2
    while at < len(lines) - 1 and _DECL.match(lines[at]):
        at += 1
    current: dict[str, int] = {}  # local variable -> the statement whose value it holds now
    out: list[Statement] = []
    for line in lines[at:-1]:
        m = _DEF.match(line) or _STORE.match(line)
        if not m:
            return None
        operands: list[int] = []

        def operand(v: re.Match[str]) -> str:
            if v.group(0) not in current:  # read before written: not CasADi's straight-line form
                raise KeyError(v.group(0))
            operands.append(current[v.group(0)])
            return f"{{{len(operands) - 1}}}"

        try:
            expr = _LOCAL.sub(operand, m.group(2).replace("{", "{{").replace("}", "}}"))
        except KeyError:
            return None
        if m.re is _DEF:
            current[m.group(1)] = len(out)
            out.append(Statement(None, expr, tuple(operands)))
        else:
            out.append(Statement(m.group(1), expr, tuple(operands)))
    return lines[0], out


def _users(stmts: list[Statement]) -> list[list[int]]:
    users: list[list[int]] = [[] for _ in stmts]
    for i, s in enumerate(stmts):
        for o in set(s.operands):
            users[o].append(i)
    return users


def list_schedule(stmts: list[Statement]) -> list[int]:
    """Constants, then the rest greedily (see the module's docstring): statement indices in their new order.

    A ready statement's key only grows (an operand's last use but one is placed, so it ends one more life), so a
    heap with an entry pushed at each growth, and stale entries skipped, gives the same choice as scanning every
    ready statement, in O(n log n)."""
    users = _users(stmts)
    const = [s.constant for s in stmts]
    order = [i for i in range(len(stmts)) if const[i]]
    pos = {i: k for k, i in enumerate(order)}
    waiting = [len({o for o in s.operands if not const[o]}) for s in stmts]  # operands not yet computed
    uses_left = [len(u) for u in users]
    placed = [False] * len(stmts)

    def key(i: int) -> tuple[int, float, int]:
        s = stmts[i]
        ends = sum(1 for o in set(s.operands) if uses_left[o] == 1 and not const[o])
        starts = 1 if s.target is None and users[i] else 0
        recent = sum(pos[o] for o in s.operands) / len(s.operands) if s.operands else -1.0
        return ends - starts, recent, -i

    heap: list[tuple[tuple[int, float, int], int]] = []

    def push(i: int) -> None:
        k = key(i)
        heapq.heappush(heap, ((-k[0], -k[1], -k[2]), i))

    for i in range(len(stmts)):
        if not const[i] and waiting[i] == 0:
            push(i)
    while heap:
        neg, best = heapq.heappop(heap)
        if placed[best] or (-neg[0], -neg[1], -neg[2]) != key(best):
            continue  # placed already, or an entry from before its key grew
        placed[best] = True
        pos[best] = len(order)
        order.append(best)
        for o in set(stmts[best].operands):
            uses_left[o] -= 1
            if uses_left[o] == 1 and not const[o]:
                # its one user left now ends its life: that user's key grew
                last = next(u for u in users[o] if not placed[u])
                if waiting[last] == 0:
                    push(last)
        for u in users[best]:
            waiting[u] -= 1
            if waiting[u] == 0:
                push(u)
    if len(order) != len(stmts):
        raise RuntimeError(f"schedule placed {len(order)} of {len(stmts)} statements: the body has a cycle")
    return order


def sink(stmts: list[Statement], order: list[int], passes: int = 4) -> list[int]:
    """`order` with each value moved down to just before its first user wherever every operand it reads is still
    read at or after that point (so no operand lives longer)."""
    users = _users(stmts)
    order = list(order)
    pos = {x: k for k, x in enumerate(order)}
    for _ in range(passes):
        moved = False
        for i in reversed(list(order)):
            if stmts[i].target is not None or not users[i]:
                continue
            first = min(pos[u] for u in users[i])
            at = pos[i]
            if first == at + 1:
                continue
            if all(any(pos[u] >= first for u in users[o] if u != i) for o in set(stmts[i].operands)):
                order.insert(first, i)
                del order[at]
                for k in range(at, first):  # the statements between moved up by one
                    pos[order[k]] = k
                moved = True
        if not moved:
            break
    return order


def emit(signature: str, stmts: list[Statement], order: list[int]) -> str:
    """The body in `order`, a local variable per live value (reused once its value is dead), declared as CasADi
    declares them."""
    users = _users(stmts)
    uses_left = [len(u) for u in users]
    free: list[str] = []
    name: dict[int, str] = {}
    count = 0
    lines: list[str] = []
    for i in order:
        s = stmts[i]
        text = s.expr.format(*(name[o] for o in s.operands))
        for o in set(s.operands):
            uses_left[o] -= 1
            if uses_left[o] == 0:
                free.append(name[o])
        if s.target is not None:
            lines.append(f"  {s.target}={text};")
            continue
        if free:
            name[i] = free.pop()
        else:
            name[i] = f"a{count:03d}"
            count += 1
        lines.append(f"  {name[i]}={text};")
    names = [f"a{k:03d}" for k in range(count)]
    decls = [f"  casadi_real {', '.join(names[k:k + _DECL_ROW])};" for k in range(0, count, _DECL_ROW)]
    return "\n".join([signature, _VOID, *decls, *lines, "  return 0;"])


def reorder(body: str) -> str:
    """A kernel's body (from its signature line to its `return 0;`) with its statements in the order of
    list_schedule and sink; the body unchanged if it is not of the form parse() reads or holds more than
    MAX_STATEMENTS statements."""
    parsed = parse(body)
    if parsed is None or len(parsed[1]) > MAX_STATEMENTS:
        return body
    signature, stmts = parsed
    return emit(signature, stmts, sink(stmts, list_schedule(stmts)))
