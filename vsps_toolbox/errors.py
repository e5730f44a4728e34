"""The toolbox's exceptions.

Every error a user can cause is a subclass of :class:`VSPSError` *and* of
:class:`ValueError`, so ``except ValueError`` keeps working, and its message
names the offending parameter, its value and the valid range.

The errors of the other subpackages derive from :class:`VSPSError` too (for example
:class:`vsps_toolbox.models.InfeasibleDispatchError` and
:class:`vsps_toolbox.simulation.SimulationError`).
"""

from __future__ import annotations

__all__ = [
    "VSPSError",
    "ParameterError",
    "ParameterFileError",
    "OperatingPointError",
    "AssumptionError",
    "InfeasibleUnitError",
]


class VSPSError(ValueError):
    """Base class of all errors raised on bad user input.

    Catch it to handle any of the toolbox's own errors at once; it is a
    :class:`ValueError`, so ``except ValueError`` catches it as well.

    Parameters
    ----------
    *args : object
        The message (as for any exception).
    parameter : str, optional
        The name of the offending parameter as the library calls it (``"units_online"``,
        ``"dispatch_mw"``, ``"controller"``), when one parameter is at fault; the CLI maps it
        to its option (``--units-online``) without reading the message. Default None.
    value : object, optional
        The offending value (default None).

    Examples
    --------
    >>> from vsps_toolbox import VSPSError, load_unit
    >>> try:
    ...     load_unit("no-such-unit")
    ... except VSPSError as exc:
    ...     print(type(exc).__name__, isinstance(exc, ValueError))
    ParameterFileError True
    """

    def __init__(self, *args: object, parameter: str | None = None,
                 value: object = None) -> None:
        super().__init__(*args)
        #: The offending parameter's name (None: not one parameter).
        self.parameter = parameter
        #: The offending value.
        self.value = value

    def reason(self) -> str:
        """The message without its leading ``parameter = value`` (what an option's own
        message puts after ``--option VALUE:``).

        Returns
        -------
        str
            The message after ``"{parameter} = {value!r}: "`` when it starts so, else the
            whole message.

        Examples
        --------
        >>> from vsps_toolbox import ParameterError
        >>> ParameterError("units_online = 9: valid range 0 to 8 units",
        ...                parameter="units_online", value=9).reason()
        'valid range 0 to 8 units'
        """
        msg = str(self)
        head = f"{self.parameter} = {self.value!r}"
        if self.parameter is not None and msg.startswith(head):
            return msg[len(head):].lstrip(": ").strip() or msg
        return msg


class ParameterError(VSPSError):
    """A parameter is missing, unknown, of the wrong type or out of range.

    Raised on validating a unit parameter set (:func:`vsps_toolbox.load_unit`,
    :meth:`vsps_toolbox.UnitParameters.replace`) and on a bad argument of a
    function (a threshold, a grid size, a search option); the message names the
    table, the key, the value and the valid range.

    Examples
    --------
    >>> from vsps_toolbox import ParameterError, load_unit
    >>> try:
    ...     load_unit("paper-250MW").replace(u_r_max=5.0)
    ... except ParameterError as exc:
    ...     print(exc)
    [dfim] u_r_max = 5.0 is outside the valid range (0, 2] pu
    """


class ParameterFileError(VSPSError):
    """A parameter file cannot be read, parsed or written.

    Raised by :func:`vsps_toolbox.load_unit` (no such file or stock set, not
    valid TOML), :func:`vsps_toolbox.save_unit` and
    :func:`vsps_toolbox.params.write_atomic` (the file exists, the folder cannot
    be written) and :class:`vsps_toolbox.params.OutputSet`.

    Examples
    --------
    >>> from vsps_toolbox import ParameterFileError, load_unit
    >>> try:
    ...     load_unit("missing.toml")
    ... except ParameterFileError as exc:
    ...     print(exc)
    missing.toml: no such file
    """


class OperatingPointError(VSPSError):
    """An operating point is malformed or outside the unit's range.

    Raised by :meth:`vsps_toolbox.OperatingPoint.check`,
    :func:`vsps_toolbox.symbolic.parse_operating_point` and the evaluations of
    :class:`vsps_toolbox.EquivalentConstraints` (also where a point has no
    steady state).

    Examples
    --------
    >>> from vsps_toolbox import OperatingPoint, OperatingPointError, load_unit
    >>> try:
    ...     OperatingPoint(P_e=0.8, omega_r=1.3).check(load_unit("paper-250MW"))
    ... except OperatingPointError as exc:
    ...     print(exc)
    omega_r = 1.3 is outside the speed range of unit 'paper-250MW': [0.85, 1.15] pu
    """


class AssumptionError(VSPSError):
    """A derivation was asked for under assumptions that do not support it.

    Raised for an unknown assumption name
    (:meth:`vsps_toolbox.Assumptions.from_switches`), a reactive power given while
    the ``zero_reactive_power`` assumption is on, a pointwise ``r_Ur`` near
    synchronous speed, and a set of assumptions the derivation cannot solve.

    Examples
    --------
    >>> from vsps_toolbox import AssumptionError, Assumptions
    >>> try:
    ...     Assumptions.from_switches({"no_such": True})
    ... except AssumptionError as exc:
    ...     print(exc)
    unknown assumption 'no_such'; valid: stator_voltage_orientation, ...
    """


class InfeasibleUnitError(ParameterError):
    """The unit's limits make its rated operating range infeasible.

    Raised by :func:`vsps_toolbox.symbolic.check_rated_range` (and so on building
    :class:`vsps_toolbox.EquivalentConstraints`) when a current or the steady
    rotor voltage exceeds its limit somewhere in the rated range, or the unit has
    no steady state there; the message says which limit and the value it needs.
    A subclass of :class:`ParameterError`.

    Examples
    --------
    >>> from vsps_toolbox import InfeasibleUnitError, load_unit
    >>> from vsps_toolbox.symbolic import check_rated_range
    >>> try:
    ...     check_rated_range(load_unit("paper-250MW").replace(u_r_max=0.1))
    ... except InfeasibleUnitError as exc:
    ...     print(exc)
    [dfim] u_r_max = 0.1 makes the rated operating range infeasible: ... u_r_max >= 0.1637 ...
    """
