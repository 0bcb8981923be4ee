"""The generators of REPORT.md, run by ``make report`` from the repository root.

Not part of the installed package: each module reads recorded runs (or makes its own), checks a
set of findings on them and writes its section between markers of the report, keeping the others.
"""

import argparse
from pathlib import Path


def section_parser(name: str, doc: str, *, runs: bool = True,
                   reuse: str | None = None) -> argparse.ArgumentParser:
    """The parser of the generator of section ``name``, with the options they all share.

    ``--report``, ``--figures`` (``docs/figures/NAME``, relative to the report) and, when it
    makes runs, ``--out`` (``runs/NAME``); ``reuse`` is the help of ``--reuse`` (what is read
    from ``--out`` instead of running again), None for no such option. ``doc`` is the
    module's docstring; its first paragraph is the description.
    """
    parser = argparse.ArgumentParser(prog=f'python -m report.{name}_report',
                                     description=doc.split('\n\n')[0])
    if runs:
        parser.add_argument('--out', type=Path, default=Path('runs') / name)
    parser.add_argument('--report', type=Path, default=Path('REPORT.md'))
    parser.add_argument('--figures', type=Path, default=Path('docs/figures') / name,
                        help='figure directory (relative to the report)')
    if reuse is not None:
        parser.add_argument('--reuse', action='store_true', help=reuse)
    return parser

