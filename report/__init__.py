"""The generators of REPORT.md, run by ``make report`` from the repository root.

Not part of the installed package: each module reads recorded runs (or makes its own), checks a
set of findings on them and writes its section between markers of the report, keeping the others.
"""
