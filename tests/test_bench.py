"""``make bench`` works and writes a well-formed ``bench.json`` (no timing assertions: a
benchmark is not a test)."""

import dataclasses
import json
import math
import subprocess

from graph_util import DOMAIN_ID, ROOT, ros_env
import pytest

from auv_bringup.bench import main
from auv_bringup.bench_micro import BenchConfig, ITER_FACTORS, SCENARIO
from auv_bringup.bench_report import BUSY_KEY, evaluate_targets, TARGETS
from auv_bringup.bench_runs import lockstep_span

#: Keys of issue 7 and of the benchmark brief (dotted paths into bench.json).
REQUIRED = [f'guidance_step_ms.{s}.{q}' for s in ('apso', 'pso', 'qp') for q in ('median', 'p99')]
REQUIRED += ['apso_ratio_to_qp', 'apso_gap.median', 'apso_gap.max', 'pso_gap.median',
             'pso_gap.max', 'improved_gap.median', 'improved_gap_sequence.median',
             'improved_gap_sequence.max', 'velocity_step_us.median', 'velocity_pd_step_us.median',
             'plant_step_us.median', 'plant_derivative_us.median', 'inprocess_wall_s',
             'inprocess_realtime_factor', 'inprocess_realtime_factor_recording',
             'inprocess_recording_inline_wall_s_per_100s',
             'inprocess_recording_discard_wall_s_per_100s', 'recording_process_ratio_to_inline',
             'graph_wall_s', 'graph_realtime_factor', 'graph_to_inprocess_ratio',
             'latency_ms.p50', 'latency_ms.p99', 'odometry_latency_ms.p50',
             'allocator_latency_ms.p50', 'allocator_latency_ms.p99',
             'latency_busy2.allocator_latency_ms.p99', 'latency_busy2.busy_processes',
             'recorder_msgs_per_s', 'bag_writer_msgs_per_s', 'machine.cores',
             'hop_ms.median', 'hop_single_ms.median', 'hop_cpu_ms', 'hop_cpu_single_ms',
             'graph_hops_per_step', 'graph_cpu_floor_ms', 'graph_messages_step_ms',
             'graph_messages_realtime_factor', 'graph_messages_cpu_floor_ms',
             'qp_preview_ms.median',
             'qp_cost_ms.median', 'qp_rows_ms.median', 'solve_share',
             'allocator_latency_held_ms.p99', 'latency_busy2.solve_share',
             'chain_ms.p50', 'chain_ms.p99', 'latency_busy2.chain_ms.p99',
             'path_ms.p50', 'path_ms.p99', 'latency_busy2.path_ms.p99',
             'path_work_ms.cold.min', 'path_work_ms.cold.median', 'path_work_ms.hot.median',
             'path_work_ms.cold.stages.velocity_controller',
             'realtime_cpu_ms_per_sample.velocity_controller', 'periodic_tick_cpu_ms',
             'periodic_publish_cpu_ms', 'improved_gap_ladder', 'improved_solve_share',
             'machine.cpu_model', 'git_commit', 'targets']
GAPS = ('apso_gap', 'pso_gap', 'improved_gap')  # >= 0 up to the QP tolerance; 0 is allowed
GAP_TOL = 1e-6                                  # that tolerance (DAQP's optimum)
IMPROVED_GAP = 'improved profile gap to QP, median (warm-started sequence)'
NOT_IN_QUICK = {'sweep speed-up, 2 Dask workers / 1'}   # targets a --quick run leaves out


def _get(data, path):
    for part in path.split('.'):
        assert isinstance(data, dict) and part in data, f'bench.json: {path} missing'
        data = data[part]
    return data


def _verdict(target):
    """The status a target must carry: its judgement, or 'not measured' without a value."""
    if target['value'] is None:
        return 'not measured'
    return 'met' if target['met'] else 'not met'


def _numbers(data, path=''):
    """(path, value) of every numeric leaf (bools excluded)."""
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _numbers(value, f'{path}.{key}' if path else key)
    elif isinstance(data, list):
        for i, value in enumerate(data):
            yield from _numbers(value, f'{path}[{i}]')
    elif isinstance(data, (int, float)) and not isinstance(data, bool):
        yield path, data


@pytest.fixture(scope='module')
def quick_bench(tmp_path_factory):
    out = tmp_path_factory.mktemp('bench') / 'tmp'
    cmd = f'source "{ROOT}/env.sh" && exec python -m auv_bringup.bench --quick --out "{out}"'
    done = subprocess.run(['bash', '-c', cmd], cwd=ROOT, env=ros_env(DOMAIN_ID),
                          capture_output=True, text=True, timeout=300)
    return out, done


@pytest.mark.graph
def test_quick_bench_runs_and_prints_the_table(quick_bench):
    out, done = quick_bench
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    for text in ('APSO step', 'lockstep graph RTF', 'latency', 'recorder', 'bench.json'):
        assert text in done.stdout
    data = json.loads((out / 'bench.json').read_text())
    assert set(data['targets']) == {t[0] for t in TARGETS}
    for verdict in data['targets'].values():   # the printed verdict is the computed one
        assert verdict['status'] == _verdict(verdict)
        assert f"{verdict['target']}: {verdict['status']}" in done.stdout


@pytest.mark.graph
def test_bench_json_is_well_formed(quick_bench):
    out, done = quick_bench
    assert done.returncode == 0, done.stderr[-3000:]
    data = json.loads((out / 'bench.json').read_text())
    assert data['quick'] is True
    for path in REQUIRED:
        _get(data, path)
    assert data['git_commit'] and data['machine']['cpu_model']
    checked = 0
    for path, value in _numbers(data):
        assert math.isfinite(value), f'{path} = {value}'
        if path.startswith(GAPS):
            assert value >= -GAP_TOL, f'{path} = {value}'
        elif path.endswith('solve_share'):                 # a fraction; 0 in a short window
            assert 0.0 <= value <= 1.0, f'{path} = {value}'
        elif not path.startswith(('machine.load_average', 'domain_id')):
            assert value > 0, f'{path} = {value}'
        checked += 1
    assert checked > 40
    assert set(data['targets']) == {t[0] for t in TARGETS}
    for name, target in data['targets'].items():
        assert target['status'] == _verdict(target), name
        if name in NOT_IN_QUICK:                  # the sweep engine is not run by --quick
            assert target['value'] is None and 'sweep' not in data, name
        else:
            assert target['value'] == pytest.approx(_get(data, target['key']))
    assert data['latency_ms']['n'] >= 10 and data['recorder_ladder']
    for name, medians in data['guidance_step_passes_ms'].items():   # the faster pass is kept
        assert len(medians) == 2 and data['guidance_step_ms'][name]['median'] == min(medians)
    assert data['apso_ratio_to_qp'] == pytest.approx(
        data['guidance_step_ms']['apso']['median'] / data['guidance_step_ms']['qp']['median'])


@pytest.mark.graph
def test_the_gap_ladder_multiplies_the_improved_swarm_budget(quick_bench):
    """The quick run's ladder: one rung per factor, the configured swarm with ``k`` times its
    iterations, on the warm-started sequence; and the gap to the exact QP (its global
    optimum) is >= 0 up to the QP tolerance on every rung, the physical bound a longer swarm
    cannot cross (no monotonicity asserted: a swarm's gap is a random variable)."""
    from auv_bringup.scenario import load_scenario
    from auv_guidance_mpc.mpc import profile_config

    out, done = quick_bench
    assert done.returncode == 0, done.stderr[-3000:]
    data = json.loads((out / 'bench.json').read_text())
    mpc_cfg, pso_cfg = profile_config('improved')
    ladder = data['improved_gap_ladder']
    assert [rung['iter_factor'] for rung in ladder] == list(ITER_FACTORS)
    samples = min(BenchConfig.quick_run().guidance_instances, 60)
    for rung in ladder:
        assert set(rung) == {'iter_factor', 'n_iter', 'n_particles', 'median', 'max',
                             'step_ms', 'n'}
        assert rung['n_iter'] == rung['iter_factor'] * pso_cfg.n_iter
        assert rung['n_particles'] == pso_cfg.n_particles
        assert 1 <= rung['n'] <= samples                   # NaN gaps (DAQP failed) left out
        assert math.isfinite(rung['median']) and math.isfinite(rung['max'])
        assert -GAP_TOL <= rung['median'] <= rung['max']
        assert rung['step_ms'] > 0
    assert data['improved_solve_share'] == pytest.approx(load_scenario(SCENARIO).dt / mpc_cfg.Ts)


class _Solver:
    """A guidance with the swarm's draw protocol: ``draw_next`` starts a draw that stays in
    flight until ``wait_for_draw``; ``step`` notes which solvers' draws were in flight."""

    def __init__(self, name, everyone, log):
        self.name, self.everyone, self.log, self.drawing = name, everyone, log, False

    def reset(self):
        pass

    def draw_next(self):
        self.drawing = True
        self.log.append(('draw', self.name))

    def wait_for_draw(self):
        self.drawing = False

    def step(self, t, eta, nu, ref):
        self.log.append(('step', self.name, t, [s.name for s in self.everyone if s.drawing]))


def test_timed_steps_run_no_draw_beside_the_timed_step():
    """Each solver's step on each instance is timed once, in the solvers' order, with no
    solver's random draw in flight (a guidance node has one swarm, drawing between its
    solves); the next draw starts after each step, as the node starts it."""
    from auv_bringup.bench_micro import timed_steps

    everyone, log = [], []
    everyone += [_Solver(n, everyone, log) for n in ('apso', 'pso', 'qp')]
    ticks = iter(range(1000))
    times = timed_steps({s.name: s for s in everyone}, [(0.0, None, None), (0.1, None, None)],
                        None, clock=lambda: float(next(ticks)))
    assert log == [event for t in (0.0, 0.1) for n in ('apso', 'pso', 'qp')
                   for event in (('step', n, t, []), ('draw', n))]
    assert times == {n: [1.0, 1.0] for n in ('apso', 'pso', 'qp')}   # one tick a step


def _ladder(medians, steps):
    """A gap ladder of the paper's swarm size (100 particles x 50 iterations at 1x)."""
    return [{'iter_factor': k, 'n_iter': 50 * k, 'n_particles': 100, 'median': median,
             'max': 10 * median, 'step_ms': step, 'n': 60}
            for k, median, step in zip(ITER_FACTORS, medians, steps, strict=True)]


def test_the_gap_limit_is_the_budget_that_reaches_the_bound_and_its_solve_time():
    """The first rung whose median gap meets the bound decides: a floor only when its solve
    takes longer than the latency target's bound on a share of the samples the p99 cannot
    leave out; no rung reaching it is a floor when the top rung is over that bound too."""
    steps = [0.8, 1.3, 1.8, 3.9, 7.6]                   # [ms] against the 2 ms latency p99
    results = {'improved_gap_sequence': {'median': 3.5e-3}, 'improved_solve_share': 0.02,
               'improved_gap_ladder': _ladder([3.5e-3, 8e-5, 2e-5, 1e-6, 1e-6], steps)}
    limit = evaluate_targets(results)[IMPROVED_GAP]['limit']        # 2x within 2 ms
    assert limit.startswith('2x the iterations (100 x 100) reach a median of 8.0e-05 at 1.30 '
                            'ms a solve, within the 2 ms latency bound of a solve sample '
                            '(2.0% of the samples solve, dt / Ts)')
    assert 'medians 1x 3.5e-03, 2x 8.0e-05, 4x 2.0e-05, 8x 1.0e-06, 16x 1.0e-06' in limit
    assert limit.endswith(': no floor reached')
    results['improved_gap_ladder'] = _ladder([3.5e-3, 1.8e-3, 1.4e-3, 3.4e-6, 7.9e-5], steps)
    limit = evaluate_targets(results)[IMPROVED_GAP]['limit']        # 8x, over 2 ms: a floor
    assert limit.startswith('floor: 8x the iterations (400 x 100) reach a median of 3.4e-06 '
                            'at 3.90 ms a solve, over the 2 ms latency bound')
    assert '16x 7.9e-05' in limit and 'no floor' not in limit
    results['improved_solve_share'] = 0.005             # Ts = 2 s: under the p99's 1% tail
    limit = evaluate_targets(results)[IMPROVED_GAP]['limit']
    assert not limit.startswith('floor') and 'fewer than the 1% the p99 leaves' in limit
    assert limit.endswith('no floor reached')
    results['improved_solve_share'] = 0.01              # Ts = 1 s: the tail itself binds
    results['improved_gap_ladder'] = _ladder([3.5e-3, 1.8e-3, 1.4e-3, 9e-4, 5e-4], steps)
    limit = evaluate_targets(results)[IMPROVED_GAP]['limit']        # never reached
    assert limit.startswith('floor: not reached at 16x the iterations (800 x 100) (median '
                            '5.0e-04, 7.60 ms a solve, over the 2 ms latency bound of a '
                            'solve sample (1.0% of the samples solve, dt / Ts)); medians 1x')
    results['improved_gap_ladder'] = _ladder([3.5e-3, 1.8e-3, 1.4e-3, 9e-4, 5e-4],
                                             [0.1, 0.2, 0.4, 0.8, 1.6])
    limit = evaluate_targets(results)[IMPROVED_GAP]['limit']        # 16x still within 2 ms
    assert limit.startswith('not reached at 16x') and 'within the 2 ms' in limit
    assert limit.endswith('a larger budget is untried, no floor reached')
    del results['improved_gap_ladder']                  # a bench.json from before the ladder
    assert evaluate_targets(results)[IMPROVED_GAP]['limit'] == ''
    assert evaluate_targets({'improved_gap_sequence': {'median': 1e-5}})[IMPROVED_GAP][
        'limit'] == ''                                  # met: nothing stops it


def test_targets_are_judged_against_their_bounds():
    results = {'guidance_step_ms': {'apso': {'median': 0.9}, 'qp': {'median': 0.2}},
               'inprocess_realtime_factor': 50.0, 'allocator_latency_ms': {'p99': 2.5}}
    got = {t['key']: t for t in evaluate_targets(results).values()}
    assert got['guidance_step_ms.apso.median']['status'] == 'met'
    assert got['guidance_step_ms.qp.median']['status'] == 'not met'
    assert got['inprocess_realtime_factor']['met']            # the bound itself is met
    assert got['allocator_latency_ms.p99']['status'] == 'not met'
    missing = got['graph_realtime_factor']
    assert missing['value'] is None and not missing['met']
    assert missing['status'] == 'not measured'
    assert got['sweep.speedup_2w']['status'] == 'not measured'
    swept = evaluate_targets({'sweep': {'speedup_2w': 1.79}})['sweep speed-up, 2 Dask workers / 1']
    assert swept['status'] == 'not met' and swept['target'] == '>= 1.8'


def test_a_target_not_met_names_what_stops_it_from_the_same_run():
    results = {'guidance_step_ms': {'apso': {'median': 1.3}, 'pso': {'median': 0.9},
                                    'qp': {'median': 0.25}},
               'swarm_draw_ms': {'median': 0.5}, 'swarm_loop_ms': {'median': 0.375},
               'qp_daqp_ms': {'median': 0.03}, 'qp_build_ms': {'median': 0.22},
               'qp_preview_ms': {'median': 0.02}, 'qp_cost_ms': {'median': 0.015},
               'qp_rows_ms': {'median': 0.005},
               'inprocess_wall_s_per_100s': 1.5, 'inprocess_recording_wall_s_per_100s': 6.0,
               'inprocess_recording_discard_wall_s_per_100s': 3.1,
               'bag_writer_msgs_per_s': 50_000.0,
               'sweep': {'speedup_2w': 1.6, 'runs_per_min_1w': 60.0,
                         'pool_runs_per_min_2w': 99.0, 'dask_overhead_s_per_run': 0.004}}
    got = evaluate_targets(results)
    limit = got['APSO 100 x 50 step, median']['limit']
    assert 'compiled loop 0.375 ms' in limit and 'draw, 0.500 ms, is made between' in limit
    assert limit.endswith('the rest 0.925 ms (the problem build, the result): no floor reached')
    results['swarm_loop_ms'] = {'median': 1.1}          # the loop alone over 1 ms: a floor
    assert evaluate_targets(results)['APSO 100 x 50 step, median']['limit'].startswith(
        'floor: compiled loop 1.100 ms')
    results['swarm_loop_ms'] = {'median': 0.375}
    assert got['PSO 100 x 50 step, median']['limit'] == ''             # met: nothing stops it
    qp = got['exact QP step, median']['limit']
    assert 'DAQP 0.030 ms + build 0.220 ms' in qp
    assert 'preview 0.020, cost 0.015, rows 0.005, the rest 0.180' in qp  # 0.22 - 0.04
    assert qp.endswith('no floor reached')          # DAQP + the kept parts: 0.07 ms < 0.1
    results['qp_preview_ms'] = {'median': 0.06}     # 0.11 ms before the rest: a floor
    qp = evaluate_targets(results)['exact QP step, median']['limit']
    assert qp.startswith('floor: DAQP and the parts kept in numpy take 0.110 ms')
    results['qp_preview_ms'] = {'median': 0.02}
    writer = (11 * 10_001 + 2) / 50_000.0                              # 2.2 s
    bag = got['in-process 100 s run, with bag']['limit']
    assert 'discards 3.10 s' in bag and f'(alone) {writer:.2f} s' in bag   # side by side
    assert bag.endswith('no floor reached')                        # the longer, 3.1 s < 4 s
    slower = evaluate_targets({**results, 'bag_writer_msgs_per_s': 25_000.0})   # 4.4 s
    assert slower['in-process 100 s run, with bag']['limit'].startswith(
        'floor: the run recording into a writer that discards 3.10 s')
    heavier = evaluate_targets({**results, 'inprocess_recording_discard_wall_s_per_100s': 4.2})
    assert heavier['in-process 100 s run, with bag']['limit'].startswith('floor:')
    assert got['in-process 100 s run, no bag']['limit'] == ''      # met (1.5 s)
    results.update(inprocess_wall_s_per_100s=2.5, plant_step_us={'median': 15.0},
                   velocity_step_us={'median': 40.0})
    parts = 10_000 * 55.0e-6 + 100 * 1.3e-3                            # 0.68 s
    assert f'= {parts:.2f} s per 100 s' in evaluate_targets(results)[
        'in-process 100 s run, no bag']['limit']
    assert '1.65x' in got['sweep speed-up, 2 Dask workers / 1']['limit']   # 99 / 60
    assert got['sweep speed-up, 2 Dask workers / 1']['limit'].startswith('floor:')  # < 1.8
    assert '+4 ms' in got['sweep speed-up, 2 Dask workers / 1']['limit']
    faster = {**results, 'sweep': {**results['sweep'], 'dask_overhead_s_per_run': -0.042}}
    assert '(Dask -42 ms a run)' in evaluate_targets(faster)[
        'sweep speed-up, 2 Dask workers / 1']['limit']              # a sign, not '+-42'
    # a figure missing: no limit is made up, and a target not measured has none
    del results['swarm_loop_ms']
    got = evaluate_targets(results)
    assert got['APSO 100 x 50 step, median']['limit'] == ''
    assert got['lockstep graph real-time factor']['limit'] == ''


def test_the_latency_limit_splits_the_samples_by_the_solve_on_their_path():
    """The p99 latency row: the samples the MPC solved on against those answered with the
    held command; a floor only when the held ones meet the bound (then the solves set it)."""
    hop = {'hop_ms': {'median': 0.17, 'p99': 0.27}, 'guidance_step_ms': {'apso': {'median': 0.66}}}
    run = {'allocator_latency_ms': {'p99': 2.8}, 'solve_share': 0.0099,
           'allocator_latency_solve_ms': {'p50': 2.6}, 'allocator_latency_held_ms': {'p99': 1.9}}
    results = {**hop, **run, BUSY_KEY: {**run, 'allocator_latency_held_ms': {'p99': 2.4}}}
    got = evaluate_targets(results)
    idle = got['odometry-to-setpoint latency p99 at the allocator']['limit']
    assert idle.startswith('floor: the 1.0% of the samples the MPC solves on')
    assert 'p50 2.60 ms; an APSO step alone 0.660 ms' in idle and 'p99 1.90 ms' in idle
    busy = got['same, two busy processes']['limit']          # held 2.4 ms > 2 ms: no floor
    assert not busy.startswith('floor') and 'p99 2.40 ms' in busy and 'no floor' in busy
    del results['solve_share']                               # not split: the hops alone
    assert evaluate_targets(results)['odometry-to-setpoint latency p99 at the allocator'][
        'limit'].startswith('3 hops')


def test_the_latency_limit_is_the_bare_chain_where_it_alone_misses_the_bound():
    """The bare chain (the same hops, no computation) over the bound is the floor, and the
    idle run's text cites the busy run's chain; under the bound it is no floor."""
    base = {'hop_ms': {'median': 0.17, 'p99': 0.27},
            'guidance_step_ms': {'apso': {'median': 0.66}}}
    run = {'allocator_latency_ms': {'p99': 3.3}, 'solve_share': 0.01,
           'allocator_latency_solve_ms': {'p50': 3.6}, 'allocator_latency_held_ms': {'p99': 3.0}}
    results = {**base, **run, 'chain_ms': {'p50': 1.8, 'p99': 2.3},
               BUSY_KEY: {**run, 'chain_ms': {'p50': 1.3, 'p99': 2.05}}}
    got = evaluate_targets(results)
    idle = got['odometry-to-setpoint latency p99 at the allocator']['limit']
    assert idle.startswith('floor: the bare chain, 3 hops') and 'p50 1.80 / p99 2.30 ms' in idle
    assert 'the same chain takes p50 1.30 ms' in idle and 'held command p99 3.00 ms' in idle
    busy = got['same, two busy processes']['limit']
    assert busy.startswith('floor: the bare chain') and 'p99 2.05 ms' in busy
    assert 'kept awake by the busy processes)' in busy
    results['chain_ms'] = {'p50': 1.2, 'p99': 1.6}                     # under 2 ms: no floor
    results['machine'] = {'cores': 2}
    results['realtime_cpu_ms_per_sample'] = {'plant': 0.25, 'guidance': 0.5,
                                             'velocity_controller': 0.5, 'allocator': 0.25}
    idle = evaluate_targets(results)['odometry-to-setpoint latency p99 at the allocator']
    assert 'p99 1.60 ms' in idle['limit'] and idle['limit'].endswith('no floor reached')
    assert ("the control path's CPU per sample 1.50 ms (plant 0.25, guidance 0.50, "
            'velocity_controller 0.50, allocator 0.25) on 2 cores;') in idle['limit']
    results.update(periodic_tick_cpu_ms=0.14, periodic_publish_cpu_ms=0.3)
    idle = evaluate_targets(results)['odometry-to-setpoint latency p99 at the allocator']
    assert ('on 2 cores (a periodic rclpy node alone: 0.14 ms a tick, 0.30 ms with one '
            'publish a tick);') in idle['limit']
    # the control path's messages alone: under the bound they are told, not a floor ...
    results['path_ms'] = {'p50': 1.1, 'p99': 1.7}
    idle = evaluate_targets(results)['odometry-to-setpoint latency p99 at the allocator']
    assert ("the control path's messages alone (each node's publishes, built once, no work): "
            'p50 1.10 / p99 1.70 ms') in idle['limit']
    assert idle['limit'].endswith('no floor reached')
    # ... over it (the bare chain under it) they are the floor
    results['path_ms'] = {'p50': 1.5, 'p99': 2.2}
    idle = evaluate_targets(results)['odometry-to-setpoint latency p99 at the allocator']
    assert idle['limit'].startswith('floor: the bare chain, 3 hops')
    assert 'p50 1.50 / p99 2.20 ms' in idle['limit']
    assert 'over the target before any callback does its work' in idle['limit']
    # the path's own work without messages: the messages' p99 plus the least the work took
    # over the bound is the floor; under it, it is told and no floor is reached
    results['path_ms'] = {'p50': 1.1, 'p99': 1.7}
    stages = {'plant': 0.2, 'guidance': 0.15, 'velocity_controller': 0.25, 'allocator': 0.1}
    results['path_work_ms'] = {'cold': {'min': 0.5, 'median': 0.8, 'p99': 1.3,
                                        'stages': stages},
                               'hot': {'min': 0.25, 'median': 0.3, 'p99': 0.4,
                                       'stages': stages}}
    got = evaluate_targets(results)
    idle = got['odometry-to-setpoint latency p99 at the allocator']['limit']
    assert idle.startswith('floor: the bare chain') and 'give 2.20 ms, over the target' in idle
    assert ('woken once a period: least 0.50 / p50 0.80 ms (p50 by node: plant 0.20, guidance '
            '0.15, velocity controller 0.25, allocator 0.10), back to back p50 0.30 ms') in idle
    results['path_work_ms']['cold']['min'] = 0.2                         # 1.9 ms: no floor
    idle = evaluate_targets(results)['odometry-to-setpoint latency p99 at the allocator']
    assert 'least 0.20 / p50 0.80 ms' in idle['limit']
    assert idle['limit'].endswith('no floor reached')


@pytest.mark.graph
def test_path_work_figures_are_order_statistics(quick_bench):
    """The quick run's path work: per mode least <= median <= p99, every stage timed."""
    out, _ = quick_bench
    work = json.loads((out / 'bench.json').read_text())['path_work_ms']
    for mode in ('hot', 'cold'):
        w = work[mode]
        assert 0.0 < w['min'] <= w['median'] <= w['p99'], mode
        assert set(w['stages']) == {'plant', 'guidance', 'velocity_controller', 'allocator'}
        assert all(ms > 0.0 for ms in w['stages'].values()), mode


def test_lockstep_span_reads_the_plant_log(tmp_path):
    log = tmp_path / 'plant.log'
    log.write_text('[INFO] [100.000000000] [plant]: waiting for odometry subscribers\n'
                   '[INFO] [101.250000000] [plant]: lockstep started at t = 0\n'
                   '[INFO] [103.000000000] [plant]: progress: t = 5.00 s of 10 s\n'
                   '[INFO] [104.750000000] [plant]: run finished at t = 10.00 s\n')
    assert lockstep_span(log) == pytest.approx(3.5)
    log.write_text('[INFO] [101.25] [plant]: lockstep started at t = 0\n')
    assert lockstep_span(log) is None                     # no end: the caller uses total wall


def test_bench_refuses_to_overwrite_a_result(tmp_path, capsys):
    (tmp_path / 'bench.json').write_text('{}')
    assert main(['--quick', '--out', str(tmp_path)]) == 2
    assert 'holds a benchmark already' in capsys.readouterr().err


def _bench_doc():
    import importlib.util

    spec = importlib.util.spec_from_file_location('bench_doc', ROOT / 'scripts' / 'bench_doc.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_benchmark_block_is_the_rendering_of_its_numbers():
    """README's Performance figures are written by scripts/bench_doc.py from a bench.json, not
    by hand: the block equals the rendering of the numbers it embeds, which name the commit,
    the machine and every target of :data:`TARGETS`."""
    doc = _bench_doc()
    text = (ROOT / 'README.md').read_text()
    assert text.count(doc.BEGIN) == 1 and text.count(doc.END) == 1
    block = doc.block_of(text)
    if doc.RAW_BEGIN not in block:          # no full `make bench` at this commit yet
        assert block == doc.BEGIN + '\n' + doc.END
        return
    data = doc.embedded(text)
    assert block == doc.render(data)
    assert data['git_commit'] and data['cpu_model'] and data['cores'] >= 1
    assert set(data['targets']) == {t[0] for t in TARGETS}


@pytest.mark.graph
def test_bench_doc_writes_the_readme_block_of_a_full_run_and_refuses_a_quick_one(
        quick_bench, tmp_path):
    out, done = quick_bench
    assert done.returncode == 0, done.stderr[-3000:]
    doc = _bench_doc()
    data = json.loads((out / 'bench.json').read_text())
    readme = tmp_path / 'README.md'
    readme.write_text(f'# x\n\n{doc.BEGIN}\nSTALE BLOCK\n{doc.END}\n\ntail\n')
    assert doc.main([str(out / 'bench.json'), '--readme', str(readme)]) == 2   # quick: refused
    assert 'STALE BLOCK' in readme.read_text()
    data['quick'] = False                                  # as a full run would write it
    full = tmp_path / 'bench.json'
    full.write_text(json.dumps(data))
    assert doc.main([str(full), '--readme', str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith('# x\n\n') and text.endswith('\n\ntail\n') and 'STALE BLOCK' not in text
    assert doc.block_of(text) == doc.render(doc.summary(data))
    assert doc.render(doc.embedded(text)) == doc.block_of(text)   # what the README test checks
    assert doc.embedded(text)['figures']['guidance_step_ms.apso.median'] == pytest.approx(
        data['guidance_step_ms']['apso']['median'])
    assert f"{data['guidance_step_ms']['apso']['median']:.3f} ms" in text


def test_lockstep_hops_count_the_guidance_only_where_the_graph_waits_for_it():
    from auv_bringup.bench_micro import BenchConfig
    from auv_bringup.bench_runs import LOCKSTEP_HOPS, lockstep_hops
    from auv_bringup.scenario import load_controller, load_scenario, node_parameters

    scenario = load_scenario('case1_wave')
    held = node_parameters(scenario, load_controller('mpc_apso_ntsmc'), 'lockstep')
    every = node_parameters(scenario, load_controller('pd_pd'), 'lockstep')
    # Ts = 1 s, dt = 0.01 s: the guidance is on the path at 1 step in 100
    assert lockstep_hops(held, 0.01) == pytest.approx(LOCKSTEP_HOPS - 1 + 0.01)
    assert lockstep_hops(every, 0.01) == LOCKSTEP_HOPS
    results = {'graph_wall_s': 30.0, 'hop_ms': {'median': 0.5},
               'graph_hops_per_step': lockstep_hops(held, 0.01)}
    from auv_bringup.bench_runs import graph_floor
    floor = graph_floor(results, dataclasses.replace(BenchConfig.quick_run(), scenario_s=10.0))
    assert floor['graph_step_ms'] == pytest.approx(30.0)                # 30 s / 1000 steps
    assert floor['graph_floor_ms'] == pytest.approx(3.01 * 0.5)
    assert floor['graph_floor_ratio'] == pytest.approx(30.0 / 1.505)


def test_child_cpu_measures_a_busy_child_against_the_kernel_accounting():
    """Oracle: the kernel's own total for the waited-for child (RUSAGE_CHILDREN)."""
    import resource
    import subprocess
    import sys
    import time

    from auv_bringup.bench_runs import ChildCpu

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with ChildCpu(period=0.05) as cpu:
        start = time.time()
        busy = 'import time\nt = time.time() + 1.0\nwhile time.time() < t: pass'
        child = subprocess.Popen([sys.executable, '-c', busy])
        child.wait()
        end = time.time()
        time.sleep(0.1)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    kernel = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    wall, used = cpu.between(start, end)
    assert wall > 0.5 and len(used) == 1                     # the child alone
    (spent,) = used.values()
    # the samples miss at most one period at each end of the child's life
    assert kernel - 0.2 <= spent <= kernel + 0.02


def test_graph_limit_names_the_hops_and_the_nodes_cpu():
    results = {'graph_realtime_factor': 2.0, 'graph_floor_ratio': 3.0, 'graph_step_ms': 5.0,
               'graph_floor_ms': 1.0, 'graph_hops_per_step': 3.01, 'machine': {'cores': 2},
               'graph_cpu_floor_ms': 4.5,
               'graph_cpu_ms_per_step': {'plant': 1.0, 'guidance': 3.0, 'recorder': 2.0,
                                         'allocator': 1.5, 'velocity_controller': 1.5}}
    limit = evaluate_targets(results)['lockstep graph real-time factor']['limit']
    assert '3.01 bare hops a step 1.00 ms of a 5.00 ms step' in limit
    assert 'over 2 cores 4.50 ms (most: guidance 3.00, recorder 2.00' in limit
    assert limit.startswith('floor: ') and '90% of the step' in limit  # 4.5 >= 0.8 x 5 ms
    results['graph_cpu_floor_ms'] = 2.0
    assert 'run beside the hops' in evaluate_targets(results)[
        'lockstep graph real-time factor']['limit']


def test_graph_limit_is_the_graphs_messages_where_they_alone_miss_the_bound():
    """The graph's messages with no work (bench_lockstep_messages) are the floor of a graph
    target they miss already; where they meet it, the nodes' CPU decides as before."""
    results = {'graph_realtime_factor': 3.0, 'graph_floor_ratio': 6.0, 'graph_step_ms': 3.3,
               'graph_floor_ms': 0.55, 'graph_hops_per_step': 3.01, 'machine': {'cores': 2},
               'graph_cpu_floor_ms': 2.3, 'graph_cpu_ms_per_step': {'plant': 0.8},
               'graph_messages_step_ms': 1.5, 'graph_messages_realtime_factor': 10 / 1.5}
    targets = evaluate_targets(results)
    rtf = targets['lockstep graph real-time factor']['limit']
    ratio = targets['lockstep graph step / transport floor (its hops of a bare hop)']['limit']
    for limit in (rtf, ratio):
        assert limit.startswith("floor: the graph's messages alone")
        assert '1.50 ms a step' in limit and 'the other 1.80 ms' in limit     # 3.3 - 1.5
    assert '(real-time factor 6.7)' in rtf and '(2.73x the bare hops)' in ratio  # 1.5 / 0.55
    # each row judges the messages by its own bound: at 0.8 ms, RTF 12.5 >= 10 but 1.45x the
    # hops > 1.3; at 0.7 ms (1.27x) neither, and the nodes' CPU (70% of the step) is no floor
    results.update(graph_messages_step_ms=0.8, graph_messages_realtime_factor=10 / 0.8)
    targets = evaluate_targets(results)
    assert 'run beside the hops' in targets['lockstep graph real-time factor']['limit']
    assert '(1.45x the bare hops)' in targets[
        'lockstep graph step / transport floor (its hops of a bare hop)']['limit']
    results.update(graph_messages_step_ms=0.7, graph_messages_realtime_factor=10 / 0.7)
    for limit in (t['limit'] for t in evaluate_targets(results).values() if t['limit']):
        assert limit.startswith('3.01 bare hops') and 'run beside the hops' in limit


@pytest.mark.graph
def test_the_graphs_messages_run_every_step_with_the_graphs_hops(quick_bench):
    """The messages-only lockstep graph ran all its timed steps (the plant steps only once
    the setpoints and the disturbance of its step are in), counts the graph's hops, and its
    real-time factor is the step's."""
    from auv_bringup.scenario import load_scenario

    out, done = quick_bench
    assert done.returncode == 0, done.stderr[-3000:]
    data = json.loads((out / 'bench.json').read_text())
    assert data['graph_messages_steps'] == 200                     # BenchConfig.quick_run()
    assert data['graph_messages_hops_per_step'] == data['graph_hops_per_step']
    assert data['graph_messages_realtime_factor'] * data['graph_messages_step_ms'] == \
        pytest.approx(1e3 * load_scenario(SCENARIO).dt)
    assert data['graph_messages_cpu_floor_ms'] == pytest.approx(
        data['graph_messages_cpu_ms'] / data['machine']['cores'])


def test_lockstep_span_reads_a_namespaced_plant_log(tmp_path):
    """The graph's plant logs as [auv.plant] (its namespace): the span is still found."""
    log = tmp_path / 'plant.log'
    log.write_text('[INFO] [101.250000000] [auv.plant]: lockstep started at t = 0\n'
                   '[INFO] [104.750000000] [auv.plant]: run finished at t = 10.00 s\n'
                   '[INFO] [105.000000000] [other.planter]: run finished at t = 11.00 s\n')
    assert lockstep_span(log) == pytest.approx(3.5)


def test_wait_then_stop_returns_the_last_ones_output_and_stops_the_others():
    """The bench's process chains end alike: the last process's output, then every other
    process stopped by SIGINT with what it printed to stderr, in order; a last process past
    its time is killed, and the others are stopped all the same."""
    import sys

    from auv_bringup.bench_runs import _wait_then_stop

    waiter = ('import signal, sys, time\n'
              'signal.signal(signal.SIGINT, lambda *a: (print(sys.argv[1], file=sys.stderr),'
              ' sys.exit(0)))\n'
              'print("up", flush=True)\n'
              'while True:\n    time.sleep(0.01)\n')

    def start(code, *args):
        proc = subprocess.Popen([sys.executable, '-c', code, *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        if code is waiter:
            assert proc.stdout.readline() == 'up\n'     # its SIGINT handler is in place
        return proc
    others = [start(waiter, 'first'), start(waiter, 'second')]
    last = start('import sys; print("result"); print("said", file=sys.stderr)')
    out, err, errors = _wait_then_stop(last, others, 30.0)
    assert (out, err, last.returncode) == ('result\n', 'said\n', 0)
    assert errors == ['first\n', 'second\n']
    assert [p.returncode for p in others] == [0, 0]

    others = [start(waiter, 'only')]
    last = start('import time; time.sleep(60)')
    out, err, errors = _wait_then_stop(last, others, 0.5)
    assert last.returncode < 0 and out == ''            # killed past its time
    assert errors == ['only\n'] and others[0].returncode == 0
