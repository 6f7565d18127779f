"""Fleet and summary-only figures (issue 13): `replay --summary-only` throughput, `fleet`
scaling from 1 to 2 local workers, and the peak resident memory of a replay against the
log's length (summary-only streams; the full replay keeps the plots' series).

Bags are the replay bench's (bench/replay.make_bag: 50 Hz, six gyros, one bias fault).
Throughput is epochs / the replay's own elapsed time (bag reading included, after the
threshold design), as replay's summary reports it; fleet scaling is the wall time of the
whole command; memory is the peak RSS (VmHWM) of a child process running the CLI.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from redundant_imu_fdi.bench.replay import make_bag


def summary_only_throughput(duration: float = 600.0, workdir: str | None = None) -> dict:
    """epochs/s of `replay BAG --summary-only` on a ``duration`` s bag (in this process)."""
    from redundant_imu_fdi.cli.main import main

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        bag = make_bag(Path(tmp) / "bench.mcap", duration)
        out = Path(tmp) / "out"
        t0 = time.perf_counter()
        rc = main(["replay", str(bag), "--out", str(out), "--summary-only"])
        wall = time.perf_counter() - t0
        if rc != 0:
            raise RuntimeError(f"replay --summary-only exited {rc}")
        s = json.loads((out / "summary.json").read_text())
    return {"bag_duration_s": duration, "epochs": s["epochs"], "elapsed_s": s["elapsed_s"], "wall_s": wall,
            "epochs_per_s": s["epochs_per_second"], "wall_epochs_per_s": s["epochs"] / wall,
            "command": f"redundant-imu-fdi replay BAG({duration:g} s, 50 Hz, 6 gyros) --out DIR --summary-only"}


def fleet_scaling(n_bags: int = 4, duration: float = 120.0, workdir: str | None = None) -> dict:
    """Wall time of `fleet` over ``n_bags`` bags with --workers 1 and --workers 2."""
    from redundant_imu_fdi.cli.main import main

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        root = Path(tmp) / "logs"
        (root / "veh_0").mkdir(parents=True)
        first = make_bag(root / "veh_0" / "log_0.mcap", duration, seed=11)
        for k in range(1, n_bags):
            dst = root / f"veh_{k % 2}" / f"log_{k}.mcap"
            dst.parent.mkdir(exist_ok=True)
            shutil.copy(first, dst)
        walls, epochs = {}, 0
        for workers in (1, 2):
            out = Path(tmp) / f"out{workers}"
            t0 = time.perf_counter()
            rc = main(["fleet", str(root), "--params", _params(Path(tmp)), "--out", str(out),
                       "--workers", str(workers)])
            walls[workers] = time.perf_counter() - t0
            if rc not in (0, 1):
                raise RuntimeError(f"fleet --workers {workers} exited {rc}")
            epochs = sum(e["epochs"] for e in json.loads((out / "fleet.json").read_text())["bags"])
    return {"bags": n_bags, "bag_duration_s": duration, "epochs": epochs, "wall_1_s": walls[1],
            "wall_2_s": walls[2], "speedup": walls[1] / walls[2],
            "command": f"redundant-imu-fdi fleet DIR({n_bags} bags of {duration:g} s) --params P --out OUT "
                       f"--workers 1 | 2"}


def _params(tmp: Path) -> str:
    p = tmp / "defaults.yaml"
    if not p.exists():
        p.write_text("/**:\n  ros__parameters:\n    method: advanced\n")
    return str(p)


def replay_peak_rss(durations: tuple[float, ...] = (600.0, 1800.0), summary_only: bool = True,
                    workdir: str | None = None) -> dict:
    """Peak RSS (MB) of `replay BAG [--summary-only]` in a child process, per bag length."""
    rows = []
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        for d in durations:
            bag = make_bag(Path(tmp) / f"b{d:g}.mcap", d)
            argv = [sys.executable, "-c", _CHILD, str(bag), str(Path(tmp) / f"o{d:g}")]
            if summary_only:
                argv.append("--summary-only")
            else:
                argv.append("--no-plots")
            p = subprocess.run(argv, capture_output=True, text=True, timeout=3600)
            if p.returncode != 0:
                raise RuntimeError(f"replay child exited {p.returncode}: {p.stderr[-500:]}")
            r = json.loads(p.stdout.strip().splitlines()[-1])
            rows.append({"bag_duration_s": d, "epochs": r["epochs"], "peak_rss_mb": r["peak_rss_mb"]})
            bag.unlink()
    mode = "--summary-only" if summary_only else "--no-plots"
    return {"rows": rows, "summary_only": summary_only,
            "growth_mb_per_million_epochs": _slope(rows),
            "command": f"redundant-imu-fdi replay BAG --out DIR {mode} (child process, peak RSS)"}


def _slope(rows: list[dict]) -> float:
    if len(rows) < 2 or rows[-1]["epochs"] == rows[0]["epochs"]:
        return float("nan")
    return (rows[-1]["peak_rss_mb"] - rows[0]["peak_rss_mb"]) / (rows[-1]["epochs"] - rows[0]["epochs"]) * 1e6


# The child: run the CLI's replay, print epochs and its own peak RSS. VmHWM (Linux) is the
# peak of this process image; ru_maxrss would carry the forking parent's RSS across exec.
_CHILD = """
import json, resource, sys
from pathlib import Path
from redundant_imu_fdi.cli.main import main
bag, out, *opts = sys.argv[1:]
rc = main(["replay", bag, "--out", out, *opts])
s = json.loads((Path(out) / "summary.json").read_text())
try:
    hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:"))
except OSError:
    hwm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"rc": rc, "epochs": s["epochs"], "peak_rss_mb": hwm / 1024.0}))
"""
