"""codegen.schedule: the kernels' statements reordered for fewer live values. Every output must still be the
same expression of the same inputs (compared as expression graphs, independently of the reordering's own
bookkeeping), the reordered body must keep fewer values live than CasADi's order, and bodies the reorder does not
understand must come back unchanged. That the C computes the same numbers is test_codegen_c's (C against CasADi on
random states) and test_kernels'."""
from __future__ import annotations

import re

import pytest
from conftest import ALL_ROBOTS

from pvfc.codegen import generate, schedule

_BODY = re.compile(r"^static int casadi_f\d+\(const casadi_real\*\* arg.*?\n  return 0;", re.S | re.M)


def casadi_bodies(ctl) -> list[str]:
    """The internal kernels' bodies as CasADi orders them (with the C API's own NULL-test removal applied)."""
    kernels = [ctl.kernels[k] for k in ("law", "finish", "safe", "params")]
    source, _ = generate.casadi_sources(kernels, "t")
    source = generate._without_null_checks(source, [f.name() for f in kernels])
    return _BODY.findall(source)


def outputs_as_graphs(body: str, table: dict) -> dict[str, int]:
    """{output element: id of its expression graph}; `table` interns (expression, operand ids) so that equal
    expressions of equal operands get equal ids whichever body they come from."""
    parsed = schedule.parse(body)
    assert parsed is not None, "not a body schedule.parse reads"
    _, stmts = parsed
    ids: list[int] = []
    out = {}
    for s in stmts:
        key = (s.expr, tuple(ids[o] for o in s.operands))
        ids.append(table.setdefault(key, len(table)))
        if s.target is not None:
            assert s.target not in out, f"{s.target} written twice"
            out[s.target] = ids[-1]
    return out


def most_live(body: str) -> int:
    """The most values (not constants) live at once in `body`'s own order."""
    _, stmts = schedule.parse(body)
    last = {}
    for k, s in enumerate(stmts):
        for o in s.operands:
            last[o] = k
    live, most = set(), 0
    for k, s in enumerate(stmts):
        live -= {o for o in s.operands if last[o] == k}
        if s.target is None and not s.constant and k in last:
            live.add(k)
        most = max(most, len(live))
    return most


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_reordered_kernels_compute_the_same_expressions_with_fewer_live_values(robot, controllers):
    bodies = casadi_bodies(controllers[robot])
    assert len(bodies) == 4
    for body in bodies:
        reordered = schedule.reorder(body)
        assert reordered != body
        table: dict = {}
        before, after = outputs_as_graphs(body, table), outputs_as_graphs(reordered, table)
        assert after == before  # the same outputs, each the same graph of the same statements
        # the same statements, each once (nothing dropped, nothing computed twice)
        assert sorted(s.expr for s in schedule.parse(reordered)[1]) == sorted(s.expr for s in schedule.parse(body)[1])
    law_before, law_after = most_live(bodies[0]), most_live(schedule.reorder(bodies[0]))
    assert law_after < law_before, (law_before, law_after)


def test_a_body_the_reorder_does_not_read_is_left_as_it_is():
    head = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
            "int mem) {\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n  casadi_real a0, a1;\n")
    good = head + "  a0=arg[0][0];\n  a1=(a0*a0);\n  res[0][0]=a1;\n  return 0;"
    assert schedule.parse(good) is not None
    for other in (head + "  for (i=0; i<3; ++i) a0=arg[0][i];\n  res[0][0]=a0;\n  return 0;",  # a loop
                  head + "  a1=(a0*a0);\n  res[0][0]=a1;\n  return 0;",  # a local read before it is written
                  head + "  casadi_copy(arg[0], 3, w);\n  res[0][0]=w[0];\n  return 0;",  # the work vector
                  good.replace("  return 0;", "  return 1;")):
        assert schedule.parse(other) is None
        assert schedule.reorder(other) == other


def test_values_are_computed_before_use_and_each_local_is_declared():
    body = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
            "int mem) {\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n  casadi_real a0, a1, a2, a3;\n"
            "  a0=arg[0][0];\n  a1=arg[0][1];\n  a2=SEED_REAL(2.);\n  a3=(a2*a0);\n  a2=(a0+a1);\n"
            "  res[1][0]=a2;\n  a0=(a3-a1);\n  res[0][0]=a0;\n  res[0][1]=a3;\n  return 0;")
    out = schedule.reorder(body)
    table: dict = {}
    assert outputs_as_graphs(out, table) == outputs_as_graphs(body, table)
    declared = set(re.findall(r"\ba\d+\b", "".join(line for line in out.split("\n") if "casadi_real a" in line)))
    used = set(re.findall(r"\ba\d+\b", out)) - declared
    assert not used, f"undeclared locals {used}"


def test_a_body_above_the_size_limit_keeps_casadi_order():
    head = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
            "int mem) {\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n  casadi_real a0, a1;\n")
    # loads first, then their uses: the schedule would interleave them
    def body(n: int) -> str:
        loads = "".join(f"  a{i}=arg[0][{i}];\n" for i in range(n))
        stores = "".join(f"  res[0][{i}]=a{i};\n" for i in range(n))
        return head + loads + stores + "  return 0;"
    small, large = body(10), body(schedule.MAX_STATEMENTS // 2 + 1)
    assert schedule.reorder(small) != small
    assert schedule.reorder(large) == large
