"""The AMPC's settings: one validated dataclass, a docstring entry per field."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ...errors import ParameterError
from ...params.specs import Spec, param
from ..settings import Settings

__all__ = ["AMPCSettings", "DEFAULT_MEASUREMENT_STD"]

#: Standard deviations (pu) of the measurement noise the Kalman filter assumes, by signal.
DEFAULT_MEASUREMENT_STD = {"omega_pcc": 1e-5, "omega_r": 1e-4, "P_e": 1e-3, "G": 1e-3}


def _nonneg(unit: str, meaning: str, high: float = 1e12) -> Spec:
    return Spec(unit, meaning, 0.0, high, low_open=False, high_open=False)


@dataclass(frozen=True)
class AMPCSettings(Settings):
    """Settings of the adaptive MPC (paper section II). Per unit on each machine's base; the
    disturbance on the 100 MVA system base; weights per pu squared.

    Every field is optional; the defaults are the documented ones. Each field is checked
    against its valid range on creation (in brackets: a closed end, in parentheses: an open
    one).

    Parameters
    ----------
    sample_time : float
        Control period and prediction step, s, in ``(0, 10]``. Default 0.1.
    delay : float
        Computation delay, s, in ``[0, sample_time]``. Default 0.
    N : int
        Prediction horizon, steps, in ``[0, 2000]``: with 0 (the default) the horizon is
        ``ceil(horizon_s / sample_time)`` steps, so a faster sample time does not shorten
        what the controller sees; a number above 0 overrides ``horizon_s``.
    horizon_s : float
        Prediction horizon in seconds, in ``(0, 600]``, used when ``N`` is 0. Default 6.
    Nc : int
        Control horizon, moves (``1 <= Nc <= N``): with ``blocking="hold"`` the moves after
        step ``Nc - 1`` are blocked (the command is held at its value of step ``Nc - 1``);
        with ``"spread"``, the ``Nc`` moves are spread geometrically over the horizon
        (:func:`~vsps_toolbox.controllers.ampc.qp.spread_moves`). Default 20.
    blocking : {"hold", "spread"}
        Where the ``Nc`` moves lie in the horizon (see ``Nc``). Default ``"spread"``.
    p_pcc : float
        Weight of the grid-frequency error ``omega_pcc - 1 - domega*_PCC`` (eq. 2), 1/pu^2.
        Default 1e6.
    p_i : float
        Weight of each unit's rotor-speed error ``omega_r[i] - omega_r*[i]`` (eq. 2), 1/pu^2.
        Default 10.
    p_share : float
        Weight of each unit's power command from its share of the imbalance by eq. (1): small,
        it fixes how the plant's power is split between its units (eq. (2) alone weighs only
        the speeds and the frequency, so moving power from one unit to another at equal speeds
        costs nothing and the closed loop keeps a neutral mode). 1/pu^2; default 1.
    reserve_weight : float
        Weight of each rotor's speed error ``omega_r[i] - omega_r*[i]`` at the horizon's end
        (a terminal cost), 1/pu^2: the plan keeps the rotor's kinetic reserve in view, so
        that it is not parked at its speed floor where no move is left that keeps the
        frequency above its past extreme. Default 0.
    r_p, r_g : float
        Weights of the moves of the power command ``P_ref[i]`` and of the gate command
        ``G_ref[i]`` from one step to the next (the first move from the applied command),
        1/pu^2. Default 1 each.
    plan_weight : float
        Weight of each command's distance from the previous plan (shifted one step): a
        proximal term that keeps consecutive plans consistent. Without it, two units on one
        penstock can take turns between two mirror-image plans, one sample each (the problem
        is not convex: the efficiency surface), and their commands chatter. 1/pu^2; default
        30.
    objective : {"one_sided", "literal", "peak"}
        ``"literal"``: eq. (2) as printed, the frequency error penalized on both sides of its
        steady-state target. ``"one_sided"``: the frequency below its target weighs
        ``p_pcc``, above it ``overshoot_weight * p_pcc``; eq. (2) taken literally penalizes
        the frequency for being above its target early in the transient and makes the
        controller cut power then. ``"peak"`` (default): the largest predicted deviation
        ``|omega_pcc - 1|`` over the horizon (one epigraph variable ``t``, ``p_pcc t^2 / 2``,
        what the case study measures and the bound minimizes), not below the largest
        deviation so far (after the first extreme the frequency may come back to it at no
        cost, so the rotor's speed is recovered, but not beyond), plus the two-sided tracking
        of eq. (2) at the weight ``overshoot_weight * p_pcc``.
    recovery_margin : float
        With ``"peak"``: the fraction of the deviation so far that a later deviation must
        stay short of to cost nothing, in ``[0, 1]`` (the peak variable's lower bound is
        ``(1 - recovery_margin)`` times the largest deviation so far): the frequency, once
        past its first extreme, comes back towards it only at a price, so it does not fall
        to it again while the rotors recover. Default 0 (a margin can park the rotor at its
        floor: measured, see the documentation).
    overshoot_weight : float
        Weight of the frequency above its target, as a fraction of ``p_pcc`` (``"one_sided"``;
        0 is strictly one-sided, 1 is the literal form), or of the frequency's two-sided
        error (``"peak"``), in ``[0, 1]``. Default 1e-3.
    terminal_speed : bool
        Terminal speed rows: from ``terminal_after`` seconds after the imbalance first passes
        ``no_reverse_threshold`` on, each rotor's speed margin to its floor at the horizon's
        last step decays at most at the rate ``terminal_decay`` (with a load increase; to its
        ceiling, with a decrease), in the ``terminal_form``, softened by the unit's mechanical
        slack at its exact penalty. Without them, where the grid needs the plant's power
        longer than the horizon, every plan spends the rotors down to their floor exactly at
        its last step; the horizon moves on by a sample, the same energy must last a sample
        longer, and the frequency creeps past its first extreme at every sample (see "Why the
        AMPC holds"). Default True (measured on the validation set: see the documentation).
    terminal_form : {"settled", "step"}
        What the terminal speed rows hold: ``"settled"`` (the default), the rotor's
        acceleration at the horizon's last step with the unit's gate at its last command, its
        water column at the flow that gate passes and its converter at its power command (the
        gate's remaining travel and the water still to accelerate count as power to come);
        ``"step"``, the rotor speed's last step (what the mechanical power delivers by then).
        Measured: the step form cuts the power at once at 225 MW per unit, where the water
        column lags the gate by more than the horizon's last steps (see the documentation).
    terminal_decay : float
        The rate, 1/s, at which the terminal speed rows let each rotor's speed margin (to its
        floor with a load increase, to its ceiling with a decrease) decay at the horizon's
        end, in ``[0, 10]``: the rows read ``domega_r/dt >= -terminal_decay (omega_r -
        omega_floor)``, so that the rotor may still give up speed at the horizon's end, less
        the nearer it is to its floor; 0 gives up no speed at the horizon's end. Default 0.4
        (measured: 0 makes the plans cut the power as soon as the rows apply at 225 MW per
        unit, where the grid needs the plant's power for longer than the water column takes
        to follow the gate).
    terminal_ramp : bool
        Ease the terminal speed rows in (with ``terminal_decay > 0``): ``t`` seconds after
        they first apply the decay they allow is ``max(terminal_decay, 1 / (t + T_s))``, so
        that the pace ``1 / decay`` at which a rotor may approach its floor grows from one
        sample to ``1 / terminal_decay`` instead of being imposed at once (measured: the
        rows' onset otherwise steps the frequency on the stiffer grid, H_sys x 2). Default
        True.
    terminal_after : float
        Seconds after the event from which the terminal speed rows apply (the arrest before
        then is unconstrained by them), in ``[0, 1000]``. Default 2.
    no_reverse : bool
        Keep each unit's power command from moving against the estimated imbalance: with a
        load increase (``d_hat > no_reverse_threshold``) ``P_ref[i]`` stays at or above the
        lower of its dispatch and its last command, and the reverse for a load decrease. Without
        it the quadratic objective may cut the power at first to store kinetic energy for the
        frequency's later fall (see the documentation). Default False: with the peak
        objective, cutting the power at first to store kinetic energy for the peak is what
        the bound does too.
    gate_no_reverse : bool
        Keep each unit's gate command from closing against the estimated imbalance: with a
        load increase (``d_hat > no_reverse_threshold``) ``G_ref[i]`` stays at or above the
        lower of its pre-disturbance opening (the opening at the operating point the
        controller was built at) and its last command, and the reverse for a load
        decrease. Without it, after the
        arrest, with the frequency held at its past extreme, the plan may close the gate for
        the water column's inverse response (a closing gate first raises the turbine's power)
        and lose the mechanical power for good (see "Why the AMPC holds"). Default True.
    gate_hold : float
        Seconds after the imbalance first passes ``no_reverse_threshold`` from which, with
        ``gate_no_reverse``, no gate command is below the last one (with a load increase; the
        reverse for a decrease): once the arrest is over the gate no longer closes while the
        imbalance lasts, in ``[0, 1000]``, 0 for never. Without it, where the grid needs
        the plant's power for tens of seconds, the plan holds the frequency at its extreme
        by closing the gate a little at every sample (the water column's inverse response),
        the mechanical power falls and the rotors stay at their floor (see "Why the AMPC
        holds"). The hold applies to the whole plan, not to its steps from the hold on: a
        plan that foresees it closes the gate before. An imbalance back below the threshold,
        or of the other sign, ends the event: the next one's clock starts afresh. Default 10.
    no_reverse_threshold : float
        The estimated imbalance (pu on 100 MVA) beyond which the no-reverse bound applies, in
        ``[0, 100]``. Default 0.05.
    droop : float
        Droop of the VSPS units in eq. (1) (pu frequency per pu of rated active power): the
        units' share of the steady-state power and the frequency target follow from it. In
        ``(0, 1)``; default 0.05.
    margin : float
        Fraction of each DFIM limit (``i_r_max``, ``i_s_max``, ``u_r_max``) the rows keep free,
        and of each side of the speed range (``1 - speed_min``, ``speed_max - 1``): the rows are
        first-order expansions of the limits, and the currents are convex in the deviations,
        so a row touching its limit lets the exact current exceed it by the expansion's
        second-order term; the prediction model's power loop ignores the rotor losses of the
        detailed machine, whose speed then ends a little below the predicted one. In
        ``[0, 0.5)``; default 0.01.
    slack_linear, slack_quadratic : float
        Exact-penalty weights of the slack on every softened constraint (per pu of violation
        and step; linear, 1/pu, in ``[0, 1e12]``, and quadratic, 1/pu^2, in ``(0, 1e12]``).
        The linear weight above the constraints' multipliers makes the soft optimum the hard
        one whenever the hard problem is feasible. Default 1e6 and 1e5.
    prediction : {"lti", "ltv"}
        ``"lti"``: the paper's prediction, one linearization at the current estimate over the
        whole horizon. ``"ltv"`` (default): each step of the horizon linearized along the
        previous plan, shifted one step (the improvement the paper names as its open limit).
    sqp_iterations : int
        With ``"ltv"``, QPs solved per sample, each linearized along the plan of the one
        before (a sequential QP at the same instant; 1, the default, is one QP along the
        previous sample's plan: the real-time iteration). In ``[1, 20]``.
    measured : tuple of str
        The signals the Kalman filter reads: plant-wide names (``omega_pcc``) or per-unit
        base names (``omega_r``: every unit's); it must include ``omega_pcc``. The grid
        governors' states are never measured. Default ``("omega_pcc", "omega_r", "P_e",
        "G")``.
    measurement_std : dict
        Standard deviation (pu, finite, > 0) of each measured signal's noise, by base name.
        Default :data:`~vsps_toolbox.controllers.ampc.settings.DEFAULT_MEASUREMENT_STD`.
    process_std : float
        Standard deviation per sample of the process noise on every state, pu, in ``(0, 1)``.
        Default 1e-5.
    disturbance_std : float
        Standard deviation per sample of the random walk of the unknown imbalance ``P_load``
        (pu on 100 MVA): how fast the filter follows a load step. In ``(0, 100)``; default
        0.5.
    initial_std : float
        Standard deviation of the initial state estimate, pu, in ``(0, 1)``. Default 1e-4.
    max_failures : int
        Solver failures in a row after which the shifted previous plan gives way to the safe
        droop law (it runs until a solve succeeds again); a failure with no previous plan (or
        more failures than the plan has steps) goes to the droop law at once. In
        ``[0, 1000]``; default 3.
    fallback_droop_gain : float
        The safe law's droop gain, power command (pu, machine base) per pu of frequency
        deviation, on the speed governor (the VIC's default droop: a larger droop asks more
        power than the rate-limited gate follows and can stall the rotor). In ``[0, 100]``;
        default 3.
    time_budget : float
        A solve taking longer than this (s) counts as a failure (0, the default: no budget; a
        budget makes a run depend on the machine's speed). In ``[0, 10]``.
    eps_abs, eps_rel, max_iter : float, float, int
        PIQP's absolute and relative tolerances (in ``(0, 1)``; default 1e-8 and 1e-9) and
        iteration limit (in ``[1, 10000]``; default 100).
    kkt_solver : {"sparse_multistage", "sparse_ldlt"}
        PIQP's KKT backend (the multistage one, the default, exploits the horizon's band
        structure).
    slack_scope : {"horizon", "step"}
        The softened constraints' slacks: one per unit and kind for the whole horizon
        (``"horizon"``, the default: the penalty weighs the largest violation) or one per
        unit, kind and step (``"step"``: it weighs the violation summed over the horizon).
        Where every limit can be kept both give the same plan (the exact penalty); shared
        slacks make the condensed problem small.
    formulation : {"auto", "sparse", "condensed"}
        The QP handed to PIQP: the sparse multistage one (states as variables, the
        dynamics as equalities), the condensed one (states eliminated with the stage models;
        PIQP's dense backend; :mod:`~vsps_toolbox.controllers.ampc.condensed`), or
        ``"auto"`` (the default): the one the cost model of
        :func:`~vsps_toolbox.controllers.ampc.condensed.prefer_condensed` expects faster
        for the problem's sizes (fitted to ``benchmarks/ampc.py``'s measurements). Both give
        the same plan.
    screening : float
        Row screening of the condensed QP, a band in the free variables' units (pu), in
        ``[0, 10]``: PIQP is handed only the inequality rows within this distance of their
        bound at the last accepted solution (the working set); the solution is then checked
        against every row, and the rows it violates or comes within the band of are added
        and the QP solved again, until none is violated. For a convex QP this is the same
        solution (a relaxation's optimum that keeps every row is the full problem's) on a
        fraction of the rows. Default 0.02 (on the validation set's transients about a
        fifth of the rows, and no second solve); 0 hands PIQP every row, as the sparse
        formulation always does.

    Raises
    ------
    ParameterError
        If a field has a bad type or a value outside its range, ``Nc > N``,
        ``delay > sample_time``, ``measured`` is not a non-empty sequence of names including
        ``omega_pcc``, or a measured signal has no valid standard deviation.

    Examples
    --------
    >>> from vsps_toolbox.controllers import AMPCSettings
    >>> s = AMPCSettings(N=20, Nc=5)
    >>> s.N, s.Nc, s.sample_time, s.prediction
    (20, 5, 0.1, 'ltv')
    >>> AMPCSettings().steps, AMPCSettings(sample_time=0.05).steps  # 6 s
    (60, 120)
    >>> s.replace(prediction="lti").prediction
    'lti'
    >>> AMPCSettings(N=5, Nc=10)
    Traceback (most recent call last):
    ...
    vsps_toolbox.errors.ParameterError: [AMPCSettings] Nc = 10 must not exceed N = 5
    """

    sample_time: float = param(Spec("s", "control period and prediction step", 0.0, 10.0,
                                    high_open=False), 0.1)
    delay: float = param(_nonneg("s", "computation delay", 10.0), 0.0)
    N: int = param(Spec("", "prediction horizon, steps (0: from horizon_s)", 0, 2000,
                        low_open=False, high_open=False, kind=int), 0)
    horizon_s: float = param(Spec("s", "prediction horizon in seconds (with N = 0)", 0.0,
                                  600.0, high_open=False), 6.0)
    Nc: int = param(Spec("", "control horizon, moves", 1, 2000, low_open=False, high_open=False,
                         kind=int), 20)
    blocking: str = param(Spec("", "where the moves lie in the horizon", kind=str,
                               choices=("hold", "spread")), "spread")
    p_pcc: float = param(_nonneg("1/pu^2", "weight of the grid-frequency error"), 1e6)
    p_i: float = param(_nonneg("1/pu^2", "weight of each unit's rotor-speed error"), 10.0)
    p_share: float = param(_nonneg("1/pu^2", "weight of each unit's power from its share"),
                           1.0)
    reserve_weight: float = param(_nonneg("1/pu^2", "terminal weight of the speed error"),
                                  0.0)
    r_p: float = param(_nonneg("1/pu^2", "weight of the power-command moves"), 1.0)
    r_g: float = param(_nonneg("1/pu^2", "weight of the gate-command moves"), 1.0)
    plan_weight: float = param(_nonneg("1/pu^2", "weight of the distance from the last plan"),
                               30.0)
    objective: str = param(Spec("", "frequency-tracking objective", kind=str,
                                choices=("one_sided", "literal", "peak")), "peak")
    recovery_margin: float = param(Spec("", "share of the past peak a later one stays short of",
                                        0.0, 1.0, low_open=False, high_open=False), 0.0)
    overshoot_weight: float = param(_nonneg("", "weight above the frequency target / p_pcc",
                                            1.0), 1e-3)
    no_reverse: bool = False
    terminal_speed: bool = True
    terminal_form: str = param(Spec("", "what the terminal speed rows hold", kind=str,
                                    choices=("settled", "step")), "settled")
    terminal_decay: float = param(Spec("1/s", "decay rate of the speed margin the terminal "
                                       "rows allow", 0.0, 10.0, low_open=False,
                                       high_open=False), 0.4)
    terminal_ramp: bool = True
    terminal_after: float = param(_nonneg("s", "time after the event from which the terminal "
                                          "speed rows apply", 1e3), 2.0)
    gate_no_reverse: bool = True
    gate_hold: float = param(_nonneg("s", "time after the event from which the gate holds",
                                     1e3), 10.0)
    no_reverse_threshold: float = param(_nonneg("pu", "imbalance that triggers no-reverse",
                                                100.0), 0.05)
    droop: float = param(Spec("pu/pu", "droop of the VSPS units in eq. (1)", 0.0, 1.0), 0.05)
    margin: float = param(Spec("", "fraction of the DFIM limits kept free", 0.0, 0.5,
                               low_open=False), 0.01)
    slack_linear: float = param(_nonneg("1/pu", "linear exact-penalty weight"), 1e6)
    slack_quadratic: float = param(Spec("1/pu^2", "quadratic penalty weight", 0.0, 1e12,
                                        high_open=False), 1e5)
    prediction: str = param(Spec("", "prediction model", kind=str, choices=("lti", "ltv")),
                            "ltv")
    sqp_iterations: int = param(Spec("", "QPs per sample along the last plan (ltv)", 1, 20,
                                     low_open=False, high_open=False, kind=int), 1)
    measured: tuple = ("omega_pcc", "omega_r", "P_e", "G")
    measurement_std: dict = field(default_factory=lambda: dict(DEFAULT_MEASUREMENT_STD))
    process_std: float = param(Spec("pu", "process noise std per sample", 0.0, 1.0), 1e-5)
    disturbance_std: float = param(Spec("pu", "imbalance random-walk std per sample", 0.0,
                                        100.0), 0.5)
    initial_std: float = param(Spec("pu", "initial estimate std", 0.0, 1.0), 1e-4)
    max_failures: int = param(Spec("", "failures before the droop law", 0, 1000,
                                   low_open=False, high_open=False, kind=int), 3)
    fallback_droop_gain: float = param(_nonneg("pu/pu", "droop gain of the safe law", 100.0),
                                       3.0)
    time_budget: float = param(_nonneg("s", "solve-time budget (0: none)", 10.0), 0.0)
    eps_abs: float = param(Spec("", "PIQP absolute tolerance", 0.0, 1.0), 1e-8)
    eps_rel: float = param(Spec("", "PIQP relative tolerance", 0.0, 1.0), 1e-9)
    max_iter: int = param(Spec("", "PIQP iteration limit", 1, 10000, low_open=False,
                               high_open=False, kind=int), 100)
    kkt_solver: str = param(Spec("", "PIQP KKT backend", kind=str,
                                 choices=("sparse_multistage", "sparse_ldlt")),
                            "sparse_multistage")
    slack_scope: str = param(Spec("", "slacks per step or per horizon", kind=str,
                                  choices=("horizon", "step")), "horizon")
    formulation: str = param(Spec("", "QP formulation", kind=str,
                                  choices=("auto", "sparse", "condensed")), "auto")
    screening: float = param(Spec("pu", "row screening band of the condensed QP (0: every row)",
                                  0.0, 10.0, low_open=False, high_open=False), 0.02)

    @property
    def steps(self) -> int:
        """The prediction horizon in steps: ``N`` when above 0, else
        ``ceil(horizon_s / sample_time)``."""
        if self.N > 0:
            return self.N
        return max(1, math.ceil(self.horizon_s / self.sample_time - 1e-9))

    def validate(self) -> None:
        """Check the relations between fields (and make ``measured`` a tuple).

        Raises
        ------
        ParameterError
            If ``no_reverse`` is not a bool, ``Nc > N``, ``delay > sample_time``, ``measured``
            is not a non-empty sequence of names including ``omega_pcc``, or a measured
            signal has no finite standard deviation > 0 in ``measurement_std``.
        """
        for name in ("no_reverse", "gate_no_reverse"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"[AMPCSettings] {name} = {getattr(self, name)!r}: "
                                     "expected True or False")
        if self.Nc > self.steps:
            raise ParameterError(f"[AMPCSettings] Nc = {self.Nc} must not exceed N = "
                                 f"{self.steps}" + ("" if self.N else
                                                    f" (horizon_s = {self.horizon_s:g} s)"))
        if self.steps > 2000:
            raise ParameterError(f"[AMPCSettings] horizon_s = {self.horizon_s:g} s is "
                                 f"{self.steps} steps of {self.sample_time:g} s; at most 2000")
        if self.delay > self.sample_time:
            raise ParameterError(f"[AMPCSettings] delay = {self.delay:g} s outside [0, "
                                 f"sample_time = {self.sample_time:g}] s")
        if not (isinstance(self.measured, tuple | list) and self.measured
                and all(isinstance(m, str) for m in self.measured)):
            raise ParameterError(f"[AMPCSettings] measured = {self.measured!r}: expected a "
                                 "non-empty tuple of signal names")
        if "omega_pcc" not in self.measured:
            raise ParameterError("[AMPCSettings] measured must include 'omega_pcc': the "
                                 "imbalance is estimated from the grid frequency")
        object.__setattr__(self, "measured", tuple(self.measured))
        for name in self.measured:
            std = self.measurement_std.get(name)
            if std is None or not (isinstance(std, int | float) and math.isfinite(std)
                                   and std > 0):
                raise ParameterError(f"[AMPCSettings] measurement_std[{name!r}] = {std!r}: every "
                                     "measured signal needs a finite standard deviation > 0 pu")
