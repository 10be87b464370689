"""The plant's step compiled with numba: :meth:`plant.assembly.Plant.step` over flat arrays.

:class:`plant.fast.FastPlant` keeps the plant's state in two arrays (floats ``sf``, ints ``si``;
slots named by the ``F_*`` / ``I_*`` constants below) and its constants in ``cf`` (``C_*``),
the constraint rows in ``rows`` (gear, element, 4), the lock modes of every (gear, mask) in
``modes`` (see :func:`mode_table`) and an engine map, if any, in ``emap``. :func:`step` is
``Plant.step`` and its ``_substep``, ``Accumulator.step`` and the helpers they call, statement
by statement in the same order: same operations on IEEE doubles, no fast-math, so the results
are the reference's to the bit (``tests/test_fast_plant.py`` checks it on closed-loop runs).
A change to the physics in ``plant/assembly.py`` (or the modules it calls) must be made here
too; that test fails until it is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

# BWR nitrogen (plant.accumulator's constants, same values and products).
from plant.accumulator import (
    _A,
    _A0,
    _A_ALPHA,
    _ATM,
    _B0_R,
    _B_R,
    _C,
    _C0,
    _FIFTH_A_ALPHA,
    _GAMMA,
    _HALF_A,
    _LATM_J,
    _NEG_A0,
    _NEG_THREE_C0,
    _R_LATM,
    _THREE_C,
    CV0_J,
)

# ---- float state slots (sf)
F_WS, F_WR, F_WPM, F_WW = 0, 1, 2, 3
F_PCL = 4  # 3
F_KCAP = 7  # 3
F_X, F_BRAKE, F_GOV_I, F_SHIFT_TIMER, F_TIME, F_GRADE = 10, 11, 12, 13, 14, 15
F_SC_GRADE, F_SIN_A, F_COS_A = 16, 17, 18
F_DIR = 19  # 6
F_SLIP0 = 25  # 6 (scratch)
F_TEL = 31  # 6
F_TE, F_FUEL_RATE, F_T_ST, F_T_AUX = 37, 38, 39, 40
F_P_DEMAND, F_P_AUX_ENGINE, F_P_FROM_STORE, F_P_RECHARGE = 41, 42, 43, 44
F_T_PM, F_Q_PM, F_T_DL, F_Q_IN, F_P_IN, F_ROAD_FORCE = 45, 46, 47, 48, 49, 50
F_FUEL_G, F_STARTER_J, F_ENG_WORK_J, F_PM_LOSS_J = 51, 52, 53, 54
F_CL_LOSS = 55  # 3
F_DL_LOSS_J, F_BRAKE_LOSS_J, F_ROLL_LOSS_J, F_AERO_J, F_GRADE_J, F_AUX_J = 58, 59, 60, 61, 62, 63
F_AUX_STORE_J, F_AUX_STORE0, F_AUX_STORE_LOSS_J, F_RESTART_FUEL_G = 64, 65, 66, 67
F_MESH_J, F_SPIN_J, F_DRAG_J, F_LINE_J, F_BOOST_J, F_DP_LINE, F_P_BOOST = 68, 69, 70, 71, 72, 73, 74
F_RELIEF_J, F_CHARGE_J, F_DISCHARGE_J, F_KE_GROSS_J = 75, 76, 77, 78
F_HEAT0, F_KE0, F_STORED0 = 79, 80, 81
F_LAG_DT = 82
F_LAG = 83  # 4
# accumulator state
F_A_VOL, F_A_TEMP, F_A_P, F_A_RATE, F_A_U_MOL = 87, 88, 89, 90, 91
F_A_HEAT, F_A_WORK, F_A_RELIEF, F_A_DECAY_H, F_A_DECAY, F_A_WALL = 92, 93, 94, 95, 96, 97
N_F = 98

# Plant attribute -> float slot (lists and tuples take consecutive slots).
FLOAT_ATTRS: tuple[tuple[str, int, int], ...] = (
    ("_ws", F_WS, 0),
    ("_wr", F_WR, 0),
    ("_wpm", F_WPM, 0),
    ("_ww", F_WW, 0),
    ("_pcl", F_PCL, 3),
    ("_kcap", F_KCAP, 3),
    ("_x", F_X, 0),
    ("_brake", F_BRAKE, 0),
    ("_gov_i", F_GOV_I, 0),
    ("_shift_timer", F_SHIFT_TIMER, 0),
    ("_time", F_TIME, 0),
    ("_grade", F_GRADE, 0),
    ("_sc_grade", F_SC_GRADE, 0),
    ("_sin_a", F_SIN_A, 0),
    ("_cos_a", F_COS_A, 0),
    ("_dir", F_DIR, 6),
    ("_slip0", F_SLIP0, 6),
    ("_t_elem", F_TEL, 6),
    ("_te", F_TE, 0),
    ("_fuel_rate", F_FUEL_RATE, 0),
    ("_t_st", F_T_ST, 0),
    ("_t_aux", F_T_AUX, 0),
    ("_p_demand", F_P_DEMAND, 0),
    ("_p_aux_engine", F_P_AUX_ENGINE, 0),
    ("_p_from_store", F_P_FROM_STORE, 0),
    ("_p_recharge", F_P_RECHARGE, 0),
    ("_t_pm", F_T_PM, 0),
    ("_q_pm", F_Q_PM, 0),
    ("_t_dl", F_T_DL, 0),
    ("_q_in", F_Q_IN, 0),
    ("_p_in", F_P_IN, 0),
    ("_road_force", F_ROAD_FORCE, 0),
    ("_fuel_g", F_FUEL_G, 0),
    ("_starter_j", F_STARTER_J, 0),
    ("_eng_work_j", F_ENG_WORK_J, 0),
    ("_pm_loss_j", F_PM_LOSS_J, 0),
    ("_cl_loss", F_CL_LOSS, 3),
    ("_dl_loss_j", F_DL_LOSS_J, 0),
    ("_brake_loss_j", F_BRAKE_LOSS_J, 0),
    ("_roll_loss_j", F_ROLL_LOSS_J, 0),
    ("_aero_j", F_AERO_J, 0),
    ("_grade_j", F_GRADE_J, 0),
    ("_aux_j", F_AUX_J, 0),
    ("_aux_store_j", F_AUX_STORE_J, 0),
    ("_aux_store0", F_AUX_STORE0, 0),
    ("_aux_store_loss_j", F_AUX_STORE_LOSS_J, 0),
    ("_restart_fuel_g", F_RESTART_FUEL_G, 0),
    ("_mesh_j", F_MESH_J, 0),
    ("_spin_j", F_SPIN_J, 0),
    ("_drag_j", F_DRAG_J, 0),
    ("_line_j", F_LINE_J, 0),
    ("_boost_j", F_BOOST_J, 0),
    ("_dp_line", F_DP_LINE, 0),
    ("_p_boost", F_P_BOOST, 0),
    ("_relief_j", F_RELIEF_J, 0),
    ("_charge_j", F_CHARGE_J, 0),
    ("_discharge_j", F_DISCHARGE_J, 0),
    ("_ke_gross_j", F_KE_GROSS_J, 0),
    ("_heat0", F_HEAT0, 0),
    ("_ke0", F_KE0, 0),
    ("_stored0", F_STORED0, 0),
    ("_lag_dt", F_LAG_DT, 0),
    ("_lag", F_LAG, 4),
)
# Accumulator attribute -> float slot.
ACC_ATTRS: tuple[tuple[str, int], ...] = (
    ("volume_m3", F_A_VOL),
    ("temperature_k", F_A_TEMP),
    ("pressure_pa", F_A_P),
    ("_rate", F_A_RATE),
    ("_u_mol", F_A_U_MOL),
    ("heat_loss_j", F_A_HEAT),
    ("work_in_j", F_A_WORK),
    ("relief_flow_m3ps", F_A_RELIEF),
    ("_decay_h", F_A_DECAY_H),
    ("_decay", F_A_DECAY),
    ("wall_k", F_A_WALL),
)

# ---- int state slots (si)
I_GEAR, I_MASK, I_RUNNING = 0, 1, 2
I_LOCK_EV = 3  # 3
N_I = 6

# ---- constants (cf)
C_N_GEARS, C_SHIFT_TIME, C_SUBSTEPS, C_R, C_MG, C_CRR, C_K_AERO = 0, 1, 2, 3, 4, 5, 6
C_LOSS_DRIVE, C_LOSS_OVERRUN, C_BRAKE_MAX, C_BRAKE_SLEW = 7, 8, 9, 10
C_CL_CAP = 11  # 3
C_CL_RATIO = 14  # 3
C_CL_PMAX = 17  # 3
C_CL_TAU = 20  # 3
C_P_RES, C_GOV_I_MAX = 23, 24
C_M00, C_M01X2, C_M11, C_M22, C_M33 = 25, 26, 27, 28, 29
C_RATIO = 30  # n_gears + 1, at most 16
C_K_S, C_K_R, C_A_S, C_A_R = 46, 47, 48, 49
C_M_FLAT = 50  # 16
# engine common
C_E_IDLE, C_E_FIRING, C_E_STALL, C_E_GOV_GAIN, C_E_GOV_IGAIN = 66, 67, 68, 69, 70
C_E_ST_TORQUE, C_E_ST_FULL, C_E_ST_CUTOFF, C_E_LHV, C_E_BREAKAWAY = 71, 72, 73, 74, 75
# engine model: 0 parametric, 1 map
C_E_KIND = 76
C_PE_W_IDLE, C_PE_W_LO, C_PE_W_HI, C_PE_W_RATED, C_PE_W_MAX = 77, 78, 79, 80, 81
C_PE_T_PEAK, C_PE_T_IDLE, C_PE_T_RATED, C_PE_F0, C_PE_F1 = 82, 83, 84, 85, 86
C_PE_K_FUEL, C_PE_W_PEAK, C_PE_LOW_LOSS, C_PE_H_LEN, C_PE_P_HI, C_PE_DP_R = 87, 88, 89, 90, 91, 92
C_ME_C_W0, C_ME_C_DW, C_ME_C_N, C_ME_W0, C_ME_DW = 93, 94, 95, 96, 97
C_ME_NW, C_ME_T0, C_ME_DT, C_ME_NT = 98, 99, 100, 101
# pump/motor
C_PM_D, C_PM_K_SLIP, C_PM_K_COMP, C_PM_K_VISC, C_PM_K_COUL, C_PM_K_HYDRO = (
    102,
    103,
    104,
    105,
    106,
    107,
)
C_PM_W_MAX, C_PM_TAU = 108, 109
# auxiliaries
C_AX_ED, C_AX_BUS, C_AX_CAP, C_AX_ETA_CH, C_AX_ETA_DIS, C_AX_RECH, C_AX_ETA_ST = (
    110,
    111,
    112,
    113,
    114,
    115,
    116,
)
# losses
C_L_RESTART, C_L_MESH_DRIVING, C_L_MESH_DRIVEN, C_L_BETA = 117, 118, 119, 120
C_L_GB_SPIN, C_L_FD_SPIN, C_L_FD_RATIO, C_L_DRAG, C_L_LINE_K, C_L_BOOST = (
    121,
    122,
    123,
    124,
    125,
    126,
)
C_L_SPIN_ON, C_L_DRAG_OR_MESH = 127, 128
# accumulator constants
C_A_MOLES, C_A_U_REF, C_A_P_RELIEF, C_A_EMPTY, C_A_TAU = 129, 130, 131, 132, 133
C_RELEASED_FRACTION, C_X_ISOLATION = 134, 135
N_C = 136

# ---- mode table rows: modes[gear * 64 + mask, :]
M_A = 0  # 16
M_P = 16  # 16
M_L = 32  # 6 x 4 locked-element rows
M_LOCKED = 56  # 6 element indices (as floats)
M_N_LOCKED = 62
M_VALID = 63
N_M = 64

_INF = math.inf
C0, C1, C2, GROUND, ENGINE, PM_FRICTION = 0, 1, 2, 3, 4, 5

# The Measurements fields in their order (what step returns).
MeasurementValues = tuple[Any, ...]


@njit(cache=True)
def _ecurve(cf: np.ndarray, em: np.ndarray, base: int, w: float) -> float:
    x = (w - cf[C_ME_C_W0]) / cf[C_ME_C_DW]
    if x <= 0.0:
        return em[base]
    n = int(cf[C_ME_C_N]) - 1
    if x >= n:
        return em[base + n]
    i = int(x)
    f = x - i
    return em[base + i] + f * (em[base + i + 1] - em[base + i])


@njit(cache=True)
def _wot(cf: np.ndarray, em: np.ndarray, w: float) -> float:
    if cf[C_E_KIND] != 0.0:
        return _ecurve(cf, em, 0, w)
    if w <= cf[C_PE_W_IDLE]:
        return cf[C_PE_T_IDLE]
    if w < cf[C_PE_W_LO]:
        return cf[C_PE_T_IDLE] + (cf[C_PE_T_PEAK] - cf[C_PE_T_IDLE]) * (w - cf[C_PE_W_IDLE]) / (
            cf[C_PE_W_LO] - cf[C_PE_W_IDLE]
        )
    if w <= cf[C_PE_W_HI]:
        return cf[C_PE_T_PEAK]
    if w < cf[C_PE_W_RATED]:
        s = (w - cf[C_PE_W_HI]) / cf[C_PE_H_LEN]
        return (cf[C_PE_P_HI] + cf[C_PE_DP_R] * (2.0 * s - s * s)) / w
    if w < cf[C_PE_W_MAX]:
        return cf[C_PE_T_RATED] * (cf[C_PE_W_MAX] - w) / (cf[C_PE_W_MAX] - cf[C_PE_W_RATED])
    return 0.0


@njit(cache=True)
def _drag(cf: np.ndarray, em: np.ndarray, w: float) -> float:
    if cf[C_E_KIND] != 0.0:
        d = _ecurve(cf, em, int(cf[C_ME_C_N]), abs(w))
        return d if d < 0.0 else 0.0
    return -(cf[C_PE_F0] + cf[C_PE_F1] * abs(w))


@njit(cache=True)
def _emap(cf: np.ndarray, em: np.ndarray, w: float, t: float) -> float:
    x = (w - cf[C_ME_W0]) / cf[C_ME_DW]
    nw = int(cf[C_ME_NW])
    if x <= 0.0:
        i, fx = 0, 0.0
    elif x >= nw - 1:
        i, fx = nw - 2, 1.0
    else:
        i = int(x)
        fx = x - i
    y = (t - cf[C_ME_T0]) / cf[C_ME_DT]
    nt = int(cf[C_ME_NT])
    j = nt - 2 if y >= nt - 1 else (int(y) if y > 0.0 else 0)
    fy = y - j
    row = 2 * int(cf[C_ME_C_N]) + i * nt
    a = em[row + j] + fy * (em[row + j + 1] - em[row + j])
    b = em[row + nt + j] + fy * (em[row + nt + j + 1] - em[row + nt + j])
    return a + fx * (b - a)


@njit(cache=True)
def _fuel_rate(cf: np.ndarray, em: np.ndarray, w: float, t: float) -> float:
    if cf[C_E_KIND] != 0.0:
        if w <= 0.0:
            return 0.0
        td = _drag(cf, em, w)
        if t <= td:
            return 0.0
        t0 = cf[C_ME_T0]
        if t < t0:
            return _emap(cf, em, w, t0) * (t - td) / (t0 - td)
        v = _emap(cf, em, w, t)
        return v if v > 0.0 else 0.0
    ti = t + (cf[C_PE_F0] + cf[C_PE_F1] * w)
    if ti <= 0.0 or w <= 0.0:
        return 0.0
    if w < cf[C_PE_W_PEAK]:
        d = 1.0 - w / cf[C_PE_W_PEAK]
        f = 1.0 - cf[C_PE_LOW_LOSS] * d * d
        return ti * w * cf[C_PE_K_FUEL] / (f if f > 0.3 else 0.3)
    return ti * w * cf[C_PE_K_FUEL]


@njit(cache=True)
def _kinetic(cf: np.ndarray, q0: float, q1: float, q2: float, q3: float) -> float:
    """ModeTable.kinetic_energy: 1/2 q^T M q, same loop order."""
    e = 0.0
    m = C_M_FLAT
    e += q0 * (cf[m] * q0 + cf[m + 1] * q1 + cf[m + 2] * q2 + cf[m + 3] * q3)
    e += q1 * (cf[m + 4] * q0 + cf[m + 5] * q1 + cf[m + 6] * q2 + cf[m + 7] * q3)
    e += q2 * (cf[m + 8] * q0 + cf[m + 9] * q1 + cf[m + 10] * q2 + cf[m + 11] * q3)
    e += q3 * (cf[m + 12] * q0 + cf[m + 13] * q1 + cf[m + 14] * q2 + cf[m + 15] * q3)
    return 0.5 * e


@njit(cache=True)
def _acc_step(sf: np.ndarray, cf: np.ndarray, q_in_m3ps: float, h: float, p: float) -> None:
    """Accumulator.step with ``p_hold`` given."""
    p_start = sf[F_A_P]
    n = cf[C_A_MOLES]
    v_old = sf[F_A_VOL]
    t = sf[F_A_TEMP]
    q = q_in_m3ps
    v_new = v_old - q * h
    empty = cf[C_A_EMPTY]
    if v_new > empty:
        v_new = empty
        q = (v_old - v_new) / h
    sf[F_A_RELIEF] = 0.0
    u_old = sf[F_A_U_MOL]
    p_relief = cf[C_A_P_RELIEF]
    wall = sf[F_A_WALL]
    t1 = t2 = lin_j = k2 = p_new = 0.0
    for attempt in range(2):
        rho = n / (v_new * 1000.0)
        r2 = rho * rho
        s = _GAMMA * r2
        e = math.exp(-s)
        g = 1.0 - (1.0 + 0.5 * s) * e
        lin = _NEG_A0 * rho - _HALF_A * r2 + _FIFTH_A_ALPHA * r2 * r2 * rho
        k2 = (_NEG_THREE_C0 * rho + _THREE_C * g / _GAMMA) * _LATM_J
        lin_j = lin * _LATM_J
        w_in = p * q * h
        u_target = u_old + w_in / n
        it2 = 1.0 / (t * t)
        u_t = CV0_J * t + lin_j + k2 * it2
        cv = CV0_J - 2.0 * k2 * it2 / t
        t1 = t + (u_target - u_t) / cv
        it2 = 1.0 / (t1 * t1)
        t1 += (u_target - (CV0_J * t1 + lin_j + k2 * it2)) / (CV0_J - 2.0 * k2 * it2 / t1)
        if h != sf[F_A_DECAY_H]:
            sf[F_A_DECAY_H] = h
            sf[F_A_DECAY] = math.exp(-h / cf[C_A_TAU])
        t2 = wall + (t1 - wall) * sf[F_A_DECAY]
        r3 = r2 * rho
        it2b = 1.0 / (t2 * t2)
        p_new = (
            _R_LATM * t2 * rho
            + (_B0_R * t2 - _A0 - _C0 * it2b) * r2
            + (_B_R * t2 - _A) * r3
            + _A_ALPHA * r3 * r3
            + _C * r3 * it2b * (1.0 + s) * e
        ) * _ATM
        if p_new <= p_relief or q <= 0.0 or attempt == 1:
            break
        frac = (p_relief - p_start) / (p_new - p_start) if p_start < p_relief else 0.0
        frac = max(0.0, min(1.0, frac))
        q_adm = q * frac
        sf[F_A_RELIEF] = q - q_adm
        q = q_adm
        v_new = v_old - q * h
    t1_inv = 1.0 / (t1 * t1)
    t2_inv = 1.0 / (t2 * t2)
    sf[F_A_HEAT] += n * (CV0_J * (t1 - t2) + k2 * (t1_inv - t2_inv))
    sf[F_A_WORK] += p * q * h
    sf[F_A_VOL] = v_new
    sf[F_A_TEMP] = t2
    sf[F_A_P] = p_new
    sf[F_A_RATE] = (p_new - p_start) / h
    sf[F_A_U_MOL] = CV0_J * t2 + lin_j + k2 * t2_inv


@njit(cache=True)
def _substep(
    sf: np.ndarray,
    si: np.ndarray,
    cf: np.ndarray,
    rows: np.ndarray,
    modes: np.ndarray,
    em: np.ndarray,
    h: float,
    throttle: float,
    starter_on: bool,
    sin_a: float,
    cos_a: float,
) -> None:
    ws = sf[F_WS]
    wr = sf[F_WR]
    wpm = sf[F_WPM]
    ww = sf[F_WW]
    gear = si[I_GEAR]
    running = si[I_RUNNING] != 0
    idle = cf[C_E_IDLE]
    # ---- engine, starter
    if running:
        # brake_torque_nm
        t_wot = _wot(cf, em, ws)
        gov = cf[C_E_GOV_GAIN] * (idle - ws) + sf[F_GOV_I]
        demand = throttle * t_wot if throttle > 0.0 else gov
        if gov > demand:
            demand = gov
        if demand > t_wot:
            demand = t_wot
        drag = _drag(cf, em, ws)
        te = demand if demand > drag else drag
        fuel = _fuel_rate(cf, em, ws, te)
    else:
        te = 0.0
        fuel = 0.0
    t_st = 0.0
    if starter_on:
        if ws <= cf[C_E_ST_FULL]:
            t_st = cf[C_E_ST_TORQUE]
        elif ws >= cf[C_E_ST_CUTOFF]:
            t_st = 0.0
        else:
            t_st = (
                cf[C_E_ST_TORQUE] * (cf[C_E_ST_CUTOFF] - ws) / (cf[C_E_ST_CUTOFF] - cf[C_E_ST_FULL])
            )
    # ---- pump/motor
    p_acc = sf[F_A_P] + 0.5 * h * sf[F_A_RATE]
    p_res = cf[C_P_RES]
    dp = p_acc - p_res
    x = sf[F_X]
    d_rad = cf[C_PM_D]
    k_slip = cf[C_PM_K_SLIP]
    k_comp = cf[C_PM_K_COMP]
    awpm = wpm if wpm >= 0.0 else -wpm
    x_iso = cf[C_X_ISOLATION]
    pressurised = x >= x_iso or x <= -x_iso
    q_pm = 0.0
    ax = 0.0
    if pressurised:
        ax = x if x >= 0.0 else -x
        q_pm = x * d_rad * wpm + k_slip * dp + (k_comp * dp * awpm * (1.0 + ax) * 0.5)
        pressurised = not (q_pm > 0.0 and sf[F_A_VOL] + q_pm * h > cf[C_A_EMPTY])
    dp_pm = dp
    if pressurised:
        lk = cf[C_L_LINE_K]
        if lk > 0.0:
            drop = lk * q_pm * (q_pm if q_pm >= 0.0 else -q_pm)
            drop = dp if drop > dp else drop
            dp_pm = dp - drop
            q_pm = x * d_rad * wpm + k_slip * dp_pm + (k_comp * dp_pm * awpm * (1.0 + ax) * 0.5)
        t_pmi = x * d_rad * dp_pm
        st_pm = cf[C_PM_K_COUL] * dp_pm
        kin_pm = cf[C_PM_K_VISC] * awpm + st_pm + cf[C_PM_K_HYDRO] * x * x * wpm * wpm
    else:
        q_pm = 0.0
        t_pmi = 0.0
        st_pm = 0.0
        kin_pm = cf[C_PM_K_VISC] * awpm
    # ---- auxiliaries
    turning = running or ws >= idle
    f_belt = 0.0 if (not turning or ws <= 0.0) else (ws / idle if ws < idle else 1.0)
    p_boost = cf[C_L_BOOST] if pressurised else 0.0
    p_bus = cf[C_AX_BUS] + p_boost
    if f_belt > 0.0:
        p_ed = cf[C_AX_ED]
        p_rech = 0.0
        if cf[C_AX_RECH] > 0.0 and ws >= idle:
            room = cf[C_AX_CAP] - sf[F_AUX_STORE_J]
            if room > 0.0:
                pr = room / (cf[C_AX_ETA_CH] * h)
                p_rech = pr if pr < cf[C_AX_RECH] else cf[C_AX_RECH]
        p_belt = p_ed + p_bus + p_rech
        t_aux = -p_belt / (ws if ws > idle else idle)
    else:
        p_ed = p_rech = p_belt = 0.0
        t_aux = 0.0
    # ---- road and driveline
    r = cf[C_R]
    v = ww * r
    f_aero = cf[C_K_AERO] * v * abs(v)
    mg = cf[C_MG]
    f_grade = mg * sin_a
    roll_n = mg * cf[C_CRR] * cos_a
    t_roll = roll_n * r
    ratio = cf[C_RATIO + gear]
    t0_prev = sf[F_TEL + C0]
    t2_prev = sf[F_TEL + C2]
    t_dl = 0.0
    if gear and t0_prev != 0.0:
        k = cf[C_LOSS_OVERRUN] if t0_prev * ww < 0.0 else cf[C_LOSS_DRIVE]
        t_dl = k * abs(ratio * t0_prev)
    # ---- friction element capacities
    k0 = sf[F_KCAP] if gear else 0.0
    k1 = sf[F_KCAP + 1]
    k2 = sf[F_KCAP + 2]
    brake = sf[F_BRAKE]
    t_spin = 0.0
    if cf[C_L_SPIN_ON] != 0.0:
        i0 = cf[C_L_FD_RATIO]
        ks = cf[C_L_GB_SPIN] * ratio * ratio + cf[C_L_FD_SPIN] * i0 * i0
        t_spin = ks * abs(ww)
    kg = brake + t_roll + t_dl + t_spin
    if running:
        ke_ = 0.0
        se_ = 0.0
    else:
        ke_ = -_drag(cf, em, ws)
        se_ = cf[C_E_BREAKAWAY]
    kin = (k0, k1, k2, kg, ke_, kin_pm)
    stat = (k0 * cf[C_CL_RATIO], k1 * cf[C_CL_RATIO + 1], k2 * cf[C_CL_RATIO + 2], kg, se_, st_pm)
    # ---- generalised forces of the applied torques
    fs = te + t_st + t_aux
    fr = 0.0
    fp = t_pmi
    fw = -(f_aero + f_grade) * r
    mask = si[I_MASK]
    for j in range(6):
        sf[F_TEL + j] = 0.0
    for j in range(6):
        if mask >> j & 1:
            continue
        if gear == 0 and j == C0:
            continue
        c0 = rows[gear, j, 0]
        c1 = rows[gear, j, 1]
        c2 = rows[gear, j, 2]
        c3 = rows[gear, j, 3]
        s = c0 * ws + c1 * wr + c2 * wpm + c3 * ww
        sf[F_SLIP0 + j] = s
        kj = kin[j]
        if s == 0.0:
            if stat[j] > 0.0:
                mask |= 1 << j
                if j < 3:
                    si[I_LOCK_EV + j] += 1
            continue
        if kj <= 0.0:
            continue
        tj = kj if s > 0.0 else -kj
        sf[F_TEL + j] = tj
        fs -= tj * c0
        fr -= tj * c1
        fp -= tj * c2
        fw -= tj * c3
    # ---- open / slipping wet clutches: viscous drag, mesh friction on C1
    x1 = x2 = 0.0
    xm = 0.0
    if cf[C_L_DRAG_OR_MESH] != 0.0:
        cd = cf[C_L_DRAG]
        if not mask >> C1 & 1:
            s1 = sf[F_SLIP0 + C1]
            if s1 != 0.0:
                km = cf[C_L_MESH_DRIVING] if t2_prev * (wr - ws) > 0.0 else cf[C_L_MESH_DRIVEN]
                t1m = km * abs(t2_prev) / cf[C_L_BETA]
                t1 = (cd * (s1 if s1 > 0.0 else -s1) if k1 == 0.0 else 0.0) + t1m
                if s1 < 0.0:
                    t1 = -t1
                    t1m = -t1m
                x1 = t1
                xm = t1m
        if not mask >> C2 & 1:
            s2 = sf[F_SLIP0 + C2]
            if s2 != 0.0 and k2 == 0.0:
                x2 = cd * s2
        for jj in range(2):
            j = C1 if jj == 0 else C2
            tx = x1 if jj == 0 else x2
            if tx != 0.0:
                sf[F_TEL + j] += tx
                fs -= tx * rows[gear, j, 0]
                fr -= tx * rows[gear, j, 1]
                fp -= tx * rows[gear, j, 2]
                fw -= tx * rows[gear, j, 3]
    # ---- locked elements: constraint torques; release those beyond static capacity
    released = 0
    mrow = 0
    while True:
        mrow = gear * 64 + mask
        if modes[mrow, M_VALID] == 0.0:
            raise ValueError("C0 cannot be locked in neutral")
        worst = -1
        worst_ratio = 1.0
        for idx in range(int(modes[mrow, M_N_LOCKED])):
            j = int(modes[mrow, M_LOCKED + idx])
            lb = M_L + 4 * idx
            tj = (
                modes[mrow, lb] * fs
                + modes[mrow, lb + 1] * fr
                + modes[mrow, lb + 2] * fp
                + modes[mrow, lb + 3] * fw
            )
            sf[F_TEL + j] = tj
            sj = stat[j]
            ratio_j = abs(tj) / sj if sj > 0.0 else _INF
            if ratio_j > worst_ratio:
                worst = j
                worst_ratio = ratio_j
        if worst < 0:
            break
        mask &= ~(1 << worst)
        released |= 1 << worst
        dj = 1.0 if sf[F_TEL + worst] > 0.0 else -1.0
        sf[F_DIR + worst] = dj
        tj = kin[worst] * dj
        sf[F_TEL + worst] = tj
        fs -= tj * rows[gear, worst, 0]
        fr -= tj * rows[gear, worst, 1]
        fp -= tj * rows[gear, worst, 2]
        fw -= tj * rows[gear, worst, 3]
    # ---- explicit Euler on the constrained dynamics
    a = M_A
    d0 = modes[mrow, a] * fs + modes[mrow, a + 1] * fr + modes[mrow, a + 2] * fp
    d0 = d0 + modes[mrow, a + 3] * fw
    d1 = modes[mrow, a + 4] * fs + modes[mrow, a + 5] * fr + modes[mrow, a + 6] * fp
    d1 = d1 + modes[mrow, a + 7] * fw
    d2 = modes[mrow, a + 8] * fs + modes[mrow, a + 9] * fr + modes[mrow, a + 10] * fp
    d2 = d2 + modes[mrow, a + 11] * fw
    d3 = modes[mrow, a + 12] * fs + modes[mrow, a + 13] * fr + modes[mrow, a + 14] * fp
    d3 = d3 + modes[mrow, a + 15] * fw
    hh = 0.5 * h
    wsm = ws + hh * d0
    wrm = wr + hh * d1
    wpmm = wpm + hh * d2
    wwm = ww + hh * d3
    ws1 = ws + h * d0
    wr1 = wr + h * d1
    wpm1 = wpm + h * d2
    ww1 = ww + h * d3
    # ---- energy booking with mid-step speeds
    te_report = te if running else -sf[F_TEL + ENGINE]
    e_eng = te_report * wsm * h
    sf[F_ENG_WORK_J] += e_eng
    sf[F_FUEL_G] += fuel * h
    e_st = t_st * wsm * h
    sf[F_STARTER_J] += e_st
    e_aux = -t_aux * wsm * h
    if p_belt > 0.0:
        e_rech = e_aux * (p_rech / p_belt)
        e_bus_eng = e_aux * (p_bus / p_belt)
        e_ed = e_aux - e_rech - e_bus_eng
    else:
        e_rech = e_bus_eng = e_ed = 0.0
    e_bus = p_bus * h
    e_store_out = e_bus - e_bus_eng if e_bus > e_bus_eng else 0.0
    p_from_store = e_store_out / h
    e_delivered = e_aux - e_rech + e_store_out
    sf[F_AUX_J] += e_delivered
    sf[F_BOOST_J] += p_boost * h
    eta_ch = cf[C_AX_ETA_CH]
    d_out = e_store_out / cf[C_AX_ETA_DIS]
    d_st = e_st / cf[C_AX_ETA_ST]
    sf[F_AUX_STORE_J] += eta_ch * e_rech - d_out - d_st
    sf[F_AUX_STORE_LOSS_J] += (1.0 - eta_ch) * e_rech + (d_out - e_store_out) + (d_st - e_st)
    e_pm_hyd = dp_pm * q_pm * h
    e_line = (dp - dp_pm) * q_pm * h
    sf[F_LINE_J] += e_line
    e_pm_shaft = t_pmi * wpmm * h
    e_pm_fric = 0.0 if mask >> PM_FRICTION & 1 else sf[F_TEL + PM_FRICTION] * wpmm * h
    sf[F_PM_LOSS_J] += e_pm_hyd - e_pm_shaft + e_pm_fric
    gross = abs(e_eng) + e_st + e_aux + e_store_out
    gross += abs(e_pm_hyd) + abs(e_pm_shaft) + abs(e_pm_fric) + abs(e_line)
    for j in range(3):
        tj = sf[F_TEL + j]
        if tj != 0.0 and not mask >> j & 1:
            slip_h = (
                rows[gear, j, 0] * wsm
                + rows[gear, j, 1] * wrm
                + rows[gear, j, 2] * wpmm
                + rows[gear, j, 3] * wwm
            ) * h
            e = tj * slip_h
            gross += abs(e)
            if j == C1 and x1 != 0.0:
                e_mesh = xm * slip_h
                sf[F_MESH_J] += e_mesh
                sf[F_DRAG_J] += (x1 - xm) * slip_h
                e -= x1 * slip_h
            elif j == C2 and x2 != 0.0:
                sf[F_DRAG_J] += x2 * slip_h
                e -= x2 * slip_h
            sf[F_CL_LOSS + j] += e
    if kg > 0.0:
        fb = brake / kg
        fd = t_dl / kg
        fsp = t_spin / kg
    else:
        fb = fd = fsp = 0.0
    if not mask >> GROUND & 1 and sf[F_TEL + GROUND] != 0.0:
        e = sf[F_TEL + GROUND] * wwm * h
        sf[F_BRAKE_LOSS_J] += e * fb
        sf[F_DL_LOSS_J] += e * fd
        sf[F_SPIN_J] += e * fsp
        sf[F_ROLL_LOSS_J] += e * (1.0 - fb - fd - fsp)
        gross += abs(e)
    e = f_aero * r * wwm * h
    sf[F_AERO_J] += e
    gross += abs(e)
    e = f_grade * r * wwm * h
    sf[F_GRADE_J] += e
    gross += abs(e)
    # ---- accumulator (oil into it = -P/M draw)
    q_in = -q_pm
    w_before = sf[F_A_WORK]
    heat_before = sf[F_A_HEAT]
    _acc_step(sf, cf, q_in, h, p_acc)
    w_gas = sf[F_A_WORK] - w_before
    if w_gas >= 0.0:
        sf[F_CHARGE_J] += w_gas
    else:
        sf[F_DISCHARGE_J] -= w_gas
    e_rel = (p_acc - p_res) * sf[F_A_RELIEF] * h
    sf[F_RELIEF_J] += e_rel
    gross += abs(w_gas) + e_rel + abs(sf[F_A_HEAT] - heat_before)
    # ---- lock-up: slip reached or crossed zero
    for j in range(6):
        if mask >> j & 1 or stat[j] <= 0.0:
            continue
        if gear == 0 and j == C0:
            continue
        s1 = (
            rows[gear, j, 0] * ws1
            + rows[gear, j, 1] * wr1
            + rows[gear, j, 2] * wpm1
            + rows[gear, j, 3] * ww1
        )
        s0 = sf[F_SLIP0 + j]
        crossed = s1 * sf[F_DIR + j] < 0.0 if released >> j & 1 else s0 * s1 <= 0.0
        if not crossed:
            continue
        ke_before = _kinetic(cf, ws1, wr1, wpm1, ww1)
        mask |= 1 << j
        pr = gear * 64 + mask
        if modes[pr, M_VALID] == 0.0:
            raise ValueError("C0 cannot be locked in neutral")
        p = M_P
        n0 = (
            modes[pr, p] * ws1
            + modes[pr, p + 1] * wr1
            + modes[pr, p + 2] * wpm1
            + modes[pr, p + 3] * ww1
        )
        n1 = (
            modes[pr, p + 4] * ws1
            + modes[pr, p + 5] * wr1
            + modes[pr, p + 6] * wpm1
            + modes[pr, p + 7] * ww1
        )
        n2 = (
            modes[pr, p + 8] * ws1
            + modes[pr, p + 9] * wr1
            + modes[pr, p + 10] * wpm1
            + modes[pr, p + 11] * ww1
        )
        n3 = (
            modes[pr, p + 12] * ws1
            + modes[pr, p + 13] * wr1
            + modes[pr, p + 14] * wpm1
            + modes[pr, p + 15] * ww1
        )
        ws1, wr1, wpm1, ww1 = n0, n1, n2, n3
        loss = ke_before - _kinetic(cf, ws1, wr1, wpm1, ww1)
        gross += abs(loss)
        if j < 3:
            sf[F_CL_LOSS + j] += loss
            si[I_LOCK_EV + j] += 1
        elif j == GROUND:
            sf[F_BRAKE_LOSS_J] += loss * fb
            sf[F_DL_LOSS_J] += loss * fd
            sf[F_SPIN_J] += loss * fsp
            sf[F_ROLL_LOSS_J] += loss * (1.0 - fb - fd - fsp)
        elif j == ENGINE:
            sf[F_ENG_WORK_J] -= loss
        else:
            sf[F_PM_LOSS_J] += loss
    sf[F_WS] = ws1
    sf[F_WR] = wr1
    sf[F_WPM] = wpm1
    sf[F_WW] = ww1
    sf[F_KE_GROSS_J] += gross
    si[I_MASK] = mask
    # ---- last-sub-step values for the truth record
    sf[F_TE] = te_report
    sf[F_FUEL_RATE] = fuel
    sf[F_T_ST] = t_st
    sf[F_T_AUX] = t_aux
    sf[F_P_DEMAND] = (e_ed + (e_bus_eng if e_bus_eng > e_bus else e_bus)) / h
    sf[F_P_AUX_ENGINE] = -t_aux * ws
    sf[F_P_FROM_STORE] = p_from_store
    sf[F_P_RECHARGE] = p_rech * f_belt
    sf[F_P_BOOST] = p_boost
    sf[F_DP_LINE] = dp - dp_pm
    sf[F_T_PM] = t_pmi - sf[F_TEL + PM_FRICTION]
    sf[F_Q_PM] = q_pm
    sf[F_T_DL] = (fd + fsp) * sf[F_TEL + GROUND]
    q_in_net = q_in - sf[F_A_RELIEF]
    sf[F_Q_IN] = q_in_net
    sf[F_P_IN] = p_acc * q_in_net
    sgn = 1.0 if ww > 0.0 else (-1.0 if ww < 0.0 else 0.0)
    sf[F_ROAD_FORCE] = f_aero + f_grade + roll_n * sgn


@njit(cache=True)
def step(
    sf: np.ndarray,
    si: np.ndarray,
    cf: np.ndarray,
    rows: np.ndarray,
    modes: np.ndarray,
    em: np.ndarray,
    throttle: float,
    starter_on: bool,
    fuel_enable: bool,
    c0_cmd: float,
    c1_cmd: float,
    c2_cmd: float,
    xc: float,
    bc: float,
    req: int,
    grade: float,
    dt_s: float,
) -> MeasurementValues:
    """Plant.step: returns the Measurements fields in order. Bad input raises ValueError
    before any state changes (the caller words the message)."""
    if not dt_s > 0.0:
        raise ValueError("dt")
    if not (
        math.isfinite(throttle)
        and math.isfinite(c0_cmd)
        and math.isfinite(c1_cmd)
        and math.isfinite(c2_cmd)
        and math.isfinite(xc)
        and math.isfinite(bc)
        and math.isfinite(grade)
    ):
        raise ValueError("finite")
    n_gears = int(cf[C_N_GEARS])
    if not 0 <= req <= n_gears:
        raise ValueError("gear")
    # ---- step-boundary events: gearbox
    if sf[F_SHIFT_TIMER] > 0.0:
        sf[F_SHIFT_TIMER] -= dt_s
        if sf[F_SHIFT_TIMER] <= 1e-9:
            sf[F_SHIFT_TIMER] = 0.0
            si[I_GEAR] = req
    elif req != si[I_GEAR]:
        si[I_MASK] &= ~(1 << C0)
        if req == 0 or cf[C_SHIFT_TIME] <= 0.0:
            si[I_GEAR] = req
        else:
            si[I_GEAR] = 0
            sf[F_SHIFT_TIMER] = cf[C_SHIFT_TIME]
    # ---- engine state
    ws_start = sf[F_WS]
    if si[I_RUNNING] != 0:
        if not fuel_enable:
            si[I_RUNNING] = 0
    elif fuel_enable and ws_start >= cf[C_E_FIRING]:
        si[I_RUNNING] = 1
        si[I_MASK] &= ~(1 << ENGINE)
        restart = cf[C_L_RESTART]
        sf[F_FUEL_G] += restart
        sf[F_RESTART_FUEL_G] += restart
    # ---- actuators (exact lags over the step)
    if dt_s != sf[F_LAG_DT]:
        sf[F_LAG_DT] = dt_s
        sf[F_LAG] = 1.0 - math.exp(-dt_s / cf[C_CL_TAU])
        sf[F_LAG + 1] = 1.0 - math.exp(-dt_s / cf[C_CL_TAU + 1])
        sf[F_LAG + 2] = 1.0 - math.exp(-dt_s / cf[C_CL_TAU + 2])
        sf[F_LAG + 3] = 1.0 - math.exp(-dt_s / cf[C_PM_TAU])
    for k in range(3):
        c = c0_cmd if k == 0 else (c1_cmd if k == 1 else c2_cmd)
        c = 0.0 if c < 0.0 else (1.0 if c > 1.0 else c)
        pmax = cf[C_CL_PMAX + k]
        pk = sf[F_PCL + k] + (c * pmax - sf[F_PCL + k]) * sf[F_LAG + k]
        sf[F_PCL + k] = pk
        f = pk / pmax
        sf[F_KCAP + k] = cf[C_CL_CAP + k] * f if f >= cf[C_RELEASED_FRACTION] else 0.0
    wpm = sf[F_WPM]
    w_max = cf[C_PM_W_MAX]
    if -w_max <= wpm <= w_max:
        lim = 1.0
    else:
        aw = abs(wpm)
        if aw <= w_max:
            lim = 1.0
        else:
            fl = (1.1 * w_max - aw) / (0.1 * w_max)
            lim = fl if fl > 0.0 else 0.0
    xc = -lim if xc < -lim else (lim if xc > lim else xc)
    sf[F_X] += (xc - sf[F_X]) * sf[F_LAG + 3]
    bmax = cf[C_BRAKE_MAX]
    bc = 0.0 if bc < 0.0 else (bmax if bc > bmax else bc)
    db = cf[C_BRAKE_SLEW] * dt_s
    b = sf[F_BRAKE]
    sf[F_BRAKE] = bc if abs(bc - b) <= db else (b + db if bc > b else b - db)
    # ---- mechanics and accumulator
    throttle = 0.0 if throttle < 0.0 else (1.0 if throttle > 1.0 else throttle)
    sf[F_GRADE] = grade
    if grade == 0.0:
        sin_a = grade
        cos_a = 1.0
    else:
        if grade != sf[F_SC_GRADE]:
            sf[F_SC_GRADE] = grade
            sf[F_SIN_A] = math.sin(grade)
            sf[F_COS_A] = math.cos(grade)
        sin_a = sf[F_SIN_A]
        cos_a = sf[F_COS_A]
    n_sub = int(cf[C_SUBSTEPS])
    h = dt_s / n_sub
    for _ in range(n_sub):
        _substep(sf, si, cf, rows, modes, em, h, throttle, starter_on, sin_a, cos_a)
    sf[F_TIME] += dt_s
    # ---- idle governor integral, anti-windup in [0, T_wot(idle)]
    ws = sf[F_WS]
    if si[I_RUNNING] != 0:
        gi = sf[F_GOV_I] + cf[C_E_GOV_IGAIN] * (cf[C_E_IDLE] - ws) * dt_s
        top = cf[C_GOV_I_MAX]
        sf[F_GOV_I] = 0.0 if gi < 0.0 else (top if gi > top else gi)
    else:
        sf[F_GOV_I] = 0.0
    # ---- stall
    if si[I_RUNNING] != 0 and ws < cf[C_E_STALL] and ws < ws_start and not starter_on:
        si[I_RUNNING] = 0
    return measure(sf, si, cf)


@njit(cache=True)
def measure(sf: np.ndarray, si: np.ndarray, cf: np.ndarray) -> MeasurementValues:
    """Plant._measure: the Measurements fields in order."""
    ws = sf[F_WS]
    wr = sf[F_WR]
    mask = si[I_MASK]
    gear = si[I_GEAR]
    c0_locked = mask & 1 != 0 if gear else sf[F_PCL] > 0.05 * cf[C_CL_PMAX]
    return (
        sf[F_WW] * cf[C_R],
        sf[F_WW],
        ws,
        sf[F_WPM],
        wr,
        cf[C_K_S] * ws + cf[C_K_R] * wr,
        sf[F_A_P],
        sf[F_A_TEMP],
        cf[C_P_RES],
        sf[F_PCL],
        sf[F_PCL + 1],
        sf[F_PCL + 2],
        c0_locked,
        mask & 2 != 0,
        mask & 4 != 0,
        si[I_RUNNING] != 0,
        int(gear),
    )


@njit(cache=True)
def _stored_energy(sf: np.ndarray, cf: np.ndarray) -> float:
    return (cf[C_A_MOLES] * sf[F_A_U_MOL] - cf[C_A_U_REF]) - cf[C_P_RES] * (
        cf[C_A_EMPTY] - sf[F_A_VOL]
    )


@njit(cache=True)
def truth_into(sf: np.ndarray, si: np.ndarray, cf: np.ndarray, out: np.ndarray, k: int) -> None:
    """Plant.truth_row written into row ``k`` of ``out`` (TRUTH_FIELDS order)."""
    fuel_j = sf[F_FUEL_G] * cf[C_E_LHV]
    heat = sf[F_A_HEAT] - sf[F_HEAT0]
    ws = sf[F_WS]
    wr = sf[F_WR]
    wpm = sf[F_WPM]
    ww = sf[F_WW]
    ke = (
        cf[C_M00] * ws * ws
        + cf[C_M01X2] * ws * wr
        + cf[C_M11] * wr * wr
        + cf[C_M22] * wpm * wpm
        + cf[C_M33] * ww * ww
    )
    volume = sf[F_A_VOL]
    stored = _stored_energy(sf, cf)
    cl0 = sf[F_CL_LOSS]
    cl1 = sf[F_CL_LOSS + 1]
    cl2 = sf[F_CL_LOSS + 2]
    eng_work = sf[F_ENG_WORK_J]
    engine_loss = fuel_j - eng_work
    aux = sf[F_AUX_J]
    pm_loss = sf[F_PM_LOSS_J]
    dl_loss = sf[F_DL_LOSS_J]
    brake_loss = sf[F_BRAKE_LOSS_J]
    roll_loss = sf[F_ROLL_LOSS_J]
    aero = sf[F_AERO_J]
    grade_j = sf[F_GRADE_J]
    relief = sf[F_RELIEF_J]
    aux_store = sf[F_AUX_STORE_J]
    aux_store_loss = sf[F_AUX_STORE_LOSS_J]
    mesh = sf[F_MESH_J]
    spin = sf[F_SPIN_J]
    drag = sf[F_DRAG_J]
    line = sf[F_LINE_J]
    losses = (
        engine_loss
        + aux
        + aux_store_loss
        + mesh
        + spin
        + drag
        + line
        + pm_loss
        + cl0
        + cl1
        + cl2
        + dl_loss
        + brake_loss
        + roll_loss
        + aero
        + grade_j
        + heat
        + relief
    )
    residual = (
        fuel_j
        - losses
        - (ke - sf[F_KE0])
        - (stored - sf[F_STORED0])
        - (aux_store - sf[F_AUX_STORE0])
    )
    throughput = 0.5 * (fuel_j + abs(engine_loss) + sf[F_KE_GROSS_J])
    gear = si[I_GEAR]
    te = sf[F_TE]
    t_st = sf[F_T_ST]
    t_aux = sf[F_T_AUX]
    t0 = sf[F_TEL]
    t1 = sf[F_TEL + 1]
    t2 = sf[F_TEL + 2]
    o = out[k]
    o[0] = sf[F_TIME]
    o[1] = te
    o[2] = sf[F_FUEL_RATE]
    o[3] = t_st
    o[4] = t_aux
    o[5] = te + t_st + t_aux - t1
    o[6] = t2
    o[7] = t0
    o[8] = sf[F_T_PM]
    o[9] = sf[F_X]
    o[10] = sf[F_Q_PM]
    o[11] = cf[C_RATIO + gear] * t0 - sf[F_T_DL]
    o[12] = sf[F_BRAKE]
    o[13] = sf[F_KCAP] if gear else 0.0
    o[14] = sf[F_KCAP + 1]
    o[15] = sf[F_KCAP + 2]
    o[16] = t0
    o[17] = t1
    o[18] = t2
    o[19] = cf[C_A_S] * ws + cf[C_A_R] * wr
    o[20] = volume
    o[21] = sf[F_Q_IN]
    o[22] = sf[F_P_IN]
    o[23] = sf[F_A_RELIEF]
    o[24] = sf[F_ROAD_FORCE]
    o[25] = sf[F_GRADE]
    o[26] = float(si[I_LOCK_EV])
    o[27] = float(si[I_LOCK_EV + 1])
    o[28] = float(si[I_LOCK_EV + 2])
    o[29] = sf[F_FUEL_G]
    o[30] = fuel_j
    o[31] = sf[F_STARTER_J]
    o[32] = eng_work
    o[33] = engine_loss
    o[34] = pm_loss
    o[35] = cl0 + cl1 + cl2
    o[36] = cl0
    o[37] = cl1
    o[38] = cl2
    o[39] = dl_loss
    o[40] = brake_loss
    o[41] = roll_loss
    o[42] = aero
    o[43] = grade_j
    o[44] = aux
    o[45] = heat
    o[46] = relief
    o[47] = sf[F_CHARGE_J]
    o[48] = sf[F_DISCHARGE_J]
    o[49] = ke
    o[50] = stored
    o[51] = residual
    o[52] = throughput
    o[53] = sf[F_P_DEMAND]
    o[54] = sf[F_P_AUX_ENGINE]
    o[55] = sf[F_P_FROM_STORE]
    o[56] = sf[F_P_RECHARGE]
    o[57] = aux_store
    o[58] = aux_store_loss
    o[59] = sf[F_RESTART_FUEL_G]
    o[60] = mesh
    o[61] = spin
    o[62] = drag
    o[63] = line
    o[64] = sf[F_DP_LINE]
    o[65] = sf[F_P_BOOST]
    o[66] = sf[F_BOOST_J]


N_TRUTH = 67


@njit(cache=True)
def step_logged(
    sf: np.ndarray,
    si: np.ndarray,
    cf: np.ndarray,
    rows: np.ndarray,
    modes: np.ndarray,
    em: np.ndarray,
    out: np.ndarray,
    k: int,
    throttle: float,
    starter_on: bool,
    fuel_enable: bool,
    c0_cmd: float,
    c1_cmd: float,
    c2_cmd: float,
    xc: float,
    bc: float,
    req: int,
    grade: float,
    dt_s: float,
) -> MeasurementValues:
    """:func:`step`, then the truth record after it into row ``k`` of ``out`` (one call)."""
    m = step(
        sf,
        si,
        cf,
        rows,
        modes,
        em,
        throttle,
        starter_on,
        fuel_enable,
        c0_cmd,
        c1_cmd,
        c2_cmd,
        xc,
        bc,
        req,
        grade,
        dt_s,
    )
    truth_into(sf, si, cf, out, k)
    return m


# A log row of the closed loop (bench.closed_loop): the truth record, the measurements and the
# inputs of the step that leaves the row's tick, as floats (bools 1.0 / 0.0, the gears whole).
N_MEAS = 17  # Measurements fields
N_INPUTS = 10  # PlantInputs fields
LOG_MEAS = N_TRUTH  # first column of the measurements
LOG_INPUTS = N_TRUTH + N_MEAS  # first column of the inputs
N_LOG = N_TRUTH + N_MEAS + N_INPUTS


@njit(cache=True)
def _meas_into(m: MeasurementValues, out: np.ndarray, k: int) -> None:
    o = out[k]
    j = LOG_MEAS
    o[j] = m[0]
    o[j + 1] = m[1]
    o[j + 2] = m[2]
    o[j + 3] = m[3]
    o[j + 4] = m[4]
    o[j + 5] = m[5]
    o[j + 6] = m[6]
    o[j + 7] = m[7]
    o[j + 8] = m[8]
    o[j + 9] = m[9]
    o[j + 10] = m[10]
    o[j + 11] = m[11]
    o[j + 12] = 1.0 if m[12] else 0.0
    o[j + 13] = 1.0 if m[13] else 0.0
    o[j + 14] = 1.0 if m[14] else 0.0
    o[j + 15] = 1.0 if m[15] else 0.0
    o[j + 16] = float(m[16])


@njit(cache=True)
def state_into(sf: np.ndarray, si: np.ndarray, cf: np.ndarray, out: np.ndarray, k: int) -> None:
    """The truth record and the measurements of the present state into log row ``k``."""
    truth_into(sf, si, cf, out, k)
    _meas_into(measure(sf, si, cf), out, k)


@njit(cache=True)
def step_row(
    sf: np.ndarray,
    si: np.ndarray,
    cf: np.ndarray,
    rows: np.ndarray,
    modes: np.ndarray,
    em: np.ndarray,
    out: np.ndarray,
    k: int,
    throttle: float,
    starter_on: bool,
    fuel_enable: bool,
    c0_cmd: float,
    c1_cmd: float,
    c2_cmd: float,
    xc: float,
    bc: float,
    req: int,
    grade: float,
    dt_s: float,
) -> MeasurementValues:
    """:func:`step` from tick ``k`` to ``k + 1`` logged into the rows of ``out`` (N_LOG wide):
    its inputs into row ``k``, the truth record and the measurements after it into row
    ``k + 1``. Returns the Measurements fields, as :func:`step`; on bad input it raises
    before it writes anything."""
    m = step(
        sf,
        si,
        cf,
        rows,
        modes,
        em,
        throttle,
        starter_on,
        fuel_enable,
        c0_cmd,
        c1_cmd,
        c2_cmd,
        xc,
        bc,
        req,
        grade,
        dt_s,
    )
    o = out[k]
    j = LOG_INPUTS
    o[j] = throttle
    o[j + 1] = 1.0 if starter_on else 0.0
    o[j + 2] = 1.0 if fuel_enable else 0.0
    o[j + 3] = c0_cmd
    o[j + 4] = c1_cmd
    o[j + 5] = c2_cmd
    o[j + 6] = xc
    o[j + 7] = bc
    o[j + 8] = float(req)
    o[j + 9] = grade
    truth_into(sf, si, cf, out, k + 1)
    _meas_into(m, out, k + 1)
    return m
