"""The registry of energy laws, selected by name (no ROS).

:data:`REGULATORS` maps a law's name (the controller's ``regulator`` parameter) to its
:class:`~softleg_control.control.energy_law.EnergyLaw` (the contract is that module's
docstring): the built-ins below, and the laws other packages register through the entry-point
group :data:`ENTRY_POINT_GROUP` (``softleg.laws``), e.g. in their ``setup.cfg``::

    [options.entry_points]
    softleg.laws =
        my_law = my_package.my_law:LAW

Adding a law to softleg is its module and one entry here; from another package, its module and
its entry point. Plug-ins are read once, at import (their settings become parameters of the
controller node, :class:`~softleg_control.control.controller.ControllerGains`); a built-in name
wins, and a plug-in that cannot be loaded is left out with one line on stderr naming it.
"""

from __future__ import annotations

import sys
from importlib.metadata import entry_points

from softleg_control.control import adaptive, bang_bang, continuous
from softleg_control.control.energy_law import EnergyLaw

__all__ = ['REGULATORS', 'ENTRY_POINT_GROUP']

ENTRY_POINT_GROUP = 'softleg.laws'
"""Entry-point group of the energy laws of other packages (name -> EnergyLaw)."""


def _registry() -> dict[str, EnergyLaw]:
    laws = {'bang_bang': bang_bang.LAW, 'continuous': continuous.LAW, 'adaptive': adaptive.LAW}
    for point in entry_points(group=ENTRY_POINT_GROUP):
        if point.name in laws:
            continue
        try:
            law = point.load()
        except Exception as err:   # a plug-in's import may fail in any way: name it, go on
            print(f'softleg: energy law {point.name!r}: cannot load the plug-in '
                  f'{point.value!r}: {type(err).__name__}: {err}', file=sys.stderr)
            continue
        if not isinstance(law, EnergyLaw):
            print(f'softleg: energy law {point.name!r}: the plug-in {point.value!r} is '
                  f'{law!r}, not an EnergyLaw', file=sys.stderr)
            continue
        laws[point.name] = law
    return laws


REGULATORS: dict[str, EnergyLaw] = _registry()
"""Energy law name -> :class:`~softleg_control.control.energy_law.EnergyLaw`."""
