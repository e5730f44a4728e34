"""Signal names: the one place that spells them.

Plant-wide signals have plain names (``omega_pcc``, ``P_load``); a signal of pumped-storage unit
``i`` (1-based) or of generation group ``name`` carries the index in brackets: ``omega_r[1]``,
``P_ref[2]``, ``dP[nuclear]``. Build and parse them with these helpers instead of f-strings.

Examples
--------
>>> from vsps_toolbox.models.signals import signal, unit_signals, split
>>> signal("omega_r", 1)
'omega_r[1]'
>>> unit_signals("P_ref", 2)
['P_ref[1]', 'P_ref[2]']
>>> split("G_ref[2]")
('G_ref', '2')
"""

from __future__ import annotations

__all__ = ["tag", "signal", "unit_signals", "split"]


def tag(index: int | str) -> str:
    """The bracketed suffix of unit (or group) ``index``: ``"[1]"``."""
    return f"[{index}]"


def signal(name: str, index: int | str) -> str:
    """The name of signal ``name`` of unit (or group) ``index``: ``"omega_r[1]"``."""
    return f"{name}{tag(index)}"


def unit_signals(name: str, n: int) -> list[str]:
    """``name`` of units 1 to ``n``, in order."""
    return [signal(name, i) for i in range(1, n + 1)]


def split(name: str) -> tuple[str, str | None]:
    """``"omega_r[1]" -> ("omega_r", "1")``; a plant-wide name gives ``(name, None)``."""
    if name.endswith("]") and "[" in name:
        base, _, rest = name.partition("[")
        return base, rest[:-1]
    return name, None
