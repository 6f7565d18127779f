"""A threshold designer for tests whose B must not depend on what other tests designed."""
from __future__ import annotations

from redundant_imu_fdi.core.designer import ThresholdDesigner


class BoundOnlyDesigner(ThresholdDesigner):
    """A background designer that designs nothing (no worker): every B is the bound."""

    def __init__(self) -> None:
        super().__init__(background=True)

    def _submit(self, key) -> None:
        pass

    def ready(self, key):
        return self._exact.get(key)  # not the roots other tests left in this process
