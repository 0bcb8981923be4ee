"""An independent model of the spatial quadruped, for its tests: own kinematics, own dynamics.

Written from the robot's parameters alone (``SpatialQuadrupedParameters``' numbers and the
geometry of ``softleg_control/description/spatial_quadruped.py``'s docstring), with no URDF, no
MuJoCo and nothing of ``softleg_control.models``:

- forward kinematics of the body pose ``q = (x, y, z, roll, pitch, yaw)`` (``R = Rz Ry Rx``,
  the body frame at ``(0, 0, H) + (x, y, z)``, ``H`` the rest height) and closed-form inverse
  kinematics of each leg with its foot pinned where the rest pose puts it: the abduction angle
  from the foot's direction about the hip's x axis (the leg below the hip), then the planar
  two-link leg (the knee bent to its side);
- every rigid body replaced by its dynamically equivalent cluster of six point masses (``m/6`` at
  ``+-d_k`` along each principal axis, ``m d_k^2 / 3 = (tr I / 2 - I_kk)``: the same mass, centre
  and inertia tensor), so the kinetic energy is ``1/2 sum_i m_i |p_i_dot|^2``;
- the equations of motion by d'Alembert's principle on the points, ``sum_i m_i J_i^T (J_i q_ddot
  + a0_i) = -dV/dq``, with ``J_i`` by central differences (step :data:`STEP`) and ``a0_i``, the
  points' acceleration at ``q_ddot = 0``, by the second central difference along ``q_dot``.

All functions take a batch of poses as rows (shape (S, 6)).
"""

from __future__ import annotations

import numpy as np

from softleg_control.description.spatial_quadruped import (
    LEG_SIGNS,
    SpatialQuadrupedParameters,
)

STEP = 1e-6
"""Central-difference step of the Jacobians and the potential's gradient [m or rad]: truncation
``~STEP^2`` (1e-12), rounding ``~1e-16 / STEP`` (1e-10) relative."""

CURVATURE_STEP = 1e-4
"""Length of the second difference along ``q_dot`` [m or rad]: truncation ``~1e-8 / 12``,
rounding ``~1e-16 / 1e-8`` relative."""


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([one, zero, zero], -1), np.stack([zero, c, -s], -1),
                     np.stack([zero, s, c], -1)], -2)


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, zero, s], -1), np.stack([zero, one, zero], -1),
                     np.stack([-s, zero, c], -1)], -2)


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1),
                     np.stack([zero, zero, one], -1)], -2)


def rotation(q):
    """Body rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` of poses (S, 6), shape (S, 3, 3)."""
    q = np.atleast_2d(q)
    return _rz(q[:, 5]) @ _ry(q[:, 4]) @ _rx(q[:, 3])


class Reference:
    """The spatial quadruped of ``params`` (module docstring)."""

    def __init__(self, params: SpatialQuadrupedParameters | None = None) -> None:
        self.p = SpatialQuadrupedParameters() if params is None else params
        p = self.p
        self.height = 2.0 * p.link_length * np.cos(p.rest_flexion)
        # Feet: under each flexion joint of the rest pose, on the ground.
        self.feet = np.array([(sx * p.hip_offset, sy * (p.hip_width + p.hip_length), 0.0)
                              for sx, sy in LEG_SIGNS])
        self.points = self._clusters()

    # ------------------------------------------------------------------ masses
    @staticmethod
    def _cluster(mass, centre, inertia):
        ixx, iyy, izz = inertia
        half = 0.5 * (ixx + iyy + izz)
        out = []
        for k, moment in enumerate((ixx, iyy, izz)):
            d = np.sqrt(max(3.0 * (half - moment) / mass, 0.0))
            for sign in (1.0, -1.0):
                offset = np.zeros(3)
                offset[k] = sign * d
                out.append((mass / 6.0, np.asarray(centre) + offset))
        return out

    def _clusters(self):
        """``(body, mass, point in the body frame)``: body 0 the base, 1 + 3 leg + j the legs'."""
        p = self.p
        b = p.link_length
        out = [(0, m, r) for m, r in self._cluster(p.body_mass, (0.0, 0.0, 0.0),
                                                   p.body_inertia())]
        rod = lambda m, length: m * length * length / 12.0   # noqa: E731
        for leg, (_, sy) in enumerate(LEG_SIGNS):
            hip = rod(p.hip_mass, p.hip_length)
            parts = [(p.hip_mass, (0.0, 0.5 * sy * p.hip_length, 0.0), (hip, 0.0, hip)),
                     (p.upper_mass, (0.0, 0.0, -0.5 * b), (rod(p.upper_mass, b),) * 2 + (0.0,)),
                     (p.lower_mass, (0.0, 0.0, -0.5 * b), (rod(p.lower_mass, b),) * 2 + (0.0,))]
            for j, (mass, centre, inertia) in enumerate(parts):
                out += [(1 + 3 * leg + j, m, r) for m, r in self._cluster(mass, centre, inertia)]
        return out

    # ------------------------------------------------------------------ kinematics
    def joints(self, q):
        """Leg joint angles (S, 4, 3): abduction, flexion, knee of each leg [rad]."""
        q = np.atleast_2d(q)
        p = self.p
        b, rot = p.link_length, rotation(q)
        origin = np.array([0.0, 0.0, self.height]) + q[:, :3]
        out = np.empty((q.shape[0], 4, 3))
        for leg, (sx, sy) in enumerate(LEG_SIGNS):
            hip = np.array([sx * p.hip_offset, sy * p.hip_width, 0.0])
            # the foot from the abduction joint, in body axes
            d = np.einsum('sji,sj->si', rot, self.feet[leg] - origin) - hip
            rho2 = d[:, 1] ** 2 + d[:, 2] ** 2
            y1, z1 = sy * p.hip_length, -np.sqrt(rho2 - p.hip_length ** 2)
            abduction = np.arctan2(d[:, 2], d[:, 1]) - np.arctan2(z1, y1)
            abduction = (abduction + np.pi) % (2.0 * np.pi) - np.pi
            u, w = d[:, 0], z1                                    # in the leg's plane
            knee = -sx * 2.0 * np.arccos(np.sqrt(u * u + w * w) / (2.0 * b))
            flexion = np.arctan2(-u, -w) - 0.5 * knee
            out[:, leg] = np.stack([abduction, flexion, knee], -1)
        return out

    def frames(self, q):
        """Rotations (S, 13, 3, 3) and origins (S, 13, 3) of the base and the 12 leg links."""
        q = np.atleast_2d(q)
        p = self.p
        b, rot = p.link_length, rotation(q)
        origin = np.array([0.0, 0.0, self.height]) + q[:, :3]
        angles = self.joints(q)
        rotations, origins = [rot], [origin]
        down = np.array([0.0, 0.0, -b])
        for leg, (sx, sy) in enumerate(LEG_SIGNS):
            a, h, k = angles[:, leg, 0], angles[:, leg, 1], angles[:, leg, 2]
            hip_r = rot @ _rx(a)
            hip_o = origin + rot @ np.array([sx * p.hip_offset, sy * p.hip_width, 0.0])
            upper_r = hip_r @ _ry(h)
            upper_o = hip_o + hip_r @ np.array([0.0, sy * p.hip_length, 0.0])
            lower_r = upper_r @ _ry(k)
            lower_o = upper_o + upper_r @ down
            rotations += [hip_r, upper_r, lower_r]
            origins += [hip_o, upper_o, lower_o]
        return np.stack(rotations, 1), np.stack(origins, 1)

    def foot_positions(self, q):
        """Each foot's position (S, 4, 3) by forward kinematics of :meth:`joints` [m]."""
        rotations, origins = self.frames(q)
        down = np.array([0.0, 0.0, -self.p.link_length])
        return np.stack([origins[:, 3 + 3 * leg] + rotations[:, 3 + 3 * leg] @ down
                         for leg in range(4)], 1)

    def point_positions(self, q):
        """World positions of every point mass, shape (S, P, 3) [m]."""
        rotations, origins = self.frames(q)
        bodies = np.array([b for b, _, _ in self.points])
        local = np.array([r for _, _, r in self.points])
        return origins[:, bodies] + np.einsum('spij,pj->spi', rotations[:, bodies], local)

    @property
    def masses(self):
        return np.array([m for _, m, _ in self.points])

    # ------------------------------------------------------------------ energy, dynamics
    def potential(self, q):
        """``V = g sum m_i z_i + sum k/2 (angle - rest)^2`` [J], shape (S,)."""
        p = self.p
        angles = self.joints(q)
        rest = np.array([[0.0, sx * p.rest_flexion, -2.0 * sx * p.rest_flexion]
                         for sx, _ in LEG_SIGNS])
        k = np.array([p.abduction_stiffness, p.flexion_stiffness, p.knee_stiffness])
        springs = 0.5 * np.sum(k * (angles - rest) ** 2, axis=(1, 2))
        return p.gravity * self.point_positions(q)[..., 2] @ self.masses + springs

    def _stencil(self, q):
        """Poses ``q +- STEP e_j`` (12, 6) around one pose ``q`` (6,)."""
        e = STEP * np.eye(6)
        return np.concatenate([q + e, q - e])

    def gradient(self, q):
        """``dV/dq`` at one pose (6,) by central differences."""
        values = self.potential(self._stencil(q))
        return (values[:6] - values[6:]) / (2.0 * STEP)

    def mass_matrix(self, q):
        """``M(q) = sum m_i J_i^T J_i`` (6, 6) at one pose."""
        points = self.point_positions(self._stencil(q))
        jac = (points[:6] - points[6:]) / (2.0 * STEP)          # (6 coordinates, P, 3)
        return np.einsum('jpk,p,lpk->jl', jac, self.masses, jac)

    def acceleration(self, q, q_dot):
        """``q_ddot`` (6,) at one state: d'Alembert on the point masses (module docstring)."""
        q, q_dot = np.asarray(q, float), np.asarray(q_dot, float)
        speed = float(np.max(np.abs(q_dot)))
        poses = [self._stencil(q), q[None]]
        eps = CURVATURE_STEP / speed if speed > 0.0 else 0.0
        if speed > 0.0:
            poses.append(np.stack([q + eps * q_dot, q - eps * q_dot]))
        stacked = np.concatenate(poses)
        points = self.point_positions(stacked)
        potential = self.potential(stacked)
        jac = (points[:6] - points[6:12]) / (2.0 * STEP)
        mass = np.einsum('jpk,p,lpk->jl', jac, self.masses, jac)
        force = -(potential[:6] - potential[6:12]) / (2.0 * STEP)
        if speed > 0.0:
            a0 = (points[13] - 2.0 * points[12] + points[14]) / eps ** 2
            force = force - np.einsum('jpk,p,pk->j', jac, self.masses, a0)
        return np.linalg.solve(mass, force)

    def equilibrium(self, guess=None, iterations: int = 30):
        """The root of ``dV/dq`` by Newton's method (Hessian by differences of the gradient)."""
        q = np.zeros(6) if guess is None else np.asarray(guess, float)
        for _ in range(iterations):
            g = self.gradient(q)
            h = 1e-4
            hess = np.array([(self.gradient(q + h * e) - self.gradient(q - h * e)) / (2 * h)
                             for e in np.eye(6)])
            step = np.linalg.solve(0.5 * (hess + hess.T), g)
            q = q - step
            if np.max(np.abs(step)) < 1e-13:
                break
        return q

    def stiffness(self, q, h: float = 1e-4):
        """``d^2 V / dq^2`` (6, 6): second central differences of ``V``, Richardson-extrapolated.

        ``(4 K(h) - K(2 h)) / 3``: truncation ``O(h^4)`` (~1e-12 relative for the legs' 0.1 m
        scale), rounding ``~1e-16 V / h^2`` (2e-7 N/m of K >= 29: ~1e-8 relative).
        """
        return (4.0 * self._second_differences(q, h) - self._second_differences(q, 2.0 * h)) / 3.0

    def _second_differences(self, q, h):
        out = np.empty((6, 6))
        e = h * np.eye(6)
        for i in range(6):
            for j in range(i, 6):
                poses = np.stack([q + e[i] + e[j], q + e[i] - e[j], q - e[i] + e[j],
                                  q - e[i] - e[j]])
                v = self.potential(poses)
                out[i, j] = out[j, i] = (v[0] - v[1] - v[2] + v[3]) / (4.0 * h * h)
        return out
