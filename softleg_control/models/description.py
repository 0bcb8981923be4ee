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
pitch joints), the other joints the legs'. At a base pose the legs' joints follow by inverse
kinematics (each foot's origin held at its position in the rest pose; Newton with ``mj_jac``,
least squares, to 1e-14 m); the legs' Jacobian ``A = d(all joints)/d(base)`` comes from the
constraint Jacobian (implicit function theorem) and the dynamics are reduced onto the base::

    M_r = A^T M A,    f_r = A^T (Q_springs + tau_all - bias - M (A_dot q_dot))

with ``A_dot q_dot`` by a central directional difference of ``A`` along ``q_dot``.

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

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from scipy.optimize import minimize

from softleg_control.errors import DescriptionError, SingularStateError, StateError
from softleg_control.models.base import LinearModes, MechanicalModel

if TYPE_CHECKING:
    import mujoco

__all__ = ['NAMESPACE', 'MASS_BOUND', 'INERTIA_BOUND', 'Spring', 'Joint',
           'DescriptionParameters', 'DescriptionModel', 'load_description']

NAMESPACE = 'https://softleg.dev/description'
"""XML namespace of the softleg extension elements in a URDF (prefix ``softleg``)."""

MASS_BOUND = 1e-12
"""Smallest mass of a moving body [kg] (MuJoCo's ``boundmass``): massless links weigh this."""

INERTIA_BOUND = 1e-12
"""Smallest principal inertia of a moving body [kg m^2] (MuJoCo's ``boundinertia``)."""

DEFAULT_GRAVITY = 9.81
"""Gravity [m/s^2] along -z when the description gives none."""

_IK_TOL = 1e-14        # foot position error of the inverse kinematics [m]
_IK_ITERATIONS = 50
_CURVATURE_STEP = 1e-6  # step of the directional difference of A, times (1 + |q|) / |q_dot|
_UNREACHABLE = 1e30    # potential [J] the equilibrium's start search gives unreachable states
_JOINT_TYPES = {'revolute': 'rad', 'continuous': 'rad', 'prismatic': 'm'}


@dataclass(frozen=True)
class Spring:
    """One series-elastic spring (module docstring).

    Attributes
    ----------
    name : str
        The spring's (the model joint's) name, as on ``/joint_states``.
    stiffness : float
        ``k`` [N m/rad], > 0.
    reference : float
        ``q0`` [rad]: the spring angle at rest at zero motor displacement.
    coefficients : tuple of (str, float)
        ``(joint, c_j)``: the spring angle is ``sum_j c_j q_j``.
    """

    name: str
    stiffness: float
    reference: float
    coefficients: tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class Joint:
    """A non-fixed joint of the description.

    Attributes
    ----------
    name : str
        Joint name.
    kind : str
        ``revolute``, ``continuous`` or ``prismatic``.
    lower, upper : float
        Position limits [rad or m]; ``-inf``, ``+inf`` where unbounded.
    effort : float
        Effort limit [N m or N]; ``inf`` where none is given (or given as 0).
    velocity : float
        Velocity limit [rad/s or m/s]; ``inf`` where none is given (or given as 0).
    damping : float
        Viscous damping [N m s/rad or N s/m] (exposed, not applied).
    friction : float
        Dry friction [N m or N] (exposed, not applied).
    """

    name: str
    kind: str
    lower: float = -math.inf
    upper: float = math.inf
    effort: float = math.inf
    velocity: float = math.inf
    damping: float = 0.0
    friction: float = 0.0


@dataclass(frozen=True)
class DescriptionParameters:
    """The model's identity: the description's text and the springs YAML's text.

    Attributes
    ----------
    description : str
        URDF or MJCF text.
    springs : str
        Springs YAML text ('' for none).
    """

    description: str
    springs: str = ''


# ----------------------------------------------------------------------- parsing


def _number(element_name: str, attribute: str, text, *, positive: bool = False,
            default: float | None = None) -> float:
    """``text`` as a finite float, else a DescriptionError naming the element and attribute."""
    if text is None:
        if default is None:
            raise DescriptionError(f'{element_name}: missing {attribute}')
        return default
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise DescriptionError(f'{element_name}: {attribute} must be a number, got {text!r}'
                               ) from None
    if not math.isfinite(value):
        raise DescriptionError(f'{element_name}: {attribute} must be finite, got {text!r}')
    if positive and value <= 0.0:
        raise DescriptionError(f'{element_name}: {attribute} must be > 0, got {text!r}')
    return value


def _ns(tag: str) -> str:
    return f'{{{NAMESPACE}}}{tag}'


@dataclass(frozen=True)
class _Parsed:
    """What the loader reads from a description (before MuJoCo compiles it)."""

    joints: tuple[Joint, ...]
    springs: tuple[Spring, ...]
    gravity: float
    feet: tuple[str, ...]
    mujoco_xml: str
    urdf: bool


def _urdf_joint(element: ET.Element) -> Joint | None:
    name = element.get('name')
    if not name:
        raise DescriptionError('URDF <joint> without a name')
    kind = element.get('type')
    label = f'joint {name!r}'
    if kind == 'fixed':
        return None
    if kind not in _JOINT_TYPES:
        raise DescriptionError(f'{label}: type must be one of '
                               f'{sorted(_JOINT_TYPES) + ["fixed"]}, got {kind!r}')
    values: dict[str, Any] = {}
    limit = element.find('limit')
    if limit is not None and kind != 'continuous':
        lower = _number(f'{label} <limit>', 'lower', limit.get('lower'), default=0.0)
        upper = _number(f'{label} <limit>', 'upper', limit.get('upper'), default=0.0)
        if lower > upper:
            raise DescriptionError(f'{label} <limit>: lower {lower!r} > upper {upper!r}')
        if lower < upper:
            values |= {'lower': lower, 'upper': upper}
    if limit is not None:
        for attribute in ('effort', 'velocity'):
            value = _number(f'{label} <limit>', attribute, limit.get(attribute), default=0.0)
            if value < 0.0:
                raise DescriptionError(f'{label} <limit>: {attribute} must be >= 0, got '
                                       f'{value!r}')
            values[attribute] = value if value > 0.0 else math.inf
    dynamics = element.find('dynamics')
    if dynamics is not None:
        for attribute in ('damping', 'friction'):
            value = _number(f'{label} <dynamics>', attribute, dynamics.get(attribute),
                            default=0.0)
            if value < 0.0:
                raise DescriptionError(f'{label} <dynamics>: {attribute} must be >= 0, got '
                                       f'{value!r}')
            values[attribute] = value
    return Joint(name, kind, **values)


def _spring(name, stiffness, reference, coefficients, where: str) -> Spring:
    if not isinstance(name, str) or not name:
        raise DescriptionError(f'{where}: a spring needs a name, got {name!r}')
    label = f'{where} spring {name!r}'
    if not coefficients:
        raise DescriptionError(f'{label}: no joints')
    pairs = []
    for joint, c in coefficients:
        if not isinstance(joint, str) or not joint:
            raise DescriptionError(f'{label}: joint name must be a string, got {joint!r}')
        pairs.append((joint, _number(f'{label} joint {joint!r}', 'coefficient', c)))
    return Spring(name, _number(label, 'stiffness', stiffness, positive=True),
                  _number(label, 'reference', reference, default=0.0), tuple(pairs))


def _parse_urdf(root: ET.Element) -> _Parsed:
    joints = tuple(j for j in map(_urdf_joint, root.findall('joint')) if j is not None)
    springs = []
    for gazebo in root.findall('gazebo'):
        stiffness = gazebo.find('springStiffness')
        if stiffness is None:
            continue
        joint = gazebo.get('reference')
        reference = gazebo.find('springReference')
        springs.append(_spring(joint, stiffness.text,
                               None if reference is None else reference.text,
                               [(joint, 1.0)], '<gazebo>'))
    for element in root.findall(_ns('spring')):
        coefficients = [(j.get('name'), j.get('coefficient', '1'))
                        for j in element.findall(_ns('joint'))]
        springs.append(_spring(element.get('name'), element.get('stiffness'),
                               element.get('reference'), coefficients, '<softleg:spring>'))
    gravity = DEFAULT_GRAVITY
    for element in root.findall(_ns('gravity')):
        gravity = _number('<softleg:gravity>', 'value', element.get('value'), positive=True)
    feet = []
    for element in root.findall(_ns('foot')):
        link = element.get('link')
        if not link:
            raise DescriptionError('<softleg:foot> needs a link')
        feet.append(link)
    # MuJoCo reads the rest; its compiler options sit in a <mujoco> child of <robot>.
    for child in list(root):
        if child.tag == 'gazebo' or child.tag == 'mujoco' or (
                isinstance(child.tag, str) and child.tag.startswith(f'{{{NAMESPACE}}}')):
            root.remove(child)
    ET.SubElement(ET.SubElement(root, 'mujoco'), 'compiler', fusestatic='false',
                  discardvisual='true', inertiafromgeom='false', boundmass=repr(MASS_BOUND),
                  boundinertia=repr(INERTIA_BOUND))
    return _Parsed(joints, tuple(springs), gravity, tuple(feet),
                   ET.tostring(root, encoding='unicode'), urdf=True)


def _parse_springs_yaml(text: str) -> tuple[tuple[Spring, ...], float | None, tuple[str, ...]]:
    """Springs, gravity and feet of a springs YAML (module docstring)."""
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise DescriptionError(f'springs YAML is not YAML: {err}'.splitlines()[0]) from None
    if not isinstance(document, Mapping):
        raise DescriptionError(f'springs YAML must be a mapping, got {document!r}')
    unknown = set(document) - {'springs', 'gravity', 'feet'}
    if unknown:
        raise DescriptionError(f'springs YAML: unknown keys {sorted(unknown)}; known: '
                               f"['feet', 'gravity', 'springs']")
    springs = []
    entries = document.get('springs', [])
    if not isinstance(entries, list):
        raise DescriptionError(f'springs YAML: springs must be a list, got {entries!r}')
    for entry in entries:
        if not isinstance(entry, Mapping) or not isinstance(entry.get('joints'), Mapping):
            raise DescriptionError(f'springs YAML: each spring needs name, stiffness, '
                                   f'reference and a joints mapping, got {entry!r}')
        springs.append(_spring(entry.get('name'), entry.get('stiffness'),
                               entry.get('reference'), list(entry['joints'].items()),
                               'springs YAML'))
    gravity = document.get('gravity')
    if gravity is not None:
        gravity = _number('springs YAML', 'gravity', gravity, positive=True)
    feet = document.get('feet', [])
    if not isinstance(feet, list) or not all(isinstance(f, str) for f in feet):
        raise DescriptionError(f'springs YAML: feet must be a list of link names, got {feet!r}')
    return tuple(springs), gravity, tuple(feet)


def _parse_mjcf(text: str) -> tuple[_Parsed, mujoco.MjModel]:
    import mujoco
    model = _compile(text, 'MJCF')
    joints, springs = [], []
    for j in range(model.njnt):
        joint = model.joint(j)
        name = joint.name
        if model.jnt_type[j] in (int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)):
            raise DescriptionError(f'MJCF joint {name!r}: free and ball joints are not '
                                   f'supported (name hinge or slide joints)')
        if not name:
            raise DescriptionError(f'MJCF joint {j} has no name')
        kind = ('prismatic' if model.jnt_type[j] == int(mujoco.mjtJoint.mjJNT_SLIDE)
                else 'revolute')
        lower, upper = ((float(model.jnt_range[j, 0]), float(model.jnt_range[j, 1]))
                        if model.jnt_limited[j] else (-math.inf, math.inf))
        dof = model.jnt_dofadr[j]
        joints.append(Joint(name, kind, lower, upper, damping=float(model.dof_damping[dof]),
                            friction=float(model.dof_frictionloss[dof])))
        if model.jnt_stiffness[j] > 0.0:
            springs.append(Spring(name, float(model.jnt_stiffness[j]),
                                  float(model.qpos_spring[model.jnt_qposadr[j]]),
                                  ((name, 1.0),)))
    for t in range(model.ntendon):
        if model.tendon_stiffness[t] <= 0.0:
            continue
        name = model.tendon(t).name
        if not name:
            raise DescriptionError(f'MJCF tendon {t} with stiffness has no name')
        start, count = model.tendon_adr[t], model.tendon_num[t]
        pairs = []
        for w in range(start, start + count):
            if model.wrap_type[w] != int(mujoco.mjtWrap.mjWRAP_JOINT):
                raise DescriptionError(f'MJCF tendon {name!r}: only fixed tendons can be '
                                       'springs')
            pairs.append((model.joint(model.wrap_objid[w]).name, float(model.wrap_prm[w])))
        springs.append(Spring(name, float(model.tendon_stiffness[t]),
                              float(model.tendon_lengthspring[t, 0]), tuple(pairs)))
    gravity = -float(model.opt.gravity[2])
    if np.any(model.opt.gravity[:2] != 0.0) or gravity < 0.0:
        raise DescriptionError(f'MJCF <option gravity>: must point along -z, got '
                               f'{model.opt.gravity.tolist()}')
    return _Parsed(tuple(joints), tuple(springs), gravity, (), text, urdf=False), model


def _compile(text: str, kind: str) -> mujoco.MjModel:
    import mujoco
    try:
        return mujoco.MjModel.from_xml_string(text)
    except ValueError as err:
        raise DescriptionError(f'MuJoCo cannot read the {kind}: '
                               f'{" ".join(str(err).split())}') from None


def _text(source, what: str) -> str:
    """The text of ``source``: XML/YAML text as is, else the file at that path."""
    if isinstance(source, Path) or (isinstance(source, str) and '\n' not in source
                                    and not source.lstrip().startswith('<')):
        path = Path(source)
        try:
            return path.read_text()
        except OSError as err:
            raise DescriptionError(f'cannot read the {what} {str(path)!r}: {err.strerror}'
                                   ) from None
    if not isinstance(source, str):
        raise DescriptionError(f'{what} must be a path or text, got {source!r}')
    return source


# ----------------------------------------------------------------------- the compiled robot


@dataclass(frozen=True)
class _Robot:
    """A description compiled: MuJoCo's model and the softleg layer over it."""

    model: mujoco.MjModel
    joints: tuple[Joint, ...]        # every non-fixed joint, description order
    springs: tuple[Spring, ...]
    gravity: float
    spring_matrix: np.ndarray        # C over every joint, shape (m, N)
    reference: np.ndarray            # q0, shape (m,)
    stiffness: np.ndarray            # k, shape (m,)
    qpos: np.ndarray                 # MuJoCo qpos address of each joint, shape (N,)
    dof: np.ndarray                  # MuJoCo dof address of each joint, shape (N,)
    base: np.ndarray                 # indices (into joints) of the model's coordinates
    legs: np.ndarray                 # indices of the joints found by inverse kinematics
    feet: tuple[int, ...]            # MuJoCo body ids of the pinned feet
    foot_targets: np.ndarray         # their pinned positions, shape (feet, 3) [m]
    rest: np.ndarray                 # the rest pose of every joint, shape (N,)


@functools.lru_cache(maxsize=32)
def _robot(params: DescriptionParameters) -> _Robot:
    """Parse and compile a description once per process (frozen identity -> cached)."""
    import mujoco
    try:
        root = ET.fromstring(params.description)
    except ET.ParseError as err:
        raise DescriptionError(f'robot description is not XML: {err}') from None
    if root.tag == 'robot':
        parsed = _parse_urdf(root)
        model = _compile(parsed.mujoco_xml, 'URDF')
    elif root.tag == 'mujoco':
        parsed, model = _parse_mjcf(params.description)
    else:
        raise DescriptionError(f'robot description must be a URDF <robot> or an MJCF '
                               f'<mujoco>, got <{root.tag}>')
    springs, gravity, feet = parsed.springs, parsed.gravity, parsed.feet
    if params.springs:
        extra, yaml_gravity, yaml_feet = _parse_springs_yaml(params.springs)
        springs, feet = springs + extra, feet + yaml_feet
        gravity = gravity if yaml_gravity is None else yaml_gravity
    joints = parsed.joints
    if not joints:
        raise DescriptionError('robot description has no revolute, continuous or prismatic '
                               'joint')
    index = {j.name: i for i, j in enumerate(joints)}
    if not springs:
        raise DescriptionError('robot description has no springs (<gazebo> springStiffness, '
                               '<softleg:spring>, a springs YAML, or MJCF stiffness)')
    names = [s.name for s in springs]
    for name in names:
        if names.count(name) > 1:
            raise DescriptionError(f'spring {name!r} declared twice')
    matrix = np.zeros((len(springs), len(joints)))
    for row, spring in enumerate(springs):
        for joint, c in spring.coefficients:
            if joint not in index:
                raise DescriptionError(f'spring {spring.name!r}: no non-fixed joint named '
                                       f'{joint!r}; joints: {list(index)}')
            matrix[row, index[joint]] += c
    ids = []
    for joint in joints:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint.name)
        if j < 0:
            raise DescriptionError(f'joint {joint.name!r}: MuJoCo dropped it')
        ids.append(j)
    if model.njnt != len(joints):
        raise DescriptionError(f'MuJoCo made {model.njnt} joints of the {len(joints)} '
                               'non-fixed joints of the description')
    # The model is conservative and has no ground: MuJoCo's own springs, damping, friction
    # and contacts are off (the springs are computed here, the rest is exposed).
    model.jnt_stiffness[:] = 0.0
    model.tendon_stiffness[:] = 0.0
    model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.tendon_damping[:] = 0.0
    model.opt.gravity[:] = (0.0, 0.0, -gravity)
    model.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONTACT
                               | mujoco.mjtDisableBit.mjDSBL_LIMIT
                               | mujoco.mjtDisableBit.mjDSBL_EQUALITY)
    qpos = model.jnt_qposadr[ids].astype(int)
    dof = model.jnt_dofadr[ids].astype(int)
    reference = np.array([s.reference for s in springs])
    stiffness = np.array([s.stiffness for s in springs])
    rest, *_ = np.linalg.lstsq(matrix, reference, rcond=None)
    feet_ids, base, legs = [], np.arange(len(joints)), np.array([], dtype=int)
    targets = np.zeros((0, 3))
    if feet:
        for link in feet:
            b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link)
            if b < 0:
                raise DescriptionError(f'foot {link!r}: no link of that name')
            feet_ids.append(b)
        base, legs = _base_and_legs(model, ids, feet_ids, [j.name for j in joints])
        data = mujoco.MjData(model)
        data.qpos[qpos] = rest
        mujoco.mj_kinematics(model, data)
        targets = np.array([data.xpos[b].copy() for b in feet_ids])
    robot = _Robot(model, joints, springs, gravity, matrix, reference, stiffness, qpos, dof,
                   base, legs, tuple(feet_ids), targets, rest)
    _check_rank(robot)
    return robot


def _base_and_legs(model, ids, feet, names) -> tuple[np.ndarray, np.ndarray]:
    """Joints on the path to every foot (the base) and on the path to some (the legs)."""
    paths = []
    for foot in feet:
        path, body = set(), foot
        while body > 0:
            for j in range(model.body_jntadr[body], model.body_jntadr[body]
                           + model.body_jntnum[body]):
                path.add(j)
            body = model.body_parentid[body]
        paths.append(path)
    common = set.intersection(*paths)
    union = set.union(*paths)
    base = np.array([i for i, j in enumerate(ids) if j in common], dtype=int)
    legs = np.array([i for i, j in enumerate(ids) if j in union - common], dtype=int)
    loose = [names[i] for i, j in enumerate(ids) if j not in union]
    if loose:
        raise DescriptionError(f'joints {loose} lead to no foot: a floating-base description '
                               'needs every joint on a leg')
    if base.size == 0:
        raise DescriptionError(f'feet {[model.body(f).name for f in feet]} share no base '
                               'joint: give the base its planar or spatial joints')
    return base, legs


def _check_rank(robot: _Robot) -> None:
    """The springs must determine the coordinates; each coordinate must move some mass."""
    n = robot.base.size
    if robot.legs.size:
        return   # floating base: the spring angles over-determine the base (least squares)
    if np.linalg.matrix_rank(robot.spring_matrix) < n:
        raise DescriptionError(
            f'the springs {[s.name for s in robot.springs]} do not determine the joints '
            f'{[j.name for j in robot.joints]} (spring matrix of rank '
            f'{np.linalg.matrix_rank(robot.spring_matrix)} < {n})')


# ----------------------------------------------------------------------- the model


def _unit(kind: str) -> str:
    return _JOINT_TYPES[kind]


class _IndexModes:
    """``modes`` of a description: none on the class, the modes by index on an instance."""

    def __get__(self, instance, owner) -> dict[str, int]:
        return {} if instance is None else instance._index_modes()


class DescriptionModel(MechanicalModel):
    """A robot description as a mechanical model (module docstring).

    Coordinates, units and joints are the description's (instance attributes); the modes are
    named by their 1-based index in ascending linear frequency (``'1'``, ``'2'`` ...), the
    modal coordinate of each the one with the largest share ``|v_i (M v)_i|`` of its
    mass-normalised shape ``v`` (ties: the first).

    Parameters
    ----------
    params : DescriptionParameters
        The description and springs texts.

    Raises
    ------
    DescriptionError
        If the description or the springs are malformed (one line naming the element).
    """

    name = 'description'
    Parameters = DescriptionParameters
    modes = _IndexModes()

    def __init__(self, params: DescriptionParameters) -> None:
        import mujoco
        if not isinstance(params, DescriptionParameters):
            raise DescriptionError(f'description parameters must be DescriptionParameters, '
                                   f'got {params!r}')
        self.params = params
        self.robot = _robot(params)
        robot = self.robot
        self.coordinates = tuple(robot.joints[i].name for i in robot.base)
        self.units = tuple(_unit(robot.joints[i].kind) for i in robot.base)
        self.joints = tuple(s.name for s in robot.springs)
        self._data = mujoco.MjData(robot.model)
        self._floating = robot.legs.size > 0
        self._modes: dict[str, int] | None = None
        if not self._floating:
            self._pinv = np.linalg.pinv(robot.spring_matrix)
            self._torque_map = np.linalg.pinv(robot.spring_matrix.T)
        nv = robot.model.nv
        self._mass = np.zeros((nv, nv))
        self._last_q: tuple[np.ndarray, np.ndarray] | None = None
        self._lower = np.array([j.lower for j in robot.joints])
        self._upper = np.array([j.upper for j in robot.joints])
        dof = robot.dof
        self._dof_order = (None if np.array_equal(dof, np.arange(nv)) else np.ix_(dof, dof))
        """Rows and columns of MuJoCo's M in description order (None: the same order)."""
        self._last_mass: tuple[tuple[float, ...] | None, np.ndarray | None] = (None, None)
        if not self._floating:
            self._check_moving_mass()

    def __repr__(self) -> str:
        return f'DescriptionModel(coordinates={self.coordinates}, joints={self.joints})'

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> DescriptionModel:
        """The model of ``robot_description`` (text or path) and ``springs_file`` (optional).

        Raises
        ------
        DescriptionError
            If ``robot_description`` is missing or a text is malformed.
        """
        source = params.get('robot_description')
        if not source:
            raise DescriptionError('parameter robot_description (URDF/MJCF text or path) is '
                                   'required')
        springs = params.get('springs_file') or None
        return load_description(source, springs)

    # ------------------------------------------------------------------ exposed data

    @property
    def joint_stiffness(self) -> tuple[float, ...]:
        """Each spring's ``k`` [N m/rad], shape (m,)."""
        return tuple(float(k) for k in self.robot.stiffness)

    @property
    def spring_matrix(self) -> np.ndarray:
        """``C = dy/d(joints)``, shape (m, N) over every non-fixed joint."""
        return self.robot.spring_matrix.copy()

    @property
    def description_joints(self) -> tuple[Joint, ...]:
        """Every non-fixed joint of the description (limits, effort, damping, friction)."""
        return self.robot.joints

    @property
    def damping(self) -> dict[str, float]:
        """Viscous damping of each joint [N m s/rad] (exposed for simulators; not applied)."""
        return {j.name: j.damping for j in self.robot.joints}

    @property
    def friction(self) -> dict[str, float]:
        """Dry friction of each joint [N m] (exposed for simulators; not applied)."""
        return {j.name: j.friction for j in self.robot.joints}

    @property
    def gravity(self) -> float:
        """Gravity along -z [m/s^2]."""
        return self.robot.gravity

    def rest_guess(self) -> np.ndarray:
        """A start for the equilibrium search, shape (n,): the potential's nearby minimum.

        From the springs' rest pose (least squares ``C q = q0``; the base at its joints' zero),
        BFGS on ``V(q)`` to a gradient of 1e-6 (base poses the feet cannot reach count as
        :data:`_UNREACHABLE`); :meth:`equilibrium` then refines the root of ``q_ddot = 0``.
        """
        start = self.robot.rest[self.robot.base].copy()

        def energy(q):
            try:
                return float(self.potential(q))
            except StateError:
                return _UNREACHABLE

        result = minimize(energy, start, method='BFGS', options={'gtol': 1e-6})
        return result.x if result.fun < _UNREACHABLE else start

    # ------------------------------------------------------------------ modes by index

    def _index_modes(self) -> dict[str, int]:
        """``'1'``, ``'2'`` ... (ascending linear frequency) -> index of the modal coordinate."""
        if self._modes is None:
            self._modes = {}
            try:
                modes = MechanicalModel.linear_modes(self)
            except BaseException:
                self._modes = None
                raise
            mass = np.asarray(self.mass_matrix(tuple(self.equilibrium())), dtype=float)
            modal = [int(np.argmax(np.abs(v * (mass @ v)))) for v in modes.shapes.T]
            names = tuple(str(i + 1) for i in range(len(modal)))
            self._modes = dict(zip(names, modal, strict=True))
            self._linear_modes = replace(modes, names=names)
        return self._modes

    def linear_modes(self) -> LinearModes:
        """Linear modes, named ``'1'``, ``'2'`` ... in ascending frequency."""
        self._index_modes()
        return self._linear_modes

    def mode_name(self, modal: int) -> str:
        """Name of the lowest mode whose modal coordinate is ``q[modal]``."""
        for name, index in self.modes.items():
            if index == modal:
                return name
        raise DescriptionError(f'no mode has {self.coordinates[modal]!r} as its modal '
                               f'coordinate; modal coordinates: '
                               f'{[self.coordinates[i] for i in self.modes.values()]}')

    # ------------------------------------------------------------------ validation

    def _check_moving_mass(self) -> None:
        """Refuse a joint whose motion moves (next to) no mass: its M(q) row is singular."""
        import mujoco
        data, robot = self._data, self.robot
        data.qpos[robot.qpos] = robot.rest
        mujoco.mj_fwdPosition(robot.model, data)
        mujoco.mj_fullM(robot.model, data, self._mass)
        diagonal = np.diag(self._mass)[robot.dof]
        for joint, value in zip(robot.joints, diagonal, strict=True):
            if value < 1e3 * max(MASS_BOUND, INERTIA_BOUND):
                raise DescriptionError(f'joint {joint.name!r} moves no mass (its links and '
                                       'their children are massless)')

    def _vectors(self, name: str, value, n: int) -> np.ndarray:
        array = np.asarray(value, dtype=float)
        if array.shape[:1] != (n,):
            raise StateError(f'{name} must have {n} entries (axis 0), got shape {array.shape}')
        if not np.all(np.isfinite(array)):
            raise StateError(f'{name} must be finite, got {value!r}')
        return array

    def check(self, q) -> None:
        """Raise where ``q`` is non-finite, or a joint is at or beyond a limit.

        Raises
        ------
        StateError
            If an entry is not finite or ``q`` has the wrong length.
        SingularStateError
            If a joint (a coordinate, or a leg's joint by inverse kinematics) is at or beyond
            one of its position limits, or the inverse kinematics fail.
        """
        q = self._vectors('coordinates q', q, len(self.coordinates))
        for sample in q.reshape(q.shape[0], -1).T:
            self._check_limits(self._all_joints(sample))

    def _check_limits(self, joints: np.ndarray) -> None:
        for joint, value in zip(self.robot.joints, joints, strict=True):
            if not joint.lower < value < joint.upper:
                raise SingularStateError(
                    f'joint {joint.name!r} at {float(value)!r} '
                    f'{_unit(joint.kind)} is at or beyond its limits [{joint.lower!r}, '
                    f'{joint.upper!r}]')

    def margin(self, y) -> float:
        """Distance [rad or m] of spring angles ``y`` to the nearest joint limit (inf: none)."""
        if not self._floating and _floats(len(self.joints), y):
            joints = self._pinv @ y
        else:
            q, _ = self.from_joints(y, np.zeros(len(self.joints)))
            joints = self._all_joints(np.asarray(q, dtype=float))
        return float(np.min(np.minimum(joints - self._lower, self._upper - joints)))

    # ------------------------------------------------------------------ kinematics

    def _all_joints(self, q: np.ndarray) -> np.ndarray:
        """Every joint's position, shape (N,), of the coordinates ``q`` (n,)."""
        import mujoco
        robot = self.robot
        if not self._floating:
            return q
        if self._last_q is not None and np.array_equal(self._last_q[0], q):
            return self._last_q[1].copy()
        joints = (robot.rest.copy() if self._last_q is None else self._last_q[1].copy())
        joints[robot.base] = q
        model, data = robot.model, self._data
        jac = np.zeros((3, model.nv))
        for _ in range(_IK_ITERATIONS):
            data.qpos[robot.qpos] = joints
            mujoco.mj_kinematics(model, data)
            error = np.concatenate([data.xpos[b] - t for b, t in
                                    zip(robot.feet, robot.foot_targets, strict=True)])
            if np.max(np.abs(error)) <= _IK_TOL:
                break
            mujoco.mj_comPos(model, data)
            rows = []
            for b in robot.feet:
                mujoco.mj_jacBody(model, data, jac, None, b)
                rows.append(jac[:, robot.dof[robot.legs]].copy())
            step, *_ = np.linalg.lstsq(np.vstack(rows), error, rcond=None)
            joints[robot.legs] -= step
        else:
            raise SingularStateError(f'no leg configuration pins the feet at the base pose '
                                     f'{q.tolist()} (inverse kinematics: foot error '
                                     f'{float(np.max(np.abs(error)))!r} m)')
        self._last_q = (q.copy(), joints.copy())
        return joints

    def _joint_map(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every joint of ``q`` and ``A = d(joints)/dq`` (N, n): identity columns fixed-base."""
        import mujoco
        robot = self.robot
        joints = self._all_joints(q)
        n, total = len(self.coordinates), len(robot.joints)
        a = np.zeros((total, n))
        a[robot.base, np.arange(n)] = 1.0
        if not self._floating:
            return joints, a
        model, data = robot.model, self._data
        data.qpos[robot.qpos] = joints
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        jac = np.zeros((3, model.nv))
        rows_legs, rows_base = [], []
        for b in robot.feet:
            mujoco.mj_jacBody(model, data, jac, None, b)
            rows_legs.append(jac[:, robot.dof[robot.legs]].copy())
            rows_base.append(jac[:, robot.dof[robot.base]].copy())
        # J_legs dlegs + J_base dbase = 0 (the feet stay pinned): dlegs/dbase by least squares.
        a_legs, *_ = np.linalg.lstsq(np.vstack(rows_legs), -np.vstack(rows_base), rcond=None)
        a[robot.legs] = a_legs
        return joints, a

    def to_joints(self, q, q_dot):
        """Spring angles and rates ``(y [rad], y_dot [rad/s])``, each shape (m, ...)."""
        n = len(self.coordinates)
        q = self._vectors('coordinates q', q, n)
        q_dot = self._vectors('rates q_dot', q_dot, n)
        q, q_dot = np.broadcast_arrays(q, q_dot)
        c = self.robot.spring_matrix
        if not self._floating:
            return (np.einsum('ij,j...->i...', c, q), np.einsum('ij,j...->i...', c, q_dot))
        shape = q.shape[1:]
        flat_q, flat_v = q.reshape(n, -1), q_dot.reshape(n, -1)
        y = np.empty((len(self.joints), flat_q.shape[1]))
        y_dot = np.empty_like(y)
        for s in range(flat_q.shape[1]):
            joints, a = self._joint_map(flat_q[:, s])
            y[:, s] = c @ joints
            y_dot[:, s] = c @ a @ flat_v[:, s]
        m = len(self.joints)
        return y.reshape((m,) + shape), y_dot.reshape((m,) + shape)

    def from_joints(self, y, y_dot):
        """``(q, q_dot)`` of spring angles ``y`` [rad] and rates [rad/s], shape (m, ...).

        Fixed base: ``q = C^+ y`` (exact: ``C`` has full column rank). Floating base: the base
        pose whose spring angles fit ``y`` best (Gauss-Newton from the rest pose), and
        ``q_dot`` the least-squares solution of ``C A q_dot = y_dot``.
        """
        m = len(self.joints)
        if not self._floating and _floats(m, y, y_dot):
            return tuple((self._pinv @ y).tolist()), tuple((self._pinv @ y_dot).tolist())
        y = self._vectors('joint positions y', y, m)
        y_dot = self._vectors('joint rates y_dot', y_dot, m)
        y, y_dot = np.broadcast_arrays(y, y_dot)
        if not self._floating:
            return (np.einsum('ij,j...->i...', self._pinv, y),
                    np.einsum('ij,j...->i...', self._pinv, y_dot))
        n, shape = len(self.coordinates), y.shape[1:]
        flat_y, flat_v = y.reshape(m, -1), y_dot.reshape(m, -1)
        q = np.empty((n, flat_y.shape[1]))
        q_dot = np.empty_like(q)
        c = self.robot.spring_matrix
        for s in range(flat_y.shape[1]):
            guess = self.rest_guess() if self._last_q is None else self._last_q[0].copy()
            for _ in range(_IK_ITERATIONS):
                joints, a = self._joint_map(guess)
                ca = c @ a
                step, *_ = np.linalg.lstsq(ca, flat_y[:, s] - c @ joints, rcond=None)
                guess = guess + step
                if np.max(np.abs(step)) < 1e-13:
                    break
            joints, a = self._joint_map(guess)
            q[:, s] = guess
            q_dot[:, s], *_ = np.linalg.lstsq(c @ a, flat_v[:, s], rcond=None)
        return q.reshape((n,) + shape), q_dot.reshape((n,) + shape)

    def joint_torques(self, q, tau_q):
        """Least-norm spring torques ``tau_y`` [N m], shape (m, ...): ``(C A)^T tau_y = tau_q``."""
        n = len(self.coordinates)
        if not self._floating and _floats(n, tau_q):
            return tuple((self._torque_map @ tau_q).tolist())
        tau = self._vectors('generalized forces tau_q', tau_q, n)
        if not self._floating:
            return np.einsum('ij,j...->i...', self._torque_map, tau)
        q = self._vectors('coordinates q', q, n)
        q, tau = np.broadcast_arrays(q, tau)
        shape, c = q.shape[1:], self.robot.spring_matrix
        flat_q, flat_t = q.reshape(n, -1), tau.reshape(n, -1)
        out = np.empty((len(self.joints), flat_q.shape[1]))
        for s in range(flat_q.shape[1]):
            _, a = self._joint_map(flat_q[:, s])
            out[:, s] = np.linalg.pinv((c @ a).T) @ flat_t[:, s]
        return out.reshape((len(self.joints),) + shape)

    # ------------------------------------------------------------------ dynamics

    def _load(self, joints: np.ndarray, rates: np.ndarray | None = None) -> None:
        """Put every joint's position (and rate) into the MjData and run the position stage."""
        import mujoco
        robot, data = self.robot, self._data
        data.qpos[robot.qpos] = joints
        data.qvel[:] = 0.0
        if rates is not None:
            data.qvel[robot.dof] = rates
        mujoco.mj_fwdPosition(robot.model, data)

    def _full_mass(self) -> np.ndarray:
        """M over every joint in description order, shape (N, N), of the loaded state."""
        import mujoco
        mujoco.mj_fullM(self.robot.model, self._data, self._mass)
        if self._dof_order is None:
            return self._mass.copy()
        return self._mass[self._dof_order]

    def _spring_force(self, joints: np.ndarray) -> np.ndarray:
        """``C^T K (q0 - C q)`` [N m], the springs' generalized force on every joint (N,)."""
        robot = self.robot
        stretch = robot.reference - robot.spring_matrix @ joints
        return robot.spring_matrix.T @ (robot.stiffness * stretch)

    def _samples(self, arrays, names):
        n = len(self.coordinates)
        values = [self._vectors(name, value, n) for name, value in zip(names, arrays,
                                                                       strict=True)]
        values = np.broadcast_arrays(*values)
        shape = values[0].shape[1:]
        return [v.reshape(n, -1) for v in values], shape

    def mass_matrix(self, q):
        """Mass matrix ``M(q)`` [kg m^2, kg m, kg], shape (..., n, n) (``A^T M A`` floating).

        A fixed-base state of floats (the control loop) takes ``mj_kinematics``, ``mj_comPos``,
        ``mj_crb`` and ``mj_fullM`` alone, and the last one's matrix is kept (the controller
        asks twice at one state).
        """
        if not self._floating and _floats(len(self.coordinates), q):
            return self._fixed_mass_matrix(tuple(q))
        (flat,), shape = self._samples([q], ['coordinates q'])
        n = len(self.coordinates)
        out = np.empty((flat.shape[1], n, n))
        for s in range(flat.shape[1]):
            joints, a = self._joint_map(flat[:, s])
            self._load(joints)
            out[s] = a.T @ self._full_mass() @ a
        return out.reshape(shape + (n, n))

    def _fixed_mass_matrix(self, q: tuple[float, ...]) -> np.ndarray:
        """:meth:`mass_matrix` of one fixed-base state of floats, shape (n, n) (a copy)."""
        import mujoco
        last_q, last = self._last_mass
        if q == last_q:
            return last.copy()
        robot, data, model = self.robot, self._data, self.robot.model
        data.qpos[robot.qpos] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_crb(model, data)
        mass = self._full_mass()
        self._last_mass = (q, mass)
        return mass.copy()

    def potential(self, q):
        """``V = sum_b m_b g z_b + sum_s k_s/2 (y_s - q0_s)^2`` [J], shape (...)."""
        import mujoco
        if not self._floating and _floats(len(self.coordinates), q):
            robot, data = self.robot, self._data
            data.qpos[robot.qpos] = q
            mujoco.mj_kinematics(robot.model, data)
            stretch = robot.spring_matrix @ np.array(q) - robot.reference
            return (robot.gravity * float(robot.model.body_mass @ data.xipos[:, 2])
                    + 0.5 * float(robot.stiffness @ (stretch * stretch)))
        (flat,), shape = self._samples([q], ['coordinates q'])
        robot = self.robot
        masses = robot.model.body_mass
        out = np.empty(flat.shape[1])
        for s in range(flat.shape[1]):
            joints = self._all_joints(flat[:, s])
            self._data.qpos[robot.qpos] = joints
            mujoco.mj_kinematics(robot.model, self._data)
            stretch = robot.spring_matrix @ joints - robot.reference
            out[s] = (robot.gravity * float(masses @ self._data.xipos[:, 2])
                      + 0.5 * float(robot.stiffness @ (stretch * stretch)))
        return out.reshape(shape) if shape else float(out[0])

    def acceleration(self, q, q_dot, tau=None):
        """``q_ddot``, shape (n, ...): ``M_r^-1 A^T (Q_springs - bias - M A_dot q_dot) + tau``.

        Parameters
        ----------
        q, q_dot : array_like
            Coordinates [rad or m] and rates, shape (n, ...).
        tau : array_like, optional
            Generalized forces along the coordinates [N m or N], shape (n, ...).
        """
        import mujoco
        if not self._floating and _floats(len(self.coordinates), q, q_dot, tau):
            return self._fixed_acceleration(q, q_dot, tau)
        n = len(self.coordinates)
        arrays = [q, q_dot] + ([] if tau is None else [tau])
        flats, shape = self._samples(arrays, ['coordinates q', 'rates q_dot',
                                              'generalized forces tau'][:len(arrays)])
        if not self._floating:
            out = self._fixed_accelerations(*flats)
            return out.reshape((n,) + shape) if shape else out[:, 0]
        out = np.empty((n, flats[0].shape[1]))
        for s in range(flats[0].shape[1]):
            qs, vs = flats[0][:, s], flats[1][:, s]
            joints, a = self._joint_map(qs)
            rates = a @ vs
            curvature = self._curvature(qs, vs) if self._floating else None
            self._load(joints, rates)
            mujoco.mj_fwdVelocity(self.robot.model, self._data)
            mass = self._full_mass()
            force = self._spring_force(joints) - self._data.qfrc_bias[self.robot.dof]
            if curvature is not None:
                force = force - mass @ curvature
            generalized = a.T @ force
            if tau is not None:
                generalized = generalized + flats[2][:, s]
            out[:, s] = np.linalg.solve(a.T @ mass @ a, generalized)
        return out.reshape((n,) + shape) if shape else out[:, 0]

    def _fixed_acceleration(self, q, q_dot, tau) -> np.ndarray:
        """:meth:`acceleration` of one fixed-base state of floats, shape (n,).

        The springs' and the given forces go in as ``qfrc_applied``, and ``mj_forward`` (no
        contact, limit or equality constraint) solves ``M q_ddot = qfrc_applied - bias``.
        """
        import mujoco
        robot, data = self.robot, self._data
        data.qpos[robot.qpos] = q
        data.qvel[robot.dof] = q_dot
        force = self._spring_force(np.array(q, dtype=float))
        data.qfrc_applied[robot.dof] = force if tau is None else force + tau
        mujoco.mj_forward(robot.model, data)
        return data.qacc[robot.dof]

    def _fixed_accelerations(self, q, q_dot, tau=None) -> np.ndarray:
        """:meth:`_fixed_acceleration` of samples as columns, shape (n, S): one MjData in turn."""
        import mujoco
        robot, data = self.robot, self._data
        c = robot.spring_matrix
        force = c.T @ (robot.stiffness[:, None] * (robot.reference[:, None] - c @ q))
        if tau is not None:
            force = force + tau
        out = np.empty_like(force)
        qpos, dof, model = robot.qpos, robot.dof, robot.model
        for s in range(force.shape[1]):
            data.qpos[qpos] = q[:, s]
            data.qvel[dof] = q_dot[:, s]
            data.qfrc_applied[dof] = force[:, s]
            mujoco.mj_forward(model, data)
            out[:, s] = data.qacc[dof]
        return out

    def _curvature(self, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """``A_dot q_dot`` (N,): the joints' acceleration at ``q_ddot = 0``, central difference.

        ``d/dt (A(q) q_dot) = (dA/dq . q_dot) q_dot`` = the directional derivative of
        ``A q_dot`` along ``q_dot``.
        """
        speed = float(np.max(np.abs(q_dot)))
        if speed == 0.0:
            return np.zeros(len(self.robot.joints))
        h = _CURVATURE_STEP * (1.0 + float(np.max(np.abs(q)))) / speed
        _, a_plus = self._joint_map(q + h * q_dot)
        _, a_minus = self._joint_map(q - h * q_dot)
        self._joint_map(q)   # leaves the cache at q
        return (a_plus - a_minus) @ q_dot / (2.0 * h)


def _floats(n: int, *vectors) -> bool:
    """Whether every vector (None aside) is a tuple or list of ``n`` finite plain floats."""
    for v in vectors:
        if v is None:
            continue
        if not isinstance(v, (tuple, list)) or len(v) != n:
            return False
        for x in v:
            if type(x) is not float or not math.isfinite(x):
                return False
    return True


def load_description(source, springs=None) -> DescriptionModel:
    """The model of a robot description (module docstring).

    Parameters
    ----------
    source : str or path
        A URDF (``.urdf``) or MJCF (``.xml``, ``.mjcf``) file, or the URDF/MJCF text itself.
    springs : str or path, optional
        A springs YAML file (or its text): springs, gravity and feet added to the
        description's.

    Raises
    ------
    DescriptionError
        If a file cannot be read or a text is malformed (one line naming the element).
    """
    text = _text(source, 'robot description')
    springs_text = '' if springs is None else _text(springs, 'springs file')
    return DescriptionModel(DescriptionParameters(text, springs_text))
