"""The plant with its step compiled (:mod:`plant.kernel`): same interface, same numbers.

``FastPlant(params)`` is a :class:`plant.assembly.Plant` whose ``step`` and ``truth_row`` run
the numba kernel on the state held in two flat arrays. ``reset`` is the reference's (it sets
the attributes, which are then copied into the arrays), and everything else the reference
offers (``speeds``, ``truth()``, ``kinetic_energy_j()``, ...) first copies the arrays back into
the attributes, so it reads the same state. Results are bit-identical to ``Plant``
(``tests/test_fast_plant.py``): the kernel performs the reference's operations in its order.

The kernel is compiled on first use and cached on disk next to the module (numba's
``cache=True``; under ``__pycache__``); a first run on a fresh install compiles it once
(about 10-20 s on a 2-core machine), later processes load it in well under a second.

``truth_into(out, k)`` writes the truth record straight into row ``k`` of a float array
(the bench's log), which saves building a 67-tuple per tick.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from plant import kernel as kn
from plant.assembly import RELEASED_FRACTION, Plant
from plant.coupler import C0, N_ELEMENTS, Geometry, ModeTable
from plant.engine import MapEngine, ParametricEngine
from plant.params import VehicleParams
from plant.pump_motor import X_ISOLATION
from plant.signals import Measurements, PlantInputs, make_measurements

# Reference members that read the state: each copies the arrays back into the attributes first.
_SYNCED_METHODS = ("kinetic_energy_j", "stored_energy_j", "truth", "_measure")
_SYNCED_PROPERTIES = (
    "aux_store_energy_j",
    "speeds",
    "lock_mask",
    "engaged_gear",
    "engine_running",
    "governor_integral_nm",
    "displacement_fraction",
    "friction_brake_torque_nm",
    "clutch_kinetic_capacities_nm",
)


class FastPlant(Plant):
    """:class:`plant.assembly.Plant` with the compiled step (see the module docstring)."""

    def __init__(self, params: VehicleParams) -> None:
        self._sf = np.zeros(kn.N_F)
        self._si = np.zeros(kn.N_I, dtype=np.int64)
        self._in_arrays = False
        super().__init__(params)
        self._cf = _constants(self)
        self._rows_a, self._modes_a = _mode_arrays(self.geometry)
        self._em = _engine_map(self.engine)
        self._kstep = kn.step
        self._kstep_logged = kn.step_logged
        self._ktruth = kn.truth_into
        self._row = np.empty((1, kn.N_TRUTH))

    # ---- state: attributes <-> arrays

    def _pack(self) -> None:
        sf, si = self._sf, self._si
        d = object.__getattribute__(self, "__dict__")
        for name, i, n in kn.FLOAT_ATTRS:
            if n:
                sf[i : i + n] = d[name]
            else:
                sf[i] = d[name]
        acc = d["acc"]
        for name, i in kn.ACC_ATTRS:
            sf[i] = getattr(acc, name)
        si[kn.I_GEAR] = d["_gear"]
        si[kn.I_MASK] = d["_mask"]
        si[kn.I_RUNNING] = 1 if d["_running"] else 0
        si[kn.I_LOCK_EV : kn.I_LOCK_EV + 3] = d["_lock_events"]
        d["_in_arrays"] = True

    def _unpack(self) -> None:
        d = object.__getattribute__(self, "__dict__")
        if not d["_in_arrays"]:
            return
        sf, si = self._sf, self._si
        for name, i, n in kn.FLOAT_ATTRS:
            if n:
                values = [float(v) for v in sf[i : i + n]]
                d[name] = tuple(values) if name == "_lag" else values
            else:
                d[name] = float(sf[i])
        acc = d["acc"]
        for name, i in kn.ACC_ATTRS:
            setattr(acc, name, float(sf[i]))
        d["_gear"] = int(si[kn.I_GEAR])
        d["_mask"] = int(si[kn.I_MASK])
        d["_running"] = bool(si[kn.I_RUNNING])
        d["_lock_events"] = [int(v) for v in si[kn.I_LOCK_EV : kn.I_LOCK_EV + 3]]
        d["_in_arrays"] = False

    # ---- the reference's interface

    def reset(self, **kwargs: Any) -> Measurements:
        self._in_arrays = False
        m = super().reset(**kwargs)
        self._pack()
        return m

    def step(self, inputs: PlantInputs, dt_s: float) -> Measurements:
        if not self._in_arrays:
            self._pack()
        try:
            out = self._kstep(
                self._sf,
                self._si,
                self._cf,
                self._rows_a,
                self._modes_a,
                self._em,
                inputs.throttle,
                inputs.starter_on,
                inputs.fuel_enable,
                inputs.c0_cmd,
                inputs.c1_cmd,
                inputs.c2_cmd,
                inputs.displacement_cmd,
                inputs.friction_brake_torque_nm,
                inputs.gear_request,
                inputs.grade_rad,
                dt_s,
            )
        except ValueError:
            self._refused(inputs, dt_s)
            raise  # pragma: no cover - the reference raises whatever the kernel refused
        return make_measurements(*out)

    def _refused(self, inputs: PlantInputs, dt_s: float) -> None:
        """Bad input (the kernel checks it before changing any state) or a mode that cannot
        exist: the reference raises the worded error on the same state."""
        self._unpack()
        super().step(inputs, dt_s)

    def step_logged(
        self,
        out: np.ndarray,
        k: int,
        throttle: float,
        starter_on: bool,
        fuel_enable: bool,
        c0_cmd: float,
        c1_cmd: float,
        c2_cmd: float,
        displacement_cmd: float,
        friction_brake_torque_nm: float,
        gear_request: int,
        grade_rad: float,
        dt_s: float,
    ) -> tuple[Any, ...]:
        """:meth:`step` on the PlantInputs fields given in their order, then
        :meth:`truth_into` ``(out, k)``, in one compiled call; returns the Measurements
        fields as a tuple, in their order (what a logging loop needs, without the records)."""
        if not self._in_arrays:
            self._pack()
        try:
            return self._kstep_logged(
                self._sf,
                self._si,
                self._cf,
                self._rows_a,
                self._modes_a,
                self._em,
                out,
                k,
                throttle,
                starter_on,
                fuel_enable,
                c0_cmd,
                c1_cmd,
                c2_cmd,
                displacement_cmd,
                friction_brake_torque_nm,
                gear_request,
                grade_rad,
                dt_s,
            )
        except ValueError:
            inputs = PlantInputs(
                throttle,
                starter_on,
                fuel_enable,
                c0_cmd,
                c1_cmd,
                c2_cmd,
                displacement_cmd,
                friction_brake_torque_nm,
                gear_request,
                grade_rad,
            )
            self._refused(inputs, dt_s)
            raise  # pragma: no cover - the reference raises whatever the kernel refused

    def row_stepper(
        self, out: np.ndarray
    ) -> tuple[Callable[..., tuple[Any, ...]], Callable[..., None]]:
        """The step of a closed loop that logs into ``out``, an (n, ``kernel.N_LOG``)
        C-contiguous float array, as ``(step, refused)``.

        ``step(k, *PlantInputs fields in order, dt_s)`` steps
        from tick ``k`` to ``k + 1``, writes the step's inputs into row ``k`` and the truth
        record and the measurements after it into row ``k + 1`` (:func:`plant.kernel.step_row`),
        and returns the Measurements fields as a tuple, in their order. When it raises
        ValueError (bad input, refused before anything changed), ``refused`` called with the
        same arguments raises the reference's worded error, as :meth:`step` does.

        The compiled kernel is called through its entry point for this signature, with the
        state arrays bound: numba's dispatcher would otherwise work out the types of all 19
        arguments again on every call (about half the cost of a step). Between its calls
        nothing else may use the plant (the bench's loop does not): any other method may take
        the state out of the arrays the step works on; ask for a new stepper after one."""
        if out.dtype != np.float64 or out.ndim != 2 or out.shape[1] != kn.N_LOG:
            raise ValueError(f"row_stepper: an (n, {kn.N_LOG}) float64 array expected")
        if not out.flags.c_contiguous or not out.flags.writeable:
            raise ValueError("row_stepper: the log array must be C-contiguous and writeable")
        if not self._in_arrays:
            self._pack()
        state = (self._sf, self._si, self._cf, self._rows_a, self._modes_a, self._em, out)
        # the kernel's types for these arguments (the values are examples: only types count)
        example = (*state, 0, 0.0, False, False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.01)
        disp = kn.step_row
        entry = disp.compile(tuple(disp.typeof_pyval(a) for a in example))
        kernel = functools.partial(entry, *state)

        def refused(
            k: int,
            throttle: float,
            starter_on: bool,
            fuel_enable: bool,
            c0_cmd: float,
            c1_cmd: float,
            c2_cmd: float,
            displacement_cmd: float,
            friction_brake_torque_nm: float,
            gear_request: int,
            grade_rad: float,
            dt_s: float,
        ) -> None:
            inputs = PlantInputs(
                throttle,
                starter_on,
                fuel_enable,
                c0_cmd,
                c1_cmd,
                c2_cmd,
                displacement_cmd,
                friction_brake_torque_nm,
                gear_request,
                grade_rad,
            )
            try:
                self._refused(inputs, dt_s)
            finally:
                # the reference refused before changing anything: the state goes back into the
                # arrays the step works on, unchanged
                self._pack()
            raise ValueError("FastPlant: input refused")  # pragma: no cover - _refused raises

        return kernel, refused

    def state_into(self, out: np.ndarray, k: int) -> None:
        """The truth record and the measurements of the present state into row ``k`` of a
        :meth:`row_stepper` log array."""
        if not self._in_arrays:
            self._pack()
        kn.state_into(self._sf, self._si, self._cf, out, k)

    def truth_row(self) -> tuple[float, ...]:
        if not self._in_arrays:
            self._pack()
        self._ktruth(self._sf, self._si, self._cf, self._row, 0)
        return tuple(self._row[0].tolist())

    def truth_into(self, out: np.ndarray, k: int) -> None:
        """Write :meth:`truth_row` into ``out[k]`` (a C-contiguous float64 array)."""
        if not self._in_arrays:
            self._pack()
        self._ktruth(self._sf, self._si, self._cf, out, k)


def _synced_method(name: str) -> Any:
    ref = getattr(Plant, name)

    @functools.wraps(ref)
    def method(self: FastPlant, *args: Any, **kwargs: Any) -> Any:
        self._unpack()
        return ref(self, *args, **kwargs)

    return method


def _synced_property(name: str) -> property:
    ref = getattr(Plant, name)
    assert isinstance(ref, property) and ref.fget is not None
    fget = ref.fget

    def get(self: FastPlant) -> Any:
        self._unpack()
        return fget(self)

    return property(get, doc=ref.__doc__)


for _name in _SYNCED_METHODS:
    setattr(FastPlant, _name, _synced_method(_name))
for _name in _SYNCED_PROPERTIES:
    setattr(FastPlant, _name, _synced_property(_name))


def _constants(p: Plant) -> np.ndarray:
    cf = np.zeros(kn.N_C)
    n_ratio = len(p._ratio)
    if n_ratio > 16:
        raise ValueError(f"FastPlant: {n_ratio - 1} gears, at most 15 supported")
    cf[kn.C_N_GEARS] = p._n_gears
    cf[kn.C_SHIFT_TIME] = p._shift_time
    cf[kn.C_SUBSTEPS] = p._substeps
    cf[kn.C_R] = p._r
    cf[kn.C_MG] = p._mg
    cf[kn.C_CRR] = p._crr
    cf[kn.C_K_AERO] = p._k_aero
    cf[kn.C_LOSS_DRIVE] = p._loss_drive
    cf[kn.C_LOSS_OVERRUN] = p._loss_overrun
    cf[kn.C_BRAKE_MAX] = p._brake_max
    cf[kn.C_BRAKE_SLEW] = p._brake_slew
    cf[kn.C_CL_CAP : kn.C_CL_CAP + 3] = p._cl_cap
    cf[kn.C_CL_RATIO : kn.C_CL_RATIO + 3] = p._cl_ratio
    cf[kn.C_CL_PMAX : kn.C_CL_PMAX + 3] = p._cl_pmax
    cf[kn.C_CL_TAU : kn.C_CL_TAU + 3] = p._cl_tau
    cf[kn.C_P_RES] = p._p_res
    cf[kn.C_GOV_I_MAX] = p._gov_i_max
    cf[kn.C_M00] = p._m00
    cf[kn.C_M01X2] = p._m01x2
    cf[kn.C_M11] = p._m11
    cf[kn.C_M22] = p._m22
    cf[kn.C_M33] = p._m33
    cf[kn.C_RATIO : kn.C_RATIO + n_ratio] = p._ratio
    g = p.geometry
    cf[kn.C_K_S] = g.k_s
    cf[kn.C_K_R] = g.k_r
    cf[kn.C_A_S] = g.a_s
    cf[kn.C_A_R] = g.a_r
    cf[kn.C_M_FLAT : kn.C_M_FLAT + 16] = p.modes.m_flat
    e = p.eng
    cf[kn.C_E_IDLE] = e.idle_radps
    cf[kn.C_E_FIRING] = e.firing_radps
    cf[kn.C_E_STALL] = e.stall_radps
    cf[kn.C_E_GOV_GAIN] = e.governor_gain
    cf[kn.C_E_GOV_IGAIN] = e.governor_integral_gain
    cf[kn.C_E_ST_TORQUE] = e.starter_torque_nm
    cf[kn.C_E_ST_FULL] = e.starter_full_radps
    cf[kn.C_E_ST_CUTOFF] = e.starter_cutoff_radps
    cf[kn.C_E_LHV] = e.fuel_lhv_j_per_g
    cf[kn.C_E_BREAKAWAY] = e.breakaway_torque_nm
    en = p.engine
    if isinstance(en, ParametricEngine):
        cf[kn.C_E_KIND] = 0.0
        cf[kn.C_PE_W_IDLE] = en.w_idle
        cf[kn.C_PE_W_LO] = en.w_lo
        cf[kn.C_PE_W_HI] = en.w_hi
        cf[kn.C_PE_W_RATED] = en.w_rated
        cf[kn.C_PE_W_MAX] = en.w_max
        cf[kn.C_PE_T_PEAK] = en.t_peak
        cf[kn.C_PE_T_IDLE] = en.t_idle
        cf[kn.C_PE_T_RATED] = en.t_rated
        cf[kn.C_PE_F0] = en.f0
        cf[kn.C_PE_F1] = en.f1
        cf[kn.C_PE_K_FUEL] = en._k_fuel
        cf[kn.C_PE_W_PEAK] = en.w_peak
        cf[kn.C_PE_LOW_LOSS] = en.low_speed_loss
        cf[kn.C_PE_H_LEN] = en._h_len
        cf[kn.C_PE_P_HI] = en._p_hi
        cf[kn.C_PE_DP_R] = en._dp_r
    else:
        assert isinstance(en, MapEngine)
        cf[kn.C_E_KIND] = 1.0
        cf[kn.C_ME_C_W0] = en._c_w0
        cf[kn.C_ME_C_DW] = en._c_dw
        cf[kn.C_ME_C_N] = en._c_n
        cf[kn.C_ME_W0] = en._m_w0
        cf[kn.C_ME_DW] = en._m_dw
        cf[kn.C_ME_NW] = en._m_nw
        cf[kn.C_ME_T0] = en._m_t0
        cf[kn.C_ME_DT] = en._m_dt
        cf[kn.C_ME_NT] = en._m_nt
    pm = p.pmc
    cf[kn.C_PM_D] = pm.d_m3_per_rad
    cf[kn.C_PM_K_SLIP] = pm.k_slip
    cf[kn.C_PM_K_COMP] = pm.k_comp
    cf[kn.C_PM_K_VISC] = pm.k_visc
    cf[kn.C_PM_K_COUL] = pm.k_coul
    cf[kn.C_PM_K_HYDRO] = pm.k_hydro
    cf[kn.C_PM_W_MAX] = pm.max_speed_radps
    cf[kn.C_PM_TAU] = pm.time_constant_s
    a = p.aux
    cf[kn.C_AX_ED] = a.engine_driven_w
    cf[kn.C_AX_BUS] = a.bus_w
    cf[kn.C_AX_CAP] = a.capacity_j
    cf[kn.C_AX_ETA_CH] = a.charge_efficiency
    cf[kn.C_AX_ETA_DIS] = a.discharge_efficiency
    cf[kn.C_AX_RECH] = a.recharge_w
    cf[kn.C_AX_ETA_ST] = a.starter_efficiency
    lc = p.lc
    cf[kn.C_L_RESTART] = lc.restart_fuel_g
    cf[kn.C_L_MESH_DRIVING] = lc.mesh_driving
    cf[kn.C_L_MESH_DRIVEN] = lc.mesh_driven
    cf[kn.C_L_BETA] = lc.beta
    cf[kn.C_L_GB_SPIN] = lc.gearbox_spin_nms
    cf[kn.C_L_FD_SPIN] = lc.final_drive_spin_nms
    cf[kn.C_L_FD_RATIO] = lc.final_drive_ratio
    cf[kn.C_L_DRAG] = lc.clutch_drag_nms
    cf[kn.C_L_LINE_K] = lc.line_k
    cf[kn.C_L_BOOST] = lc.boost_w
    cf[kn.C_L_SPIN_ON] = 1.0 if lc.spin_on else 0.0
    cf[kn.C_L_DRAG_OR_MESH] = 1.0 if lc.drag_or_mesh else 0.0
    acc = p.acc
    cf[kn.C_A_MOLES] = acc.moles
    cf[kn.C_A_U_REF] = acc._u_ref
    cf[kn.C_A_P_RELIEF] = acc.p_relief
    cf[kn.C_A_EMPTY] = acc.empty_volume_m3
    cf[kn.C_A_TAU] = acc.tau_s
    cf[kn.C_RELEASED_FRACTION] = RELEASED_FRACTION
    cf[kn.C_X_ISOLATION] = X_ISOLATION
    return cf


@functools.lru_cache(maxsize=8)
def _mode_arrays(geometry: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Constraint rows (gear, element, 4) and every (gear, lock mask) mode, built by the
    reference's ModeTable for this geometry (0.14 s; kept for the next plant of the same
    geometry, e.g. the runs of a sweep). Shared: the kernel only reads them."""
    modes = ModeTable(geometry)
    n_ratio = len(geometry.gear_ratios) + 1
    rows = np.zeros((n_ratio, N_ELEMENTS, 4))
    for gear in range(n_ratio):
        for j in range(N_ELEMENTS):
            if not (j == C0 and gear == 0):
                rows[gear, j] = modes.rows[(j, gear)]
    table = np.zeros((n_ratio * 64, kn.N_M))
    for gear in range(n_ratio):
        for mask in range(1 << N_ELEMENTS):
            if gear == 0 and mask & (1 << C0):
                continue  # C0 cannot lock in neutral: the kernel refuses the row
            mode = modes.get(mask, gear)
            r = table[gear * 64 + mask]
            r[kn.M_A : kn.M_A + 16] = mode.a
            r[kn.M_P : kn.M_P + 16] = mode.p
            for idx, (j, lrow) in enumerate(zip(mode.locked, mode.l_rows, strict=True)):
                r[kn.M_L + 4 * idx : kn.M_L + 4 * idx + 4] = lrow
                r[kn.M_LOCKED + idx] = j
            r[kn.M_N_LOCKED] = len(mode.locked)
            r[kn.M_VALID] = 1.0
    return rows, table


def _engine_map(engine: object) -> np.ndarray:
    if isinstance(engine, MapEngine):
        return np.array(engine._wot + engine._drag + engine._fuel, dtype=np.float64)
    return np.zeros(1)
