"""Reading a robot description: URDF/MJCF text and springs YAML -> the compiled robot.

The formats are those of :mod:`softleg_control.models.description`; :func:`compile_robot`
parses them, compiles the rigid bodies with MuJoCo and returns the frozen :class:`Robot` the
model computes with (cached per description). Every malformed input raises
:class:`~softleg_control.errors.DescriptionError` in one line naming the element.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from softleg_control.errors import DescriptionError

if TYPE_CHECKING:
    import mujoco

__all__ = ['NAMESPACE', 'MASS_BOUND', 'INERTIA_BOUND', 'DEFAULT_GRAVITY', 'JOINT_UNITS',
           'BASE_JOINT_TYPES', 'Spring', 'Joint', 'DescriptionParameters', 'Robot',
           'compile_robot', 'mujoco_source', 'read_text']

NAMESPACE = 'https://softleg.dev/description'
"""XML namespace of the softleg extension elements in a URDF (prefix ``softleg``)."""

MASS_BOUND = 1e-12
"""Smallest mass of a moving body [kg] (MuJoCo's ``boundmass``): massless links weigh this."""

INERTIA_BOUND = 1e-12
"""Smallest principal inertia of a moving body [kg m^2] (MuJoCo's ``boundinertia``)."""

DEFAULT_GRAVITY = 9.81
"""Gravity [m/s^2] along -z when the description gives none."""

JOINT_UNITS = {'revolute': 'rad', 'continuous': 'rad', 'prismatic': 'm'}
"""Unit of each non-fixed joint type's position."""

BASE_JOINT_TYPES = ('floating', 'planar')
"""URDF joint types read as a base: chains of prismatic and revolute joints (package docstring)."""

_ROTATIONS = {0: 'roll', 1: 'pitch', 2: 'yaw'}
"""Name of the rotation about each axis of a base joint's frame (x, y, z)."""

_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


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
    if kind not in JOINT_UNITS:
        raise DescriptionError(f'{label}: type must be one of '
                               f'{sorted(JOINT_UNITS) + ["fixed", *BASE_JOINT_TYPES]}, got '
                               f'{kind!r}')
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


def _base_steps(element: ET.Element, label: str) -> list[tuple[str, str, tuple[float, ...]]]:
    """``(suffix, type, axis)`` of the chain a floating or planar joint stands for, root first.

    Floating: ``x``, ``y``, ``z`` prismatic along the joint frame's axes, then ``yaw`` about
    ``z``, ``pitch`` about the turned ``y``, ``roll`` about the turned ``x`` (``R = Rz(yaw)
    Ry(pitch) Rx(roll)``). Planar, axis ``n`` along one of the frame's axes (either sign): the
    two other axes prismatic in ``x, y, z`` order, then the rotation about ``n`` itself.
    """
    if element.get('type') == 'floating':
        return [('x', 'prismatic', _AXES[0]), ('y', 'prismatic', _AXES[1]),
                ('z', 'prismatic', _AXES[2]), ('yaw', 'continuous', _AXES[2]),
                ('pitch', 'revolute', _AXES[1]), ('roll', 'continuous', _AXES[0])]
    axis_element = element.find('axis')
    text = '1 0 0' if axis_element is None else axis_element.get('xyz', '1 0 0')
    try:
        axis = [float(v) for v in text.split()]
    except ValueError:
        axis = []
    nonzero = [i for i, v in enumerate(axis) if v != 0.0]
    if len(axis) != 3 or len(nonzero) != 1 or not math.isfinite(axis[nonzero[0]]):
        raise DescriptionError(f'{label} <axis>: a planar joint\'s axis must lie along x, y or '
                               f'z of its frame, got {text!r}')
    normal = nonzero[0]
    sign = math.copysign(1.0, axis[normal])
    steps = [('xyz'[i], 'prismatic', _AXES[i]) for i in range(3) if i != normal]
    return steps + [(_ROTATIONS[normal], 'continuous',
                     tuple(sign * v for v in _AXES[normal]))]


def _expand_base_joint(root: ET.Element, element: ET.Element) -> list[Joint]:
    """Replace a floating or planar joint by its chain (:func:`_base_steps`) in ``root``.

    The chain's joints are named ``<joint>_<suffix>``, its inner links ``<joint>_<suffix>_link``
    (massless); the first joint takes the original origin, the last one the original child.
    Returns the chain's joints in coordinate order (``x, y, z, roll, pitch, yaw``, those there
    are); the floating pitch is bounded by ``+-pi/2`` (its Euler angles' singularity).
    """
    name = element.get('name')
    if not name:
        raise DescriptionError('URDF <joint> without a name')
    label = f'joint {name!r}'
    parent, child = element.find('parent'), element.find('child')
    if parent is None or child is None or not parent.get('link') or not child.get('link'):
        raise DescriptionError(f'{label}: needs <parent link> and <child link>')
    steps = _base_steps(element, label)
    taken = {e.get('name') for e in root.iter() if e.tag in ('link', 'joint')}
    index = list(root).index(element)
    root.remove(element)
    upper = parent.get('link')
    joints = {}
    for i, (suffix, kind, axis) in enumerate(steps):
        joint_name = f'{name}_{suffix}'
        last = i == len(steps) - 1
        link = child.get('link') if last else f'{joint_name}_link'
        for new in (joint_name,) if last else (joint_name, link):
            if new in taken:
                raise DescriptionError(f'{label}: its {element.get("type")} coordinates need '
                                       f'the name {new!r}, which the description uses')
        joint = ET.Element('joint', name=joint_name, type=kind)
        ET.SubElement(joint, 'parent', link=upper)
        ET.SubElement(joint, 'child', link=link)
        origin = element.find('origin') if i == 0 else None
        joint.append(ET.Element('origin', xyz='0 0 0', rpy='0 0 0') if origin is None
                     else origin)
        ET.SubElement(joint, 'axis', xyz=' '.join(repr(v) for v in axis))
        bounds = {}
        if kind == 'revolute':
            bounds = {'lower': -0.5 * math.pi, 'upper': 0.5 * math.pi}
            ET.SubElement(joint, 'limit', lower=repr(bounds['lower']),
                          upper=repr(bounds['upper']), effort='0', velocity='0')
        root.insert(index, joint)
        index += 1
        if not last:
            root.insert(index, ET.Element('link', name=link))
            index += 1
        upper = link
        joints[suffix] = Joint(joint_name, kind, **bounds)
    order = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
    return [joints[s] for s in order if s in joints]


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
    joints = []
    for element in root.findall('joint'):
        if element.get('type') in BASE_JOINT_TYPES:
            joints += _expand_base_joint(root, element)
        elif (joint := _urdf_joint(element)) is not None:
            joints.append(joint)
    joints = tuple(joints)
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


def read_text(source, what: str) -> str:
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
class Robot:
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
def compile_robot(params: DescriptionParameters) -> Robot:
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
    robot = Robot(model, joints, springs, gravity, matrix, reference, stiffness, qpos, dof,
                   base, legs, tuple(feet_ids), targets, rest)
    _check_rank(robot)
    return robot


def mujoco_source(params: DescriptionParameters) -> str:
    """The text MuJoCo compiles of a description (a simulator builds its plant from it).

    The URDF with the loader's compiler options (and without the softleg and Gazebo
    elements), or the MJCF as it is.

    Raises
    ------
    DescriptionError
        If the description is not XML.
    """
    try:
        root = ET.fromstring(params.description)
    except ET.ParseError as err:
        raise DescriptionError(f'robot description is not XML: {err}') from None
    return _parse_urdf(root).mujoco_xml if root.tag == 'robot' else params.description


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
    if legs.size == 0:
        raise DescriptionError(f'feet {[model.body(f).name for f in feet]} leave no leg joint: '
                               'every joint is on the path to every foot')
    return base, legs


def _check_rank(robot: Robot) -> None:
    """Fixed base: the spring angles must determine the joints (``C`` of full column rank)."""
    n = robot.base.size
    if robot.legs.size:
        return   # floating base: the spring angles over-determine the base (least squares)
    if np.linalg.matrix_rank(robot.spring_matrix) < n:
        raise DescriptionError(
            f'the springs {[s.name for s in robot.springs]} do not determine the joints '
            f'{[j.name for j in robot.joints]} (spring matrix of rank '
            f'{np.linalg.matrix_rank(robot.spring_matrix)} < {n})')
