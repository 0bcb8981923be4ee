"""Keep a seeded uniform random sample of a cosmic-ray session's pending mutants, skip the rest.

    python mutation/sample.py SESSION.sqlite CONFIG.toml

A filter in the manner of ``cr-filter-operators``, run after it (``mutation/run.sh`` with
``MUTATION_SAMPLE=1``): of the mutants still pending, ``size`` drawn without replacement by
``random.Random(seed)`` (both from the config's ``[cosmic-ray.filters.sample]``) stay pending;
the others are marked skipped with the output ``SKIPPED_OUTPUT``, which
``mutation/survivors.py`` counts apart. The draw is from the pending mutants sorted by position
and operator, so a seed names the same sample of the same source on every machine.
"""

import random
import sys

import tomllib
from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import WorkerOutcome, WorkResult

SKIPPED_OUTPUT = 'not in the sample'


def sample(session: str, seed: int, size: int) -> tuple[int, int]:
    """Keep ``size`` of the pending mutants of ``session`` (all if fewer): (kept, pending)."""
    if size < 1:
        raise ValueError(f'the sample size must be >= 1, got {size!r}')
    with use_db(session, WorkDB.Mode.open) as db:
        pending = sorted(db.pending_work_items, key=lambda item: [
            (m.start_pos, m.end_pos, m.operator_name, m.occurrence) for m in item.mutations])
        drawn = random.Random(seed).sample(pending, min(size, len(pending)))
        kept = {item.job_id for item in drawn}
        left_out = [item.job_id for item in pending if item.job_id not in kept]
        db.set_multiple_results(left_out, WorkResult(output=SKIPPED_OUTPUT,
                                                     worker_outcome=WorkerOutcome.SKIPPED))
    return len(kept), len(pending)


def main(argv: list[str]) -> int:
    """Sample the session ``argv[0]`` with the seed and size of the config ``argv[1]``."""
    session, config = argv
    with open(config, 'rb') as stream:
        settings = tomllib.load(stream)['cosmic-ray']['filters'].get('sample')
    if settings is None:
        raise SystemExit(f'{config} has no [cosmic-ray.filters.sample] (seed, size)')
    kept, pending = sample(session, int(settings['seed']), int(settings['size']))
    print(f'{session}: sample of {kept} of {pending} pending mutants (seed {settings["seed"]})')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
