"""
Unit factors, defined once: the code runs in SI (rad/s, m/s^2, s).

deg/h and deg/s appear only in reports and in parameter comments that say so; these turn them
into SI.
"""
from __future__ import annotations

import math

#: rad/s in 1 deg/h.
DEG_H = math.pi / 180.0 / 3600.0
