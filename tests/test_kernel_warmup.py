"""Warming up the compiled kernels before the first sample (the nodes' start-up).

numba reads a cached kernel from disk at its first call, a few tenths of a second in a fresh
process: without a warm-up a node answers its first sample late. Each library object the
nodes step has ``warm_up()``; the oracle is numba's own record of the machine code a kernel
has loaded (``Dispatcher.overloads``): in a fresh process per controller, after the objects
of a run are built and warmed, the 3 s run itself must load no kernel at all, and without
the warm-up it must (so the check can fail).
"""

import json
import subprocess
import sys

import pytest

from auv_bringup.scenario import PAPER_CONTROLLERS

# In a fresh process: the run of run_inprocess, with each object it builds warmed up as the
# nodes warm theirs (or not); the kernels' loaded overloads when the last object is built
# and after the run; prints the kernels the run loaded.
_SCRIPT = r"""
import dataclasses, json, sys
from numba.core.registry import CPUDispatcher
from auv_bringup import inprocess
from auv_bringup.scenario import load_controller, load_scenario, node_parameters

def loaded():
    return {f'{name}.{key}': len(v.overloads) for name, mod in list(sys.modules.items())
            if name.startswith('auv_') for key, v in list(vars(mod).items())
            if isinstance(v, CPUDispatcher)}

controller, warm = sys.argv[1], sys.argv[2] == 'warm'
built = {}

def wrap(factory, last=False):
    def make(*args, **kwargs):
        obj = factory(*args, **kwargs)
        if warm:
            obj.warm_up()
        if last:
            built.update(loaded())
        return obj
    return make

inprocess.Plant = wrap(inprocess.Plant)
inprocess.GuidanceLoop = wrap(inprocess.GuidanceLoop)
inprocess.VelocityLoop = wrap(inprocess.VelocityLoop)
inprocess.allocator_from_params = wrap(inprocess.allocator_from_params, last=True)
scenario = dataclasses.replace(load_scenario('case1_wave'), duration=3.0)
run = inprocess.run_inprocess(node_parameters(scenario, load_controller(controller),
                                              'lockstep'), None)
assert not run.lost and run.steps == 300, run
after = loaded()
print(json.dumps({k: n - built.get(k, 0) for k, n in after.items() if n != built.get(k, 0)}))
"""


def _kernels_loaded_by_the_run(controller: str, warm: bool) -> dict[str, int]:
    out = subprocess.run([sys.executable, '-c', _SCRIPT, controller,
                          'warm' if warm else 'cold'],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize('controller', [*PAPER_CONTROLLERS, 'mpc_qp_ntsmc',
                                        'mpc_apso_ntsmc_improved'])
def test_after_the_warm_up_a_run_loads_no_kernel(controller):
    assert _kernels_loaded_by_the_run(controller, warm=True) == {}


def test_without_the_warm_up_the_run_loads_the_kernels():
    """The control: the same check sees the kernels a cold run loads at its first steps."""
    cold = _kernels_loaded_by_the_run('mpc_apso_ntsmc', warm=False)
    for kernel in ('auv_guidance_mpc.pso.swarm_loop_kernel', 'auv_velocity_ntsmc.ntsmc.law_kernel',
                   'auv_dynamics.plant.rk4_kernel'):
        assert cold.get(kernel, 0) >= 1, cold


def test_warm_up_leaves_the_objects_as_they_were():
    """A warmed loop gives the same bits as a cold one: the warm-up steps throwaways (the
    guidance's seeded generator included)."""
    import numpy as np

    from auv_bringup.inprocess import with_defaults
    from auv_bringup.scenario import load_controller, load_scenario, node_parameters
    from auv_guidance_mpc.loop import GuidanceLoop
    from auv_guidance_mpc.node_config import PARAMS as GP
    from auv_guidance_mpc.node_config import settings_from_params as guidance_settings
    from auv_msgs_py.install_paths import default_config_path
    from auv_velocity_ntsmc.loop import VelocityLoop
    from auv_velocity_ntsmc.node_config import PARAMS as VP
    from auv_velocity_ntsmc.node_config import settings_from_params as velocity_settings

    params = node_parameters(load_scenario('case1_wave'), load_controller('mpc_apso_ntsmc'),
                             'lockstep')
    g_settings = guidance_settings(with_defaults(GP, params['guidance']))
    v_cfg = with_defaults(VP, params['velocity_controller'])
    v_settings = velocity_settings(v_cfg, v_cfg['vehicle_file']
                                   or default_config_path('auv_dynamics', 'vehicle.yaml'))
    g_cold, g_warm = GuidanceLoop(g_settings), GuidanceLoop(g_settings)
    v_cold, v_warm = VelocityLoop(v_settings), VelocityLoop(v_settings)
    g_warm.warm_up()
    v_warm.warm_up()
    eta, nu = np.array([0.3, -0.2, 0.1, 0.02, 0.1]), np.array([0.2, 0.0, 0.05, 0.0, 0.01])
    for ns in range(0, 2_100_000_000, 10_000_000):      # three solves (Ts = 1 s)
        a, b = g_cold.update(ns, eta, nu), g_warm.update(ns, eta, nu)
        assert np.array_equal(a.v_cmd, b.v_cmd) and a.status['cost'] == b.status['cost']
        (tau_a, _), (tau_b, _) = (v_cold.update(ns, eta, nu, a.v_cmd),
                                  v_warm.update(ns, eta, nu, b.v_cmd))
        assert np.array_equal(tau_a, tau_b)


def test_env_sh_always_names_the_workspaces_kernel_cache():
    """``env.sh`` points numba at the workspace's own cache even when the caller's
    environment names another one (``make setup`` fills and empties that folder)."""
    import os
    import pathlib
    import subprocess

    root = pathlib.Path(__file__).resolve().parents[1]

    def cache(env):
        return subprocess.run(['bash', '-c', f'. "{root}/env.sh" >/dev/null && '
                               'echo "$NUMBA_CACHE_DIR"'], env=env, capture_output=True,
                              text=True, check=True).stdout.strip()

    base = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    assert cache(base) == str(root / '.numba_cache')
    assert cache({**base, 'NUMBA_CACHE_DIR': '/elsewhere/cache'}) == str(root / '.numba_cache')
