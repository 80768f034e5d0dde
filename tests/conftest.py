"""Test set-up: library tests import the packages straight from ``src/``.

Node tests start the installed executables (``install/``, built by ``make setup``); the
library tests need no build, so ``src/<package>`` is put first on ``sys.path`` here.
"""

import os
import pathlib
import signal
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
for pkg in sorted((ROOT / 'src').iterdir()):
    if (pkg / 'package.xml').exists() and str(pkg) not in sys.path:
        sys.path.insert(0, str(pkg))

# Every process a test starts keeps DDS on loopback (workplace rule).
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

# The tests Ctrl-C the programs they start (make run, replay) and expect what a terminal's
# Ctrl-C gives. A suite started in the background by a non-interactive shell (`cmd &`,
# nohup, some CI runners) inherits SIGINT ignored, and an ignored signal stays ignored across
# exec, so those programs would never see it (found in a background dry run: run and replay
# ran on after SIGINT). A handler, unlike SIG_IGN, is reset to the default at exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import pytest  # noqa: E402


@pytest.fixture(scope='session')
def repo_root() -> pathlib.Path:
    """The repository checkout."""
    return ROOT


_REPORT: list[tuple[str, dict]] = []


@pytest.fixture
def report():
    """``report(title, {name: value})``: measured figures printed after the test summary."""
    def add(title: str, values: dict) -> None:
        _REPORT.append((title, values))
    return add


#: Reruns of a failed test that starts real node processes over DDS (marker ``graph``).
#: Their timing rests on a shared 2-core machine's scheduling (real-time timeouts of 17 ms,
#: discovery); a test that fails three times fails the run, and every rerun is named in the
#: short summary (``RERUN``, pytest.ini's ``-raR``; ``-ra`` alone counts reruns without
#: naming them). Library tests are never rerun.
GRAPH_RERUNS = 2


#: Modules of long closed-loop runs (many 40-100 s scenarios in process, sweeps, tuning,
#: a fault-injection graph): marked ``slow``. ``make test`` runs everything; ``make
#: test-fast`` leaves these out.
SLOW_MODULES = frozenset({'test_tracking_ceilings', 'test_results_fresh', 'test_end_to_end',
                          'test_sweep', 'test_tune', 'test_sweep_bench', 'test_faults',
                          'test_shutdown', 'test_recorder_crash', 'test_realtime_plant'})


def pytest_collection_modifyitems(config, items):
    rerun = config.pluginmanager.hasplugin('rerunfailures')
    for item in items:
        if item.module.__name__.rsplit('.', 1)[-1] in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
        if rerun and item.get_closest_marker('graph') is not None:
            item.add_marker(pytest.mark.flaky(reruns=GRAPH_RERUNS, reruns_delay=1))


def pytest_terminal_summary(terminalreporter):
    if not _REPORT:
        return
    terminalreporter.section('measured by the tests')
    for title, values in _REPORT:
        text = ', '.join(f'{k}={v:.4g}' if isinstance(v, float) else f'{k}={v}'
                         for k, v in values.items())
        terminalreporter.write_line(f'{title}: {text}')
