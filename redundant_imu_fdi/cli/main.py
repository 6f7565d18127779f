"""
`redundant-imu-fdi simulate | replay | fleet | montecarlo | threshold | import | realdata`.

The core, offline, no DDS; and `lifecycle | param` for a running node (cli/ros_cmd.py,
loopback DDS), where ros2cli is not installed.

Exit codes: 0 success; 2 a bad input (unreadable bag, no configured topics, bad
parameter file, bad option, refused threshold design; for lifecycle / param: no such node
or parameter) with a one-line reason on stderr; lifecycle / param: 1 the node refused.
fleet: 1 when every bag ran and one detected a fault, 2 when a bag failed (fleet --help).
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

from .common import CliError, one_line, PROG, progress_bar


def build_parser() -> argparse.ArgumentParser:
    from . import fleet, import_cmd, realdata, replay, ros_cmd, simulate, threshold_cmd

    from redundant_imu_fdi import __version__

    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.strip().splitlines()[0])
    parser.add_argument('--version', action='version', version=f'{PROG} {__version__}')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    simulate.add_parser(sub)
    replay.add_parser(sub)
    fleet.add_parser(sub)
    _add_montecarlo(sub)
    threshold_cmd.add_parser(sub)
    import_cmd.add_parser(sub)
    realdata.add_parser(sub)
    ros_cmd.add_parsers(sub)
    return parser


def _float_list(text: str) -> list[float]:
    try:
        if '..' in text and ',' not in text:  # 0..20 -> 0, 1, ..., 20
            lo, hi = (float(x) for x in text.split('..'))
            return [float(v) for v in range(int(lo), int(hi) + 1)]
        return [float(x) for x in text.split(',') if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'expected numbers like 0,2,4 or 0..20, got {text!r}'
        ) from None


def _add_montecarlo(sub) -> None:
    from redundant_imu_fdi.mc.montecarlo import DEFAULT_METHODS

    p = sub.add_parser(
        'montecarlo',
        help='isolation Monte Carlo against F/N (Figs. 10-11)',
        description='Isolation Monte Carlo against F/N (Figs. 10-11); the run protocol '
        'is in redundant_imu_fdi/mc/montecarlo.py and docs/results.md.',
    )
    p.add_argument('--runs', type=int, default=10_000, help='runs per F/N point (default 10000)')
    p.add_argument(
        '--fn', type=_float_list, default=None, help='F/N values: 0,2,4 or 0..20 (default 0..20)'
    )
    p.add_argument(
        '--methods',
        default=','.join(DEFAULT_METHODS),
        help='comma-separated: advanced, modified, glt, px4, nikiforov (default '
             'advanced,modified)',
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument('--workers', type=int, default=1, help='local worker processes (default 1)')
    g.add_argument(
        '--scheduler', default=None, help='address of an existing Dask scheduler (tcp://host:port)'
    )
    p.add_argument('--seed', type=int, default=0)
    p.add_argument(
        '--chunk',
        type=int,
        default=None,
        help='runs per chunk (part of the seeding; default 2000)',
    )
    p.add_argument(
        '--out', default='out/montecarlo', help='output directory (default out/montecarlo)'
    )
    p.set_defaults(func=_run_montecarlo)


def _run_montecarlo(args: argparse.Namespace) -> int:
    import time

    from redundant_imu_fdi.mc import montecarlo as mc

    methods = [m.strip() for m in args.methods.split(',') if m.strip()]
    protocol = mc.Protocol() if args.chunk is None else mc.Protocol(chunk=args.chunk)
    if protocol.chunk < 1:
        raise CliError(f'--chunk: must be >= 1, got {protocol.chunk}')
    fns = args.fn if args.fn is not None else list(mc.DEFAULT_FN)
    if not fns:
        raise CliError('--fn: no F/N value (a range LO..HI needs LO <= HI, e.g. 2..5)')
    n_tasks = len(mc.tasks(methods, fns, max(args.runs, 1), args.seed, protocol))
    bar = progress_bar(n_tasks, 'montecarlo', unit='chunk')
    t0 = time.perf_counter()
    try:
        study = mc.run_study(methods, fns, args.runs, args.seed, protocol, workers=args.workers,
                             scheduler=args.scheduler, progress=bar.update)
    except ValueError as e:
        raise CliError(one_line(e)) from None
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    paths = mc.write_outputs(study, args.out)
    print(
        f"{'method':<10} {'F/N':>5} {'correct%':>9} {'false%':>7} {'missed%':>8} {'delay_s':>9} "
        f"{'p95_s':>8} {'lorden_s':>9}"
    )
    for p in study.points:
        print(
            f'{p.method:<10} {p.fn:>5g} {p.correct_pct:>9.2f} {p.false_pct:>7.2f} '
            f'{p.missed_pct:>8.2f} {p.delay_mean_s:>9.4f} {p.delay_p95_s:>8.4f} '
            f'{p.lorden_bound_s:>9.4f}'
        )
    print(
        f'{len(methods)} method(s) x {len(fns)} F/N x {args.runs} runs in {elapsed:.1f} s; wrote '
        + ', '.join(str(v) for v in paths.values())
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code (also when called in-process)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: 2 on a usage error, 0 on --help
        return int(e.code or 0)
    try:
        return int(args.func(args) or 0)
    except CliError as e:
        print(f'{PROG} {args.command}: error: {one_line(e)}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{PROG} {args.command}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
