"""The law's tail: what a second run of the law recomputes once gamma's interval and the minimax gamma are known.

On the rare path (adaptive mode, the line's tension outside the box) the C API ran the law twice, the second time
with gamma_mm and gamma_box given; most of the law (the dynamics, A, the tensions a and b, the energy books) does
not depend on them. split_tail cuts the law's expressions at the values the gamma-dependent part reads: the law
gives them as one more output (the tail, a state scratch), and the finish kernel computes the gamma-dependent
outputs from them instead of the second run. The operations are the same ones in the same order, so the finish
kernel's outputs are the second run's bits, but for one thing: where the law reads -A (an arm's A = -dl/dq^T) the
finish kernel reads A negated, and SX simplifies the double negation, so a torque that is exactly zero may come out
as +0 where the second run gives -0. A's entries are not stored: the finish kernel reads them from the structure
array as the structure (or matrix) kernel makes them, the same bits. Values of the parameters alone and the law's
inputs are read as the law reads them.

specialise makes the law's first run and the second from one expression by substituting constants, and SX folds
what they decide (0 * x -> 0, x + 0 -> x): not IEEE's arithmetic where x is not finite, so the kernels are checked
against the unspecialised law evaluated with those values at run time, non-finite inputs included
(tests/test_kernels.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .hoist import entries_of, graph_nodes, reads_any, reads_only, rebuild, rebuilt_expression


@dataclass(frozen=True)
class Tail:
    outputs: dict[str, ca.SX]  # the gamma-dependent outputs, read from `symbol`, `matrix` and the law's inputs
    values: ca.SX              # what they read of the law's first part, as the law computes it (column)
    symbol: ca.SX              # where the finish kernel reads `values`
    matrix: ca.SX              # where it reads A's entries (the structure array's first nq * nt)


# the most operations of a value the finish kernel computes again instead of reading it from the tail
RECOMPUTE_MAX = 24


def _operations_below(h: int, nodes: dict[int, ca.SX], deps: dict[int, list[int]], stop) -> set[int]:
    """The operations under node h (itself included) down to the leaves and the nodes `stop` says are given."""
    out: set[int] = set()
    stack = [h]
    while stack:
        x = stack.pop()
        if x in out or nodes[x].n_dep() == 0 or stop(x):
            continue
        out.add(x)
        stack.extend(deps[x])
    return out


def specialise(outputs: dict[str, ca.SX], symbols: ca.SX, values: ca.SX | ca.DM) -> dict[str, ca.SX]:
    """The outputs with the entries of `symbols` replaced by `values` (constants: SX folds what they decide), the
    nodes that do not depend on them kept as they are: two specialisations of one expression share those nodes,
    so a Function of both computes them once."""
    names = list(outputs)
    nodes, deps, order = graph_nodes([outputs[k] for k in names])
    values = ca.SX(values)
    given = {symbols[i].element_hash(): values[i] for i in range(symbols.numel())}
    depends = reads_any(deps, order, set(given))
    rebuilt = rebuild(nodes, deps, order, given, keep=lambda h: not depends[h])
    return {k: rebuilt_expression(outputs[k], rebuilt) for k in names}


def split_tail(outputs: dict[str, ca.SX], later: ca.SX, p: ca.SX, A: ca.SX) -> Tail:
    """The outputs that depend on an entry of `later` (gamma_mm, gamma_box), rebuilt on the values of the
    rest of the law they read: an operation that does not depend on `later` or on p alone (the params kernel's), read
    by one that does. A (the model's structure matrix, the same nodes the law reads) is read from `matrix` instead,
    column by column as the structure kernel lays it out."""
    names = list(outputs)
    nodes, deps, order = graph_nodes([outputs[k] for k in names])
    gamma = reads_any(deps, order, entries_of(later))
    only_p = reads_only(nodes, deps, order, entries_of(p))
    finish = [k for k in names if any(gamma[outputs[k][i].element_hash()] for i in range(outputs[k].numel()))]
    m, n = A.shape
    matrix = ca.SX.sym("structure", m * n)
    in_matrix: dict[int, ca.SX] = {}
    for j in range(n):
        for i in range(m):
            if A.has_nz(i, j):
                e = A[i, j]
                in_matrix[e.element_hash()] = matrix[j * m + i]
                if e.n_dep() == 1 and e.op() == ca.OP_NEG:  # A = -dl/dq^T: what the law reads may be dl/dq
                    in_matrix.setdefault(e.dep(0).element_hash(), -matrix[j * m + i])
    read: list[int] = []
    seen: set[int] = set()

    def needs(h: int) -> None:
        if h not in seen and nodes[h].n_dep() > 0 and not only_p[h] and h not in in_matrix:
            seen.add(h)
            read.append(h)

    for h in order:
        if gamma[h]:
            for d in deps[h]:
                if not gamma[d]:
                    needs(d)
    for k in finish:  # an entry of a gamma-dependent port that is not itself (a port is written whole)
        for i in range(outputs[k].numel()):
            if not gamma[outputs[k][i].element_hash()]:
                needs(outputs[k][i].element_hash())
    # a value a few operations away from the law's inputs is computed again, not stored: a store on every sample
    # against a few operations on the rare one
    again: set[int] = set()
    stored = []
    for h in read:
        sub = _operations_below(h, nodes, deps, lambda d: only_p[d] or d in in_matrix)
        if len(sub) <= RECOMPUTE_MAX:
            again |= sub
        else:
            stored.append(h)
    symbol = ca.SX.sym("tail", len(stored))
    given = {**in_matrix, **{h: symbol[k] for k, h in enumerate(stored)}}
    rebuilt = rebuild(nodes, deps, order, given, keep=lambda h: not gamma[h] and h not in given and h not in again)
    finished = {k: rebuilt_expression(outputs[k], rebuilt) for k in finish}
    values = ca.vertcat(*[nodes[h] for h in stored]) if stored else ca.SX.zeros(0, 1)
    return Tail(finished, values, symbol, matrix)
