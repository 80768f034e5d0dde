#!/usr/bin/env python3
"""Write docs/RESULTS.md from the output folder of a `make paper` run.

Usage: python scripts/results_doc.py bags/paper_<stamp>
The header (how to read the tables) is kept in this script; the tables come from the run.
"""

import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]

HOW_TO_READ = """How to read it (the reasons are in [DESIGN.md](DESIGN.md)):

- **x, y of every MPC method in Case 1** (about 0.6 m) are the frozen-J prediction bias at
  Ts = 1 s: over the 10 s horizon the helix turns 1 rad and the straight-line prediction
  is off by metres. The exact QP has it too, so it is not a solver issue.
  `mpc_apso_ntsmc_improved` predicts along the rollout and removes most of it (0.10-0.13 m).
- **The paper-faithful APSO** (random start every step, no velocity clamp) returns a first
  move that differs from the optimum by up to half the increment bound; its angle errors
  (0.05-0.11 rad) come from that, and are of the same size as the paper's. The exact QP on
  the same problem tracks theta and psi to 2e-3 rad without current or with the random one,
  and to 0.01-0.05 rad with the wave current: the paper's claim that APSO beats QP is not
  reproduced.
- **Swarm rows depend on the seed** (the tables show seed 0). Over seeds 0-4, Case 1
  without disturbance, mean +- std: paper-faithful APSO x 0.66 +- 0.02 m, theta
  0.068 +- 0.008 rad; improved x 0.119 +- 0.004 m, theta 0.009 +- 0.003 rad. A change at
  the level of floating-point rounding inside the swarm moves these rows by as much.
- **PD-PD** has the largest pitch error in Case 1 (uncompensated Munk moment).
- The paper's numbers cannot be matched one to one: its ODE set-up, buoyancy centre and
  thruster arms are not given, and its angle errors are far larger than a consistent model
  gives (MODEL_SPEC 9.5, 12). Where our ranking of the paper's three controllers differs
  from the paper's, each table says so, computed from the numbers.
"""


def main() -> int:
    src = pathlib.Path(sys.argv[1])
    summary = json.loads((src / 'summary.json').read_text())
    if summary['failed']:
        print(f'{len(summary["failed"])} run(s) failed in {src}: not writing', file=sys.stderr)
        return 1
    commit = summary['runs'][0]['git_commit']
    tables = (src / 'tables.md').read_text()
    body = tables.split('\n', 1)[1] if tables.startswith('## ') else tables
    text = (f"# Results: the paper's Tables 3-8 reproduced\n\n"
            f"Produced by `make paper` ({summary['mode']} mode, {len(summary['runs'])} runs, "
            f"{summary['wall_s']:.0f} s wall on a 2-core machine) at commit `{commit[:12]}`; "
            f'regenerate with\n`make paper OUT=<dir>` and `python scripts/results_doc.py '
            f'<dir>`. MAE over t >= 20 s; x, y, z in m,\ntheta and psi in rad.\n\n'
            + HOW_TO_READ + body)
    (ROOT / 'docs' / 'RESULTS.md').write_text(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
