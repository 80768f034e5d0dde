"""``make bench`` works and writes a well-formed ``bench.json`` (no timing assertions: a
benchmark is not a test)."""

import json
import math
import subprocess

from graph_util import DOMAIN_ID, ROOT, ros_env
import pytest

from auv_bringup.bench import main
from auv_bringup.bench_report import evaluate_targets, TARGETS
from auv_bringup.bench_runs import lockstep_span

#: Keys of issue 7 and of the benchmark brief (dotted paths into bench.json).
REQUIRED = [f'guidance_step_ms.{s}.{q}' for s in ('apso', 'pso', 'qp') for q in ('median', 'p99')]
REQUIRED += ['apso_ratio_to_qp', 'apso_gap.median', 'apso_gap.max', 'pso_gap.median',
             'pso_gap.max', 'improved_gap.median', 'improved_gap_sequence.median',
             'improved_gap_sequence.max', 'velocity_step_us.median', 'velocity_pd_step_us.median',
             'plant_step_us.median', 'plant_derivative_us.median', 'inprocess_wall_s',
             'inprocess_realtime_factor', 'inprocess_realtime_factor_recording',
             'graph_wall_s', 'graph_realtime_factor', 'graph_to_inprocess_ratio',
             'latency_ms.p50', 'latency_ms.p99', 'odometry_latency_ms.p50',
             'allocator_latency_ms.p50', 'allocator_latency_ms.p99',
             'latency_busy2.allocator_latency_ms.p99', 'latency_busy2.busy_processes',
             'recorder_msgs_per_s', 'bag_writer_msgs_per_s', 'machine.cores',
             'machine.cpu_model', 'git_commit', 'targets']
GAPS = ('apso_gap', 'pso_gap', 'improved_gap')  # >= 0 up to the QP tolerance; 0 is allowed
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
            assert value >= -1e-6, f'{path} = {value}'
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
               'inprocess_wall_s_per_100s': 1.5, 'inprocess_recording_wall_s_per_100s': 6.0,
               'bag_writer_msgs_per_s': 50_000.0,
               'sweep': {'speedup_2w': 1.6, 'runs_per_min_1w': 60.0,
                         'pool_runs_per_min_2w': 99.0, 'dask_overhead_s_per_run': 0.004}}
    got = evaluate_targets(results)
    assert 'draw 0.500 + compiled loop 0.375 = 0.875 ms' in got['APSO 100 x 50 step, median'][
        'limit']
    assert got['PSO 100 x 50 step, median']['limit'] == ''             # met: nothing stops it
    assert 'DAQP 0.030 ms + build 0.220 ms' in got['exact QP step, median']['limit']
    floor = 1.5 + (11 * 10_001 + 2) / 50_000.0                          # 3.7 s
    assert f'= {floor:.2f} s' in got['in-process 100 s run, with bag']['limit']
    assert got['in-process 100 s run, no bag']['limit'] == ''      # met (1.5 s)
    results.update(inprocess_wall_s_per_100s=2.5, plant_step_us={'median': 15.0},
                   velocity_step_us={'median': 40.0})
    parts = 10_000 * 55.0e-6 + 100 * 1.3e-3                            # 0.68 s
    assert f'= {parts:.2f} s per 100 s' in evaluate_targets(results)[
        'in-process 100 s run, no bag']['limit']
    assert '1.65x' in got['sweep speed-up, 2 Dask workers / 1']['limit']   # 99 / 60
    assert '+4 ms' in got['sweep speed-up, 2 Dask workers / 1']['limit']
    # a figure missing: no limit is made up, and a target not measured has none
    del results['swarm_loop_ms']
    got = evaluate_targets(results)
    assert got['APSO 100 x 50 step, median']['limit'] == ''
    assert got['lockstep graph real-time factor']['limit'] == ''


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
    readme.write_text(f'# x\n\n{doc.BEGIN}\nold\n{doc.END}\n\ntail\n')
    assert doc.main([str(out / 'bench.json'), '--readme', str(readme)]) == 2   # quick: refused
    assert 'old' in readme.read_text()
    data['quick'] = False                                  # as a full run would write it
    full = tmp_path / 'bench.json'
    full.write_text(json.dumps(data))
    assert doc.main([str(full), '--readme', str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith('# x\n\n') and text.endswith('\n\ntail\n') and 'old' not in text
    assert doc.block_of(text) == doc.render(doc.summary(data))
    assert doc.render(doc.embedded(text)) == doc.block_of(text)   # what the README test checks
    assert doc.embedded(text)['figures']['guidance_step_ms.apso.median'] == pytest.approx(
        data['guidance_step_ms']['apso']['median'])
    assert f"{data['guidance_step_ms']['apso']['median']:.3f} ms" in text
