"""Small dense linear programs for the design check, solved by HiGHS through its own Python interface (highspy).

The design check solves thousands of LPs of a few dozen variables (a CASPR import about 3,000); scipy's
`linprog(method="highs")` spends about four fifths of each call validating and converting its arguments, so
the same solver called directly is about four times faster. One solver object per thread is reused.
"""
from __future__ import annotations

import math
import threading

import highspy
import numpy as np

_local = threading.local()


def _solver() -> highspy.Highs:
    h = getattr(_local, "highs", None)
    if h is None:
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        _local.highs = h
    return h


def minimize(c: np.ndarray, A_ub: np.ndarray, b_ub: np.ndarray, A_eq: np.ndarray, b_eq: np.ndarray,
             lower: np.ndarray, upper: np.ndarray) -> float:
    """min c^T x with A_ub x <= b_ub, A_eq x = b_eq, lower <= x <= upper (+-inf: unbounded): the optimal value,
    or +inf where the LP has no optimum (infeasible, unbounded, or the solver stopped short)."""
    inf = highspy.kHighsInf
    M = np.vstack([A_eq, A_ub]).astype(float)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = M.shape[1], M.shape[0]
    lp.col_cost_ = np.asarray(c, dtype=float)
    lp.col_lower_ = np.where(np.isfinite(lower), lower, -inf).astype(float)
    lp.col_upper_ = np.where(np.isfinite(upper), upper, inf).astype(float)
    lp.row_lower_ = np.concatenate([b_eq, np.full(len(b_ub), -inf)]).astype(float)
    lp.row_upper_ = np.concatenate([b_eq, b_ub]).astype(float)
    cols, rows = np.nonzero(M.T)  # column-wise: the columns' nonzeros in row order
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.searchsorted(cols, np.arange(M.shape[1] + 1)).astype(np.int32)
    lp.a_matrix_.index_ = rows.astype(np.int32)
    lp.a_matrix_.value_ = M.T[cols, rows]
    h = _solver()
    h.clearModel()
    h.passModel(lp)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return math.inf
    return float(h.getInfo().objective_function_value)
