"""The adaptive model predictive controller (paper section II, Fig. 2).

One controller for every VSPS unit of a plant. The speed governors are removed: it writes each
unit's power command ``P_ref[i]`` and gate command ``G_ref[i]``. At every sample:

1. **estimate**: the estimator (by default a Kalman filter; any
   :class:`~vsps_toolbox.controllers.ampc.Estimator`) on the linearized, ZOH-discretized model
   with an integrating disturbance state for the unknown imbalance ``dP_imb`` (offset-free),
   from the measurements;
2. **linearize** the plant's own CasADi model at the estimate (exact Jacobians) and
   **discretize** it (one ``expm``), at one point (``"lti"``) or along the previous plan
   (``"ltv"``);
3. **constraints**: refresh the equivalent constraints (6), (9), (11), (14) of every unit from
   the derivation's generated code, and the targets: ``domega*_PCC`` of eq. (1) with the
   estimated imbalance, each unit's ``omega_r*`` from the hill chart at its share of it;
4. **build** the QP (:mod:`vsps_toolbox.controllers.ampc.qp`) on its fixed pattern and
   **solve** it with PIQP; apply the first move;
5. on a failed solve (status, NaN, time budget), apply the shifted previous plan, then, after
   ``max_failures`` failures in a row, a safe droop law: ``dP* = -fallback_droop_gain
   domega_PCC`` on each unit's speed governor with the optimizer's feedforward, fading out over
   the last ``SPEED_GUARD`` (0.02 pu) before a speed limit; every fallback is recorded, and
   the MPC takes over again at the next successful solve.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Mapping
from importlib import resources

import control
import numpy as np
import piqp
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ...errors import ParameterError, VSPSError
from ...models.plant import Plant, build_plant
from ...models.signals import signal, split, unit_signals
from ...params.bases import SYSTEM_BASE_MVA
from ...search import Dimension
from ...symbolic import EquivalentConstraints
from ..base import Controller
from ..governor import VSPSSpeedGovernor
from ..registry import ControllerSpec, register
from .condensed import Condenser, prefer_condensed
from .estimator import Estimator, KalmanFilter
from .prediction import Predictor, StageModels
from .qp import SLACKS, MPCLayout, MPCProblem, TerminalRows, UnitLimits, spread_moves
from .settings import AMPCSettings

__all__ = ["AMPC", "SPEC"]

_STATUS_SOLVED = piqp.PIQP_SOLVED
#: Speed margin (pu) over which the fallback droop law fades out at a speed limit.
SPEED_GUARD = 0.02


class AMPC(Controller):
    """Adaptive MPC of the VSPS units of ``plant`` (see the module docstring).

    It writes every unit's ``P_ref[i]`` (pu of the machine base) and ``G_ref[i]`` (pu) and
    reads the signals of ``settings.measured`` (by default ``omega_pcc`` and every unit's
    ``omega_r``, ``P_e`` and ``G``); its sample time and delay are the settings'.

    Parameters
    ----------
    plant : Plant
        A VSPS plant (:class:`vsps_toolbox.models.Plant`) of 1 to 8 units. Its reduced model
        is the prediction model; a detailed plant gets the reduced model of the same grid,
        units and dispatch.
    settings : AMPCSettings, optional
        Documented defaults if omitted.
    estimator : Estimator, optional
        The state estimator of ``[x; d]`` (default a :class:`KalmanFilter`, the paper's); the
        AMPC keeps a copy, started at each :meth:`reset` with the settings' noise
        covariances.

    Attributes
    ----------
    settings : AMPCSettings
        The settings in use.
    estimator : Estimator
        Its state estimator (``estimator.z`` is the current ``[x_hat; d_hat]``).
    model_plant : Plant
        The reduced plant whose model is the prediction model.
    predictor : Predictor
        Linearizes and discretizes the prediction model.
    layout : MPCLayout
        The QP's variables and rows.
    problem : MPCProblem
        Builds the QP every step.
    governors : list of VSPSSpeedGovernor
        The units' speed governors, used by the safe droop law only.
    last_qp : dict
        The QP of the last step in PIQP's form (see :attr:`last_qp`).
    plan : dict or None
        The last solved plan: ``t`` (s, from the step's sample time), ``u`` (commands,
        ``(N, 2n)``, ``P_ref[1], G_ref[1], ...``) and ``x`` (states, ``(N, nx)``), absolute
        values (not deviations).
    diagnostics : dict
        The record of the last :meth:`step` (see there).

    Raises
    ------
    ParameterError
        If ``settings`` is not an :class:`~vsps_toolbox.controllers.AMPCSettings`, ``estimator``
        not an :class:`~vsps_toolbox.controllers.ampc.Estimator`, the plant's
        units are not variable-speed, a ``measured`` signal is not a base name of the plant's
        outputs, or the tracked outputs feed through from the commands.

    Examples
    --------
    The AMPC of the case study, one step at a grid frequency 0.001 pu low:

    >>> from vsps_toolbox.cases import ieee24
    >>> case = ieee24("vsps", "ampc")
    >>> ampc, plant = case.controllers[0], case.plant
    >>> ampc.settings.steps, ampc.settings.Nc, ampc.sample_time  # 6 s, 20 moves spread over it
    (60, 20, 0.1)
    >>> ampc.outputs
    ('P_ref[1]', 'G_ref[1]', 'P_ref[2]', 'G_ref[2]')
    >>> y0 = plant.outputs_at(plant.x0, plant.u0)
    >>> u0 = dict(zip(plant.model.inputs, plant.u0.tolist()))
    >>> ampc.reset({k: y0[k] for k in ampc.measurements}, {k: u0[k] for k in ampc.outputs})
    >>> y = {k: y0[k] for k in ampc.measurements}
    >>> y["omega_pcc"] -= 0.001
    >>> u = ampc.step(0.0, y)
    >>> ampc.diagnostics["status"], round(u["P_ref[1]"] - u0["P_ref[1]"], 3)
    ('solved', 0.003)
    >>> qp = ampc.last_qp
    >>> qp["P"].shape, qp["A"].shape, qp["G"].shape  # variables, equalities, inequalities
    ((1860, 1860), (1775, 1860), (1260, 1860))
    """

    def __init__(self, plant: Plant, settings: AMPCSettings | None = None,
                 estimator: Estimator | None = None) -> None:
        s = settings if settings is not None else AMPCSettings()
        if not isinstance(s, AMPCSettings):
            raise ParameterError(f"settings = {s!r}: expected AMPCSettings")
        if estimator is None:
            estimator = KalmanFilter()
        elif not isinstance(estimator, Estimator):
            raise ParameterError(f"estimator = {estimator!r}: expected an instance of "
                                 "vsps_toolbox.controllers.ampc.Estimator (KalmanFilter, "
                                 "StationaryKalmanFilter or your subclass)")
        #: the state estimator of ``[x; d]`` (a copy of the one given: started at each reset)
        self.estimator = copy.deepcopy(estimator)
        super().__init__(s.sample_time, s.delay)
        self.settings = s
        if plant.kind != "vsps":
            raise ParameterError(f"the AMPC controls variable-speed units; the plant's units are "
                                 f"{plant.kind!r}")
        self.plant = plant
        self.model_plant = plant if plant.level == "reduced" else build_plant(
            plant.grid, plant.units, plant.dispatch_mw, "vsps", "reduced")
        mp = self.model_plant
        m = mp.model
        n = self.n = mp.n_units
        self.name = "ampc"
        self.outputs = tuple(o for i in range(1, n + 1)
                             for o in (signal("P_ref", i), signal("G_ref", i)))
        self.measurements = self._measured(m)
        nx = self.nx = len(m.states)
        self._iu_ctrl = np.array([m.index("input", o) for o in self.outputs])
        self._iu_load = m.index("input", "P_load")
        self._iy_meas = np.array([m.index("output", y) for y in self.measurements])
        out = {"pcc": m.index("output", "omega_pcc"),
               "P_e": [m.index("output", y) for y in unit_signals("P_e", n)],
               "omega_r": [m.index("output", y) for y in unit_signals("omega_r", n)],
               "G": [m.index("output", y) for y in unit_signals("G", n)]}
        self._out = out
        self._ix_pcc = m.index("state", "omega_pcc")
        d_pattern = m.jacobian_sparsity["D"]
        used = [out["pcc"], *out["P_e"], *out["omega_r"], *out["G"]]
        if d_pattern[np.ix_(used, self._iu_ctrl)].any():
            raise ParameterError("the prediction model's tracked and constrained outputs feed "
                                 "through the commands; the AMPC needs them to be states")
        self._c_pattern = c_pattern = m.jacobian_sparsity["C"]
        units = mp.units
        cache: dict[int, EquivalentConstraints] = {}
        self.constraints = [cache.setdefault(id(u), EquivalentConstraints(u)) for u in units]
        self.has_dynamic = self.constraints[0].has_dynamic
        gate, power, limits = [], [], []
        for i, u in enumerate(units):
            band = u.servo.rate_max / u.servo.k_a
            gate.append((int(self._iu_ctrl[2 * i + 1]), m.index("state", signal("G", i + 1)),
                         band))
            power.append((int(self._iu_ctrl[2 * i]), u.converter.p_min, u.converter.p_max))
            d = u.dfim  # the speed range, narrowed by the margin's share of each side
            limits.append(UnitLimits(d.speed_min + s.margin * (1.0 - d.speed_min),
                                     d.speed_max - s.margin * (d.speed_max - 1.0), u.servo.g_min,
                                     u.servo.g_max, band, u.converter.p_min, u.converter.p_max,
                                     d.speed_min, d.speed_max))
        self.limits = limits
        self._ix_speed = [m.index("state", signal("omega_r", i + 1)) for i in range(n)]
        self.predictor = Predictor(m, s.sample_time, gate, power,
                                   columns=[*self._iu_ctrl, self._iu_load])
        N = s.steps
        moves = spread_moves(N, s.Nc) if s.blocking == "spread" else tuple(range(s.Nc))
        self.layout = MPCLayout(N, s.Nc, nx, n, moves=moves, peak=s.objective == "peak",
                                shared_slacks=s.slack_scope == "horizon")
        self.weights = self._weights(s)
        # the settling states: each unit's own but its rotor speed (servo, water, converter)
        tags = tuple(f"[{i + 1}]" for i in range(n))
        fast = [k for k, name in enumerate(m.states)
                if name.endswith(tags) and k not in self._ix_speed]
        terminal = TerminalRows(s.terminal_form, fast, self._ix_speed, s.sample_time,
                                s.terminal_decay)
        self.problem = MPCProblem(self.layout, out, c_pattern, self._iu_ctrl, limits,
                                  self.weights, self.has_dynamic, terminal=terminal)
        #: the QP PIQP solves: "sparse" (multistage backend) or "condensed" (dense backend)
        condensed = prefer_condensed(self.layout, screened=s.screening > 0)
        self.formulation = (s.formulation if s.formulation != "auto" else
                            "condensed" if condensed else "sparse")
        self.condenser = Condenser(self.layout) if self.formulation == "condensed" else None
        # eq. (1): domega* = -dP_imb / (sum_j S_j / delta_j + D_sys), S on the system base
        vsps_share = [u.unit.rated_power_mw / SYSTEM_BASE_MVA / s.droop for u in units]
        self.droop_sum = float(mp.grid.droop_sum + sum(vsps_share) + mp.grid.d_sys)
        self.p_set = np.array([mp.u0[k] for k in self._iu_ctrl[0::2]])
        self.g_set = np.array([mp.u0[k] for k in self._iu_ctrl[1::2]])
        self.governors = [VSPSSpeedGovernor(u, i + 1, self.p_set[i], s.sample_time)
                          for i, u in enumerate(units)]
        self.measurement_cov = np.diag([s.measurement_std[split(y)[0]] ** 2
                                        for y in self.measurements])
        self.process_cov = np.diag([s.process_std ** 2] * nx + [s.disturbance_std ** 2])
        self._solver: piqp.SparseSolver | piqp.DenseSolver | None = None
        self._qp: dict | None = None
        self._z: np.ndarray | None = None
        self.plan: dict | None = None

    # -- set-up helpers ----------------------------------------------------------------
    def _measured(self, m) -> tuple[str, ...]:
        names: list[str] = []
        for base in self.settings.measured:
            if split(base)[1] is not None:
                raise ParameterError(f"[AMPCSettings] measured: {base!r}: give base names "
                                     "(omega_r measures every unit's); a grid group's signals "
                                     "are never measured")
            if base in m.outputs:
                names.append(base)
            elif signal(base, 1) in m.outputs:
                names += unit_signals(base, self.n)
            else:
                plant_wide = ", ".join(o for o in m.outputs if split(o)[1] is None)
                per_unit = ", ".join(sorted({split(o)[0] for o in m.outputs
                                             if split(o)[1] == "1"}))
                raise ParameterError(f"[AMPCSettings] measured: no signal {base!r} in the plant; "
                                     f"plant-wide: {plant_wide}; per unit: {per_unit}")
        return tuple(names)

    @staticmethod
    def _weights(s: AMPCSettings) -> dict:
        # the QP's weights under the settings' own names (the literal objective's is the
        # quadratic one: the overshoot weighs as much as the shortfall)
        names = ("p_pcc", "overshoot_weight", "p_i", "r_p", "r_g", "slack_linear",
                 "slack_quadratic", "plan_weight", "p_share", "reserve_weight")
        w = {k: getattr(s, k) for k in names}
        if s.objective == "literal":
            w["overshoot_weight"] = 1.0
        return w

    # -- the contract --------------------------------------------------------------------
    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        """Start at the prediction model's steady state.

        The estimator starts at ``model_plant.x0`` and its imbalance ``P_load``, the
        applied commands at ``u0``; the plan, the failure count and the solver are cleared.

        Parameters
        ----------
        y0 : mapping of str to float
            Steady-state measurements (not used: the estimate starts at the model's steady
            state).
        u0 : mapping of str to float
            The steady-state commands ``P_ref[i]``, ``G_ref[i]`` (pu); other keys are ignored,
            missing ones taken from the model's steady state.
        """
        s, mp = self.settings, self.model_plant
        z0 = np.concatenate([mp.x0, [mp.u0[self._iu_load]]])
        P0 = np.diag([s.initial_std ** 2] * self.nx + [s.disturbance_std ** 2])
        self.estimator.start(z0, P0, self.process_cov, self.measurement_cov)
        self._started = True
        self.u_full = mp.u0.copy()
        for name, k in zip(self.outputs, self._iu_ctrl, strict=True):
            if name in u0:  # its own outputs' steady values (a simulator may pass more)
                self.u_full[k] = float(u0[name])
        self.u_prev = self.u_full[self._iu_ctrl].copy()
        # a unit dispatched outside the rows' narrowed speed range (at its speed limit): the
        # range widens to its steady speed; each step narrows it back as far as the estimated
        # speed allows (_optimize), never wider again
        self.problem.limits = [lim.widened(float(mp.x0[k]))
                               for lim, k in zip(self.limits, self._ix_speed, strict=True)]
        self.plan = None
        #: the largest deviations of the estimated frequency so far, below and above 1 pu
        self.peak_low = self.peak_high = 0.0
        #: when the imbalance first passed the no-reverse threshold (None: not yet, or it is
        #: back below it), s, and its sign then
        self.t_event = None
        self.event_sign = 0.0
        self.t_now = 0.0
        self.failures = 0
        self.retries = 0
        self.mode = "mpc"
        self._solver = None
        self._working = None  # the condensed QP's screened rows (settings.screening)
        self.screen_stats: dict = {}
        self._z = None
        self._lin = None
        self.diagnostics = {}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        """One sample: estimate, linearize, build and solve the QP, apply its first move.

        On a failed solve (or an error of the linearization or the constraints) it applies
        the fallback instead (the shifted plan, then the droop law) and records why.

        Parameters
        ----------
        t : float
            Sample instant, s.
        y : mapping of str to float
            The ``measurements``, pu.

        Returns
        -------
        dict of str to float
            Every unit's ``P_ref[i]`` (pu of the machine base) and ``G_ref[i]`` (pu).

        Raises
        ------
        KeyError
            If a measurement is missing from ``y``.

        Notes
        -----
        ``diagnostics`` holds ``status`` (``"solved"`` or why not), ``fallback``
        (``"none"``, ``"shifted_plan"`` or ``"droop"``), ``mode``, ``failures``, ``retries``,
        ``d_hat`` (the estimated imbalance, pu on 100 MVA), ``domega_target`` (pu),
        ``iterations``, ``objective``, the slacks (``slack_max``, ``slack_sum``,
        ``slack_electrical``, ``slack_mechanical``, pu), the active constraints (``n_active``
        and ``active``, a text) and the times of the stages (``t_*_s``, s); an error of the
        filter is recorded in ``estimate_error`` or ``predict_error``.
        """
        tic = time.perf_counter()
        rec: dict = {}
        # 1. estimate
        try:
            self._estimate(np.array([y[k] for k in self.measurements]))
        except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
            rec["estimate_error"] = f"{type(exc).__name__}: {exc}"
        x_hat, d_hat = self.estimator.z[:self.nx].copy(), float(self.estimator.z[self.nx])
        w_hat = float(x_hat[self._ix_pcc])
        if math.isfinite(w_hat):
            self.peak_low = max(self.peak_low, 1.0 - w_hat)
            self.peak_high = max(self.peak_high, w_hat - 1.0)
        t1 = time.perf_counter()
        rec["t_estimate_s"] = t1 - tic
        # 2-6. linearize, discretize, constraints, build, solve
        u_cmd, status = None, "not solved"
        try:
            u_cmd, status = self._iterate(t, x_hat, d_hat, rec, self.settings.sqp_iterations)
        except (VSPSError, np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
            status = f"error: {type(exc).__name__}: {exc}"
        rec["status"] = status
        if u_cmd is not None:
            self.failures = 0
            self.mode = "mpc"
            rec["fallback"] = "none"
        else:
            self.failures += 1
            u_cmd = self._fallback(x_hat, y, rec)
        self.u_prev = u_cmd
        self.u_full[self._iu_ctrl] = u_cmd
        # the filter's time update with what is applied
        try:
            self._predict(x_hat, d_hat, u_cmd)
        except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
            rec["predict_error"] = f"{type(exc).__name__}: {exc}"
        rec.update({"d_hat": d_hat, "failures": self.failures, "retries": self.retries,
                    "mode": self.mode,
                    "t_step_s": time.perf_counter() - tic})
        self.diagnostics = rec
        return dict(zip(self.outputs, (float(v) for v in u_cmd), strict=True))

    def plan_for(self, x_hat: np.ndarray, d_hat: float = 0.0, u_prev: np.ndarray | None = None,
                 t: float = 0.0, iterations: int = 1) -> dict:
        """The plan from an estimate: steps 2-6 of :meth:`step` (linearize, discretize,
        constraints, build, solve) without the estimator and without a fallback.

        Parameters
        ----------
        x_hat : ndarray
            A state of the prediction model (``model_plant.x0`` is its steady state).
        d_hat : float
            The imbalance, pu on 100 MVA (the plant input ``P_load``).
        u_prev : ndarray, optional
            The commands applied over the last step, ``P_ref[1], G_ref[1], ...`` (default: the
            last applied, or the steady state's).
        t : float
            The time stamp of the plan, s.
        iterations : int
            With ``prediction="ltv"``, solve again this many times at the same instant, each
            time linearized along the last plan (as a sequential QP): the plan converges to
            one consistent with the nonlinear model along it.

        Returns
        -------
        dict
            ``status`` (``"solved"`` or why not), ``u0`` (the first move, or ``None``),
            ``plan`` (as ``plan``) and ``diagnostics`` (this solve's record); the QP is in
            :attr:`last_qp` afterwards, as after a step.

        Raises
        ------
        VSPSError
            Errors of the linearization or of the equivalent constraints propagate (no
            fallback here); so do NumPy's ``LinAlgError`` and ``ValueError``.
        """
        if not getattr(self, "_started", False):
            mp = self.model_plant
            self.reset({}, {o: float(mp.u0[k]) for o, k in zip(self.outputs, self._iu_ctrl,
                                                               strict=True)})
        if u_prev is not None:
            self.u_prev = np.asarray(u_prev, float).copy()
            self.u_full[self._iu_ctrl] = self.u_prev
        rec: dict = {}
        u0, status = self._iterate(float(t), np.asarray(x_hat, float), float(d_hat), rec,
                                   iterations)
        return {"status": status, "u0": u0, "plan": self.plan if u0 is not None else None,
                "diagnostics": rec}

    def _iterate(self, t: float, x_hat: np.ndarray, d_hat: float, rec: dict,
                 iterations: int):
        """``iterations`` QPs at one instant, each (with ``"ltv"``) linearized along the plan
        of the one before, stage ``k`` at the plan's step ``k``; the last one's first move and
        status (``rec`` holds its record, with the number of QPs in ``sqp_iterations``)."""
        n = max(int(iterations), 1) if self.settings.prediction == "ltv" else 1
        self.t_now = float(t)
        u0, status = None, "not solved"
        for k in range(n):
            if k:  # a step reads the plan one step on (the next sample's): undo the shift
                self.plan = {"t": self.plan["t"],
                             "x": np.vstack([x_hat[None], self.plan["x"][:-1]]),
                             "u": np.vstack([self.plan["u"][:1], self.plan["u"][:-1]])}
            u0, status = self._optimize(t, x_hat, d_hat, rec)
            if u0 is None:
                break
        rec["sqp_iterations"] = k + 1
        return u0, status

    # -- stages --------------------------------------------------------------------------
    def _estimate(self, y: np.ndarray) -> None:
        z = self.estimator.z
        u = self.u_full.copy()
        u[self._iu_load] = z[self.nx]
        _, h, _, _, C, D = self.model_plant.model.linearization(z[:self.nx], u)
        Ca = np.hstack([C[self._iy_meas], D[self._iy_meas, self._iu_load][:, None]])
        self.estimator.correct(y, h[self._iy_meas], Ca)

    @staticmethod
    def _no_reverse(lo: np.ndarray, hi: np.ndarray, ref: np.ndarray, last: np.ndarray,
                    d_hat: float) -> tuple[np.ndarray, np.ndarray]:
        """``[lo, hi]`` narrowed against the imbalance: with a load increase no command below
        the lower of ``ref`` (the pre-disturbance command) and ``last`` (the last one), the
        reverse for a load decrease; ``last`` keeps a rate-limited command feasible."""
        if d_hat > 0:
            return np.maximum(lo, np.minimum(ref, last)), hi
        return lo, np.minimum(hi, np.maximum(ref, last))

    def _power_bounds(self, d_hat: float) -> tuple[np.ndarray, np.ndarray]:
        """The converter's range, narrowed by the no-reverse bound when it applies."""
        lo = np.array([lim.p_min for lim in self.limits])
        hi = np.array([lim.p_max for lim in self.limits])
        s = self.settings
        if s.no_reverse and abs(d_hat) > s.no_reverse_threshold:
            lo, hi = self._no_reverse(lo, hi, self.p_set, self.u_prev[0::2], d_hat)
        return lo, hi

    def _gate_bounds(self, d_hat: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The gate commands' bounds of the gate's no-reverse constraint, ``(N, n)`` per input
        step and unit (None when off or when the imbalance is below its threshold): with a
        load increase no command below the lower of the pre-disturbance opening and the last
        command (the reverse for a load decrease), so that the hard rate rows stay feasible;
        with ``gate_hold`` > 0, from ``gate_hold`` seconds after the imbalance was first
        detected on, none below the last command (the reverse for a decrease). An imbalance
        back below the threshold, or of the other sign, starts the next event's clock."""
        s = self.settings
        if abs(d_hat) <= s.no_reverse_threshold:
            self.t_event = None  # the event is over: the next one's hold starts afresh
            return None
        if self.t_event is None or np.sign(d_hat) != self.event_sign:
            self.t_event, self.event_sign = self.t_now, np.sign(d_hat)
        if not s.gate_no_reverse:
            return None
        N = self.layout.N
        lo = np.array([lim.g_min for lim in self.limits])
        hi = np.array([lim.g_max for lim in self.limits])
        last = self.u_prev[1::2]
        # once held, the last command is the reference too: the whole plan, not only its steps
        # from then on (a plan that foresees the hold closes the gate before it: measured, a
        # worse arrest on the load steps)
        held = s.gate_hold > 0.0 and self.t_now >= self.t_event + s.gate_hold - 1e-9
        lo, hi = self._no_reverse(lo, hi, last if held else self.g_set, last, d_hat)
        return np.tile(lo, (N, 1)), np.tile(hi, (N, 1))

    def _terminal(self, d_hat: float, sign: float) -> tuple[float, float]:
        """The terminal speed rows' sign and decay (``settings.terminal_speed``): ``sign``
        from ``terminal_after`` s after the event's start (``t_event``, set by the gate's
        bounds) while the imbalance exceeds the threshold, else 0 (no rows); the decay the
        setting's, eased in with ``terminal_ramp``."""
        s = self.settings
        on = (s.terminal_speed and abs(d_hat) > s.no_reverse_threshold
              and self.t_event is not None
              and self.t_now >= self.t_event + s.terminal_after - 1e-9)
        decay = s.terminal_decay
        if on and decay > 0.0 and s.terminal_ramp:
            # the pace 1/decay the rows allow grows from 0 with the time since they came on
            decay = max(decay, 1.0 / (self.t_now - self.t_event - s.terminal_after
                                      + s.sample_time))
        return (sign if on else 0.0), decay

    def _targets(self, d_hat: float) -> tuple[float, np.ndarray, np.ndarray]:
        """``domega*_PCC`` (eq. 1), each unit's power command at its share of ``d_hat`` and the
        optimal speed there (the hill chart's, at the static head)."""
        dw = -d_hat / self.droop_sum
        w, p = np.empty(self.n), np.empty(self.n)
        for i, (u, gov) in enumerate(zip(self.model_plant.units, self.governors, strict=True)):
            p[i] = gov.power_command(-dw / self.settings.droop * u.rated_power_pu)
            w[i] = gov.optimum(p[i])[0]
        return dw, w, p

    def _stages(self, x_hat: np.ndarray, u_lin: np.ndarray, rec: dict) -> StageModels:
        pr = self.predictor
        t0 = time.perf_counter()
        if self.settings.prediction == "ltv" and self.plan is not None:
            N = self.layout.N
            xs, us = self.plan["x"], self.plan["u"]
            X = np.empty((N + 1, self.nx))
            U = np.tile(u_lin, (N + 1, 1))
            X[0] = x_hat
            k = np.arange(1, N + 1)  # the previous plan, one step on
            X[1:] = xs[np.minimum(k, N - 1)]
            U[np.ix_(k, self._iu_ctrl)] = us[np.minimum(k + 1, N - 1)]
            U[1:] = pr.linearization_input(X[1:], U[1:])
            lin = pr.linearize(X, U)
        else:
            lin = pr.linearize(x_hat[None], u_lin[None])
        t1 = time.perf_counter()
        st = pr.discretize(lin)
        rec["t_linearize_s"] = t1 - t0
        rec["t_discretize_s"] = time.perf_counter() - t1
        self._lin = st
        return st

    def _rows(self, st: StageModels):
        """The equivalent-constraint rows of every unit at every point of ``st`` (one
        generated-code call per distinct unit: units sharing parameters share the call)."""
        o = self._out
        S = len(st.h)
        k = 4 if self.has_dynamic else 3
        A = np.empty((S, self.n, k, 4))
        lo = np.empty((S, self.n, k))
        up = np.empty((S, self.n, k))
        pcc = st.h[:, o["pcc"]]
        groups: dict[int, list[int]] = {}
        for i, ec in enumerate(self.constraints):
            groups.setdefault(id(ec), []).append(i)
        for members in groups.values():
            ec = self.constraints[members[0]]
            pe = st.h[:, [o["P_e"][i] for i in members]].T.ravel()
            wr = st.h[:, [o["omega_r"][i] for i in members]].T.ravel()
            if len(pe) == 1:
                r = ec.rows(float(pe[0]), float(wr[0]), float(pcc[0]), check=False)
                a, lw, hi = r.A[None], r.lower[None], r.upper[None]
            else:
                a, lw, hi = ec.rows_batch(pe, wr, np.tile(pcc, len(members)))
            for j, i in enumerate(members):
                A[:, i], lo[:, i], up[:, i] = (v[j * S:(j + 1) * S] for v in (a, lw, hi))
        # the margin: each bound moves inward by a fraction of its limit
        for i, unit in enumerate(self.model_plant.units):
            d = unit.dfim
            cut = self.settings.margin * np.array([d.i_r_max, d.i_s_max, d.u_r_max,
                                                   d.u_r_max])[:k]
            up[:, i] -= cut
            lo[:, i] += cut
        return A, lo, up

    def _optimize(self, t: float, x_hat: np.ndarray, d_hat: float, rec: dict):
        s = self.settings
        u_base = self.u_full.copy()
        u_base[self._iu_load] = d_hat
        u_lin = self.predictor.linearization_input(x_hat, u_base)
        st = self._stages(x_hat, u_lin, rec)
        t0 = time.perf_counter()
        rows = self._rows(st)
        dw, w_opt, p_star = self._targets(d_hat)
        t1 = time.perf_counter()
        u_plan = None
        if self.plan is not None:
            k = np.minimum(np.arange(1, self.layout.N + 1), self.layout.N - 1)
            u_plan = self.plan["u"][k]
        sign = -1.0 if d_hat < -s.no_reverse_threshold else 1.0
        floor = (1.0 - s.recovery_margin) * getattr(self, "peak_low" if sign > 0 else
                                                    "peak_high", 0.0)
        self.problem.limits = [lim.restored(nar, float(x_hat[k])) for lim, nar, k in
                               zip(self.problem.limits, self.limits, self._ix_speed, strict=True)]
        g_bounds = self._gate_bounds(d_hat)  # sets t_event, which the terminal rows read
        t_sign, t_decay = self._terminal(d_hat, sign)
        qp = self.problem.assemble(st, x_hat, u_lin, self.u_prev, dw, w_opt, *rows,
                                   p_bounds=self._power_bounds(d_hat),
                                   g_bounds=g_bounds, u_plan=u_plan,
                                   p_target=p_star, peak_floor=floor, peak_sign=sign,
                                   terminal_sign=t_sign, terminal_decay=t_decay)
        t2 = time.perf_counter()
        rec.update({"t_constraints_s": t1 - t0, "t_build_s": t2 - t1, "domega_target": dw,
                    "terminal_decay": t_decay if t_sign else None})
        self._qp, self._z = qp, None
        self._origin = (x_hat, u_lin)  # the QP's origins (what its variables deviate from)
        z, status, iters = self._solve_qp(qp)
        t3 = time.perf_counter()
        rec["t_solve_s"] = t3 - t2
        rec["iterations"] = iters
        if self.screen_stats:
            rec["qp_rows"], rec["qp_solves"] = (self.screen_stats["rows"],
                                                self.screen_stats["solves"])
        if status != "solved":
            return None, status
        if not np.all(np.isfinite(z)):
            return None, "non-finite solution"
        if s.time_budget and t3 - t2 > s.time_budget:
            return None, f"time budget exceeded ({t3 - t2:.4g} s > {s.time_budget:g} s)"
        self._z = z
        L = self.layout
        u_plan = u_lin[self._iu_ctrl][None] + L.u(z)
        x_plan = x_hat[None] + L.x(z)
        self.plan = {"t": float(t), "u": u_plan, "x": x_plan}
        slack = L.s(z)
        active = self.problem.active(qp, z)
        Pu = qp["P"]  # upper triangle: z'Pz = 2 z'Uz - sum(diag z^2)
        zPz = 2.0 * z @ (Pu @ z) - float(Pu.diagonal() @ (z * z))
        rec.update({"objective": float(0.5 * zPz + qp["c"] @ z + qp["const"]),
                    "slack_max": float(slack.max()), "slack_sum": float(slack.sum()),
                    "n_active": len(active), "active": _describe(active)})
        for k, name in enumerate(SLACKS):
            rec[f"slack_{name}"] = float(slack[:, k, :].max())
        self.last_active = active
        return u_plan[0].copy(), status

    def _solve_qp(self, qp: dict) -> tuple[np.ndarray, str, int]:
        """Solve with PIQP on the pattern fixed at the first step (``update`` afterwards), in
        the AMPC's formulation: the sparse QP itself, or its condensed form
        (:class:`~vsps_toolbox.controllers.ampc.condensed.Condenser`) on the dense backend,
        whose solution is mapped back to the sparse problem's variables.

        An updated solver that fails is set up afresh and tried once more: its scaling, kept
        from the set-up, can go stale (seen once on 8 units, N = 100: "primal infeasible" on a
        QP that a fresh set-up, and Clarabel, solve in 17 iterations).
        """
        if self.condenser is not None:
            dense, z0, Z = self.condenser.condense(qp)
            if self.settings.screening > 0:
                y, status, iters = self._solve_screened(dense)
                return (z0 + Z @ y if y is not None else np.full(len(z0), np.nan)), status, iters
            data = {k: dense[k] for k in ("P", "c", "G", "h_l", "h_u", "x_l", "x_u")}
        else:
            data = {k: qp[k] for k in ("P", "c", "A", "b", "G", "h_l", "h_u", "x_l", "x_u")}
        fresh = self._solver is None
        if fresh:
            self._solver = self._new_solver(data)
        else:
            self._solver.update(**data)
        status = self._solver.solve()
        iters = int(self._solver.result.info.iter)
        if status != _STATUS_SOLVED and not fresh:
            self.retries += 1
            self._solver = self._new_solver(data)
            status = self._solver.solve()
            iters += int(self._solver.result.info.iter)
        res = self._solver.result
        ok = status == _STATUS_SOLVED
        if not ok:
            self._solver = None  # set up afresh at the next step
        z = np.array(res.x)
        if self.condenser is not None:
            z = z0 + Z @ z
        return z, ("solved" if ok else str(status).split(".")[-1]), iters

    def _solve_screened(self, dense: dict) -> tuple[np.ndarray | None, str, int]:
        """The condensed QP solved on a working set of its rows (``settings.screening``).

        The working set is the rows within the band of their bound at the last accepted
        solution (every row at the first QP, or when the row count changed); after each
        solve every row is checked, and the rows violated beyond the tolerance, or within the
        band, are added and the QP solved again, until the solution keeps every row: then it
        is the full QP's solution (a relaxation's optimum feasible for the full problem).
        """
        s = self.settings
        G, hl, hu = dense["G"], dense["h_l"], dense["h_u"]
        norm = np.linalg.norm(G, axis=1)
        norm[norm == 0.0] = 1.0
        # a row's violation tolerated: PIQP's own feasibility tolerance on its scale
        tol = 10.0 * (s.eps_abs + s.eps_rel * np.maximum(np.abs(hl), np.abs(hu)).clip(max=1e3))
        tol = np.where(np.isfinite(tol), tol, 10.0 * s.eps_abs)
        work = self._working
        if work is None or len(work) != len(hl):
            work = np.ones(len(hl), bool)
        iters, solves = 0, 0
        while True:
            data = {k: dense[k] for k in ("P", "c", "x_l", "x_u")}
            data.update(G=G[work], h_l=hl[work], h_u=hu[work])
            self._solver = self._new_solver(data)
            status = self._solver.solve()
            iters += int(self._solver.result.info.iter)
            solves += 1
            if status != _STATUS_SOLVED:
                self._working = None
                self._solver = None
                self.screen_stats = {"rows": int(work.sum()), "solves": solves}
                return None, str(status).split(".")[-1], iters
            y = np.array(self._solver.result.x)
            g = G @ y
            viol = np.maximum(g - hu, hl - g)
            with np.errstate(invalid="ignore"):
                margin = np.minimum((hu - g) / norm, (g - hl) / norm)
            near = margin < s.screening
            missing = ~work & (viol > tol)
            if not missing.any():
                self._working = near | (viol > tol)
                self.screen_stats = {"rows": int(work.sum()), "solves": solves}
                return y, "solved", iters
            work = work | near | missing

    def _new_solver(self, data: dict) -> piqp.SparseSolver | piqp.DenseSolver:
        dense = self.condenser is not None
        solver = piqp.DenseSolver() if dense else piqp.SparseSolver()
        st = solver.settings
        st.eps_abs, st.eps_rel = self.settings.eps_abs, self.settings.eps_rel
        st.max_iter = self.settings.max_iter
        if not dense:
            st.kkt_solver = getattr(piqp.KKTSolver, self.settings.kkt_solver)
        # the cost's weights span 1e-1 .. 1e5: without cost scaling PIQP stalls on some steps
        # (duality gap stuck) that Clarabel solves in 20 iterations
        st.preconditioner_scale_cost = True
        # the data's magnitudes change little from step to step: the scaling computed at
        # set-up serves every update (a fresh one costs half a millisecond each)
        st.preconditioner_reuse_on_update = True
        st.verbose = False
        solver.setup(**data)  # keywords only: PIQP's positional order is a trap
        return solver

    def _fallback(self, x_hat: np.ndarray, y: Mapping[str, float], rec: dict) -> np.ndarray:
        s = self.settings
        plan = self.plan
        if plan is not None and self.failures <= s.max_failures and self.failures < self.layout.N:
            rec["fallback"] = "shifted_plan"
            self.mode = "shifted_plan"
            return plan["u"][self.failures].copy()
        m = self.model_plant.model
        w_pcc = y.get("omega_pcc", x_hat[m.index("state", "omega_pcc")])
        if self.mode != "droop":
            for i, gov in enumerate(self.governors):
                gov.resume(self.u_prev[2 * i + 1], self.u_prev[2 * i])
            self.mode = "droop"
        rec["fallback"] = "droop"
        u = np.empty(2 * self.n)
        for i, (unit, gov) in enumerate(zip(self.model_plant.units, self.governors, strict=True)):
            wr = signal("omega_r", i + 1)
            w_r = y.get(wr, x_hat[m.index("state", wr)])
            dp = -s.fallback_droop_gain * (w_pcc - 1.0)
            d = unit.dfim
            # the speed guard: no power from a rotor at its speed limit
            if dp > 0:
                dp *= min(max((w_r - d.speed_min) / SPEED_GUARD, 0.0), 1.0)
            else:
                dp *= min(max((d.speed_max - w_r) / SPEED_GUARD, 0.0), 1.0)
            out = gov.command({wr: w_r}, dp)
            u[2 * i] = out[signal("P_ref", i + 1)]
            u[2 * i + 1] = out[signal("G_ref", i + 1)]
        return u

    def _predict(self, x_hat: np.ndarray, d_hat: float, u_cmd: np.ndarray) -> None:
        st = self._lin
        if st is None:  # no linearization this step: hold the estimate
            self.estimator.predict(self.estimator.z, np.eye(self.nx + 1))
            return
        Bc = st.Bd[0][:, self._iu_ctrl]
        x_next = x_hat + Bc @ (u_cmd - st.ubar[0][self._iu_ctrl]) + st.g[0]
        Aa = np.zeros((self.nx + 1, self.nx + 1))
        Aa[:self.nx, :self.nx] = st.Ad[0]
        Aa[:self.nx, self.nx] = st.Bd[0][:, self._iu_load]
        Aa[self.nx, self.nx] = 1.0
        self.estimator.predict(np.concatenate([x_next, [d_hat]]), Aa)
        self._lin = None

    # -- inspection ----------------------------------------------------------------------
    @staticmethod
    def full_P(P_upper: sp.csc_matrix) -> sp.csc_matrix:
        """The full symmetric matrix of PIQP's upper-triangular ``P``.

        Parameters
        ----------
        P_upper : scipy.sparse.csc_matrix
            The upper triangle (diagonal included).

        Returns
        -------
        scipy.sparse.csc_matrix
            The symmetric matrix.
        """
        return MPCProblem.full_P(P_upper)

    @property
    def last_qp(self) -> dict:
        """The QP of the last step, in PIQP's form.

        ``min 1/2 x'Px + c'x`` subject to ``A x = b``, ``h_l <= G x <= h_u``,
        ``x_l <= x <= x_u``; keys ``P`` (the **full symmetric** matrix, scipy CSC; PIQP was given its upper
        triangle), ``c``, ``A``, ``b``, ``G``, ``h_l``, ``h_u``, ``x_l``, ``x_u`` (numpy;
        infinite bounds are ``-inf``/``inf``) and ``x``, PIQP's solution (``None`` if the solve
        failed). The objective printed in the diagnostics adds a constant, ``const``.

        Raises
        ------
        ParameterError
            Before the first :meth:`step` (or :meth:`plan_for`).
        """
        if self._qp is None:
            raise ParameterError("the AMPC has not solved a QP yet: call step() first")
        out = {k: self._qp[k] for k in ("c", "A", "b", "G", "h_l", "h_u", "x_l", "x_u",
                                        "const")}
        out["P"] = self.full_P(self._qp["P"])
        out["x"] = None if self._z is None else self._z.copy()
        return out

    # -- linear analysis -----------------------------------------------------------------
    def linear_equivalent(self, plant: Plant | None = None, x: np.ndarray | None = None,
                          u: np.ndarray | None = None) -> control.StateSpace:
        """The unconstrained controller, linearized at an operating point, as a discrete
        ``StateSpace`` (``dt = sample_time``) from the measurements to the commands.

        It joins the estimator's gain on the model fixed at the point
        (:meth:`~vsps_toolbox.controllers.ampc.Estimator.stationary_gain`; for the Kalman
        filters, the stationary filter: the discrete Riccati equation) with the first move of
        the QP without its inequality constraints and slack variables, on the model fixed at
        the point, with the literal quadratic objective (the one-sided form's branch below the
        target, the one a frequency drop meets). States: the filter's prior estimate ``[x; d]`` and the
        commands of the last step. The computation delay is not modelled.

        Parameters
        ----------
        plant : Plant, optional
            Ignored (the prediction model is the AMPC's own, ``model_plant``).
        x, u : ndarray, optional
            A point of the prediction model: its state and all its inputs (default its
            steady state ``model_plant.x0``, ``model_plant.u0``).

        Returns
        -------
        control.StateSpace
            Discrete (``dt = sample_time``), in deviations: inputs the ``measurements``,
            outputs the ``outputs``; states ``ampc_xhat.*``, ``ampc_dhat`` and
            ``ampc_uprev.*``.

        Raises
        ------
        ParameterError
            If ``x`` or ``u`` do not have the prediction model's shapes, or the unconstrained
            QP has no unique solution (a move weight ``r_p`` or ``r_g`` of zero).
        numpy.linalg.LinAlgError
            If the stationary Kalman filter does not exist at the point.
        """
        mp = self.model_plant
        m = mp.model
        x_op = mp.x0.copy() if x is None else np.asarray(x, float)
        u_op = mp.u0.copy() if u is None else np.asarray(u, float)
        if x_op.shape != mp.x0.shape or u_op.shape != mp.u0.shape:
            raise ParameterError(f"x, u: expected {mp.x0.shape} and {mp.u0.shape} (the AMPC's "
                                 "prediction model)")
        pr = self.predictor
        u_lin = pr.linearization_input(x_op, u_op)
        st = pr.at(x_op, u_lin)
        nx, nz, nu = self.nx, self.nx + 1, 2 * self.n
        Aa = np.zeros((nz, nz))
        Aa[:nx, :nx] = st.Ad[0]
        Aa[:nx, nx] = st.Bd[0][:, self._iu_load]
        Aa[nx, nx] = 1.0
        Ba = np.vstack([st.Bd[0][:, self._iu_ctrl], np.zeros((1, nu))])
        _, _, _, _, C, D = m.linearization(x_op, u_lin)
        Ca = np.hstack([C[self._iy_meas], D[self._iy_meas, self._iu_load][:, None]])
        Du = D[np.ix_(self._iy_meas, self._iu_ctrl)]
        K = self.estimator.stationary_gain(Aa, Ca, self.process_cov, self.measurement_cov)
        F = self._unconstrained_law(st, x_op, u_lin)  # (nu, nz + nu)
        Fz, Fu = F[:, :nz], F[:, nz:]
        M1 = np.eye(nz) - K @ Ca
        Mu = -K @ Du
        Cc = np.hstack([Fz @ M1, Fu + Fz @ Mu])
        Dc = Fz @ K
        Ac = np.block([[Aa @ M1 + Ba @ Fz @ M1, Aa @ Mu + Ba @ (Fu + Fz @ Mu)], [Cc]])
        Bc = np.vstack([Aa @ K + Ba @ Dc, Dc])
        states = [f"ampc_xhat.{n}" for n in m.states] + ["ampc_dhat"] + \
            [f"ampc_uprev.{o}" for o in self.outputs]
        return control.ss(Ac, Bc, Cc, Dc, self.sample_time, inputs=list(self.measurements),
                          outputs=list(self.outputs), states=states, name=self.name)

    def _unconstrained_law(self, st: StageModels, x_op: np.ndarray, u_lin: np.ndarray
                           ) -> np.ndarray:
        """``d u_0 / d [x_hat, d_hat, u_prev]`` of the equality-constrained QP (literal
        objective, no slacks, no inequalities) on the model fixed at one point.

        The QP's data are affine in the estimate and the last commands: with the state and
        command variables ``v`` its KKT system is ``[[H, A^T], [A, 0]] [v; lam] = [-c; b]``,
        ``H`` and ``A`` fixed, so ``dv = KKT^-1 [-dc; db]`` exactly, with (per prediction step)

        - ``b = (A_d - I) dx + B_d du + g`` (the dynamics' offset): ``db/dx_hat = A_d - I``,
          ``db/dd_hat = B_d,load``;
        - ``c_x = p_pcc e0 c_pcc + p_i sum_i (omega_r,i - omega_r,i*) c_r,i`` (frequency and
          speed tracking; ``e0`` the frequency error at the origin):
          ``dc_x/dx_hat = p_pcc c_pcc c_pcc^T + p_i sum_i c_r,i c_r,i^T``,
          ``dc_x/dd_hat = -p_pcc c_pcc domega*/dd - p_i sum_i c_r,i domega_r,i*/dd``;
        - ``c_u0 = r (u_lin - u_prev)``: ``dc_u0/du_prev = -diag(r)``;
        - ``c_p = p_share (u_lin,p - P*_i)`` on every power command:
          ``dc_p/dd_hat = -p_share dP*_i/dd``.

        The targets' slopes: ``domega*/dd = -1 / droop_sum`` (eq. 1),
        ``dP*_i/dd = rated_i / (droop droop_sum)`` where the converter's range does not clip
        it (else 0), and ``domega_r,i*/dd`` through the hill chart's optimum speed, the one
        scalar function not in closed form (a central difference of it, 0 where the speed is
        at its floor).
        """
        s, w = self.settings, self.weights
        # the tracking form's layout (no peak chain: the peak variable is an inequality's)
        L = MPCLayout(self.layout.N, self.layout.Nc, self.nx, self.n,
                      moves=self.layout.moves, peak=False)
        nx, nu, N = self.nx, L.nu, L.N
        nz = nx + 1
        lit = MPCProblem(L, self._out, self._c_pattern,
                         self._iu_ctrl, self.limits, {**w, "overshoot_weight": 1.0},
                         self.has_dynamic)
        keep = np.concatenate([L.ix[:, None] + np.arange(nx),
                               L.iu[:, None] + np.arange(nu)], axis=None)
        keep.sort()
        rows = self._rows(st)
        u_ctrl = u_lin[self._iu_ctrl]
        d0 = float(u_lin[self._iu_load])
        dw, w_opt, p_star = self._targets(d0)
        qp = lit.assemble(st, x_op, u_lin, u_ctrl, dw, w_opt, *rows, p_target=p_star)
        Pk = self.full_P(qp["P"])[keep][:, keep]
        Ak = qp["A"][:, keep]
        kkt = sp.bmat([[Pk, Ak.T], [Ak, None]], format="csc")
        try:
            lu = spla.splu(kkt)
        except RuntimeError as exc:
            raise ParameterError(f"the unconstrained AMPC has no unique solution ({exc}): the "
                                 "move weights r_p and r_g must be > 0") from None
        # the targets' slopes with respect to d_hat
        ddw = -1.0 / self.droop_sum
        dp = np.zeros(self.n)
        dwr = np.zeros(self.n)
        h = 1e-6
        for i, (u, gov) in enumerate(zip(self.model_plant.units, self.governors, strict=True)):
            c = u.converter
            if c.p_min < p_star[i] < c.p_max:
                dp[i] = u.rated_power_pu / (s.droop * self.droop_sum)
                if dp[i]:
                    dwr[i] = (gov.optimum(p_star[i] + h)[0]
                              - gov.optimum(p_star[i] - h)[0]) / (2 * h) * dp[i]
        # the data's Jacobians over theta = [x_hat, d_hat, u_prev]
        pos = np.full(L.nz, -1)
        pos[keep] = np.arange(len(keep))
        dc = np.zeros((len(keep), nz + nu))
        Cs = st.C[0][lit.sel]
        cp, cw = Cs[lit.i_pcc], Cs[lit.i_wr]  # (nx,), (n, nx)
        p, p_i = w["p_pcc"], w["p_i"]
        Hxx = p * np.outer(cp, cp) + p_i * cw.T @ cw
        cx_d = -p * cp * ddw - p_i * cw.T @ dwr
        for m in range(N):
            r_x = pos[L.ix[m] + np.arange(nx)]
            dc[r_x, :nx] = Hxx
            dc[r_x, nx] = cx_d
            if w.get("p_share", 0.0) > 0.0:
                dc[pos[L.iu[m] + 2 * np.arange(self.n)], nx] = -w["p_share"] * dp
        r = np.tile([w["r_p"], w["r_g"]], self.n)
        dc[pos[L.iu[0] + np.arange(nu)], nz + np.arange(nu)] = -r
        db = np.zeros((len(qp["b"]), nz + nu))
        step = np.hstack([st.Ad[0] - np.eye(nx), st.Bd[0][:, [self._iu_load]]])
        for m in range(N):
            db[m * nx:(m + 1) * nx, :nz] = step
        sol = lu.solve(np.vstack([-dc, db]))
        iu0 = pos[L.iu[0] + np.arange(nu)]
        return sol[iu0]


def _describe(active: list[tuple[str, int, int]]) -> str:
    """``"gate_rate unit 1 k+0..9; rotor_current unit 2 k+3"``: active constraints by name,
    unit and step (consecutive steps joined)."""
    groups: dict[tuple[str, int], list[int]] = {}
    for name, unit, step in active:
        groups.setdefault((name, unit), []).append(step)
    parts = []
    for (name, unit), steps in groups.items():
        steps = sorted(steps)
        runs, start = [], steps[0]
        for a, b in zip(steps, steps[1:] + [math.inf], strict=True):
            if b != a + 1:
                runs.append(f"k+{start}" if start == a else f"k+{start}..{a}")
                start = b
        parts.append(f"{name} unit {unit} {','.join(runs)}")
    return "; ".join(parts)


def _build(plant, settings: AMPCSettings, sample_time: float, unit=None) -> AMPC:
    """The plant's one AMPC (the registry's builder; its sample time is a setting)."""
    return AMPC(plant, settings)


#: The registry's entry of the adaptive MPC. Its tuning space is the formulation's levers
#: (the paper tuned N, Nc, p_pcc and p_i of its quadratic objective): the horizon in seconds,
#: the peak's weight p_pcc (in decades, against the moves' and the plan's weights) and the
#: gate's hold, the three the validation set's scenarios move (docs: "Why the AMPC holds").
SPEC = register(ControllerSpec(
    "ampc", "adaptive model predictive control of all units (paper section II)",
    _build, settings=AMPCSettings, scope="plant", discrete=True, label="VSPS + AMPC",
    color="C2", title="AMPC",
    tuning_space=(Dimension("horizon_s", 2.0, 12.0, step=2.0),
                  Dimension("p_pcc", 1e4, 1e8, step=1.0, log=True),
                  Dimension("gate_hold", 2.0, 20.0, step=4.0)),
    tuned={system: resources.files("vsps_toolbox.controllers") / "tuned" / f"{system}-ampc.toml"
           for system in ("rts", "calibrated")},
    paper_pct={"fsps": 49.07, "vic": 21.30}, case_study=True,
    # the linear equivalent is the unconstrained QP's first move on the model fixed at the
    # point, with the quadratic objective and without the proximal term
    small_signal={"objective": "literal", "plan_weight": 0.0, "prediction": "lti"}))
