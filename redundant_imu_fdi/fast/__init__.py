"""Compiled batch paths (numba) beside the pure-Python core, which stays the reference.

``core/`` is plain Python + numpy and imports nothing from here. This package holds
numba kernels that do what the core does for the common epoch (the Monitor in
MONITORING / DETECTION_ONLY with the SPRT methods, the assembler's common sample, the
fixed CDR layout of the input messages), and drivers that hand every other case back to
the core. A test runs both on the same inputs and compares the results to 1e-12.

Without numba (not installed, or it fails to load) :func:`available` is False, callers
take the reference path and :func:`reason` says why, once, on stderr (:func:`warn_once`).
"""
from __future__ import annotations

import os
import sys

_STATE: dict[str, object] = {}
#: set to 1 to force the reference path (studies, the equivalence tests' reference run)
DISABLE_ENV = "REDUNDANT_IMU_FDI_NO_NUMBA"


def available() -> bool:
    """numba imports and the kernels compile (or load from the cache)."""
    if "ok" not in _STATE:
        if os.environ.get(DISABLE_ENV, "") not in ("", "0"):
            _STATE.update(ok=False, reason=f"{DISABLE_ENV} is set")
        else:
            try:
                import numba  # noqa: F401

                _STATE.update(ok=True, reason="")
            except Exception as e:  # noqa: BLE001 - any import failure means the pure path
                _STATE.update(ok=False, reason=f"numba is not available ({type(e).__name__}: {e})")
    return bool(_STATE["ok"])


def reset() -> None:
    """Forget what :func:`available` found (it reads DISABLE_ENV again: tests, studies)."""
    _STATE.clear()


def reason() -> str:
    """Why the compiled path is off ('' when it is on)."""
    available()
    return str(_STATE["reason"])


def warn_once(what: str) -> None:
    """One line on stderr the first time a caller falls back to the reference path."""
    if available() or _STATE.get("warned"):
        return
    _STATE["warned"] = True
    print(f"redundant_imu_fdi: {reason()}; {what} runs the pure-Python reference path "
          f"(slower; `pip install numba` for the compiled one)", file=sys.stderr)
