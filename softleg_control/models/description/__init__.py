"""A robot from its description: a URDF or MJCF with series-elastic springs is a model, no Python.

:func:`load_description` reads the description (a file, or the text itself, as the
``robot_description`` parameter of ros2_control) and returns a :class:`DescriptionModel`, a
:class:`~softleg_control.models.base.MechanicalModel` whose rigid-body dynamics are MuJoCo's
(``mj_fullM`` for ``M(q)``, ``qfrc_bias`` for the Coriolis, centrifugal and gravity forces, the
body positions for the gravity potential); the springs' forces and energy are computed here.

Springs
-------
A spring ``s`` of stiffness ``k_s`` [N m/rad] and reference ``q0_s`` [rad] acts on a weighted sum
of joint angles, its *spring angle* ``y_s = sum_j c_sj q_j``; in series with a motor of
displacement ``d_s`` [rad] it stores ``k_s/2 (y_s - q0_s - d_s)^2`` and applies the generalized
force ``c_sj k_s (q0_s + d_s - y_s)`` on joint ``j``. The springs are the model's joints (``m`` of
them, :attr:`~DescriptionModel.joints`): ``/joint_states`` carries the spring angles ``y``, the
controller commands the displacements ``d``. Three ways to declare them:

- per joint, Gazebo's convention (``c = 1`` on that joint; the spring is named after it)::

      <gazebo reference="knee"><springStiffness>25</springStiffness>
        <springReference>0.2</springReference></gazebo>

- over several joints, the softleg extension inside the URDF, in the namespace
  :data:`NAMESPACE` (URDF parsers, MuJoCo's included, ignore it)::

      <robot name="r" xmlns:softleg="https://softleg.dev/description">
        <softleg:spring name="joint2" stiffness="25" reference="-0.22">
          <softleg:joint name="foot_joint" coefficient="1"/>
          <softleg:joint name="knee_joint" coefficient="1"/>
        </softleg:spring>
        <softleg:gravity value="9.81"/>          (optional; along -z, 9.81 m/s^2 by default)
        <softleg:foot link="front_foot"/>        (a foot pinned to the ground, one per foot)

- a springs YAML (``springs=``), the same content::

      gravity: 9.81
      springs:
        - {name: joint2, stiffness: 25, reference: -0.22,
           joints: {foot_joint: 1.0, knee_joint: 1.0}}
      feet: [front_foot]

MJCF descriptions declare springs natively: a joint's ``stiffness``/``springref``, a fixed
tendon's ``stiffness``/``springlength`` (coefficients ``coef``); gravity is the model's
``<option gravity>``. The model itself is conservative: the description's damping and friction
(URDF ``<dynamics damping friction>``, MJCF ``damping``/``frictionloss``) are read and exposed
(:attr:`DescriptionModel.damping`, :attr:`DescriptionModel.friction`), not applied.

Coordinates
-----------
Fixed base: ``q`` = the description's non-fixed joints (revolute, continuous, prismatic), by
name, in the order they are declared; the spring angles must determine them (the spring
matrix ``C``, shape (m, n), of full column rank ``n``), so ``from_joints`` is ``q = C^+ y``.

Floating base with pinned feet (``softleg:foot`` elements or ``feet`` in the YAML): the joints
on the path from the root to every foot are the base (``q``, e.g. a planar base's ``x``, ``z``,
pitch joints), the other joints the legs'. The base may be a chain of ordinary joints or one
URDF ``floating`` or ``planar`` joint, which the loader replaces by the chain it stands for
(massless links ``<joint>_<coordinate>_link`` between; the first joint at the original origin,
the last carrying the original child):

- ``floating``: coordinates ``<joint>_x``, ``<joint>_y``, ``<joint>_z`` [m] (translations along
  the joint frame's axes), ``<joint>_roll``, ``<joint>_pitch``, ``<joint>_yaw`` [rad], in that
  order; the child's orientation in the joint frame is ``R = Rz(yaw) Ry(pitch) Rx(roll)``
  (the chain turns about ``z``, then the turned ``y``, then the turned ``x``: REP 103's
  roll-pitch-yaw). The pitch is limited to ``(-pi/2, pi/2)``, where these Euler angles are
  singular (:meth:`DescriptionModel.check` refuses it).
- ``planar`` (motion in the plane normal to its ``<axis>``, which must lie along ``x``, ``y``
  or ``z`` of the joint frame, either sign): the translations along the two other axes, in
  ``x, y, z`` order, then the rotation about the axis as given (right-handed), named after it:
  axis ``+-y`` gives ``<joint>_x``, ``<joint>_z``, ``<joint>_pitch``; ``+-z`` gives ``_x``,
  ``_y``, ``_yaw``; ``+-x`` gives ``_y``, ``_z``, ``_roll``.

Every other joint is the legs'. At a base pose the legs' joints follow by inverse
kinematics (each foot's origin held at its position in the rest pose; Newton with ``mj_jac``,
least squares, to 1e-14 m); the legs' Jacobian ``A = d(all joints)/d(base)`` comes from the
constraint Jacobian (implicit function theorem) and the dynamics are reduced onto the base::

    M_r q_ddot = A^T (Q_springs - bias - M A_dot q_dot) + tau,    M_r = A^T M A

with ``A_dot q_dot`` from the feet's ``mj_jacDot`` (``J q_dot_all = 0`` differentiated) and
``tau`` the generalized forces along the base coordinates. The spring angles over-determine
the base: ``from_joints`` is their least-squares fit, ``joint_torques`` the least-norm spring
torques.
Gravity's potential is zero at the world's ``z = 0`` (for a floating base, where its joints
are zero: the feet hang below it as the rest pose puts them).

Joints' limits (``<limit lower upper effort velocity>``, MJCF ``range``) are exposed
(:attr:`DescriptionModel.description_joints`): :meth:`DescriptionModel.check` refuses a state
at or beyond a position limit, :meth:`DescriptionModel.margin` is the distance to the nearest
one (the leg's knee limit is its straight-leg singularity).

MuJoCo needs a positive mass and inertia on every moving body: the loader bounds them at
:data:`MASS_BOUND` [kg] / :data:`INERTIA_BOUND` [kg m^2] (``<compiler boundmass boundinertia>``),
so massless links weigh that much (a relative change far below any tolerance here); a joint
that moves no mass at all is refused. ``fusestatic`` is off (every URDF link stays a body),
``inertiafromgeom`` too (a link without ``<inertial>`` is massless, as URDF says, whatever its
collision geometry), visual geometry is discarded and contacts, joint limits and equality
constraints are disabled (the model has no ground but its pins; limits are for
:meth:`DescriptionModel.check`).

MuJoCo is imported on first use (the functions that call it), not with the module: its import
costs more than all of softleg's models.

Every malformed input raises :class:`~softleg_control.errors.DescriptionError` in one line
naming the element; bad states :class:`~softleg_control.errors.StateError`.
"""

from softleg_control.models.description.model import DescriptionModel, load_description
from softleg_control.models.description.read import (
    INERTIA_BOUND,
    MASS_BOUND,
    NAMESPACE,
    DescriptionParameters,
    Joint,
    Spring,
)

__all__ = ['NAMESPACE', 'MASS_BOUND', 'INERTIA_BOUND', 'Spring', 'Joint',
           'DescriptionParameters', 'DescriptionModel', 'load_description']
