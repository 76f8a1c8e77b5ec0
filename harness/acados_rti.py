"""acados SQP-RTI on the MPC's OCP: the optional peer of `quadcbf profile`.

Installed with `pip install comma-deps-acados` (on Python 3.11: 0.2.2.post92), imported as
`acados.acados_template`. Without it the profile says so and times everything else.
"""

from __future__ import annotations

import importlib.util

INSTALL_HINT = "pip install 'comma-deps-acados==0.2.2.post92' (the optional acados extra)"


def availability() -> dict:
    """{"available": bool, "version" or "reason"}."""
    if importlib.util.find_spec("acados") is None:
        return {"available": False, "reason": f"acados is not installed: {INSTALL_HINT}"}
    return {"available": False, "reason": "acados is installed, but quadcbf does not yet "
                                          "build the OCP for it (not implemented)"}


def time_rti(name: str, rows) -> None:
    raise NotImplementedError("acados OCP not built")
