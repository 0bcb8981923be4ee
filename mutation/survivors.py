"""Kill rate and surviving mutants of a cosmic-ray session (filtered operators left out).

    python mutation/survivors.py SESSION.sqlite [--diff] [--recheck CONFIG.toml]

The kill rate comes with its exact (Clopper-Pearson) binomial 95 % confidence interval: the
rate of a sample (``mutation/sample.py``) estimates the rate of all the module's mutants.

``--recheck`` applies each survivor again in the current directory (a copy of the tree, as
mutation/run.sh makes: never the working tree), runs the config's test command on it (the tests
as they are now) and restores the module: "killed now" or "survives".
"""

import json
import shlex
import subprocess
import sys
from collections import Counter
from pathlib import Path

import tomllib
from sample import SKIPPED_OUTPUT
from scipy.stats import binomtest


def recheck(config: str, mutation: dict) -> str:
    """Apply one mutation, run the test command, restore the module: the outcome."""
    with open(config, 'rb') as stream:
        command = tomllib.load(stream)['cosmic-ray']['test-command']
    module = Path(mutation['module_path'])
    original = module.read_bytes()
    try:
        subprocess.run(['cosmic-ray', 'apply', str(module), mutation['operator_name'],
                        str(mutation['occurrence'])], check=True)
        tests = subprocess.run(shlex.split(command), capture_output=True)
    finally:
        module.write_bytes(original)
    return 'survives' if tests.returncode == 0 else 'killed now'


def main(argv: list[str]) -> int:
    """Print the kill rate and the survivors (rechecked with --recheck)."""
    session, show_diff = argv[0], '--diff' in argv
    config = argv[argv.index('--recheck') + 1] if '--recheck' in argv else None
    dump = subprocess.run(['cosmic-ray', 'dump', session], capture_output=True, text=True,
                          check=True).stdout
    outcomes: Counter[str] = Counter()
    survivors = []
    for line in dump.splitlines():
        item, result = json.loads(line)
        if result is None:
            outcomes['pending'] += 1
            continue
        if result['worker_outcome'] == 'skipped':
            if result['output'] == SKIPPED_OUTPUT:
                outcomes['not sampled'] += 1
            continue  # otherwise an excluded operator (the TOML's operators-filter)
        outcome = result['test_outcome'] if result['worker_outcome'] == 'normal' else \
            result['worker_outcome']
        outcomes[outcome] += 1
        if outcome == 'survived':
            survivors.append((item, result))
    run = outcomes['killed'] + outcomes['survived'] + outcomes['incompetent'] + \
        outcomes['timeout'] + outcomes['exception']
    killed = run - outcomes['survived']
    rate = 100.0 * killed / run if run else float('nan')
    low, high = binomtest(killed, run).proportion_ci(0.95, 'exact') if run else (rate, rate)
    print(f'{session}: {run} run, {killed} killed ({rate:.1f} %, 95 % CI '
          f'{100.0 * low:.1f}-{100.0 * high:.1f} %), {outcomes["survived"]} survived, '
          f'{outcomes["pending"]} pending; {dict(outcomes)}')
    for item, result in survivors:
        (mutation,) = item['mutations']
        verdict = f': {recheck(config, mutation)}' if config else ''
        print(f'  line {mutation["start_pos"][0]}: {mutation["operator_name"]} '
              f'#{mutation["occurrence"]}{verdict}', flush=True)
        if show_diff:
            print('    ' + '\n    '.join(result['diff'].splitlines()[2:]))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
