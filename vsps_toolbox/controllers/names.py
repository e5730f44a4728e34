"""The controllers a VSPS plant can get, by name (no heavy imports: the CLI reads it)."""

__all__ = ["CONTROLLERS"]

#: The controllers of VSPS units, and what each is.
CONTROLLERS: dict[str, str] = {
    "governor": "constant power command; speed governor with the optimizer's feedforward",
    "vic": "virtual inertia control with droop over the speed governor (paper ref. [11])",
    "ampc": "adaptive model predictive control of all units (paper section II)",
}
