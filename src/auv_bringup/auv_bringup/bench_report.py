"""The report of ``make bench`` (:mod:`auv_bringup.bench`): the targets of issues 7 and 16
(:data:`TARGETS`) judged against the numbers of ``bench.json``, and the summary table."""

from __future__ import annotations

from typing import Any

__all__ = ['BUSY', 'BUSY_KEY', 'RECORDED_PER_100S', 'REALTIME_HOPS', 'SPEEDUP_TARGET',
           'STEPS_PER_100S', 'TARGETS', 'evaluate_targets', 'format_table']

#: Processes spinning on the CPU during the second real-time latency run (issue 16: 'idle and
#: with two busy processes'), and the key of that run in ``bench.json``.
BUSY = 2
BUSY_KEY = f'latency_busy{BUSY}'

#: Issue 13's target for a sweep on 2 Dask workers against 1 on this 2-core machine.
SPEEDUP_TARGET = 1.8

#: Targets of issues 7, 13 and 16: (name, JSON path, comparison, bound, unit).
TARGETS = (
    ('APSO 100 x 50 step, median', 'guidance_step_ms.apso.median', '<=', 1.0, 'ms'),
    ('exact QP step, median', 'guidance_step_ms.qp.median', '<=', 0.1, 'ms'),
    ('in-process real-time factor', 'inprocess_realtime_factor', '>=', 50.0, ''),
    ('lockstep graph real-time factor', 'graph_realtime_factor', '>=', 10.0, ''),
    ('lockstep graph step / transport floor (its hops of a bare hop)', 'graph_floor_ratio',
     '<=', 1.3, ''),
    ('odometry-to-setpoint latency p99 at the allocator', 'allocator_latency_ms.p99', '<=',
     2.0, 'ms'),
    ('same, two busy processes', f'{BUSY_KEY}.allocator_latency_ms.p99', '<=', 2.0, 'ms'),
    # issue 16: the in-process run where users wait, per 100 s of scenario
    ('in-process 100 s run, no bag', 'inprocess_wall_s_per_100s', '<=', 2.0, 's'),
    ('in-process 100 s run, with bag', 'inprocess_recording_wall_s_per_100s', '<=', 4.0, 's'),
    ('PSO 100 x 50 step, median', 'guidance_step_ms.pso.median', '<=', 1.0, 'ms'),
    ('improved profile gap to QP, median (warm-started sequence)',
     'improved_gap_sequence.median', '<=', 1e-4, ''),
    # issue 13: sweep throughput on this 2-core machine, 2 Dask workers against 1
    ('sweep speed-up, 2 Dask workers / 1', 'sweep.speedup_2w', '>=', SPEEDUP_TARGET, ''),
)


def _lookup(results: dict[str, Any], path: str) -> float | None:
    value: Any = results
    for part in path.split('.'):
        if not isinstance(value, dict) or part not in value:
            return None
        value = value[part]
    return float(value) if isinstance(value, (int, float)) else None


#: Messages the in-process runner records per 100 s of scenario: eleven topics at each of the
#: 10,001 steps, the manifest and the armed flag.
RECORDED_PER_100S = 11 * 10_001 + 2

#: Plant and velocity-loop steps per 100 s of scenario at the 10 ms step.
STEPS_PER_100S = 10_000

#: Sequential hops from the odometry to the allocator's setpoints in real time (the velocity
#: controller waits for the guidance's answer to each sample: no held command there).
REALTIME_HOPS = 3


def _limit(name: str, r: dict[str, Any], bound: float) -> str:
    """What stops a target that is not met (its bound ``bound``), from the figures of the
    same run: a measured floor where the bench measures one and it is over the bound, else
    what the time goes to ('' when the figures are missing, as in a ``--quick`` run without
    the sweep)."""
    def get(path: str) -> float:
        value = _lookup(r, path)
        if value is None:
            raise KeyError(path)
        return value
    try:
        if name.startswith(('APSO', 'PSO')):
            draw, loop = get('swarm_draw_ms.median'), get('swarm_loop_ms.median')
            step = get(f"guidance_step_ms.{'apso' if name.startswith('APSO') else 'pso'}.median")
            text = (f"compiled loop {loop:.3f} ms (APSO's; the BLAS rounding kept; the seeded "
                    f'draw, {draw:.3f} ms, is made between solves)')
            if loop > bound:
                return f'floor: {text}, the rest the problem build'
            return (f'{text}, the rest {step - loop:.3f} ms (the problem build, the result): '
                    'no floor reached')
        if name.startswith('exact QP'):
            build = [get(f'qp_{k}_ms.median') for k in ('preview', 'cost', 'rows')]
            daqp = get('qp_daqp_ms.median')
            rest = get('qp_build_ms.median') - sum(build)
            text = (f"DAQP {daqp:.3f} ms + build {get('qp_build_ms.median'):.3f} ms: preview "
                    f'{build[0]:.3f}, cost {build[1]:.3f}, rows {build[2]:.3f}, the rest '
                    f'{rest:.3f} (validation, clipping, objective, predicted path, result); '
                    "the preview and the cost are the swarm solvers' too, kept in numpy for "
                    'the rounding their reference results replay')
            kept = daqp + sum(build)
            if kept > bound:
                return (f'floor: DAQP and the parts kept in numpy take {kept:.3f} ms, over '
                        f'the target before the rest: {text}')
            return f'{text}: no floor reached'
        if name.startswith('lockstep graph'):
            hops = (f"{get('graph_hops_per_step'):.2f} bare hops a step "
                    f"{get('graph_floor_ms'):.2f} ms of a {get('graph_step_ms'):.2f} ms step")
            msgs = _lookup(r, 'graph_messages_step_ms')
            if msgs is not None:
                # the graph's messages alone, no work: over the target, they are its floor
                if name.startswith('lockstep graph real-time'):
                    floor = get('graph_messages_realtime_factor')
                    over, what = floor < bound, f'real-time factor {floor:.1f}'
                else:
                    floor = msgs / get('graph_floor_ms')
                    over, what = floor > bound, f'{floor:.2f}x the bare hops'
                if over:
                    return (f"floor: the graph's messages alone (each node's of a step, built "
                            'once, no work; the recorder taking every topic) take '
                            f'{msgs:.2f} ms a step ({what}), over the target before any work: '
                            f'{hops}; the work and the bag the other '
                            f"{get('graph_step_ms') - msgs:.2f} ms")
            cpu = _lookup(r, 'graph_cpu_floor_ms')
            if cpu is None:
                return f"{hops}: the rest is the nodes' callbacks, no floor reached"
            top = sorted(r['graph_cpu_ms_per_step'].items(), key=lambda kv: -kv[1])[:3]
            cpu_text = (f"the nodes' CPU a step over {get('machine.cores'):.0f} cores "
                        f'{cpu:.2f} ms (most: ' + ', '.join(f'{n} {ms:.2f}' for n, ms in top)
                        + ' ms)')
            if cpu >= 0.8 * get('graph_step_ms'):
                return (f'floor: {cpu_text}, {cpu / get("graph_step_ms"):.0%} of the step: '
                        'the callbacks (message conversions, executor, the laws) bind it on '
                        f'every core, not the {hops}')
            return (f'{hops}; {cpu_text}: the callbacks run beside the hops, no floor '
                    'reached')
        if name.startswith(('odometry-to-setpoint', 'same, two busy')):
            run = '' if name.startswith('odometry') else f'{BUSY_KEY}.'
            hops = (f"{REALTIME_HOPS} hops (odometry -> guidance -> velocity controller -> "
                    f"allocator) of a bare hop's {get('hop_ms.median'):.3f} / "
                    f"{get('hop_ms.p99'):.3f} ms (p50 / p99) and 3 callbacks")
            chain = _lookup(r, f'{run}chain_ms.p99')
            if chain is not None:
                hops = (f"the bare chain, {REALTIME_HOPS} hops with no computation, each "
                        'process woken once a navigation period as in the graph: p50 '
                        f"{get(f'{run}chain_ms.p50'):.2f} / p99 {chain:.2f} ms (a hop back to "
                        f"back {get('hop_ms.median'):.3f} ms)")
            path = _lookup(r, f'{run}path_ms.p99')
            if path is not None:
                hops += ("; the control path's messages alone (each node's publishes, built "
                         f"once, no work): p50 {get(f'{run}path_ms.p50'):.2f} / p99 "
                         f'{path:.2f} ms')
            share = _lookup(r, f'{run}solve_share')
            held = _lookup(r, f'{run}allocator_latency_held_ms.p99')
            solve = _lookup(r, f'{run}allocator_latency_solve_ms.p50')
            split = ''
            if share is not None and held is not None and solve is not None:
                apso = get('guidance_step_ms.apso.median')
                split = (f'the {share:.1%} of the samples the MPC solves on carry the solve '
                         f'(their p50 {solve:.2f} ms; an APSO step alone {apso:.3f} ms), the '
                         f'samples answered with the held command p99 {held:.2f} ms')
                if held <= bound:
                    return (f'floor: {split}, within the target: the p99 of all is set by '
                            'the samples whose answer waits for a solve (stamp mode: the '
                            'command of the same stamp)')
            woken = (r if not run else r.get(BUSY_KEY, {})).get('realtime_cpu_ms_per_sample')
            if woken:
                hops += (f"; the control path's CPU per sample {sum(woken.values()):.2f} ms ("
                         + ', '.join(f'{n} {ms:.2f}' for n, ms in woken.items()) + ') on '
                         f"{get('machine.cores'):.0f} cores")
                tick = _lookup(r, 'periodic_tick_cpu_ms')
                publish = _lookup(r, 'periodic_publish_cpu_ms')
                if tick is not None and publish is not None:
                    hops += (f' (a periodic rclpy node alone: {tick:.2f} ms a tick, '
                             f'{publish:.2f} ms with one publish a tick)')
            if path is not None and path > bound and not (chain is not None and chain > bound):
                return (f'floor: {hops}, over the target before any callback does its work'
                        + (f'; {split}' if split else ''))
            if chain is not None and chain > bound:
                awake = _lookup(r, f'{BUSY_KEY}.chain_ms.p50')
                why = 'the hops alone, with the CPUs kept awake by the busy processes'
                if not run and awake is not None and awake < get('chain_ms.p50'):
                    why = (f'with the CPUs kept awake by {BUSY} busy processes the same chain '
                           f'takes p50 {awake:.2f} ms: the rest is waking the processes '
                           'from idle each period')
                return (f'floor: {hops}, over the target before any callback runs ({why})'
                        + (f'; {split}' if split else ''))
            work = r.get('path_work_ms')
            if path is not None and work is not None:
                cold = work['cold']
                work_text = ("; the path's own work on a sample without its messages (one "
                             'process, idle machine; conversions, loop updates, laws), woken '
                             f"once a period: least {cold['min']:.2f} / p50 {cold['median']:.2f}"
                             f" ms (p50 by node: " + ', '.join(
                                 f"{n.replace('_', ' ')} {ms:.2f}"
                                 for n, ms in cold['stages'].items())
                             + f"), back to back p50 {work['hot']['median']:.2f} ms")
                if path + cold['min'] > bound:
                    return (f'floor: {hops}{work_text}: the messages p99 and the least the '
                            f"work takes give {path + cold['min']:.2f} ms, over the target "
                            "(this Python code's work on the path, run cold, woken once a "
                            'period)' + (f'; {split}' if split else ''))
                hops += work_text
            return ((f'{split}; ' if split else '') + f'{hops}; the rest is the callbacks '
                    "of the control path (the nodes' conversions, checks and laws) and their "
                    'scheduling on the cores: no floor reached')
        if name.startswith(('in-process real-time factor', 'in-process 100 s run, no bag')):
            plant, law = get('plant_step_us.median'), get('velocity_step_us.median')
            solve = get('guidance_step_ms.apso.median')
            parts = STEPS_PER_100S * (plant + law) * 1e-6 + 100.0 * solve * 1e-3
            return (f'the parts measured alone: {STEPS_PER_100S} plant steps of {plant:.1f} us '
                    f'and velocity-law steps of {law:.1f} us, 100 APSO solves of {solve:.3f} '
                    f'ms = {parts:.2f} s per 100 s; the rest is the runner, the allocation, '
                    'the disturbance and the Python between them: no floor reached')
        if name.startswith('in-process 100 s run, with bag'):
            # the runner's recording and the writer run side by side (the writer in its
            # process): the longer of the two is what the run cannot go below
            rate = get('bag_writer_msgs_per_s')
            own = get('inprocess_recording_discard_wall_s_per_100s')
            writer = RECORDED_PER_100S / rate
            text = (f"the run recording into a writer that discards {own:.2f} s (the "
                    f"messages' numbers and their CDR); beside it, in its process, the "
                    f"BagWriter's {RECORDED_PER_100S} messages at its own {rate:.0f} msg/s "
                    f'(alone) {writer:.2f} s')
            if max(own, writer) > bound:
                return f'floor: {text}'
            return (f'{text}; the rest is the two sharing the machine: no floor reached')
        if name.startswith('improved profile gap'):
            # A solve runs inside the odometry -> setpoint chain of its sample: over the
            # latency target's bound it puts that sample over, and the solve samples
            # (dt / Ts of them) set the p99 when they are at least the 1% it leaves above.
            latency = next(t[3] for t in TARGETS if t[1] == 'allocator_latency_ms.p99')
            share, tail = get('improved_solve_share'), 0.01
            rungs = r.get('improved_gap_ladder')
            if not rungs:
                raise KeyError('improved_gap_ladder')
            medians = ', '.join(f"{g['iter_factor']}x {g['median']:.1e}" for g in rungs)
            hit = next((g for g in rungs if g['median'] <= bound), None)
            top = hit or rungs[-1]
            slow = top['step_ms'] > latency
            few = f', fewer than the {tail:.0%} the p99 leaves above it' if share < tail else ''
            budget = (f"{top['iter_factor']}x the iterations ({top['n_iter']} x "
                      f"{top['n_particles']})")
            timing = (f"{top['step_ms']:.2f} ms a solve, {'over' if slow else 'within'} the "
                      f'{latency:g} ms latency bound of a solve sample ({share:.1%} of the '
                      f'samples solve, dt / Ts{few if slow else ""})')
            if hit is None:
                text = (f"not reached at {budget} (median {top['median']:.1e}, {timing}); "
                        f'medians {medians}')
            else:
                text = (f"{budget} reach a median of {top['median']:.1e} at {timing}; "
                        f'medians {medians}')
            if slow and not few:
                return f'floor: {text}'
            return text + (': no floor reached' if hit or slow else
                           ': a larger budget is untried, no floor reached')
        if name.startswith('sweep speed-up'):
            pool = get('sweep.pool_runs_per_min_2w') / get('sweep.runs_per_min_1w')
            text = (f'a multiprocessing pool of 2, no Dask, {pool:.2f}x in the same run (Dask '
                    f"{1e3 * get('sweep.dask_overhead_s_per_run'):+.0f} ms a run)")
            if pool < SPEEDUP_TARGET:
                return f'floor: {text}: the two cores, shared with the bench process'
            return f"{text}: Dask's overhead, no floor reached"
    except KeyError:
        return ''
    return ''


def _path_work_cells(work: dict[str, Any] | None) -> tuple[str, str, str]:
    """Measured, baseline and ratio cells of the path's work (``bench_path_work``)."""
    if work is None:
        return 'not measured', '', ''
    cold, hot = work['cold'], work['hot']
    return (f"{cold['median']:.2f} / {cold['p99']:.2f} ms",
            f"least {cold['min']:.2f} ms; back to back {hot['median']:.2f} / {hot['p99']:.2f} ms",
            f"{cold['median'] / hot['median']:.1f}x back to back")


def evaluate_targets(results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{name: {key, value, target, met, status, limit}}`` for :data:`TARGETS`; ``limit``
    says what stops a target that is not met (:func:`_limit`), '' otherwise."""
    out = {}
    for name, path, op, bound, unit in TARGETS:
        value = _lookup(results, path)
        met = value is not None and (value <= bound if op == '<=' else value >= bound)
        verdict = 'not measured' if value is None else 'met' if met else 'not met'
        out[name] = {'key': path, 'value': value, 'target': f'{op} {bound:g} {unit}'.strip(),
                     'met': met, 'status': verdict,
                     'limit': (_limit(name, results, bound)
                               if value is not None and not met else '')}
    return out


def format_table(r: dict[str, Any]) -> str:
    """The human-readable summary: figure, same-run baseline, ratio, target status."""
    g = r['guidance_step_ms']
    status = {t['key']: f"{t['target']}: {t['status']}" for t in r['targets'].values()}

    def ms(d: dict[str, float]) -> str:
        return f"{d['median']:.3f} / {d['p99']:.3f} ms"

    def us(d: dict[str, float]) -> str:
        return f"{d['median']:.1f} / {d['p99']:.1f} us"
    lat, odo, own = r['latency_ms'], r['odometry_latency_ms'], r['allocator_latency_ms']
    nan = {'p50': float('nan'), 'p99': float('nan')}      # a split not measured
    solve, held = (r.get(f'allocator_latency_{k}_ms', nan) for k in ('solve', 'held'))
    busy = r[BUSY_KEY]
    woken = r.get('realtime_cpu_ms_per_sample', {})

    def pq(d: dict[str, float]) -> str:
        return f"{d['p50']:.2f} / {d['p99']:.2f} ms"
    rows = [
        ('APSO step (median / p99)', ms(g['apso']), 'QP ' + ms(g['qp']),
         f"{r['apso_ratio_to_qp']:.1f}x", status['guidance_step_ms.apso.median']),
        ('PSO step (median / p99)', ms(g['pso']), 'QP', f"{r['pso_ratio_to_qp']:.1f}x",
         status['guidance_step_ms.pso.median']),
        ('APSO step vs its random draw', ms(g['apso']), 'draw ' + ms(r['swarm_draw_ms']),
         f"{r['apso_ratio_to_draw']:.1f}x", ''),
        ('APSO floor: loop (draw between solves)', ms(g['apso']),
         f"loop {r['swarm_loop_ms']['median']:.3f} ms (its fitness "
         f"{r['swarm_fitness_ms']['median']:.3f}; draw {r['swarm_draw_ms']['median']:.3f})",
         f"{r['swarm_loop_ms']['median']:.3f} ms", ''),
        ('QP step (median / p99)', ms(g['qp']),
         f"DAQP {r['qp_daqp_ms']['median']:.3f} + build {r['qp_build_ms']['median']:.3f} ms "
         f"(preview {r['qp_preview_ms']['median']:.3f}, cost {r['qp_cost_ms']['median']:.3f}, "
         f"rows {r['qp_rows_ms']['median']:.3f})", '', status['guidance_step_ms.qp.median']),
        ('APSO gap to QP (median / max)',
         f"{r['apso_gap']['median']:.2e} / {r['apso_gap']['max']:.2e}", '', '', ''),
        ('PSO gap to QP (median / max)',
         f"{r['pso_gap']['median']:.2e} / {r['pso_gap']['max']:.2e}", '', '', ''),
        ('improved gap, warm sequence (median / max)',
         f"{r['improved_gap_sequence']['median']:.2e} / "
         f"{r['improved_gap_sequence']['max']:.2e}",
         f"cold (from reset) {r['improved_gap']['median']:.2e}", '',
         status['improved_gap_sequence.median']),
        ('velocity NTSMC+RBF step', us(r['velocity_step_us']),
         'PD ' + us(r['velocity_pd_step_us']), f"{r['velocity_ratio_to_pd']:.1f}x", ''),
        ('plant RK4 step', us(r['plant_step_us']), 'f(x) ' + us(r['plant_derivative_us']),
         f"{r['plant_ratio_to_derivative']:.1f}x", ''),
        ('in-process RTF (no bag)', f"{r['inprocess_realtime_factor']:.1f}",
         f"with bag {r['inprocess_realtime_factor_recording']:.1f}",
         f"{r['recording_cost_ratio']:.2f}x wall", status['inprocess_realtime_factor']),
        ('in-process wall per 100 s (no bag)', f"{r['inprocess_wall_s_per_100s']:.2f} s",
         f"with bag {r['inprocess_recording_wall_s_per_100s']:.2f} s",
         f"{r['recording_cost_ratio']:.2f}x wall",
         status['inprocess_wall_s_per_100s'] + '; bag '
         + status['inprocess_recording_wall_s_per_100s']),
        ('in-process with bag per 100 s: writer in its process',
         f"{r['inprocess_recording_wall_s_per_100s']:.2f} s",
         f"in the run's process {r['inprocess_recording_inline_wall_s_per_100s']:.2f} s; "
         f"discarding {r['inprocess_recording_discard_wall_s_per_100s']:.2f} s",
         f"{r['recording_process_ratio_to_inline']:.2f}x wall", ''),
        ('lockstep graph RTF', f"{r['graph_realtime_factor']:.1f}",
         f"in-process with bag {r['inprocess_realtime_factor_recording']:.1f}",
         f"{r['graph_to_inprocess_ratio']:.1f}x wall", status['graph_realtime_factor']),
        ('lockstep graph step', f"{r['graph_step_ms']:.2f} ms",
         f"{r['graph_hops_per_step']:.2f} bare hops {r['graph_floor_ms']:.2f} ms (hop p50 "
         f"{r['hop_ms']['median']:.3f} ms)", f"{r['graph_floor_ratio']:.1f}x",
         status['graph_floor_ratio']),
        ("lockstep graph's messages, no work, a step",
         f"{r.get('graph_messages_step_ms', nan['p50']):.2f} ms",
         f"p50 {r.get('graph_messages_step_p50_ms', nan['p50']):.2f} ms; CPU a step / cores "
         f"{r.get('graph_messages_cpu_floor_ms', nan['p50']):.2f} ms",
         f"{r.get('graph_messages_step_ms', nan['p50']) / r['graph_floor_ms']:.1f}x bare hops",
         ''),
        ("bare hop p50, EventsExecutor (the nodes')", f"{r['hop_ms']['median']:.3f} ms",
         f"SingleThreadedExecutor {r['hop_single_ms']['median']:.3f} ms",
         f"{r['hop_ms']['median'] / r['hop_single_ms']['median']:.2f}x", ''),
        ('CPU per round trip at one end, EventsExecutor', f"{r['hop_cpu_ms']:.3f} ms",
         f"SingleThreadedExecutor {r['hop_cpu_single_ms']:.3f} ms",
         f"{r['hop_cpu_ms'] / r['hop_cpu_single_ms']:.2f}x", ''),
        ('lockstep graph CPU floor (CPU a step / cores)',
         f"{r.get('graph_cpu_floor_ms', float('nan')):.2f} ms",
         ', '.join(f'{n} {v:.2f}' for n, v in r.get('graph_cpu_ms_per_step', {}).items()),
         '', ''),
        ('odom->setpoints at the allocator p50 / p99', pq(own),
         f'at a subscriber here {pq(lat)}', '', status['allocator_latency_ms.p99']),
        (f'same, {BUSY} busy processes', pq(busy['allocator_latency_ms']),
         f"at a subscriber here {pq(busy['latency_ms'])}",
         f"{busy['allocator_latency_ms']['p99'] / own['p99']:.1f}x p99",
         status[f'{BUSY_KEY}.allocator_latency_ms.p99']),
        ('idle run: samples with an MPC solve / held command p50',
         f"{solve['p50']:.2f} / {held['p50']:.2f} ms",
         f"solve share {r.get('solve_share', float('nan')):.1%}; held p99 {held['p99']:.2f} ms",
         '', ''),
        ("control path's messages, no work, p50 / p99", pq(r.get('path_ms', nan)),
         f"{BUSY} busy {pq(busy.get('path_ms', nan))}",
         f"{r.get('path_ms', nan)['p99'] / r.get('chain_ms', nan)['p99']:.2f}x the bare "
         "chain's p99", ''),
        ("control path's work, no messages, once a period, p50 / p99",
         *_path_work_cells(r.get('path_work_ms')), ''),
        (f'bare chain: {REALTIME_HOPS} hops, woken every period, p50 / p99',
         pq(r.get('chain_ms', nan)), f"{BUSY} busy {pq(busy.get('chain_ms', nan))}",
         f"{r.get('chain_ms', nan)['p50'] / (REALTIME_HOPS * r['hop_ms']['median']):.1f}x "
         'hops back to back', ''),
        ("real-time control path's CPU per sample",
         f'{sum(woken.values()):.2f} ms' if woken else 'not measured',
         ', '.join(f'{n} {v:.2f}' for n, v in woken.items()), '', ''),
        ('periodic rclpy node alone, CPU per tick',
         f"{r.get('periodic_tick_cpu_ms', nan['p50']):.3f} ms",
         f"with one Odometry publish a tick {r.get('periodic_publish_cpu_ms', nan['p50']):.3f} ms",
         '', ''),
        ('odom->setpoint arrival p50 / p99', pq(lat),
         f'odometry {pq(odo)}', f"{r['latency_ratio_to_odometry']:.1f}x", ''),
        ('recorder zero-loss rate', f"{r['recorder_msgs_per_s']:.0f} msg/s",
         f"BagWriter {r['bag_writer_msgs_per_s']:.0f} msg/s",
         f"{r['recorder_ratio_to_bag_writer']:.2f}x", ''),
    ]
    head = ('figure', 'value', 'baseline (same run)', 'ratio', 'target (issues 7, 13, 16)')
    widths = [max(len(str(row[i])) for row in rows + [head]) for i in range(5)]
    lines = ['  '.join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in [head, tuple('-' * w for w in widths)] + rows]
    if r.get('sweep'):
        from auv_bringup.sweep_bench import format_sweep

        lines.append(format_sweep(r['sweep']))
    else:
        lines.append(f"sweep engine: not run (--quick); target {status['sweep.speedup_2w']}")
    for name, t in r['targets'].items():
        if t.get('limit'):
            lines.append(f'not met: {name}: {t["limit"]}')
    m = r['machine']
    for run in (r, busy):
        if not run.get('realtime_graph_ok', True):
            lines.append(f"note: the real-time graph ended early: {run['realtime_graph_note']}")
        if not run.get('realtime_priority_granted', True):
            lines.append('note: SCHED_FIFO was not granted to every control-path node: the '
                         'latency is that of normal priority')
        if not run.get('chain_priority_granted', True):
            lines.append('note: SCHED_FIFO was not granted to every process of the bare '
                         'chain: its latency is that of normal priority')
        if not run.get('path_priority_granted', True):
            lines.append("note: SCHED_FIFO was not granted to every process of the control "
                         "path's messages: their latency is that of normal priority")
    lines.append(f"machine: {m['cores']} cores, {m['cpu_model']}, load average "
                 f"{m['load_average_start'][0]:.2f} -> {m['load_average_end'][0]:.2f}; "
                 f"commit {r['git_commit']}" + ('; QUICK run' if r['quick'] else ''))
    return '\n'.join(lines)
