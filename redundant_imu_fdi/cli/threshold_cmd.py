"""
`redundant-imu-fdi threshold`: B for a design fault, noise and false-alarm target, both ways.

Prints B from eq. (7) and from the ARL of the folded-|p| CUSUM (core/threshold.py), the
false-alarm rates each B gives per sensor and per system (per hour), and alpha =
a1 / sigma_p. A design with alpha <= 2 sqrt(2/pi) = 1.596 is refused (exit 2).

Geometry: ``--axes`` (3m numbers, row by row), else ``--sensors m``: the dodecahedron
for m = 6 (Fig. 3), otherwise m axes evenly spaced in azimuth on a cone of half-angle
54.74 deg (the usual skewed layout; every such set of m >= 5 can isolate).
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from redundant_imu_fdi.config import MAX_DESIGN_FAULT_RATIO
from redundant_imu_fdi.core.geometry import Geometry, GeometryError

from .common import CliError, one_line
from ..units import DEG_H


def cone_axes(m: int) -> np.ndarray:
    """M unit axes on a cone of half-angle acos(1/sqrt(3)) about z, evenly spaced."""
    half = math.acos(1.0 / math.sqrt(3.0))
    az = 2.0 * math.pi * np.arange(m) / m
    return np.column_stack(
        [math.sin(half) * np.cos(az), math.sin(half) * np.sin(az), np.full(m, math.cos(half))]
    )


def add_parser(sub) -> None:
    p = sub.add_parser('threshold', help='design the SPRT threshold B (eq. 7 and ARL)',
                       description=__doc__.strip().splitlines()[0])
    p.add_argument(
        '--a1-ratio',
        type=float,
        required=True,
        metavar='F/N',
        help="design bias fault in units of the sensor noise (the node's design_fault_ratio)",
    )
    p.add_argument('--noise', type=float, default=4.8481e-6, metavar='RAD_S',
                   help='white noise std per sample, rad/s (default 4.8481e-6 = 1 deg/h)')
    p.add_argument('--mtbf', type=float, required=True, metavar='SECONDS',
                   help='target mean time between false alarms of the whole set, s')
    p.add_argument(
        '--rate', type=float, default=50.0, metavar='HZ', help='sample rate (default 50)'
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        '--sensors', type=int, default=6, metavar='M', help='number of sensors (default 6)'
    )
    g.add_argument(
        '--axes', type=float, nargs='+', metavar='X', help='3m axis components, row by row'
    )
    p.set_defaults(func=run)


def geometry_from(args: argparse.Namespace) -> Geometry:
    try:
        if args.axes:
            if len(args.axes) % 3:
                raise CliError(f'--axes: {len(args.axes)} numbers, expected 3 per sensor')
            return Geometry.from_axes(np.reshape(args.axes, (-1, 3)), name='--axes')
        if args.sensors == 6:
            return Geometry.dodecahedron()
        if args.sensors < 4:
            raise CliError(
                f'--sensors: {args.sensors} sensors cannot detect a fault, at least 4 needed'
            )
        return Geometry.from_axes(cone_axes(args.sensors), name='--sensors')
    except GeometryError as e:
        raise CliError(one_line(e)) from None


def run(args: argparse.Namespace) -> int:
    from redundant_imu_fdi.blas import pin_designs
    from redundant_imu_fdi.core.threshold import ThresholdDesignError, arl, design_threshold

    pin_designs()  # the B the node and replay design (one BLAS thread)
    geom = geometry_from(args)
    for name, v in (('--a1-ratio', args.a1_ratio), ('--noise', args.noise), ('--mtbf', args.mtbf),
                    ('--rate', args.rate)):
        if not (math.isfinite(v) and v > 0):
            raise CliError(f'{name}: must be finite and > 0, got {v}')
    if args.a1_ratio > MAX_DESIGN_FAULT_RATIO:  # the node's bound on design_fault_ratio
        raise CliError(
            f'--a1-ratio: {args.a1_ratio:g} is above {MAX_DESIGN_FAULT_RATIO:g}: a design fault '
            'that large only detects faults far beyond any gyro error the test is for'
        )
    try:
        d = design_threshold(
            args.a1_ratio, geom, np.full(geom.m, args.noise), args.rate, args.mtbf, method='arl'
        )
    except (ThresholdDesignError, ValueError) as e:
        raise CliError(one_line(e)) from None
    alpha = np.asarray(d.alpha)
    print(
        f'geometry: {geom.m} sensors ({geom.capability.value}); noise {args.noise:.6g} rad/s '
        f'({args.noise / DEG_H:.4g} deg/h); {args.rate:g} Hz; design fault F/N = {args.a1_ratio:g}'
    )
    print(f"alpha = a1/sigma_p: {', '.join(f'{a:.4f}' for a in np.unique(alpha.round(3)))} "
          f'(must exceed {2 * math.sqrt(2 / math.pi):.4f})')
    print(
        f'target: system MTBF {args.mtbf:.6g} s ({args.mtbf / 3600:.6g} h); per sensor '
        f'{d.mtbf_sensor_s:.6g} s (m x system, union bound)'
    )
    print(
        f"{'design':<8} {'B':>10} {'FA/h per sensor (max)':>22} {'FA/h system':>12} "
        f"{'system MTBF h':>14}"
    )
    for name, b in (('arl', d.threshold_arl), ('eq7', d.threshold_eq7)):
        per_sensor = np.array([3600.0 * args.rate / arl(a, b) for a in alpha])
        system = float(per_sensor.sum())
        mtbf_h = 1.0 / system if system > 0 else math.inf  # ARL beyond what the chain resolves
        print(f'{name:<8} {b:>10.4f} {per_sensor.max():>22.4e} {system:>12.4e} {mtbf_h:>14.4e}')
    print("B in force for the node's default threshold_method = arl: "
          f"{d.threshold_arl:.4f} (the paper's figure is 5.0813)")
    return 0
