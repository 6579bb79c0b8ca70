"""Index constants shared by host code and kernels (plain ints, usable with ti.static)."""

# Number of balls: index 0 is the cue ball, 1..9 the object balls.
NB = 10
NPAIRS = NB * (NB - 1) // 2

# Motion states (the same codes as pooltool).
STATIONARY = 0
SPINNING = 1
SLIDING = 2
ROLLING = 3
POCKETED = 4

# Parameter vector layout.
P_R, P_M, P_G, P_US, P_UR, P_USP, P_EB, P_EC, P_FC = range(9)
P_CUE_M, P_END_M, P_SQUIRT, P_TA, P_TB, P_TC = range(9, 15)
P_BB_MODEL, P_CU_MODEL, P_OMEGA_RATIO, P_CU_DET, P_MAX_EVENTS = range(15, 20)
# Cushion contact geometry (params.CUSHION_GEOMETRIES): P_CU_DET is the horizontal distance from
# a nose edge (rail line or jaw circle) to the ball centre at contact, P_CU_DZ = h - R the height
# of the nose above the centre, P_CU_JAW_C 1.0 where a jaw's normal starts at the jaw's centre.
P_CU_DZ, P_CU_JAW_C = 20, 21
P_SIZE = 24

# The kernel's environment vector ``env``: the parameters above (so prm[P_*] indexing holds),
# then the number of cushion noses and of jaws, then the table: noses (x1, y1, x2, y2), jaws
# (x, y, r), the N_POCKETS pockets (x, y, r), the noses' cloth sides (Table.nose_sides). One
# array, not several: each ndarray argument costs about 11-27 us a launch, which is most of a
# small batch's time (docs/physics.md).
E_NLIN, E_NJAW, E_TABLE = P_SIZE, P_SIZE + 1, P_SIZE + 2
N_POCKETS = 6
# A shot's input row (I_*, in ``pt`` below) [I_SIZE]: ball centres (x0, y0, x1, ...), on-table
# flags (1.0 / 0.0), the action (V0, phi, theta, a, b).
I_XY, I_ON, I_ACT, I_SIZE = 0, 2 * NB, 3 * NB, 3 * NB + 5
# Output columns: F_* [F_SIZE] floats (the time each ball dropped, then these two), and S_*
# [S_SIZE] i32 (events, first hit, truncated, ball-ball count, then the trace count).
F_TOTAL, F_FIRST_HIT, F_SIZE = NB, NB + 1, NB + 2
S_TRACED, S_SIZE = 4, 5
# What the kernel gets, packed into few arrays (each ndarray argument costs a launch time):
# bs [N, NB, BS_SIZE] per-ball floats: the state x, y, vx, vy, wx, wy, wz (0-6; 7 unused), then
#   the cached transition time (BS_T) and environment event time (BS_ENV);
# bi [N, BI_ROWS, BI_SIZE] i32: per ball the motion state, rescan flag, environment kind and id
#   (0-3), then the outputs state, pocket, cushion hits, hits after contact (BI_OUT + 0-3); row
#   NB holds the shot's counters, the output columns S_* above;
# pt [N, PT_SIZE] per-shot floats: the pair contact times (0 .. NPAIRS-1), the output columns
#   F_* (from PT_OUT), then the input row I_* (from PT_IN).
# Unused columns and rows pad each shot's block to whole 64-byte cache lines (in f64): threads
# working on neighbouring shots then never write to one line (false sharing).
BS_T, BS_ENV, BS_SIZE = 8, 9, 12
BI_OUT, BI_SIZE, BI_ROWS = 4, 8, NB + 2
PT_OUT = NPAIRS
PT_IN = NPAIRS + F_SIZE
PT_SIZE = 96
CACHE_LINE = 64
assert PT_IN + I_SIZE <= PT_SIZE and S_SIZE <= BI_SIZE
assert (NB * BS_SIZE * 8) % CACHE_LINE == 0 and (PT_SIZE * 8) % CACHE_LINE == 0
assert (BI_ROWS * BI_SIZE * 4) % CACHE_LINE == 0

# Event kinds (trace and bookkeeping).
EV_NONE = 0
EV_TRANSITION = 1  # sliding->rolling, rolling->spinning/stationary, spinning->stationary
EV_BALL_BALL = 2
EV_LINEAR_CUSHION = 3
EV_JAW = 4
EV_POCKET = 5
EV_STRIKE = 6

# Kinds of "environment" targets found by the per-ball scan.
ENV_LINEAR = 0
ENV_JAW = 1
ENV_POCKET = 2

# Per-ball state vector in the trace: x, y, vx, vy, wx, wy, wz, state.
TRACE_WIDTH = 8

INF = 1.0e30

# Slowest rebound off a cushion, and slowest parting of two balls (m/s); see resolve.cushion and
# resolve.ball_ball. Adds at most m v^2 / 2 = 2e-6 J per impact.
V_REBOUND_MIN = 5.0e-3
# Touching bodies approaching slower than this (m/s) are not collided again at once (rounding
# noise of a contact just resolved; every impact parts at >= V_REBOUND_MIN).
V_APPROACH_MIN = 1.0e-12
# Speeds below EPS_V (m/s) and spins below EPS_W (rad/s) count as zero; root brackets stop at
# a relative width of ROOT_RTOL. All scale with the float precision (set_precision).
EPS_V = 1.0e-10
EPS_W = 1.0e-8
ROOT_RTOL = 1.0e-13


def set_precision(fp: str) -> None:
    """Tolerances for f64 or f32 kernels; called by runtime.init before any kernel compiles
    (Taichi reads these module globals when it compiles a kernel)."""
    global V_APPROACH_MIN, EPS_V, EPS_W, ROOT_RTOL
    if fp == "f32":
        V_APPROACH_MIN, EPS_V, EPS_W, ROOT_RTOL = 1.0e-4, 1.0e-5, 1.0e-3, 2.0e-6
    else:
        V_APPROACH_MIN, EPS_V, EPS_W, ROOT_RTOL = 1.0e-12, 1.0e-10, 1.0e-8, 1.0e-13
