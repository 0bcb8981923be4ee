"""The controller's resolved step (a chain with modes beyond the velocity filter), its fast paths.

The Python step of a description model whose PD term is projected on the resolved modes
(:meth:`~softleg_control.control.controller.Controller._control_resolved`) runs on
preallocated buffers, the PD accelerations as one product by ``[kp P, kd P]``, the clip only
where a displacement is beyond ``max_displacement``, the velocity filter's
:meth:`~softleg_control.control.estimation.VelocityEstimator.advance` on the step's checked
input and the description model's float check passing the last tuple it passed. Each is held
here to what it replaces: the PD law computed by hand, ``np.clip``, :meth:`update`, the check
entry by entry. The 5-link tentacle: at 20 Hz its modes 3 to 5 (154, 299, 446 rad/s) are beyond
``2 pi 20 = 126 rad/s``, so ``P`` has rank 2 (``test/test_tentacle_loop.py`` has the 20-link one).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from softleg_control.control.controller import Controller, ControllerGains, Status
from softleg_control.control.estimation import VelocityEstimator
from softleg_control.description.tentacle import tentacle_urdf
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.models.description import load_description
from softleg_control.models.description.model import _floats

LINKS = 5


@pytest.fixture(scope='module')
def tentacle():
    """``(model, embedding, A)``: the 5-link tentacle, its order-4 fit of mode 1 over 1.3 A."""
    model = load_description(tentacle_urdf(LINKS))
    shape = model.linear_modes().shapes[:, 0]
    amplitude = 0.1 * abs(shape[0]) / abs(shape.sum())   # the tip link at 0.1 rad
    return model, fit_embedding(model, 4, 1.3 * amplitude, 1), amplitude


def gains(model, **values) -> ControllerGains:
    """A PD on the resolved modes at 20 Hz and the adaptive energy law on a band it is below."""
    settings = dict(kp=400.0, kd=40.0, velocity_cutoff_hz=20.0, max_displacement=0.5,
                    regulator='adaptive', alpha_max=1.0, energy_reference='equilibrium',
                    energy_lower=0.5, energy_upper=0.6, **model.controller_defaults())
    settings.update(values)
    return ControllerGains(**settings)


def steps(controller, model, amplitude, count, seed=4, start=0):
    """``count`` steps 1 ms apart at random states of ``0.5 A`` around the rest; the last out."""
    rest = model.equilibrium()
    rng = np.random.default_rng(seed)
    for k in range(start, start + count):
        q = rest + 0.5 * amplitude * rng.standard_normal(LINKS) / math.sqrt(LINKS)
        out = controller.step(tuple(q.tolist()), 1_000_000 * k)
    return out


def by_hand(controller, model, embedding, out, kp, kd, limit):
    """``(tau_q, command)`` of ``out``'s state by numpy (``test_tentacle_loop``'s formula).

    ``x = q* + P (q - q*)``, ``v = P q_dot``, ``(X, Xd)`` the embedding's array path at
    ``(x_1, v_1)``, ``tau = M(q) P (kp (X - x) + kd (Xd - v)) + alpha tau_E e_1``,
    ``d = clip(tau / k, +-limit)``.
    """
    rest = model.equilibrium()
    projection = controller.projection
    x = rest + projection @ (np.array(out.q) - rest)
    v = projection @ np.array(out.q_dot)
    X, Xd = (a[:, 0] for a in embedding.reference(np.array([x[0]]), np.array([v[0]])))
    tau = np.asarray(model.mass_matrix(out.q)) @ projection @ (kp * (X - x) + kd * (Xd - v))
    tau[0] += out.alpha * out.tau_E
    return tau, np.clip(tau / np.array(model.joint_stiffness), -limit, limit)


def test_the_5_link_tentacle_leaves_three_modes_to_themselves(tentacle):
    # Linear frequencies 6.7, 53.3, 154, 299, 446 rad/s against 2 pi 20 = 125.7: the trace of
    # the projection P is its rank, the 2 modes resolved.
    model, embedding, _ = tentacle
    controller = Controller(model, embedding, gains(model))
    assert round(np.trace(controller.projection)) == 2


@pytest.mark.parametrize('change', [dict(kp=100.0, kd=10.0), dict(kd=5.0),
                                    dict(kp=250.0, velocity_cutoff_hz=30.0)])
def test_a_live_pd_change_reaches_the_resolved_step(tentacle, change):
    # [kp P, kd P] is made anew when kp, kd or the cutoff (P) change between steps: the step
    # after the change is the by-hand law with the new gains, to 1e-12 N m (tau ~ 0.1-1 N m).
    model, embedding, amplitude = tentacle
    controller = Controller(model, embedding, gains(model))
    steps(controller, model, amplitude, 3)
    new = gains(model, **change)
    controller.gains = new
    out = steps(controller, model, amplitude, 2, seed=5, start=3)
    assert out.status is Status.OK and out.alpha != 0.0
    tau, command = by_hand(controller, model, embedding, out, new.kp, new.kd, 0.5)
    np.testing.assert_allclose(out.tau_q, tau, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.command, command, rtol=0, atol=1e-12)


@pytest.mark.parametrize('limit', [1e-4, 0.5])
def test_the_command_is_clipped_only_beyond_the_limit(tentacle, limit):
    # 1e-4 rad: every displacement saturates (|tau / k| 0.016-0.46 rad here), the command is
    # np.clip's to 1e-12 and flagged; 0.5 rad: none does, the command is tau / k bit for bit
    # (division rounds the same in Python and numpy), not flagged.
    model, embedding, amplitude = tentacle
    controller = Controller(model, embedding, gains(model, max_displacement=limit))
    out = steps(controller, model, amplitude, 3)
    assert out.status is Status.OK
    _, command = by_hand(controller, model, embedding, out, 400.0, 40.0, limit)
    np.testing.assert_allclose(out.command, command, rtol=0, atol=1e-12)
    raw = np.array(out.tau_joints) / np.array(model.joint_stiffness)
    assert out.saturated == bool(np.any(np.abs(raw) > limit))
    if limit == 0.5:
        assert not out.saturated and out.command == tuple(raw.tolist())
    else:
        assert out.saturated and set(np.abs(out.command)) == {limit}


def test_the_joint_limit_check_refuses_what_it_did(tentacle):
    # At +-max_joint_angle exactly: accepted (the first sample seeds the filter); beyond, NaN,
    # inf: BAD_INPUT, the same reasons; 1e308 on every joint (finite, the sum overflows to
    # inf): the check entry by entry, beyond the angle, not "finite".
    model, embedding, _ = tentacle
    controller = Controller(model, embedding, gains(model, max_joint_angle=0.05))
    edge = (0.05, -0.05) + (0.0,) * (LINKS - 2)
    assert controller.step(edge, 0).status is Status.FIRST_SAMPLE
    for positions, reason in [((0.05 + 1e-12,) + (0.0,) * (LINKS - 1), 'beyond max_joint_angle'),
                              ((math.nan,) + (0.0,) * (LINKS - 1), 'must be finite'),
                              ((0.0,) * (LINKS - 1) + (-math.inf,), 'must be finite'),
                              ((1e308,) * LINKS, 'beyond max_joint_angle')]:
        out = controller.step(positions, 1_000_000)
        assert out.status is Status.BAD_INPUT and reason in out.reason, out.reason
    assert controller.step(edge[::-1], 1_000_000).status is Status.OK   # state unchanged


def test_advance_is_update_to_the_bit():
    # The same operations on the same floats: equal tuples over 200 samples of jittered dt.
    rng = np.random.default_rng(7)
    checked, unchecked = VelocityEstimator(4), VelocityEstimator(4)
    first = tuple(rng.standard_normal(4).tolist())
    checked.update(first, 0.0, 50.0)
    unchecked.update(first, 0.0, 50.0)   # seeding is update's
    for _ in range(200):
        y = tuple(rng.standard_normal(4).tolist())
        dt = float(1e-3 * (1.0 + 0.2 * rng.standard_normal()) ** 2)
        assert unchecked.advance(y, dt, 50.0) == checked.update(y, dt, 50.0)
    assert unchecked.state == checked.state


def test_the_float_check_passes_a_passed_tuple_again_and_no_list():
    # A tuple of floats cannot change: passed once, it passes again (at its own length only).
    # A list can: passed, then made NaN, it fails; a tuple that fails is not remembered.
    good = tuple(np.linspace(0.0, 1.0, 6).tolist())
    assert _floats(6, good) and _floats(6, good)
    assert not _floats(5, good)
    values = [0.1, 0.2, 0.3]
    assert _floats(3, values)
    values[1] = math.nan
    assert not _floats(3, values)
    bad = (0.1, math.inf, 0.3)
    assert not _floats(3, bad) and not _floats(3, bad)
    assert not _floats(3, (0.1, 1, 0.3))   # an int: the array path


def test_a_leg_with_a_cutoff_below_its_radial_mode_runs_the_projected_python_step():
    # The leg's kernel computes the paper's PD (P = I). At 1 Hz (2 pi rad/s) the cutoff lies
    # below the leg's radial mode, so P keeps the swing alone and the controller runs its Python
    # step, which projects: the commands equal the Python-only controller's, bit for bit (the
    # kernel's would carry the radial PD term, 2.1e-6 N m at kp 0, kd 1 in the fuzz case this
    # pins). Raising the cutoff back runs the kernel again, from the same filter state.
    from softleg_control.jit import NUMBA
    from softleg_control.models.leg import LegModel
    model = LegModel()
    embedding = fit_embedding(model, 4, 0.35)
    low = ControllerGains(kp=0.0, kd=1.0, velocity_cutoff_hz=1.0)
    sut, python = Controller(model, embedding, low), Controller(model, embedding, low,
                                                                compiled=False)
    assert sut.projection is not None and not sut.compiled
    theta, r = model.equilibrium()
    for k in range(5):
        y = model.polar_to_joint(theta + 0.01 * k, r + 0.001 * k)
        out = sut.step(y, 1_000_000 * k)
        assert repr(out) == repr(python.step(y, 1_000_000 * k))
    assert out.status is Status.OK and out.tau_q[1] == 0.0   # the radial PD term left out
    sut.gains = python.gains = ControllerGains(kp=0.0, kd=1.0, velocity_cutoff_hz=20.0)
    assert sut.projection is None and sut.compiled is (sut.kernel is not None) is NUMBA
    for k in range(5, 10):
        y = model.polar_to_joint(theta + 0.01 * k, r + 0.001 * k)
        out = sut.step(y, 1_000_000 * k)
        assert repr(out) == repr(python.step(y, 1_000_000 * k))
    assert out.tau_q[1] != 0.0
