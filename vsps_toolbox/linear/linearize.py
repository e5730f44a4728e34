"""Linearization of a plant model into a python-control ``StateSpace`` with named signals.

The Jacobians come from CasADi's automatic differentiation of the same model the simulator
integrates (exact, not finite differences): :attr:`~vsps_toolbox.models.core.Model.taylor`,
generated once per model and cached.
"""

from __future__ import annotations

from collections.abc import Sequence

import control
import numpy as np

from ..errors import ParameterError
from ..models.plant import Plant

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

    Parameters
    ----------
    plant : Plant
        A built plant.
    x, u : ndarray, optional
        Operating point; default ``plant.x0``, ``plant.u0``.
    inputs, outputs : list of str, optional
        Channels to keep, by name (default all).
    name : str, optional
        System name.

    Returns
    -------
    control.StateSpace
        With ``states``, ``inputs`` and ``outputs`` named as in the model
        (``omega_pcc``, ``omega_r[1]``, ``P_ref[1]``, ...).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.linear import linearize
    >>> sys = linearize(ieee24("vsps").plant, inputs=["P_load"], outputs=["omega_pcc"])
    >>> sys.ninputs, sys.noutputs
    (1, 1)
    """
    m = plant.model
    x = plant.x0 if x is None else np.asarray(x, float)
    u = plant.u0 if u is None else np.asarray(u, float)
    _, _, A, B, C, D = m.linearization(x, u)
    iu = _select(m.inputs, inputs, "input")
    iy = _select(m.outputs, outputs, "output")
    return control.ss(A, B[:, iu], C[iy, :], D[np.ix_(iy, iu)], states=list(m.states),
                      inputs=[m.inputs[i] for i in iu], outputs=[m.outputs[i] for i in iy],
                      name=name or m.name)


def as_inputs(sys: control.StateSpace, states: Sequence[str],
              name: str | None = None) -> control.StateSpace:
    """Cut ``states`` out of ``sys`` and make them inputs (exact for a linear model).

    Used to get, e.g., the gate-to-power transfer function of the hydraulics alone: the gate
    positions ``G[i]`` stop being servo states and become inputs.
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
