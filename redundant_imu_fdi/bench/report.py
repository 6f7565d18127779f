"""`make bench`: every figure of issue 5 in one table, written as docs/bench.json and
docs/bench.md, each figure with the command that produced it.

    python -m redundant_imu_fdi.bench.report --out docs [--quick] [--skip-dds]

--quick runs every section at small sizes (seconds; what test_bench.py exercises);
--skip-dds leaves out the node-over-DDS sections (dds_load: the 1000 and 200 Hz runs
again with a one-core busy loop beside the node, started and stopped by the bench).
Figures that are compared (two-stage vs augmented KF, FDI node vs relay) are measured in
the same run, interleaved or back to back, so their ratio holds on a noisy machine.
Targets are reported, never asserted.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any, Callable

from redundant_imu_fdi import dds_loopback
from redundant_imu_fdi.bench.machine import machine

SIZES = {
    "full": dict(monitor_epochs=20_000, kf_steps=5_000, replay_s=600.0, soak_h=6.0,
                 dds_s=60.0, dds_warmup=5.0, dds_cal=3.0, memory_s=600.0,
                 fleet_bags=4, fleet_s=600.0, rss_s=(2_000.0, 20_000.0)),
    "quick": dict(monitor_epochs=1_000, kf_steps=300, replay_s=60.0, soak_h=0.02,
                  dds_s=2.0, dds_warmup=2.0, dds_cal=1.0, memory_s=3.0,
                  fleet_bags=2, fleet_s=40.0, rss_s=(40.0, 80.0)),
}
DDS_RATES = (50.0, 200.0, 1000.0)
#: Rates of the runs under a competing load of LOAD_CORES busy-loop cores (issue 11).
LOADED_RATES = (1000.0, 200.0)
LOAD_CORES = 1


class Report:
    def __init__(self, argv: list[str]) -> None:
        self.command = "python -m redundant_imu_fdi.bench.report " + " ".join(argv)
        self.figures: list[dict[str, Any]] = []
        self.details: dict[str, Any] = {}
        self.errors: dict[str, str] = {}

    def add(self, section: str, name: str, value: float, unit: str, command: str,
            target: str = "", ok: bool | None = None) -> None:
        self.figures.append({"section": section, "name": name, "value": float(value), "unit": unit,
                             "target": target, "ok": ok, "command": command})

    def section(self, name: str, fn: Callable[[], None]) -> None:
        t0 = time.perf_counter()
        print(f"== {name} ...", file=sys.stderr, flush=True)
        try:
            fn()
        except Exception as e:  # reported in the JSON, exit non-zero at the end
            self.errors[name] = f"{type(e).__name__}: {e}"
            traceback.print_exc()
        print(f"   {name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)


def _core(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench.core_timing import kalman_step_cost, monitor_epoch_cost

    m = monitor_epoch_cost(s["monitor_epochs"])
    rep.details["monitor"] = m
    c = f"{cmd}  (bench.core_timing.monitor_epoch_cost({s['monitor_epochs']}))"
    rep.add("core", "Monitor.update, MONITORING, 6 gyros, median", m["median_us"], "us", c,
            "<= 100 us", m["median_us"] <= 100.0)
    rep.add("core", "Monitor.update, MONITORING, 6 gyros, p90", m["p90_us"], "us", c)
    k = kalman_step_cost(s["kf_steps"])
    rep.details["kalman"] = k
    c = f"{cmd}  (bench.core_timing.kalman_step_cost({s['kf_steps']}), interleaved)"
    rep.add("core", "TwoStageKalmanFilter.step, median", k["two_stage"]["median_us"], "us", c)
    rep.add("core", "AugmentedKalmanFilter.step, median", k["augmented"]["median_us"], "us", c)
    rep.add("core", "augmented / two-stage step time", k["ratio_median"], "x", c,
            "> 1 (paper: two-stage cheaper)", k["ratio_median"] > 1.0)


def _replay(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench.replay import replay_throughput

    r = replay_throughput(s["replay_s"])
    rep.details["replay"] = r
    rep.add("replay", "replay throughput (bag reading included)", r["epochs_per_s"], "epochs/s",
            f"{cmd}  ({r['command']})", ">= 5000", r["epochs_per_s"] >= 5000)


def _fleet(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench import fleet as fb

    r = fb.summary_only_throughput(s["replay_s"])
    rep.details["replay_summary_only"] = r
    rep.add("fleet", "replay --summary-only throughput (bag reading included)", r["epochs_per_s"], "epochs/s",
            f"{cmd}  ({r['command']})", ">= 50000", r["epochs_per_s"] >= 50_000)
    rep.add("fleet", "replay --summary-only / 6,216 epochs/s (replay before issue 13)", r["epochs_per_s"] / 6216.0,
            "x", f"{cmd}  (the figure above / 6216)")
    r = fb.fleet_scaling(s["fleet_bags"], s["fleet_s"])
    rep.details["fleet_scaling"] = r
    rep.add("fleet", f"fleet --workers 2 / --workers 1 speed-up ({r['bags']} bags)", r["speedup"], "x",
            f"{cmd}  ({r['command']})", ">= 1.7", r["speedup"] >= 1.7)
    for summary_only in (True, False):
        r = fb.replay_peak_rss(tuple(s["rss_s"]), summary_only=summary_only)
        rep.details["replay_rss" + ("_summary_only" if summary_only else "_full")] = r
        tag = "--summary-only" if summary_only else "full (--no-plots)"
        for row in r["rows"]:
            rep.add("fleet", f"replay {tag} peak RSS, {row['epochs']} epochs", row["peak_rss_mb"], "MB",
                    f"{cmd}  ({r['command']})", "< 500 MB" if summary_only else "",
                    row["peak_rss_mb"] < 500 if summary_only else None)
        rep.add("fleet", f"replay {tag} RSS growth", r["growth_mb_per_million_epochs"], "MB per 1M epochs",
                f"{cmd}  ({r['command']})")
        last = r["rows"][-1]
        at = last["peak_rss_mb"] + r["growth_mb_per_million_epochs"] * (3.6 - last["epochs"] / 1e6)
        rep.add("fleet", f"replay {tag} peak RSS extrapolated to 3.6 M epochs (1 h, 1 kHz)", at, "MB",
                f"{cmd}  (the last row + growth x the epochs left)", "< 500 MB" if summary_only else "",
                at < 500 if summary_only else None)


def _soak(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench.soak import soak

    r = soak(s["soak_h"])
    rep.details["soak"] = r
    c = f"{cmd}  (bench.soak.soak({s['soak_h']:g} h): {r['trajectory']}, Table 1 errors, 50 Hz)"
    rep.add("soak", f"isolations in {s['soak_h']:g} h nominal", r["isolations"], "count", c, "0",
            r["isolations"] == 0)
    rep.add("soak", f"max LLR / B in {s['soak_h']:g} h nominal", r["max_llr_fraction_of_B"], "fraction",
            c, "< 1", r["max_llr_fraction_of_B"] < 1.0)


def _dds(rep: Report, s: dict, cmd: str) -> None:
    from redundant_imu_fdi.bench.load import run_abba, run_load

    rows = []
    for rate in DDS_RATES:
        pair = run_abba(rate, s["dds_s"], warmup=s["dds_warmup"], calibration_time=s["dds_cal"])
        for kind in ("fdi", "relay"):
            r = pair[kind]
            rows.append(r.as_dict())
            c = (f"{cmd}  (bench.load.run_abba({rate:g} Hz, {s['dds_s']:g} s): {r.segments} runs of "
                 f"{r.duration_s / r.segments:g} s pooled, order fdi relay relay fdi: {r.command})")
            tag = f"{kind} {rate:g} Hz"
            at1k = rate == 1000.0 and kind == "fdi"
            rep.add("dds", f"{tag}: dropped sets of {r.published_sets}", r.dropped_sets, "count", c,
                    "0" if at1k else "", (r.dropped_sets == 0) if at1k else None)
            rep.add("dds", f"{tag}: latency p50", r.latency_p50_ms, "ms", c)
            rep.add("dds", f"{tag}: latency p99", r.latency_p99_ms, "ms", c,
                    "< 2 ms" if at1k else "", (r.latency_p99_ms < 2.0) if at1k else None)
            rep.add("dds", f"{tag}: latency max", r.latency_max_ms, "ms", c)
            rep.add("dds", f"{tag}: CPU share (1 = one core)", r.cpu_share, "cores", c)
        ratio = pair["fdi"].latency_p99_ms / pair["relay"].latency_p99_ms
        rep.add("dds", f"FDI / relay p99 latency at {rate:g} Hz", ratio, "x",
                f"{cmd}  (same run, interleaved fdi relay relay fdi)", "<= 1.5" if rate == 1000.0 else "",
                (ratio <= 1.5) if rate == 1000.0 else None)
    rep.details["dds_load"] = rows
    r = run_load("fdi", 200.0, s["memory_s"], warmup=s["dds_warmup"], calibration_time=s["dds_cal"])
    rep.details["memory"] = r.as_dict()
    c = f"{cmd}  (bench.load.run_load('fdi', 200 Hz, {s['memory_s']:g} s): {r.command})"
    rep.add("memory", f"fdi RSS at start of {s['memory_s']:g} s at 200 Hz", r.rss_start_mb, "MB", c)
    rep.add("memory", f"fdi RSS at end of {s['memory_s']:g} s at 200 Hz", r.rss_end_mb, "MB", c,
            "no growth (< +1 MB)", r.rss_end_mb - r.rss_start_mb < 1.0)


def _dds_loaded(rep: Report, s: dict, cmd: str) -> None:
    """FDI and relay, ABBA, with LOAD_CORES busy-loop processes started by the bench
    beside each node run. Target: the FDI drops no more sets than the relay; the sets it
    does drop are counted in its own diagnostics (incomplete_sets + missing_sets)."""
    from redundant_imu_fdi.bench.load import run_abba

    rows = []
    for rate in LOADED_RATES:
        pair = run_abba(rate, s["dds_s"], warmup=s["dds_warmup"], calibration_time=s["dds_cal"],
                        competing_load=LOAD_CORES)
        fdi, relay = pair["fdi"], pair["relay"]
        for kind, r in pair.items():
            rows.append(r.as_dict())
            c = (f"{cmd}  (bench.load.run_abba({rate:g} Hz, {s['dds_s']:g} s, competing_load={LOAD_CORES}): "
                 f"{r.segments} runs of {r.duration_s / r.segments:g} s pooled, order fdi relay relay fdi, "
                 f"{LOAD_CORES} busy-loop core(s) at {r.competing_load_share:.2f} core beside the node: {r.command})")
            tag = f"{kind} {rate:g} Hz, {LOAD_CORES}-core load"
            rep.add("dds_load", f"{tag}: dropped sets of {r.published_sets}", r.dropped_sets, "count", c,
                    "<= relay's" if kind == "fdi" else "", (fdi.dropped_sets <= relay.dropped_sets)
                    if kind == "fdi" else None)
            rep.add("dds_load", f"{tag}: latency p99", r.latency_p99_ms, "ms", c)
            rep.add("dds_load", f"{tag}: latency max", r.latency_max_ms, "ms", c)
            rep.add("dds_load", f"{tag}: CPU share (1 = one core)", r.cpu_share, "cores", c)
            if kind == "fdi" and r.node_incomplete_sets is not None:
                rep.add("dds_load", f"{tag}: sets the node counted dropped (incomplete + missing)",
                        r.node_incomplete_sets + r.node_missing_sets, "count", c)
        rep.add("dds_load", f"FDI / relay p99 latency at {rate:g} Hz, {LOAD_CORES}-core load",
                fdi.latency_p99_ms / relay.latency_p99_ms, "x", f"{cmd}  (same run, interleaved fdi relay relay fdi)")
    rep.details["dds_load_competing"] = rows


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return str(v)
    if v == int(v) and abs(v) < 1e9:
        return str(int(v))
    return f"{v:.4g}"


def render(data: dict) -> str:
    mc = data["machine"]
    lines = [
        "# Benchmark report", "",
        f"Generated by `{data['command']}` ({data['mode']} sizes) on {data['date']}.", "",
        f"Machine: {mc['cpu']}, {mc['cores']} cores, {mc['memory_gb']} GB; {mc['os']}; "
        f"Python {mc['python']}, numpy {mc['numpy']}, {mc['rmw'] or 'rmw default'}.", "",
        "| section | figure | value | unit | target | met | command |",
        "|---|---|---|---|---|---|---|",
    ]
    for f in data["figures"]:
        met = "" if f["ok"] is None else ("yes" if f["ok"] else "**no**")
        lines.append(f"| {f['section']} | {f['name']} | {_fmt(f['value'])} | {f['unit']} | "
                     f"{f['target']} | {met} | `{f['command']}` |")
    if data["errors"]:
        lines += ["", "Sections that failed:", ""]
        lines += [f"- {k}: {v}" for k, v in data["errors"].items()]
    return "\n".join(lines) + "\n"


def table(data: dict) -> str:
    rows = [(f["section"], f["name"], _fmt(f["value"]), f["unit"], f["target"],
             "" if f["ok"] is None else ("yes" if f["ok"] else "NO")) for f in data["figures"]]
    head = ("section", "figure", "value", "unit", "target", "met")
    w = [max(len(str(r[i])) for r in rows + [head]) for i in range(6)]
    out = ["  ".join(h.ljust(w[i]) for i, h in enumerate(head))]
    out += ["  ".join(str(c).ljust(w[i]) for i, c in enumerate(r)) for r in rows]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(prog="python -m redundant_imu_fdi.bench.report", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs", help="directory for bench.json and bench.md")
    ap.add_argument("--quick", action="store_true", help="small sizes (seconds)")
    ap.add_argument("--skip-dds", action="store_true", help="leave out the node-over-DDS sections")
    args = ap.parse_args(argv)
    mode = "quick" if args.quick else "full"
    s = SIZES[mode]
    rep = Report(argv)
    cmd = rep.command
    rep.section("core", lambda: _core(rep, s, cmd))
    rep.section("replay", lambda: _replay(rep, s, cmd))
    rep.section("soak", lambda: _soak(rep, s, cmd))
    rep.section("fleet", lambda: _fleet(rep, s, cmd))
    if not args.skip_dds:
        dds_loopback.apply(os.environ)  # before rclpy loads (ground rule: 127.0.0.1 only)
        rep.section("dds", lambda: _dds(rep, s, cmd))
        rep.section("dds_load", lambda: _dds_loaded(rep, s, cmd))
    data = {"command": cmd, "mode": mode, "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "machine": machine(), "sizes": s, "skip_dds": bool(args.skip_dds),
            "figures": rep.figures, "details": rep.details, "errors": rep.errors}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(data, indent=2, default=str) + "\n")
    (out / "bench.md").write_text(render(data))
    print(table(data))
    print(f"\nwritten: {out / 'bench.json'}, {out / 'bench.md'}")
    if rep.errors:
        print(f"failed sections: {', '.join(rep.errors)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
