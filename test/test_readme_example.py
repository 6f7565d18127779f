"""
The README's core API example runs, and builds the detector the node runs.

The ```python block under "## The core API" is executed as written, with ``samples`` a
nominal 40 s of six gyros at 50 Hz (white noise of the default noise_std, 1 deg/h, seeded);
its Monitor must carry the node's defaults (FdiConfig.defaults(): tracking, motion model)
and leave calibration after its 30 s.
"""
from __future__ import annotations

import contextlib
import io
from pathlib import Path
import re

import numpy as np

from redundant_imu_fdi.config import FdiConfig

README = Path(__file__).resolve().parents[1] / 'README.md'


def _core_api_block() -> str:
    text = README.read_text()
    section = text[text.index('## The core API'):]
    m = re.search(r'```python\n(.*?)```', section, re.S)
    assert m, 'no python block under "## The core API"'
    return m.group(1)


def test_the_core_api_example_runs_the_nodes_detector():
    rng = np.random.default_rng(5)
    t0 = 1_700_000_000.0
    samples = [(t0 + k / 50.0, rng.standard_normal(6) * 4.8481e-6) for k in range(2000)]
    scope = {'samples': samples}
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(_core_api_block(), 'README.md', 'exec'), scope)  # noqa: S102
    monitor, result = scope['monitor'], scope['result']
    node = FdiConfig.defaults().monitor_config()
    assert monitor.config.tracking_time == node.tracking_time > 0
    assert monitor.config.motion_model == node.motion_model
    assert monitor.config.calibration_time == 30.0
    assert getattr(result.mode, 'value', result.mode) == 'monitoring'
    assert result.fused_rate.shape == (3,) and np.all(np.isfinite(result.fused_rate))
