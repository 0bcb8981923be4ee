"""The paper section of REPORT.md: verdicts computed from the data, other sections kept."""

from pathlib import Path

from report.paper_report import (
    BEGIN,
    END,
    SweepFacts,
    paper_section,
    replace_section,
)

FACTS = SweepFacts(window=(-0.1, 0.1), initial_theta=0.05, link_mass=0.15, link_inertia=0.0015,
                   modelled_link_mass=0.0)


def _sweep(energies, amplitudes, transient=2.5, duration=15.0, tracking=1e-3):
    alphas = (0.2, 0.5, 0.9)[:len(energies)]
    runs = [dict(name=f'alpha_{a}', alpha=a, amplitude=amp, period=1.3, transient_time=transient,
                 model_energy_mean=e, model_energy_min=e - 0.05, model_energy_max=e + 0.05,
                 true_energy_mean=e + 1.0, true_energy_min=e - 0.05, true_energy_max=e + 0.05,
                 tracking_rms=tracking)
            for a, e, amp in zip(alphas, energies, amplitudes, strict=True)]
    return dict(runs=runs, duration=duration, backend='ros', mode='lockstep')


def _spreads(sweep, value=0.05):
    return {run['name']: value for run in sweep['runs']}


IDEAL = _sweep([21.5], [0.3])


def test_findings_reproduced_when_the_data_show_them():
    hardware = _sweep([20.0, 20.3, 20.6], [0.1, 0.18, 0.24])
    text = paper_section(hardware, IDEAL, _spreads(hardware), Path('fig'), (21.0, 22.0),
                         FACTS)
    assert text.count('| reproduced |') == 3          # findings 1, 2 and 4
    assert 'reproduced, slower' in text               # 2.5 s transient vs the paper's 2 s
    assert '**not reproduced**' not in text


def test_findings_not_reproduced_when_the_data_contradict_them():
    # Energy above E- (finding 1), amplitude not increasing (2), ideal run out of the band (4).
    hardware = _sweep([20.0, 21.3, 20.6], [0.1, 0.28, 0.24])
    ideal = _sweep([22.5], [0.3])
    text = paper_section(hardware, ideal, _spreads(hardware), Path('fig'), (21.0, 22.0),
                         FACTS)
    assert text.count('**not reproduced**') == 3


def test_steady_swing_finding_fails_when_the_swing_leaves_the_manifold_or_wanders():
    # (3) needs peaks within 5 % and r - X within 1 mm RMS: each violation alone fails it.
    far = _sweep([20.0, 20.3, 20.6], [0.1, 0.18, 0.24], tracking=1.5e-3)
    text = paper_section(far, IDEAL, _spreads(far), Path('fig'), (21.0, 22.0), FACTS)
    assert text.count('**not reproduced**') == 1 and 'limit 1 mm' in text
    near = _sweep([20.0, 20.3, 20.6], [0.1, 0.18, 0.24])
    text = paper_section(near, IDEAL, _spreads(near, 0.08), Path('fig'), (21.0, 22.0), FACTS)
    assert text.count('**not reproduced**') == 1
    # the prose cites the parameters it is given, not fixed text
    assert '0.15 kg and 0.0015 kg m^2' in text and '[-0.1, 0.1] rad window' in text


def test_replace_section_keeps_the_rest_of_the_report():
    original = f'# softleg report\n\nintro\n\n{BEGIN}\nold\n{END}\n\n## Beyond the paper\nkept\n'
    updated = replace_section(original, 'new\n')
    assert 'old' not in updated
    assert f'{BEGIN}\nnew\n{END}' in updated
    assert updated.startswith('# softleg report\n\nintro\n')
    assert updated.endswith('## Beyond the paper\nkept\n')
    # Idempotent, and appended to a report without the markers.
    assert replace_section(updated, 'new\n') == updated
    assert replace_section('## other\n', 'x\n') == f'## other\n{BEGIN}\nx\n{END}\n'
