"""Linearization of a plant model into a python-control ``StateSpace`` with named signals.

The Jacobians come from CasADi's automatic differentiation of the same model the simulator
integrates (exact, not finite differences): :attr:`vsps_toolbox.models.Model.taylor`,
generated once per model and cached.
"""

from __future__ import annotations

from collections.abc import Sequence

import control
import numpy as np

from ..errors import ParameterError
from ..models.plant import Plant
from .loops import _Arrays

__all__ = ["linearize", "as_inputs"]


def _select(names: Sequence[str], wanted: Sequence[str] | None, kind: str) -> list[int]:
    if wanted is None:
        return list(range(len(names)))
    idx = []
    for w in wanted:
        if w not in names:
            raise ParameterError(f"no {kind} {w!r}; {kind}s: {', '.join(names)}")
        idx.append(list(names).index(w))
    return idx


def linearize(plant: Plant, x: np.ndarray | None = None, u: np.ndarray | None = None, *,
              inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None,
              name: str | None = None) -> control.StateSpace:
    """Linearize ``plant`` at ``(x, u)`` (default: its steady state).

    The Jacobians ``A, B, C, D`` are CasADi's exact derivatives of the model the simulator
    integrates. Every signal keeps the unit of the model: per unit on each machine's base inside
    a unit (``P_e[i]``, ``P_m[i]``, ``P_ref[i]``: pu of the machine's rated apparent power;
    ``omega_r[i]``: pu of synchronous speed; ``G[i]``: pu gate opening), ``omega_pcc`` in pu of
    the rated frequency and ``P_load`` in pu of the 100 MVA system base (see
    :mod:`vsps_toolbox.models`); the states and signals are deviations from ``(x, u)``.

    Parameters
    ----------
    plant : Plant
        A built plant (:func:`vsps_toolbox.models.build_plant`).
    x, u : ndarray, optional
        Operating point: the state and input vectors in the model's order and units; default
        ``plant.x0``, ``plant.u0`` (the steady state).
    inputs, outputs : sequence of str, optional
        Channels to keep, by name (default all, in the model's order).
    name : str, optional
        System name (default the model's name).

    Returns
    -------
    control.StateSpace
        Continuous (``dt = 0``), with ``states``, ``inputs`` and ``outputs`` named as in the
        model (``omega_pcc``, ``omega_r[1]``, ``P_ref[1]``, ...).

    Raises
    ------
    ParameterError
        If a name in ``inputs`` or ``outputs`` is not an input or output of the model.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.linear import linearize
    >>> sys = linearize(ieee24("vsps").plant, inputs=["P_load"], outputs=["omega_pcc"])
    >>> sys.ninputs, sys.noutputs
    (1, 1)
    >>> sys.nstates
    22
    """
    return _linearize(plant, x, u, inputs=inputs, outputs=outputs, name=name).to_ss()


def _linearize(plant: Plant, x=None, u=None, *, inputs=None, outputs=None, name=None):
    """:func:`linearize` as bare arrays (``loops._Arrays``)."""
    m = plant.model
    x = plant.x0 if x is None else np.asarray(x, float)
    u = plant.u0 if u is None else np.asarray(u, float)
    _, _, A, B, C, D = m.linearization(x, u)
    iu = _select(m.inputs, inputs, "input")
    iy = _select(m.outputs, outputs, "output")
    A, B, C, D = (np.asarray(M, float) for M in (A, B, C, D))
    return _Arrays(A, B[:, iu], C[iy, :], D[np.ix_(iy, iu)], 0.0, list(m.states),
                   [m.inputs[i] for i in iu], [m.outputs[i] for i in iy], name or m.name)


def as_inputs(sys: control.StateSpace, states: Sequence[str],
              name: str | None = None) -> control.StateSpace:
    """Cut ``states`` out of ``sys`` and make them inputs (exact for a linear model).

    Used to get, e.g., the gate-to-power transfer function of the hydraulics alone: the gate
    positions ``G[i]`` stop being servo states and become inputs. The cut states' columns of
    ``A`` and ``C`` become the new inputs' columns of ``B`` and ``D``; their rows are dropped.

    Parameters
    ----------
    sys : control.StateSpace
        A system with named states (e.g. from :func:`vsps_toolbox.linear.linearize`).
    states : sequence of str
        The states to cut out, by name.
    name : str, optional
        Name of the result (default ``"<sys.name>-cut"``).

    Returns
    -------
    control.StateSpace
        The remaining states; inputs: the cut states (in the order given), then the inputs
        of ``sys``; the outputs of ``sys``. Same timebase as ``sys``.

    Raises
    ------
    ParameterError
        If a name in ``states`` is not a state of ``sys``.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.linear import as_inputs, linearize
    >>> lin = linearize(ieee24("vsps").plant, outputs=["P_m[1]"])
    >>> cut = as_inputs(lin, ["G[1]", "G[2]"])
    >>> cut.input_labels[:3], lin.nstates - cut.nstates
    (['G[1]', 'G[2]', 'P_load'], 2)
    """
    names = list(sys.state_labels)
    cut = _select(names, states, "state")
    keep = [k for k in range(len(names)) if k not in cut]
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    return control.ss(A[np.ix_(keep, keep)], np.hstack([A[np.ix_(keep, cut)], B[keep]]),
                      C[:, keep], np.hstack([C[:, cut], D]),
                      states=[names[k] for k in keep],
                      inputs=[names[k] for k in cut] + list(sys.input_labels),
                      outputs=list(sys.output_labels), name=name or f"{sys.name}-cut")
