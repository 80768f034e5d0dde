"""The numerical laws still give the numbers stored before the compiled kernels (issue 16).

tests/data/reference_results.npz was written by scripts/reference_results.py at c8b4a38,
before any speed-up, and rewritten at the commit it records (``__commit__``) only where a
change was meant to change numbers: at 7a66b48 the 10 s run of ``mpc_apso_ntsmc_improved``
(the heading barrier and pitch relief of 7ce8c8d; the other 43 arrays came out equal to the
bit), and at 308501b its velocity loop and its 10 s run again (the current observer, the
+-180 N m pitch box and the barrier lead of 889e8c9; the other 42 arrays came out equal to
the bit); this test recomputes every array and requires
equality to round-off: for each array ``max |new - ref| <= RTOL * max(max |ref|, 1)``
(integer-valued entries such as iteration counts and boolean flags then match exactly,
since a difference of 1 would exceed the bound). Compiled kernels may round differently
from numpy (another summation order, no BLAS), never more than that.
"""

from __future__ import annotations

import importlib.util
import pathlib

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / 'tests' / 'data' / 'reference_results.npz'
RTOL = 1e-9
GROUPS = ('plant', 'velocity', 'allocation', 'swarm', 'run')


def _script():
    spec = importlib.util.spec_from_file_location('reference_results',
                                                  ROOT / 'scripts' / 'reference_results.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def stored() -> dict[str, np.ndarray]:
    with np.load(DATA) as data:
        return {k: data[k] for k in data.files}


def test_reference_file_records_its_commit(stored):
    commit = str(stored['__commit__'])
    assert len(commit) == 40 and all(c in '0123456789abcdef' for c in commit), commit


@pytest.mark.parametrize('group', GROUPS)
def test_group_matches_reference(stored, group):
    new = _script().compute((group,))
    expected = sorted(k for k in stored if k.startswith(group + '/'))
    assert sorted(new) == expected, 'the script and the stored file name other arrays'
    assert expected, f'no stored arrays of group {group}'
    for name in expected:
        ref, got = stored[name], new[name]
        assert got.shape == ref.shape, f'{name}: shape {got.shape} != {ref.shape}'
        assert np.all(np.isfinite(got) == np.isfinite(ref)), f'{name}: NaN pattern differs'
        finite = np.isfinite(ref)
        err = float(np.max(np.abs(got[finite] - ref[finite]), initial=0.0))
        scale = max(float(np.max(np.abs(ref[finite]), initial=0.0)), 1.0)
        assert err <= RTOL * scale, f'{name}: max abs difference {err:.3e} > {RTOL} x {scale:.3g}'
