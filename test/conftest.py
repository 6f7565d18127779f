"""
Test-wide settings and the test layers.

DDS on loopback only, one ROS_DOMAIN_ID per xdist worker, and the caches a run keeps (threshold
roots, redundant_imu_fdi/threshold_cache.py) in a directory of this test run, not the user's: one
directory for the whole run, shared by every test, every xdist worker and every process the tests
start. The roots a process finds (core.threshold.KNOWN_ROOTS, kept for the whole session) are
written there after each test, so a node or replay process started later reads them instead of
running the chains again (each root costs 0.05-0.2 s of CPU). ``make test`` starts the directory
from the threshold seed (scripts/threshold_seed.py: the roots of test/threshold_designs.txt,
computed before the run) and gives the run's roots back to the seed at the end.

``make test`` runs on two xdist workers. Each worker has a ROS_DOMAIN_ID of its own
(:func:`worker_domain`: the run's domain plus the worker's index), set here before rclpy loads, so
the nodes, node processes and subscriptions of the tests one worker runs never see the other's
(same node names, same topics, other QoS); its HOME, logs and caches are per process already
(ros_helpers.fresh_home, the log name's pid) or shared on purpose (the threshold cache). A module
runs whole in one worker, in its order (``--dist loadfile``): its module-scoped fixtures (a node
process, a replay, a study) are computed once, and tests that build on an earlier one of their
module keep it. (``xdist_group`` / ``--dist loadgroup`` groups nothing with pytest 9: xdist 3.8
renames a grouped test's ``_nodeid``, which pytest 9 no longer reads.)

Layers (markers, setup.cfg): every test is exactly one of ``unit`` (the default), ``dds``, ``slow``
or ``linter``, assigned here at collection, so a new test needs no marker of its own:

- ``dds``: the test, one of its fixtures, or a function or class of a test module they use
  reaches ``ros_node`` / ``ros_processes``, ``ensure_rclpy`` / ``start_process`` / ``ros_env``
  (test/ros_helpers.py) or imports ``rclpy`` itself (an rclpy context, node or process);
- ``slow``: the modules and tests of :data:`SLOW` (soak, long Monte Carlo, colcon, bench, the
  long real-data studies), whatever else they use;
- ``linter``: marked in its module (test_lint.py).

A test classified ``unit`` that starts rclpy, a process or a ROS environment through ros_helpers
anyway fails with the reason, so ``make test-fast`` (``-m unit``) never touches DDS.

Marker ``serial`` (not a layer): the tests ``make test`` runs in one process of their own, beside
the workers' run: the dds layer but :data:`ON_WORKERS` (dds tests that stream no samples), and the
slow tests that reach DDS or are listed in :data:`SERIAL`. Collection hands the modules of
:data:`SLOW` out first (:func:`start_order`).
"""
from __future__ import annotations

import atexit
import inspect
import json
import os
from pathlib import Path
import shutil
import tempfile
import types

import pytest
from redundant_imu_fdi import dds_loopback  # before rclpy loads

#: Fast DDS's largest domain id with the default port mapping (port 7400 + 250 * domain).
MAX_DOMAIN = 232


def worker_domain(base: int, worker: str | None) -> int:
    """
    Return the ROS_DOMAIN_ID of xdist worker ``worker`` (gw0, gw1, ...) in a run on ``base``.

    ``base + index`` (``base - index`` past :data:`MAX_DOMAIN`): workers of one run never share a
    domain; outside xdist (``worker`` None) the run's own.
    """
    if not worker:
        return base
    index = int(worker.lstrip('gw'))
    return base + index if base + index <= MAX_DOMAIN else base - index


#: The run's ROS_DOMAIN_ID, kept by its first process (pytest, or xdist's controller) for the
#: workers it starts.
RUN_DOMAIN_ENV = 'REDUNDANT_IMU_FDI_TEST_RUN_DOMAIN'
os.environ.setdefault(RUN_DOMAIN_ENV,
                      os.environ.get('ROS_DOMAIN_ID', str(100 + os.getpid() % 100)))
os.environ['ROS_DOMAIN_ID'] = str(worker_domain(int(os.environ[RUN_DOMAIN_ENV]),
                                                os.environ.get('PYTEST_XDIST_WORKER')))
dds_loopback.apply(os.environ)
#: Set by the first process of a run (pytest, or xdist's controller) to the run's cache
#: directory; xdist's workers inherit it and share the directory instead of making their own.
RUN_CACHE_ENV = 'REDUNDANT_IMU_FDI_TEST_RUN_CACHE'
#: A threshold_cache file of roots computed before the run (make test: scripts/threshold_seed.py);
#: the run starts from a copy and gives the roots it found back at its end.
SEED_ENV = 'REDUNDANT_IMU_FDI_TEST_SEED'
ROOTS_FILE = Path('redundant_imu_fdi') / 'threshold_roots.json'


def _give_back(run: Path, seed: Path) -> None:
    """Merge the run's roots into the seed file (atomic replace; best effort)."""
    try:
        doc = json.loads(seed.read_text())['by_tag'] if seed.is_file() else {}
        for tag, roots in json.loads((run / ROOTS_FILE).read_text())['by_tag'].items():
            doc.setdefault(tag, {}).update(roots)
        tmp = seed.with_name(f'{seed.name}.{os.getpid()}.tmp')
        tmp.write_text(json.dumps({'by_tag': doc}, indent=0, sort_keys=True) + '\n')
        os.replace(tmp, seed)
    except (OSError, ValueError, KeyError, AttributeError):
        pass


if RUN_CACHE_ENV not in os.environ:
    _run = Path(tempfile.mkdtemp(prefix='redundant_imu_fdi_test_cache_'))
    os.environ[RUN_CACHE_ENV] = str(_run)
    atexit.register(shutil.rmtree, _run, True)  # registered first: runs last
    if os.environ.get(SEED_ENV):
        _seed = Path(os.environ[SEED_ENV])
        if _seed.is_file():
            (_run / ROOTS_FILE).parent.mkdir(parents=True)
            shutil.copyfile(_seed, _run / ROOTS_FILE)
        atexit.register(_give_back, _run, _seed)
os.environ['XDG_CACHE_HOME'] = os.environ[RUN_CACHE_ENV]

# the DDS fixtures for every test module (a module that imported them would redefine them
# as test arguments, flake8's F811); ros_helpers loads no rclpy at import
import ros_helpers  # noqa: E402, I100
from ros_helpers import ros_node, ros_processes  # noqa: E402, F401

from redundant_imu_fdi import blas, threshold_cache  # noqa: E402, I100
from redundant_imu_fdi.core import threshold  # noqa: E402

# the run's roots (the seed's, with make test) into this process: tests that build a Monitor
# directly design from them, on one BLAS thread, as the node and replay processes do
# (FdiSession pins the designs and loads the roots)
blas.pin_designs()
threshold_cache.load()

TEST_DIR = Path(__file__).resolve().parent

#: Slow tests, with why: a module (all its tests), ``module::test`` (all its parameter sets) or
#: ``module::test[id]``: soaks, long Monte Carlo, colcon, bench, clusters of processes, and the
#: studies that cost ~25 s of CPU or more each (pytest --durations on a 2-core machine).
SLOW = {
    'test_replay_memory.py::test_full_replay_without_plots_does_not_grow_with_the_epochs':
        'two full replays (100 s and 400 s at 50 Hz) under tracemalloc, about 30 s',
    'test_replay_memory.py::test_kept_series_is_what_grows':
        'the same two replays keeping the series, about 30 s',
    'test_lag.py::test_synthetic_unsynchronised_flight_lags_converge_and_bias_is_found_sooner':
        'two 17 s synthetic flights through the core Monitor (the lag term is not compiled)',
    'test_soak.py': 'a 1-hour soak and a 2400 s false-alarm run through the Monitor',
    'test_colcon_build.py': 'colcon builds both packages in a fresh workspace',
    'test_bench.py': 'the quick bench report and its load processes',
    'test_false_alarm_rate.py': 'Monte Carlo run lengths against the designed MTBF',
    'test_cli.py::test_results_quick': 'the quick results study: every paper figure, the method '
                                       'comparison and the real-data excerpt',
    'test_fast_equivalence.py::test_summary_only_compiled_is_the_reference[mimu4444_exp1_excerpt'
    '.mcap-mimu4444_exp1_excerpt.params.yaml]': 'the real-data excerpt (24 gyros) through the '
                                                'pure-Python reference',
    'test_accel.py::test_turning_body_quiet_with_lever_arm_compensation_and_not_without':
        'two 100 s runs of 24 gyros and 24 accelerometers through the per-sample pipeline, and '
        'a third to its first alarm (~37 s)',
    'test_fleet.py::test_two_local_workers_and_a_loopback_dask_cluster_give_the_local_results':
        'a loopback dask cluster and two worker processes over the committed bags',
    'test_montecarlo.py::test_dask_cluster_gives_the_same_numbers_as_the_local_run':
        'a loopback dask cluster (scheduler and worker processes)',
    'test_flight.py::test_study_section_on_a_synthetic_flight':
        'the flights study section on a synthetic flight (every method, each fault)',
    'test_flight.py::test_shared_flight_healthy': 'three shared flights through the pipeline',
    'test_flight.py::test_shared_flight_second_fault_after_an_isolation':
        'a shared flight through the pipeline, two faults',
    'test_flight.py::test_shared_flight_accelerometers_healthy_and_x_bias':
        'a shared flight with its 12 accelerometers through the pipeline, healthy and biased',
    'test_calibration_uncertainty.py::test_boot_at_rest_then_motion_learns_misalignment_and_'
    'isolates_a_10_sigma_bias': '206 s of a six-gyro set through the core Monitor, with and '
                                'without the low-frequency test',
    'test_flight.py::test_block_test_calibrated_at_rest_measures_its_noise_again_in_flight':
        'a 110 s synthetic 4-IMU flight at 120 Hz through the core and the compiled Monitor',
    'test_block_test.py::test_after_a_calibration_at_rest_the_block_test_measured_in_motion_'
    'finds_a_bias': 'a 125 s synthetic 4-IMU run at 120 Hz through the core Monitor',
    'test_real_imu.py::test_drifting_healthy_set_stays_quiet_for_two_hours_and_frozen_calibration'
    '_does_not': 'a soak: two hours of a drifting healthy set, with and without tracking',
    'test_data_check_replay.py::test_every_ansfl_quad_flight_is_quiet':
        "the mounting check over all 27 shared flights' calibrations through the core Monitor",
    'test_block_test.py::test_shared_flight_block_test_finds_10_deg_s_on_horizontal_1':
        'a shared flight through the pipeline, healthy and biased',
    'test_block_test.py::test_shared_flight_yaw_calibration_never_saw_isolates_nothing':
        'a 27 s shared flight through the core Monitor (the block test is not compiled)',
    # the longest unit tests of make test-fast (5-10 s of CPU each, 2026-12-24 20:40 UTC):
    # integration runs whose parts the unit layer checks on shorter data
    'test_blas.py::test_a_design_gives_the_same_b_bits_on_two_blas_threads_as_on_one':
        'three fresh processes, each importing numpy and scipy and designing a root from no '
        'kept roots',
    'test_realdata_excerpt.py::test_the_block_feed_gives_the_per_sample_feeds_epochs_and_'
    'isolations': 'the real-data excerpt (24 gyros, 24 accelerometers) through the per-sample '
                  'push loop, the reference of the block feed',
    'test_real_imu.py::test_unsynchronised_imu_at_1_5_ms_gives_no_false_alarm_during_manoeuvres':
        'three unsynchronised IMUs at 200 Hz in brisk motion through the pipeline sample by '
        'sample, and a control run through the Monitor',
    'test_data_check_replay.py::test_the_committed_mimu4444_excerpt_is_quiet':
        'the real-data excerpt (48 channels) through replay --summary-only',
    'test_import.py::test_realdata_on_data_bin_and_on_its_imported_bag_agree':
        'an import of a MIMU4444 recording and three realdata runs of it',
    'test_block_test.py::test_a_drift_the_bias_tracking_follows_isolates_nothing':
        '400 s of 12 gyros at 100 Hz through the core Monitor (4-5 s of CPU): the isolation it '
        'guards against came at 280 s, so a shorter run could not fail',
}

#: The modules holding a :data:`SLOW` entry, in its order (:func:`start_order`).
FIRST = {m: i for i, m in enumerate(dict.fromkeys(k.split('::')[0] for k in SLOW))}

#: Slow tests that start node processes through the project's own runners (not ros_helpers):
#: marked serial with the dds layer, so make test runs them in its one-process pass.
SERIAL = {
    'test_bench.py::test_dds_load_figures_are_finite': 'the bench runs the node at 1 kHz, beside '
                                                       'a relay and competing load',
    'test_bench.py::test_dds_fault_run_reports_its_isolation': 'the bench offers a fault to the '
                                                               'node over DDS',
}

#: Modules and tests whose dds tests stream no samples (parameters and files checked at configure,
#: lifecycle and parameter services, start-up logs, sockets): nothing in them depends on how
#: fast a node keeps up, so make test runs them on the workers (ROS_DOMAIN_IDs of their own),
#: not in the one-process pass with the node runs that do.
ON_WORKERS = {
    'test_node_parameters.py': 'in-process nodes: declared parameters, sets, configure',
    'test_param_files.py': 'parameter files read by node and replay alike',
    'test_node_start_checks.py': 'bad parameter files: exit 2 with one line',
    'test_node_param_sources.py': 'which files and sections applied: the start-up log',
    'test_node_lifecycle_requests.py': 'change_state / get_state services from every state',
    'test_node_transition_errors.py': 'a failing transition: state and diagnostics after it',
    'test_loopback.py': 'the sockets of a node and a subscriber',
    'test_cli_ros.py': 'the CLI against a node: lifecycle and parameter services',
    'test_node_nominal.py::test_bad_parameter_file_exits_nonzero_naming_it':
        'a bad parameter file: the exit code and the line naming it',
    'test_node_accel.py::test_bad_accelerometer_parameters_refused_at_configure_naming_them':
        "configure's refusals, in-process",
}

#: Fixtures that are DDS by themselves.
DDS_FIXTURES = frozenset({'ros_node', 'ros_processes'})
#: Functions of ros_helpers that start rclpy or a process, or make a ROS process's environment.
DDS_ENTRIES = (ros_helpers.ensure_rclpy, ros_helpers.start_process, ros_helpers.ros_env)
LAYERS = ('unit', 'dds', 'slow', 'linter')


def _codes(code: types.CodeType):
    """Yield ``code`` and the code of its lambdas, comprehensions and nested functions."""
    yield code
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            yield from _codes(c)


def _in_tests(obj) -> bool:
    """Tell whether ``obj`` is a function or class of a test module (ros_helpers excluded)."""
    try:
        f = inspect.getsourcefile(obj)
    except TypeError:
        return False
    return f is not None and Path(f).resolve().parent == TEST_DIR and \
        Path(f).name != 'ros_helpers.py'


def _functions(obj):
    """Yield the plain functions behind a function, method, fixture or class (its methods)."""
    obj = getattr(obj, '__wrapped__', obj)
    obj = getattr(obj, '__func__', obj)
    if isinstance(obj, type):
        for v in vars(obj).values():
            if isinstance(v, (staticmethod, classmethod)):
                v = v.__func__
            if isinstance(v, property):
                v = v.fget
            if isinstance(v, types.FunctionType):
                yield v
    elif isinstance(obj, types.FunctionType):
        yield obj


def _reaches_dds(obj, visiting: set[int]) -> bool:
    """
    Tell whether ``obj`` reaches DDS: it imports rclpy, calls a DDS entry or names a DDS fixture.

    Follows the globals its code names into functions and classes of the test modules.
    """
    if id(obj) in visiting:
        return False  # a cycle adds nothing the first visit does not find
    visiting.add(id(obj))
    for fn in _functions(obj):
        g = fn.__globals__
        for code in _codes(fn.__code__):
            names = set(code.co_names) | set(code.co_varnames[:code.co_argcount])
            if 'rclpy' in names or names & DDS_FIXTURES:
                return True
            for name in code.co_names:
                ref = g.get(name)
                if ref is not None and (any(ref is e for e in DDS_ENTRIES) or (
                        _in_tests(ref) and _reaches_dds(ref, visiting))):
                    return True
    return False


def _uses_dds(obj, known: dict[object, bool]) -> bool:
    """Return :func:`_reaches_dds` of ``obj``, kept in ``known`` (holding ``obj``: no id reuse)."""
    if obj not in known:
        known[obj] = _reaches_dds(obj, set())
    return known[obj]


def _reason(item: pytest.Item, table: dict[str, str]) -> str | None:
    """Return ``item``'s entry of ``table`` (:data:`SLOW`: its module, the test, a parameter)."""
    module = Path(str(item.fspath)).name
    # the module's file name and the rest of the node id (a parameter id may hold a "/": a
    # split of the whole node id on "/" would lose the test's name)
    _, sep, rest = item.nodeid.partition('::')
    tail = module + sep + rest
    for key in (module, tail.split('[', 1)[0], tail):
        if key in table:
            return table[key]
    return None


def _slow_reason(item: pytest.Item) -> str | None:
    """Return why ``item`` is slow (:data:`SLOW`)."""
    return _reason(item, SLOW)


def layer(item: pytest.Item, known: dict[object, bool]) -> str:
    """Return the layer of ``item``: linter (its own marker), slow (:data:`SLOW`), dds or unit."""
    if item.get_closest_marker('linter'):
        return 'linter'
    if _slow_reason(item) is not None:
        return 'slow'
    return 'dds' if _item_uses_dds(item, known) else 'unit'


def _item_uses_dds(item: pytest.Item, known: dict[object, bool]) -> bool:
    """Tell whether ``item``, one of its fixtures, or what they call reaches DDS."""
    if DDS_FIXTURES & set(getattr(item, 'fixturenames', ())):
        return True
    funcs = [getattr(item, 'function', None)]
    info = getattr(item, '_fixtureinfo', None)
    if info is not None:
        for defs in info.name2fixturedefs.values():
            funcs += [d.func for d in defs]
    return any(f is not None and _uses_dds(f, known) for f in funcs)


@pytest.hookimpl(tryfirst=True)  # before -m selects by them
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Give every collected test its one layer marker (module docstring)."""
    known: dict[object, bool] = {}
    for item in items:
        name = layer(item, known)
        for other in LAYERS:
            if other != name and item.get_closest_marker(other):
                raise pytest.UsageError(f'{item.nodeid}: marked {other}, but it is {name}')
        if not item.get_closest_marker(name):
            item.add_marker(getattr(pytest.mark, name))
        if name == 'dds' and _reason(item, ON_WORKERS) is not None:
            pass  # streams no samples: on the workers
        elif name == 'dds' or _reason(item, SERIAL) is not None or (
                name == 'slow' and _item_uses_dds(item, known)):
            item.add_marker(pytest.mark.serial)
    items[:] = sorted(items, key=start_order)


def start_order(item: pytest.Item) -> int:
    """
    Return where ``item``'s module starts in the run: the modules of :data:`SLOW` first.

    ``--dist loadfile`` hands whole modules to the workers in collection order; a long module
    handed out last would leave one worker running it alone. The order of :data:`SLOW` is theirs
    (a stable sort keeps each module's own test order, and the rest alphabetical).
    """
    module = Path(str(item.fspath)).name
    return FIRST.get(module, len(FIRST))


@pytest.fixture(autouse=True)
def _unit_tests_stay_off_dds(request: pytest.FixtureRequest):
    """Make ensure_rclpy / start_process refuse inside a test not classified dds or slow."""
    dds = any(request.node.get_closest_marker(m) for m in ('dds', 'slow'))
    ros_helpers.UNIT_TEST = None if dds else request.node.nodeid
    yield
    ros_helpers.UNIT_TEST = None


@pytest.fixture(autouse=True)
def _blas_thread_environment_restored():
    """
    Put back the BLAS thread variables a test changed in os.environ.

    distributed's LocalCluster leaves OPENBLAS/OMP/MKL_NUM_THREADS=1 in the process that starts
    it (its nanny's pre-spawn environment): a later test that starts a process on BLAS's default
    (test_blas.py) would get one thread instead.
    """
    before = {k: os.environ.get(k) for k in blas.THREAD_ENV}
    yield
    for k, v in before.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


#: The roots this process has written, by cache file: a test that found no root beyond them does
#: not call threshold_cache.save, which reads the file and takes its tag (two threadpoolctl scans
#: of every loaded library, ~4.5 ms) to learn the same. A root the file lacks is only designed
#: again by the process that needs it, so a skipped save could cost time, never a result.
_SAVED: dict[str, frozenset] = {}


def pytest_runtest_logfinish(nodeid: str, location) -> None:
    """Write the roots found so far to this run's cache (nothing when none is new)."""
    keys = frozenset(threshold.KNOWN_ROOTS)
    where = str(threshold_cache.path())
    saved = _SAVED.get(where, frozenset())
    if keys <= saved:
        return
    threshold_cache.save()
    _SAVED[where] = saved | keys
