"""The interface table: the ports of the controller's step and init Functions and of its C state, of the
plant, and of the wall.

The CasADi Functions' port names and order, the C structs (`<robot>_state`, `<robot>_output`), the
`arg[i]` / `res[i]` wiring of the C API, the ctypes mirrors and the runtime's records are all derived
from these tuples, so a port added or moved here reaches every layer. Python callers use names.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from .distribution import by_cables
from .spec import RobotSpec, coordinates
from .tension import gram_size
from .variables import Variable, parameter_size, status_description


@dataclass(frozen=True)
class Port:
    name: str
    size: str            # "nq", "nt", "nf", "np", "ns" (structure_size), "nr" (3 nt),
    #                      "na" ((2 + nq) nt), "nx" ((4 + nq) nt), "nm" (C(nt, nt - nq)), "nd" (C(nt, nt - nq - 1)),
    #                      "npre" (the law's parameter-only values: controller.parameter_terms_size), "ntail" (what
    #                      the law's gamma-dependent part reads: controller.tail_size), "nk" (nq nt), "nb"
    #                      (2 nt + 1: the cached box, P_BOX), "nz" (ns - nq nt: the structure after A), "ny" (nz -
    #                      nt (nt - nq): the structure after A and the basis), "nsw" (ns + basis_work_size: the state's
    #                      structure array), "ng" (nq (nq + 1) / 2: A A^T's triangle) or a count such as "2"
    unit: str
    description: str
    state: str = ""      # the state member this port reads (inputs) or writes (outputs), if any
    flags: bool = False  # bit flags: an unsigned int in C, a float in CasADi
    fmu: str = ""        # the FMU variable's name where it differs from `name`
    default: float = 0.0  # value a CasADi call by name gets when the caller leaves the input out
    space: int = 2       # the port exists on robots whose space has at least this many dimensions

    def dim(self, spec: RobotSpec) -> int:
        sizes = {"nq": spec.nq, "nt": spec.nt, "nf": spec.nf}
        if self.size == "np":
            return parameter_size(spec)
        if self.size == "ns":
            return structure_size(spec)
        if self.size in _DERIVED_SIZES:
            return _DERIVED_SIZES[self.size](spec)
        if self.size == "npre":
            raise RuntimeError(f"port {self.name}: its size is the law's count of parameter-only values, known once "
                               f"pvfc.modeling.controller is imported")
        if self.size == "nk":
            return spec.nq * spec.nt
        if self.size == "nb":
            return 2 * spec.nt + 1
        if self.size == "nz":
            return structure_size(spec) - spec.nq * spec.nt
        if self.size == "ny":
            return structure_size(spec) - spec.nq * spec.nt - spec.nt * (spec.nt - spec.nq)
        if self.size == "nsw":
            return structure_size(spec) + basis_work_size(spec)
        if self.size == "ng":
            return gram_size(spec.nq)
        if self.size == "nr":
            return spec.nt * 3
        if self.size == "na":
            return spec.nt * (2 + spec.nq)
        if self.size == "nx":
            return spec.nt * (4 + spec.nq)
        if self.size == "nm":
            return math.comb(spec.nt, spec.nt - spec.nq)
        if self.size == "nd":
            return math.comb(spec.nt, spec.nt - spec.nq - 1)
        return sizes[self.size] if self.size in sizes else int(self.size)

    @property
    def scalar(self) -> bool:
        return self.size == "1"


# Sizes only a built law knows (its parameter-only values, modeling.hoist): modeling.controller registers them, so
# that this table stays below it
_DERIVED_SIZES: dict[str, Callable[[RobotSpec], int]] = {}


def register_size(key: str, size: Callable[[RobotSpec], int]) -> None:
    _DERIVED_SIZES[key] = size


def structure_size(spec: RobotSpec) -> int:
    """Length of the structure kernel's output: A (nq x nt, column by column) and, where the distribution goes in
    a null-space basis (nq > nt - nq: platforms), that basis N (nt x (nt - nq)), A's rank measure and, under
    gravity, A^+ g (the safe tension's terms: controller.safe_basis); without a basis (an arm's distribution by
    cables, or controller.tension_distribution = "paper_only") A alone and, under gravity, the gravity force g at q
    (nq: the safe tension's too, controller.structure_vector)."""
    m, n = spec.nq, spec.nt
    if not has_basis(spec):
        return m * n + (m if spec.has_gravity else 0)
    return m * n + n * (n - m) + 1 + (n if spec.has_gravity else 0)


def has_basis(spec: RobotSpec) -> bool:
    """The structure holds a null-space basis: a platform's distribution with the search (nq > nt - nq; an arm's
    goes by cables, a build without the search has none)."""
    return spec.controller.null_space_search and not by_cables(spec.nq, spec.nt)


def basis_work_size(spec: RobotSpec) -> int:
    """Entries of the state's structure array after the structure, where the C API makes a platform's basis a column
    at a time: W (nq x nt; before it, A A^T summed cable by cable in its place), three residual diagonals (the first,
    then two in turn) and the factor whiten_step reads (nq (nq + 1) / 2); 0 without a basis."""
    return spec.nq * spec.nt + 3 * spec.nt + gram_size(spec.nq) if has_basis(spec) else 0


STRUCTURE = Port("structure", "ns", "", "internal: A at q and (a platform's, with the null-space search) its "
                 "null-space basis, rank measure and A^+ g, or (without a basis, under gravity) g at q, made by the "
                 "structure kernel (a platform's in C: the matrix kernel, then the basis helper) before the first "
                 "interval, "
                 "distribute, finish or safe kernel of a sample, which read it (the finish kernel, A alone: where the "
                 "structure holds a basis, the matrix kernel's if the structure kernel had no reason to run)")



# the distribution's round-off tolerance, relative to the tensions: the C API passes the one of its precision
DIST_TOL = Port("dist_tol", "1", "1", "relative round-off tolerance of the null-space distribution (the C API "
                "passes 1e-10 in double, 1e-5 in float)", default=1e-10)
STEP_INPUTS = (
    Port("q", "nq", "rad", "measured joint angles (relative), or a parallel robot's coordinates"),
    Port("dq", "nq", "rad/s", "measured joint velocities (coordinate rates)"),
    Port("qf", "nf", "rad/s", "flywheel velocity predicted for this sample", state="qf"),
    Port("Ef", "1", "J", "flywheel energy after the previous sample's guard (< 0: unknown)", state="Ef"),
    Port("l_prev", "nt", "m", "cable lengths at the previous sample", state="l_prev"),
    Port("U_prev", "1", "J", "potential energy at the previous sample", state="U_prev"),
    Port("T_hold", "nt", "N", "tension applied since the previous sample", state="T_hold"),
    Port("h_prev", "1", "s", "time since the previous sample (the refill's budget)", state="h_prev"),
    Port("ready", "1", "", "1: initialised (0: the sample is INVALID_INPUT)", state="ready", default=1.0),
    Port("h", "1", "s", "control period to the next sample (valid: 0 <= h <= h_max)"),
    Port("p", "np", "", "packed parameter vector"),
    DIST_TOL,
)

STEP_OUTPUTS = (
    Port("T", "nt", "N", "cable tensions for [t, t+h]"),
    Port("tau", "nq", "N.m", "joint torques A T (a parallel robot: generalised forces, N for positions)"),
    Port("gamma", "1", "1", "gamma used"),
    Port("gamma_min", "1", "1", "exact box interval, lower end (-1e30: unbounded; > gamma_max: empty)"),
    Port("gamma_max", "1", "1", "exact box interval, upper end (+1e30: unbounded)"),
    Port("gamma_paper", "2", "1", "the paper's eq. (34) interval [lo, hi] (a necessary condition only)"),
    Port("gamma_ball", "2", "1", "exact interval of the inscribed ball, eq. (27) [lo, hi]"),
    Port("E_aug", "1", "J", "augmented kinetic energy at the sample, after the energy guard"),
    Port("E_field", "1", "J", "V^T M V / 2 at the sample; must stay below Ebar"),
    Port("E_flywheel", "1", "J", "flywheel energy at the sample, after the energy guard"),
    Port("E_removed", "1", "J", "energy the guard took out of the flywheel at this sample (>= 0)"),
    Port("E_added", "1", "J", "energy the refill put into the flywheel at this sample (>= 0; 0 when energy_refill "
         "= 0)"),
    Port("status", "1", "", "status bits", flags=True),
    Port("T_a", "nt", "N", "the law's tensions are T_a + gamma T_b: T_a is the part without R (G, gravity, T0)"),
    Port("T_b", "nt", "N", "the law's tensions per unit gamma (the R part); T_a, T_b feed the diagnostics"),
    Port("qf_next", "nf", "rad/s", "flywheel velocity predicted for the next sample", state="qf"),
    Port("Ef_next", "1", "J", "flywheel energy booked for the next sample (< 0: none)", state="Ef"),
    Port("l_next", "nt", "m", "cable lengths at this sample", state="l_prev"),
    Port("U_next", "1", "J", "potential energy at this sample", state="U_prev"),
    Port("h_next", "1", "s", "this sample's step h where valid, else 0", state="h_prev"),
)

# Controller state, owned by the caller of the C API (one member per port, in this order).
_STATE = (
    Port("qf", "nf", "rad/s", "flywheel velocity"),
    Port("Ef", "1", "J", "flywheel energy booked at the previous sample; < 0: none (restart the books)"),
    Port("l_prev", "nt", "m", "cable lengths at the previous sample"),
    Port("U_prev", "1", "J", "potential energy of the robot in gravity at the previous sample (0 without gravity)"),
    Port("T_hold", "nt", "N", "last valid tension: held on bad samples, applied since the previous sample"),
    Port("h_prev", "1", "s", "time since the previous sample (its step h; 0 after init or an invalid h): the "
         "refill's budget is energy_refill x h_prev"),
    Port("ready", "1", "", "1 after an init that succeeded; 0 before (a zeroed state) or after a failed init: "
         "every step is then INVALID_INPUT and holds a safe tension"),
    # The parameter checks, cached: a step re-runs them only when the packed parameters differ from p_seen.
    Port("p_seen", "np", "", "internal: the packed parameters of the last init or step (the kernels read them "
         "here); p_ok belongs to them"),
    Port("p_ok", "2", "", "internal: checks of p_seen: [1 every parameter valid, 1 m_f and Ebar valid]"),
    Port("p_pre", "npre", "", "internal: the law's values of p_seen alone (the box's middle, the clip tolerances, "
         "the field's constants, ...), made with p_ok"),
    Port("p_box", "nb", "N", "internal: the box a safe tension stays in, from p_seen, made with p_ok: lo (T_min_i "
         "where in range, else 0), hi (T_max_i where in range and above lo_i, else lo_i), then 1 where every limit "
         "is valid"),
    # scratch, not state: written and read within one step, never read before it is written there
    Port("structure", "nsw", "", STRUCTURE.description + "; after it, where the basis helper makes a platform's "
         "basis a column at a time, W (A A^T before it), the residual diagonals and the factor of A A^T"),
    Port("tail", "ntail", "", "internal scratch: the law's values that its gamma-dependent part reads, written by "
         "the law on every sample and read by the finish kernel on the rare path"),
)
# scratch too: the law's next state (the finish kernel after it reads the state until the step is done), copied
# into the members above at the step's end; in the state rather than on the step's stack
NEXT_STATE = tuple(Port(f"next_{p.state}", p.size, p.unit, f"internal scratch: {p.description}, written by the law "
                        f"and copied into `{p.state}` at the step's end") for p in STEP_OUTPUTS if p.state)
STATE = _STATE + NEXT_STATE

# The step in kernels (Controller.kernels; the C API calls them as the sample requires). The law runs every
# sample. Adaptive mode keeps gamma_nominal wherever its line tension is inside the box; elsewhere the law needs
# the box interval: the paper's line asks the minimax kernel for it (with the minimax gamma), the whole null space
# asks the interval kernel (and, where that holds no gamma >= 0, the minimax kernel for the minimax gamma); the
# finish kernel then gives the law's gamma-dependent part with them (modeling.tail). A bad sample gets the safe
# tension; the box, paper's and ball intervals are computed on request. The parameter checks are the params
# kernel's: run when the parameters change, cached in the state (p_seen, p_ok) and read by the law. Together they
# give the outputs of the one-piece step.
DIAGNOSTIC_OUTPUTS = ("gamma_min", "gamma_max", "gamma_paper", "gamma_ball")
GAMMA_MM = Port("gamma_mm", "1", "1", "the minimax gamma, used where adaptive mode finds the box interval empty")
GAMMA_BOX = Port("gamma_box", "2", "1", "gamma's box interval [lo, hi] where the law asked for it: the paper's "
                 "line's (need_minimax: the minimax kernel) or over the whole null space (need_interval: the interval "
                 "kernel)")
NEED_MINIMAX = Port("need_minimax", "1", "", "1: adaptive mode with the paper's line, gamma_nominal's line tension "
                    "outside the box on a valid sample: compute the line's gamma_box and gamma_mm (the minimax kernel) "
                    "and run the finish kernel")
NEED_INTERVAL = Port("need_interval", "1", "", "1: adaptive mode over the whole null space, gamma_nominal's line "
                     "tension outside the box on a valid sample: compute gamma_box (the interval kernel; the "
                     "minimax gamma where it asks) and run the finish kernel")
NEED_DISTRIBUTION = Port("need_distribution", "1", "", "1: the whole null space is searched (tension_distribution "
                         "= 1) and the line's tension leaves the box on a valid sample (adaptive mode: with gamma in "
                         "the box interval): run the distribute kernel")
P_OK = Port("p_ok", "2", "", "the params kernel's checks of p", state="p_ok")
P_PRE = Port("p_pre", "npre", "", "the law's values of p alone, made when p changes (modeling.hoist)",
             state="p_pre")
# what the safe tension (and init's held tension) need of the checks: made by the params kernel with p_ok rather than
# by each kernel from p
P_BOX = Port("p_box", "nb", "N", "the params kernel's box of p: lo, hi, 1 where every limit is valid",
             state="p_box")
PARAMS_INPUTS = (Port("p", "np", "", "packed parameter vector"),)
PARAMS_OUTPUTS = (P_OK, P_PRE, P_BOX)


# Read from the step's tables when called, not at import: a port added to STEP_INPUTS or STEP_OUTPUTS reaches
# the kernels too.
def law_inputs() -> tuple[Port, ...]:
    return STEP_INPUTS + (P_OK, P_PRE)


def law_outputs() -> tuple[Port, ...]:
    return (tuple(p for p in STEP_OUTPUTS if p.name not in DIAGNOSTIC_OUTPUTS)
            + (NEED_MINIMAX, NEED_INTERVAL, NEED_DISTRIBUTION, TAIL))


# The finish kernel (modeling.tail): the law's gamma-dependent outputs once gamma_mm and gamma_box are known, from the
# law's inputs, its tail and A, instead of a second run of the law
TAIL = Port("tail", "ntail", "", "the law's values that its gamma-dependent part reads (the finish kernel's)")
MATRIX = Port("matrix", "nk", "", "A at q, column by column (the structure array's first nq nt entries, as the "
              "structure or the matrix kernel makes them)")
MATRIX_OUTPUTS = (Port("matrix", "nk", "", "A at q, column by column"),)


def finish_inputs() -> tuple[Port, ...]:
    return law_inputs() + (GAMMA_MM, GAMMA_BOX, Port("tail", "ntail", "", TAIL.description, state="tail"), MATRIX)


def finish_outputs(names) -> tuple[Port, ...]:
    """The law's outputs among `names` (the gamma-dependent ones, modeling.tail.split_tail), in the law's order."""
    return tuple(p for p in law_outputs() if p.name in names)


def diagnostics_outputs() -> tuple[Port, ...]:
    return tuple(p for p in STEP_OUTPUTS if p.name in DIAGNOSTIC_OUTPUTS)


MINIMAX_INPUTS = (
    Port("T_a", "nt", "N", "the law's T_a"),
    Port("T_b", "nt", "N", "the law's T_b"),
    Port("p", "np", "", "packed parameter vector"),
)
MINIMAX_OUTPUTS = (Port("gamma_mm", "1", "1", "the gamma >= 0 minimising the largest limit violation"),
                   Port("gamma_box", "2", "1", "the paper's line interval of gamma [lo, hi] (read where the law asked: "
                        "the paper's line; after the interval kernel, the null space's interval stands)"))
# The minimax gamma in three kernels, the C API running the first two (tension.minimax_line, tension.minimax_cable)
# over the cables
MINIMAX_END_INPUTS = MINIMAX_INPUTS + (Port("acc", "3", "1", "over every cable: the lines' crossing, the line's "
                                                 "interval [lo, hi] before its clamp"),)
STRUCTURE_IN = Port("structure", "ns", "", "the structure kernel's A and basis at q")
# A and the distribution's basis at q: once per sample, before the first interval, distribute or safe kernel
STRUCTURE_INPUTS = (Port("q", "nq", "rad", "measured joint angles"),)
STRUCTURE_OUTPUTS = (STRUCTURE,)
# a platform's structure in C: A (the matrix kernel), then the rest from it (the basis kernel, into the structure
# array after A)
BASIS_INPUTS = (Port("q", "nq", "rad", "measured joint angles"),
                Port("matrix", "nk", "", "A at q, column by column (the matrix kernel's: the structure array's first "
                     "nq nt entries)"),
                Port("gram", "ng", "", "A A^T's upper triangle row by row, summed one cable at a time (the gram "
                     "kernel's, modeling.tension.gram_step)"))
BASIS_OUTPUTS = (Port("terms", "ny", "", "the structure array after A and the basis: A's rank measure and, under "
                      "gravity, A^+ g (the safe tension's terms)"),
                 Port("factor", "ng", "", "L's entries below the diagonal row by row, then D^-1/2 (L D L^T = A A^T): "
                      "the whiten kernel makes W = D^-1/2 L^-1 A and P's diagonal from it a cable at a time (the "
                      "structure array's work, after the residual diagonals)"))
# gamma's box interval over the whole null space (modeling.distribution.gamma_interval), run where the law asks
INTERVAL_INPUTS = (
    STRUCTURE_IN,
    Port("T_a", "nt", "N", "the law's T_a"),
    Port("T_b", "nt", "N", "the law's T_b"),
    Port("p", "np", "", "packed parameter vector"),
    DIST_TOL,
)
# The interval from a basis in a loop (a platform's: the C API runs one support's code over a table of them):
# the cables' rows, then the support kernel (modeling.distribution.support_step) per support, then the end
INTERVAL_ROWS_OUTPUTS = (
    Port("rows", "nr", "", "per cable (contiguous): T_min - T_a, T_max - T_a, T_b"),
    Port("minors", "nm", "", "det N[S, :] of the basis N for every (nt - nq)-subset S of the cables"),
    Port("floor", "1", "N", "the round-off level below which a support's y counts as zero"),
)
# ... or from A's columns in a loop (a serial arm's: modeling.distribution.cable_support_step per support)
INTERVAL_CABLE_ROWS_OUTPUTS = (
    Port("rows", "na", "", "per cable (contiguous): T_min - T_a, T_max - T_a, A's column"),
    Port("Ab", "nq", "", "A T_b"),
)
INTERVAL_END_INPUTS = (Port("acc", "2", "1", "gamma's interval intersected over every support [lo, hi]"),)
INTERVAL_OUTPUTS = (GAMMA_BOX, Port("need_minimax", "1", "", "1: no gamma >= 0 in gamma_box: compute the minimax "
                                    "gamma (the minimax kernel) before the finish kernel runs"))
SAFE_INPUTS = (
    STRUCTURE_IN,
    Port("q", "nq", "rad", "measured joint angles"),
    Port("T_hold", "nt", "N", "last valid tension", state="T_hold"),
    Port("p", "np", "", "packed parameter vector"),
    Port("status_in", "1", "", "the law's status bits"),
    P_BOX,
)
SAFE_OUTPUTS = (
    Port("T", "nt", "N", "the safe tension of a bad sample"),
    Port("tau", "nq", "N.m", "joint torques A T"),
    Port("status", "1", "", "status bits, INVALID_INPUT added where A T is not finite", flags=True),
)
# The distribution over the whole null space (modeling.distribution), run where the law asks for it
DISTRIBUTE_INPUTS = (
    STRUCTURE_IN,
    Port("T_a", "nt", "N", "the law's T_a"),
    Port("T_b", "nt", "N", "the law's T_b"),
    Port("gamma", "1", "1", "the gamma the law used"),
    Port("p", "np", "", "packed parameter vector"),
    Port("status_in", "1", "", "the law's status bits"),
    DIST_TOL,
)
DISTRIBUTE_OUTPUTS = (
    Port("T", "nt", "N", "a tension in the box delivering the law's wrench (T_a + gamma T_b moved in null(A))"),
    Port("tau", "nq", "N.m", "joint torques A T"),
    Port("status", "1", "", "status bits: the law's, with LIMITS_VIOLATED (fixed mode) or TENSION_CLIPPED (adaptive) "
         "where the distribution failed to round-off", flags=True),
)
# The distribution's first coordinate in a loop (a basis of r >= 2 columns): the same distribution in three kernels,
# the C API running the middle one (modeling.distribution.first_support_step) over the supports
DISTRIBUTE_ROWS_OUTPUTS = (
    Port("rows", "nr", "", "per cable (contiguous): T_min - T, T_max - T, N[:, 0] (T = T_a + gamma T_b)"),
    Port("minors", "nd", "", "det N[S, 1:] of the basis N for every (nt - nq - 1)-subset S of the cables"),
    Port("bounds", "3", "", "reach (the width beyond which a support's strip cannot decide the first "
         "coordinate), floor (the round-off level below which a support's y counts as zero), the tensions' "
         "magnitude"),
)
DISTRIBUTE_MID_INPUTS = DISTRIBUTE_INPUTS + (
    Port("acc", "2", "1", "the first coordinate's interval intersected over every support [lo, hi]"),
    DISTRIBUTE_ROWS_OUTPUTS[-1])
# ... and its last coordinate in a loop over the cables (modeling.distribution.last_support_step) between a kernel
# that makes the coordinates before it and the end
DISTRIBUTE_MID_OUTPUTS = (
    Port("rows", "nr", "", "per cable (contiguous): T_min - T, T_max - T, N[:, r - 1] (T the tension after every "
         "coordinate but the last)"),
    Port("cur", "nt", "N", "the tension after every coordinate but the last"),
)
DISTRIBUTE_END_INPUTS = DISTRIBUTE_INPUTS + (
    DISTRIBUTE_ROWS_OUTPUTS[-1],
    Port("last", "2", "1", "the last coordinate's interval intersected over every cable [lo, hi]"),
    DISTRIBUTE_MID_OUTPUTS[-1])
# The distribution by cables in a loop (a serial arm's): the cables' rows, the support kernel
# (modeling.distribution.by_cables_step) over each free cable's supports and the choose kernel after them, the end
BOUNDS = Port("bounds", "3", "", "the tensions' magnitude, the round-off floor of a support's strip, the tolerance")
DISTRIBUTE_CABLE_ROWS_OUTPUTS = (
    Port("rows", "nx", "", "per cable (contiguous): T_min - T, T_max - T, 0, |A_i|_1, A's column A_i "
         "(T = T_a + gamma T_b)"),
    BOUNDS,
)
DISTRIBUTE_CABLE_END_INPUTS = DISTRIBUTE_INPUTS + (
    Port("rows", "nx", "", "the rows with every free cable fixed: 0, 0, its move d"), BOUNDS,
    Port("W", "nq", "N", "the free cables' wrench: sum of A_i d_i"))
DIAGNOSTICS_INPUTS = MINIMAX_INPUTS + (
    Port("status", "1", "", "the sample's status bits (a bad sample: empty intervals)"),
    Port("gamma_box", "2", "1", "the interval kernel's gamma_box at the sample (the whole null space's interval)"),
)

INIT_INPUTS = (
    Port("q", "nq", "rad", "joint angles at the start"),
    Port("dq", "nq", "rad/s", "joint velocities at the start"),
    Port("p", "np", "", "packed parameter vector"),
)

# the C API's init kernel: check_params has just cached the parameter checks in the state
INIT_KERNEL_INPUTS = INIT_INPUTS + (P_OK, P_BOX)

INIT_OUTPUTS = (
    Port("qf", "nf", "rad/s", "flywheel velocity", state="qf"),
    Port("Ef", "1", "J", "flywheel energy", state="Ef"),
    Port("l_prev", "nt", "m", "cable lengths at the start", state="l_prev"),
    Port("U_prev", "1", "J", "potential energy at the start", state="U_prev"),
    Port("T_hold", "nt", "N", "tension held until the first valid sample: the middle of the box", state="T_hold"),
    Port("h_prev", "1", "s", "no time has passed: 0", state="h_prev"),
    Port("ready", "1", "", "1 when the init succeeded (no INVALID_INPUT), else 0", state="ready"),
    Port("status", "1", "", "status bits", flags=True),
    Port("E_aug", "1", "J", "augmented kinetic energy at the start"),
)


# The plant (modeling.plant; the plant FMU; the verification bench's C plant): per communication step the
# tensions are held, the state advances, and these are read.
PLANT_INPUTS = (
    Port("T", "nt", "N", "tension held over the step"),
)

PLANT_OUTPUTS = (
    Port("q", "nq", "rad", "joint angle (relative)"),
    Port("dq", "nq", "rad/s", "joint velocity"),
    Port("x", "1", "m", "task point position, x (an arm's tip, a platform's reference point)"),
    Port("y", "1", "m", "task point position, y"),
    Port("z", "1", "m", "task point position, z", space=3),
    Port("E_robot", "1", "J", "kinetic energy of the robot"),
    Port("E_wall", "1", "J", "potential energy stored in the wall"),
)


def plant_outputs(spec: RobotSpec) -> tuple[Port, ...]:
    """The plant's output ports of this robot: z only in a 3-D space."""
    return tuple(p for p in PLANT_OUTPUTS if p.space <= spec.space)


# The compliant wall: the plant's wall parameter vector, in this order (modeling.plant.wall_vector).
WALL = (
    Port("wall_enabled", "1", "", "compliant wall on"),
    Port("wall_nx", "1", "1", "wall normal, x (into free space; normalised inside)"),
    Port("wall_ny", "1", "1", "wall normal, y"),
    Port("wall_nz", "1", "1", "wall normal, z (a spatial robot's only: a planar robot's wall is a line in x-y)",
         space=3),
    Port("wall_offset", "1", "m", "wall boundary n.x = offset (a line, or a plane in 3-D), n the unit normal"),
    Port("wall_k", "1", "N/m", "wall stiffness k_e", fmu="k_e"),
    Port("wall_d", "1", "N.s/m", "wall damping d_e", fmu="d_e"),
)


def wall_ports(spec: RobotSpec) -> tuple[Port, ...]:
    """The wall parameters this robot's plant FMU exposes (wall_nz only in a 3-D space; the wall vector always
    holds every entry of WALL, a planar plant ignores wall_nz)."""
    return tuple(p for p in WALL if p.space <= spec.space)


def element_unit(spec: RobotSpec, port: Port, i: int) -> str:
    """The unit of entry i of a port: a port of joint size follows the robot's coordinates (a platform's
    positions are in m, its forces in N; its angles in rad, its torques in N.m)."""
    if port.size != "nq" or not spec.parallel:
        return port.unit
    linear = coordinates(spec)[i][1] == "m"
    return {"rad": "m", "rad/s": "m/s", "N.m": "N"}.get(port.unit, port.unit) if linear else port.unit


def fmu_name(port: Port) -> str:
    return port.fmu or port.name


def names(ports: tuple[Port, ...]) -> list[str]:
    return [p.name for p in ports]


def output_ports() -> tuple[Port, ...]:
    """The members of the C output struct: step outputs that are not state."""
    return tuple(p for p in STEP_OUTPUTS if not p.state)


def index(ports: tuple[Port, ...], name: str) -> int:
    for i, p in enumerate(ports):
        if p.name == name:
            return i
    raise KeyError(f"no port {name!r}; ports: {', '.join(names(ports))}")


def output_variables(spec: RobotSpec) -> tuple[Variable, ...]:
    """One scalar per entry of every output port of modeling.interface (the FMU's outputs, in the port
    table's order): arrays as T1..Tn, tau1..taum; intervals as <name>_lo, <name>_hi."""
    out: list[Variable] = []
    for port in output_ports():
        width = port.dim(spec)
        if port.flags:
            out.append(Variable(port.name, 1, "", status_description(), integer=True, member=port.name))
        elif width == 1:
            out.append(Variable(port.name, 1, port.unit, port.description, member=port.name))
        elif port.size == "2":
            for end, label in ((0, "lo"), (1, "hi")):
                out.append(Variable(f"{port.name}_{label}", 1, port.unit, f"{port.description}, {label} end",
                                    member=f"{port.name}[{end}]"))
        else:
            element = {"nt": "cable", "nq": "joint", "nf": "flywheel axis"}[port.size]
            out += [Variable(f"{port.name}{i + 1}", 1, element_unit(spec, port, i),
                             f"{port.description}, {element} {i + 1}",
                             member=f"{port.name}[{i}]") for i in range(width)]
    return tuple(out)
