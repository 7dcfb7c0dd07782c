"""Parameter-only values out of a kernel: what depends on the parameters alone is computed when they change.

The law's expressions contain values of the packed parameters only (the box's middle, the clip tolerance per
cable, the field's unit normal, 2 Ebar, ...): the same on every sample until a parameter changes. hoist finds
the largest such subexpressions that the rest of the law reads and replaces them by the entries of a new symbol;
the params kernel, which runs only when the parameters change, computes them and the C API caches them in the
state. The operations are the same ones in the same order, so the values are the same bits.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class Hoisted:
    outputs: list[ca.SX]  # the expressions with the parameter-only values read from `symbol`
    values: ca.SX         # the parameter-only values, as expressions of p (column vector)
    symbol: ca.SX         # what `outputs` read them from (same length as values)


def graph_nodes(outputs: list[ca.SX]) -> tuple[dict[int, ca.SX], dict[int, list[int]], list[int]]:
    """Every node under the outputs' entries by its hash, its dependencies' hashes, and the order in which each
    node comes after its dependencies (an explicit stack: sums over many cables nest deeper than Python recurses)."""
    nodes: dict[int, ca.SX] = {}
    deps: dict[int, list[int]] = {}
    order: list[int] = []
    for out in outputs:
        for i in range(out.numel()):
            stack = [(out[i], False)]
            while stack:
                e, expanded = stack.pop()
                h = e.element_hash()
                if expanded:
                    if h not in deps:
                        deps[h] = [e.dep(k).element_hash() for k in range(e.n_dep())]
                        order.append(h)
                    continue
                if h in nodes:
                    continue
                nodes[h] = e
                stack.append((e, True))
                stack.extend((e.dep(k), False) for k in range(e.n_dep()))
    return nodes, deps, order


def entries_of(x: ca.SX) -> set[int]:
    """The hashes of the entries of a symbol (or any SX)."""
    return {x[i].element_hash() for i in range(x.numel())}


def reads_any(deps: dict[int, list[int]], order: list[int], entries: set[int]) -> dict[int, bool]:
    """Per node (graph_nodes): whether it depends on any of `entries` (symbols' hashes)."""
    out: dict[int, bool] = {}
    for h in order:
        out[h] = h in entries or any(out[d] for d in deps[h])
    return out


def reads_only(nodes: dict[int, ca.SX], deps: dict[int, list[int]], order: list[int],
               entries: set[int]) -> dict[int, bool]:
    """Per node (graph_nodes): whether it depends on nothing but `entries` (symbols' hashes) and constants."""
    out: dict[int, bool] = {}
    for h in order:
        e = nodes[h]
        out[h] = h in entries if e.is_symbolic() else e.is_constant() or all(out[d] for d in deps[h])
    return out


def rebuilt_expression(x: ca.SX, rebuilt: dict[int, ca.SX]) -> ca.SX:
    """x with each entry replaced by its rebuilt node (rebuild), in x's shape."""
    entries = [rebuilt[x[i].element_hash()] for i in range(x.numel())]
    return ca.reshape(ca.vertcat(*entries), x.shape[0], x.shape[1]) if entries else ca.SX.zeros(x.shape)


def rebuild(nodes: dict[int, ca.SX], deps: dict[int, list[int]], order: list[int], given: dict[int, ca.SX],
            keep: Callable[[int], bool] = lambda h: False) -> dict[int, ca.SX]:
    """Every node (graph_nodes) as an expression in which the nodes of `given` are replaced by their values: the
    same operation on its rebuilt arguments, or the node itself where it is a leaf or `keep` says so."""
    rebuilt = dict(given)
    for h in order:
        if h in rebuilt:
            continue
        e = nodes[h]
        if e.n_dep() == 0 or keep(h):
            rebuilt[h] = e
        elif e.n_dep() == 1:
            rebuilt[h] = ca.SX.unary(e.op(), rebuilt[deps[h][0]])
        elif e.n_dep() == 2:
            rebuilt[h] = ca.SX.binary(e.op(), rebuilt[deps[h][0]], rebuilt[deps[h][1]])
        else:  # SX's operations take one or two arguments; anything else would be rebuilt wrong
            raise ValueError(f"an operation with {e.n_dep()} arguments (op {e.op()}) cannot be rebuilt")
    return rebuilt


def hoist(outputs: list[ca.SX], p: ca.SX, name: str = "p_pre") -> Hoisted:
    """The outputs with every largest parameter-only subexpression (an operation on entries of p and constants
    only, read by an operation that is not, or an output itself) replaced by an entry of a new symbol `name`."""
    nodes, deps, order = graph_nodes(outputs)
    only_p = reads_only(nodes, deps, order, entries_of(p))
    read_by_rest: set[int] = set()
    for h in order:
        if not only_p[h]:
            read_by_rest.update(d for d in deps[h] if only_p[d])
    for out in outputs:
        read_by_rest.update(out[i].element_hash() for i in range(out.numel())
                            if only_p[out[i].element_hash()])
    # an entry of p or a constant is read as it is: operations only (even a single one: reading its value back
    # costs less than reading its operands and computing it, measured: spatial8's step 6,171 x86 instructions
    # caching only values of two operations or more, 6,133 caching all)
    frontier = [h for h in order if h in read_by_rest and nodes[h].n_dep() > 0]
    symbol = ca.SX.sym(name, len(frontier))
    rebuilt = rebuild(nodes, deps, order, {h: symbol[k] for k, h in enumerate(frontier)})
    new_outputs = [rebuilt_expression(out, rebuilt) for out in outputs]
    values = ca.vertcat(*[nodes[h] for h in frontier]) if frontier else ca.SX.zeros(0, 1)
    return Hoisted(new_outputs, values, symbol)
