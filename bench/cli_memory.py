"""Peak memory of the simulating subcommands against the size of the run asked for.

Runs the ``spot-gripper`` executable (``source tools/env.sh`` first) and prints each run's
peak resident memory and wall time, with the load average:

- ``simulate --trials N``: flat in N (one trial held at a time);
- ``tune --seeds N`` (one search round skipped: ``--rounds 0``): flat once the candidates'
  trials fill a slice (``batch.BATCH_BYTES``);
- ``campaign --trials N``: grows with N up to the bound the command refuses beyond
  (``campaign.MAX_TRIAL_SAMPLES``);
- the batch's bytes per trial-sample, the figure those bounds are set from.

    python bench/cli_memory.py [--quick]
"""

import argparse
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

PER_SAMPLE = '''
import resource, sys
from spot_gripper.batch import Trial, file_params, run_batch
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant_parameters import load_plant_parameters
n, record = int(sys.argv[1]), sys.argv[2] == '1'
plant, (law, bypass) = load_plant_parameters(), file_params('pid')
hold = load_maneuver(kind='hold')
trials = [Trial('pid', law, 'straight', i, plant, hold, bypass=bypass) for i in range(n)]
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
batch = run_batch(trials, hold.duration_s, record=record)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print((after - before) * 1024 / (n * batch.t.size))
'''


def peak(command: list[str]) -> tuple[float, float, int]:
    """Run ``command``; return its peak RSS (MB), wall time (s) and exit status."""
    started = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    return usage.ru_maxrss / 1024, time.perf_counter() - started, process.returncode


def row(label: str, command: list[str]) -> None:
    """Print one run's figures."""
    rss, wall, status = peak(command)
    print(f'{label:44s} {rss:8.0f} MB {wall:8.1f} s  exit {status}', flush=True)


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='the smallest sizes only')
    args = parser.parse_args()
    exe = shutil.which('spot-gripper')
    if exe is None:
        sys.exit('spot-gripper is not on PATH: source tools/env.sh')
    print(f'load average before {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    out = Path(tempfile.mkdtemp(prefix='cli_memory.'))
    try:
        for n in ((2, 8) if args.quick else (2, 8, 32)):
            row(f'simulate --trials {n} --duration 100',
                [exe, 'simulate', '--controller', 'pid', '--duration', '100', '--trials', str(n)])
        for n in ((5, 20) if args.quick else (5, 20, 50, 100)):
            row(f'tune --seeds {n} --rounds 0 --duration 60',
                [exe, 'tune', '--controller', 'pid', '--seeds', str(n), '--rounds', '0',
                 '--validation-seeds', '1', '--duration', '60', '--validation-duration', '31',
                 '--out', str(out / f'tune_{n}.yaml')])
        for n in ((1, 5) if args.quick else (1, 5, 10, 19)):
            row(f'campaign --trials {n} --no-figures (500 s)',
                [exe, 'campaign', '--trials', str(n), '--no-figures', '--out',
                 str(out / f'campaign_{n}')])
        for n, record in ((60, '1'), (240, '0')):
            done = subprocess.run([sys.executable, '-c', PER_SAMPLE, str(n), record],
                                  capture_output=True, text=True, check=True)
            print(f'run_batch, {n} trials of 500 s, record={record == "1"}: '
                  f'{float(done.stdout):.0f} bytes per trial-sample')
    finally:
        shutil.rmtree(out, ignore_errors=True)
    print(f'load average after {" ".join(f"{v:.2f}" for v in os.getloadavg())}')


if __name__ == '__main__':
    main()
