"""
Seeded simulator of redundant single-axis gyros (numpy only).

eq. (8) with faults; and of accelerometers on the same motion (specific_force.py).
"""
from redundant_imu_fdi.sim.faults import Fault, FAULT_KINDS, FaultError, parse_fault
from redundant_imu_fdi.sim.sensors import (
    DEG, DEG_PER_HOUR, no_errors, SensorErrors, TABLE1_BIAS, table1_errors, TABLE1_MISALIGNMENT,
    TABLE1_SCALE_FACTOR,
)
from redundant_imu_fdi.sim.simulator import fault_onset_index, SimResult, simulate
from redundant_imu_fdi.sim.specific_force import AccelSimResult, GRAVITY, simulate_accel
from redundant_imu_fdi.sim.trajectory import (
    ConstantRate, RestThen, Sinusoid, SmoothRandom, Table2, TABLE2_AXIS, TRAJECTORIES, Trajectory,
)

__all__ = [
    'GRAVITY',
    'AccelSimResult',
    'simulate_accel',
    'DEG',
    'DEG_PER_HOUR',
    'FAULT_KINDS',
    'TABLE1_BIAS',
    'TABLE1_MISALIGNMENT',
    'TABLE1_SCALE_FACTOR',
    'TABLE2_AXIS',
    'TRAJECTORIES',
    'ConstantRate',
    'Fault',
    'FaultError',
    'RestThen',
    'SensorErrors',
    'SimResult',
    'Sinusoid',
    'SmoothRandom',
    'Table2',
    'Trajectory',
    'fault_onset_index',
    'no_errors',
    'parse_fault',
    'simulate',
    'table1_errors',
]
