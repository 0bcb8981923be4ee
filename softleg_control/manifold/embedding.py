"""Eigenmanifold embeddings of any model: polynomial ``(X, Xdot)`` fitted by Galerkin (no ROS).

A mode of a :class:`~softleg_control.models.base.MechanicalModel` (its 1-based index in
ascending linear frequency, or a name the model declares) has a modal coordinate ``x_m``
(:meth:`MechanicalModel.mode`: the largest share of its linear shape, or the one asked for;
``theta`` for the leg's swing). On the mode's
Eigenmanifold every other coordinate ``q_k`` and its rate are functions of the modal state
(``docs/MODEL.md`` section 4)::

    q_k = X_k(x_m, x_m_dot)          q_k_dot = Xdot_k(x_m, x_m_dot)

with ``X_k`` a polynomial in ``u = x_m - x_m*`` (centred on the equilibrium ``q*``) and
``x_m_dot``: monomials ``u^i x_m_dot^j``. Time reversal (every model is conservative) makes
``X_k`` even in ``x_m_dot`` and ``Xdot_k`` odd. Where the model declares a reflection
``q - q* -> s (q - q*)`` that flips the modal coordinate (``s_m = -1``: the massless leg's
``theta -> -theta``), ``X_k - q_k*`` has the parity ``s_k`` in ``u`` and ``Xdot_k`` the opposite
one, and the engine keeps only those monomials (for the massless leg: ``X_r`` even in both
arguments, ``Xdot_r`` odd in both, the basis of the paper). Without a declared symmetry every
``i`` is kept: the link-mass leg's manifold is asymmetric.

- :func:`fit_embedding` fits the polynomials to the invariance conditions in the Galerkin sense
  and returns an :class:`Embedding`, evaluated by the controller at 1 kHz and saved to / loaded
  from YAML or JSON (``format: softleg-embedding``, ``version: 3``; version-1 and -2 files of
  the built-in robots still load).
- :func:`x_powers`, :func:`x_dot_powers` list the monomials.

The exact normal modes the polynomials are measured against are in
:mod:`softleg_control.manifold.normal_modes`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from softleg_control.errors import EmbeddingError, ParameterError, StateError
from softleg_control.models import model_class
from softleg_control.models.base import MechanicalModel

__all__ = [
    'EMBEDDING_FORMAT',
    'EMBEDDING_VERSION',
    'Embedding',
    'fit_embedding',
    'x_powers',
    'x_dot_powers',
]

EMBEDDING_FORMAT = 'softleg-embedding'
"""Value of the ``format`` key of a saved embedding."""

EMBEDDING_VERSION = 3
"""Version of the saved-embedding layout this module writes (it reads 1, 2 and 3)."""

_NEWTON_STEPS = 30
_NEWTON_TOL = 1e-10          # last Newton step on the scaled coefficients [units of q, q_dot]
_FD_STEP = 1e-7              # central-difference step [units of q, q_dot] of the Jacobian
_AMPLITUDE_BISECTIONS = 64   # smallest amplitude step: the domain's amplitude over this
_QUADRATURE_EXTRA = 8        # quadrature points per direction beyond the polynomial order
_SCALARS = (float, int, np.floating, np.integer)


# --------------------------------------------------------------------------- basis

def x_powers(order: int, parity: int | None = 0) -> tuple[tuple[int, int], ...]:
    """Monomials ``u^i x_m_dot^j`` of an ``X_k``: ``j`` even, ``i + j <= order``.

    ``parity`` 0 keeps even ``i``, 1 odd ``i`` plus the constant, None every ``i``. Ordered by
    total degree, then by falling ``i``; for order 4, parity 0:
    ``(0, 0), (2, 0), (0, 2), (4, 0), (2, 2), (0, 4)``.
    """
    return tuple((i, n - i) for n in range(order + 1) for i in range(n, -1, -1)
                 if (n - i) % 2 == 0
                 and (parity is None or i % 2 == parity or (i, n) == (0, 0)))


def x_dot_powers(order: int, parity: int | None = 1) -> tuple[tuple[int, int], ...]:
    """Monomials ``u^i x_m_dot^j`` of an ``Xdot_k``: ``j`` odd, ``i + j <= order``.

    ``parity`` as in :func:`x_powers` (without the constant); for order 4, parity 1:
    ``(1, 1), (3, 1), (1, 3)``.
    """
    return tuple((i, n - i) for n in range(order + 1) for i in range(n, -1, -1)
                 if (n - i) % 2 == 1 and (parity is None or i % 2 == parity))


def _parities(model: MechanicalModel, modal: int) -> dict[int, int | None]:
    """Parity in ``u`` of each ``X_k - q_k*``: from the declared reflection if it flips ``x_m``."""
    signs = model.symmetry
    others = [k for k in range(len(model.coordinates)) if k != modal]
    if signs is None or signs[modal] != -1:
        return dict.fromkeys(others)
    return {k: 0 if signs[k] == 1 else 1 for k in others}


def _horner_rows(powers, coefficients, offset: int) -> tuple[tuple[float, ...], ...]:
    """Coefficient table of ``sum c u^i w^((j - offset) / 2)`` for :func:`_horner`.

    Row ``i`` (outer, highest first) lists the coefficients for falling powers of ``w``;
    missing terms are 0.
    """
    top_i = max(i for i, _ in powers)
    top_j = max((j - offset) // 2 for _, j in powers)
    rows = [[0.0] * (top_j + 1) for _ in range(top_i + 1)]
    for (i, j), c in zip(powers, coefficients, strict=True):
        rows[i][(j - offset) // 2] = c
    return tuple(tuple(reversed(row)) for row in reversed(rows))


MATRIX_MIN = 8
"""From this many non-modal coordinates :meth:`Embedding.reference` evaluates a float input as
one product of the coefficients with the monomials (:func:`_monomial_matrix`), faster than a
Horner scheme per coordinate in Python (equal to rounding, not bit for bit: the built-in robots,
with fewer, keep the Horner scheme the compiled step repeats)."""


def _monomial_matrix(x_tables, x_dot_tables):
    """``(T, R, C)``: the Horner tables as one matrix on the monomials ``u^i w^j``.

    ``T`` (2 k, R C): rows the ``X`` then the ``Xdot / x_m_dot`` polynomials of the ``k``
    non-modal coordinates (in ``q`` order), columns ``u^i w^j`` at ``(R - 1 - i) C + (C - 1 -
    j)``, the falling powers ``i < R`` and ``j < C`` (:func:`_monomials`).
    """
    tables = list(x_tables) + list(x_dot_tables)
    rows = max(len(t) for t in tables)
    columns = max(len(row) for t in tables for row in t)
    matrix = np.zeros((len(tables), rows, columns))
    for k, table in enumerate(tables):
        for r, row in enumerate(table):   # pad the highest powers: their coefficients are 0
            matrix[k, rows - len(table) + r, columns - len(row):] = row
    return matrix.reshape(len(tables), -1), rows, columns


def _monomials(u: float, w: float, rows: int, columns: int) -> list[float]:
    """The columns of :func:`_monomial_matrix`: ``u^i w^j``, falling ``i < rows``, ``j < columns``.

    Powers by repeated products in floats (a few numpy calls cost more at these sizes).
    """
    u_powers, w_powers = [1.0], [1.0]
    for _ in range(rows - 1):
        u_powers.append(u_powers[-1] * u)
    for _ in range(columns - 1):
        w_powers.append(w_powers[-1] * w)
    w_powers.reverse()
    return [a * b for a in reversed(u_powers) for b in w_powers]


def _horner(rows, u, w):
    """``sum_i u^i sum_j c_ij w^j`` by nested Horner; floats or numpy arrays."""
    total = 0.0
    for row in rows:
        inner = 0.0
        for c in row:
            inner = inner * w + c
        total = total * u + inner
    return total


def _check_order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
        raise ParameterError(f'embedding order must be an even integer >= 2, got {order!r}')
    if order < 2 or order % 2:
        raise ParameterError(f'embedding order must be an even integer >= 2, got {order!r}')
    return int(order)


def _check_positive(name: str, value, error=ParameterError) -> float:
    if isinstance(value, bool) or not isinstance(value, _SCALARS):
        raise error(f'{name} must be a number, got {value!r}')
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise error(f'{name} must be finite and > 0, got {value!r}')
    return value


def _finite_number(name: str, value) -> float:
    if (isinstance(value, bool) or not isinstance(value, _SCALARS)
            or not math.isfinite(value)):
        raise EmbeddingError(f'{name} must be a finite number, got {value!r}')
    return float(value)


# --------------------------------------------------------------------------- embedding

@dataclass(frozen=True)
class Embedding:
    """Polynomial embedding ``(X, Xdot)`` of one mode's Eigenmanifold (module docstring).

    ``X_k = sum_n x_coefficients[k][n] u^i x_m_dot^j`` over ``x_powers[n] = (i, j)``, with
    ``u = x_m - modal_equilibrium``; ``Xdot_k`` likewise over ``x_dot_powers``. Units: ``u`` and
    ``x_m_dot`` those of the modal coordinate and its rate; a coefficient has the units of
    ``q_k`` (``q_k_dot``) over ``u^i x_m_dot^j``.

    Call it as ``X, X_dot = embedding(x_m, x_m_dot)`` for the non-modal coordinates (floats
    or arrays when there is one, as the leg's ``r, r_dot = embedding(theta, theta_dot)``;
    tuples in ``coordinates[1:]`` order otherwise), or :meth:`reference` for the full vectors.

    Attributes
    ----------
    model : str
        Name of the model (:func:`softleg_control.models.model_class`: built-in or plug-in).
    parameters : dataclass
        The model's parameters (``model.params``) the embedding was fitted for.
    mode : str or int
        The mode: its declared name, else its 1-based index in ascending linear frequency
        (:attr:`softleg_control.models.base.Mode.key`).
    coordinates : tuple of str
        The model's coordinates, the modal one first, the others in the model's order.
    modal_equilibrium : float
        ``x_m*``, the modal coordinate at the equilibrium.
    order : int
        Total polynomial degree, even, >= 2.
    amplitude : float
        Amplitude ``A`` of the fit domain, the ellipse ``u^2 + (x_m_dot / frequency)^2 <= A^2``
        (units of the modal coordinate).
    frequency : float
        Linear frequency [rad/s] of the mode, the ``x_m_dot`` axis of the domain.
    x_powers, x_dot_powers : tuple of (int, int)
        Monomials ``(i, j)`` shared by every coordinate (a coefficient outside a coordinate's
        basis is 0).
    x_coefficients, x_dot_coefficients : dict of str to tuple of float
        Coefficients per non-modal coordinate, in the order of the powers.
    residual : float
        RMS over the domain (area-weighted) of the invariance conditions,
        ``sqrt(mean(sum_k R_dyn_k^2 + (frequency R_kin_k)^2))`` (:func:`fit_embedding`).
    modal : int, optional
        Index of the modal coordinate in the model's ``q``; omitted, the coordinate of the
        named mode in the model class's ``modes`` (as version-2 files of the built-ins say).

    Raises
    ------
    EmbeddingError
        At construction, if a field is malformed (unknown model, wrong number of coefficients,
        non-finite values, powers of the wrong parity in ``x_m_dot``...).
    """

    model: str
    parameters: Any
    mode: str
    coordinates: tuple[str, ...]
    modal_equilibrium: float
    order: int
    amplitude: float
    frequency: float
    x_powers: tuple[tuple[int, int], ...]
    x_coefficients: Mapping[str, tuple[float, ...]]
    x_dot_powers: tuple[tuple[int, int], ...]
    x_dot_coefficients: Mapping[str, tuple[float, ...]]
    residual: float
    modal: int | None = None
    _tables: tuple = field(init=False, repr=False, compare=False)
    _matrix: tuple | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.model, str) and self.model):
            raise EmbeddingError(f'embedding model must be a model\'s name, got {self.model!r}')
        try:
            model_type = model_class(self.model)
        except ParameterError:
            # A model of no registry (a class of the caller's): it fits and saves; loading the
            # file needs it registered (from_dict).
            model_type = _Unregistered
        if model_type is not _Unregistered and not isinstance(self.parameters,
                                                              model_type.Parameters):
            raise EmbeddingError(f'embedding parameters must be {model_type.Parameters.__name__}'
                                 f', got {self.parameters!r}')
        named = isinstance(self.mode, str) and (self.mode in model_type.modes or (
            model_type is _Unregistered and bool(self.mode)))
        indexed = (isinstance(self.mode, (int, np.integer)) and not isinstance(self.mode, bool)
                   and self.mode >= 1)
        if not (named or indexed):
            raise EmbeddingError(f'embedding mode must be an index >= 1 or one of '
                                 f'{list(model_type.modes)}, got {self.mode!r}')
        coordinates = tuple(self.coordinates)
        if (len(coordinates) < 2 or len(set(coordinates)) != len(coordinates)
                or not all(isinstance(c, str) and c for c in coordinates)):
            raise EmbeddingError(f'embedding coordinates must be two or more distinct names, '
                                 f'got {list(coordinates)}')
        object.__setattr__(self, 'coordinates', coordinates)
        modal = self.modal
        # Coordinates the model class declares (the built-ins; a description's are its own).
        declared = getattr(model_type, 'coordinates', None)
        if modal is None:
            if not named or not isinstance(declared, tuple):
                raise EmbeddingError(f'embedding modal: the index of the modal coordinate '
                                     f'{coordinates[0]!r} in the model\'s coordinates is needed '
                                     f'for the {self.mode!r} mode of {self.model!r}')
            modal = model_type.modes[self.mode]
        if (isinstance(modal, bool) or not isinstance(modal, (int, np.integer))
                or not 0 <= modal < len(coordinates)):
            raise EmbeddingError(f'embedding modal must be an index in 0 .. '
                                 f'{len(coordinates) - 1}, got {modal!r}')
        if isinstance(declared, tuple) and len(declared) == len(coordinates):
            expected = (declared[modal],) + tuple(c for i, c in enumerate(declared) if i != modal)
            if coordinates != expected:
                raise EmbeddingError(f'embedding coordinates {list(coordinates)} must be '
                                     f'{list(expected)} (the modal one first)')
        object.__setattr__(self, 'modal', int(modal))
        object.__setattr__(self, 'mode', self.mode if named else int(self.mode))
        try:
            order = _check_order(self.order)
        except ParameterError as err:
            raise EmbeddingError(str(err)) from None
        object.__setattr__(self, 'order', order)
        for name in ('amplitude', 'frequency'):
            object.__setattr__(self, name,
                               _check_positive(f'embedding {name}', getattr(self, name),
                                               EmbeddingError))
        object.__setattr__(self, 'modal_equilibrium',
                           _finite_number('embedding modal_equilibrium', self.modal_equilibrium))
        residual = _finite_number('embedding residual', self.residual)
        if residual < 0.0:
            raise EmbeddingError(f'embedding residual must be >= 0, got {residual!r}')
        object.__setattr__(self, 'residual', residual)
        tables = []
        for name, offset in (('x', 0), ('x_dot', 1)):
            powers = self._powers(f'{name}_powers', offset)
            coefficients = self._coefficients(f'{name}_coefficients', len(powers))
            object.__setattr__(self, f'{name}_powers', powers)
            object.__setattr__(self, f'{name}_coefficients', coefficients)
            tables.append(tuple(_horner_rows(powers, coefficients[c], offset)
                                for c in self.coordinates[1:]))
        # coordinates[1:] is the model's order without the modal coordinate: per entry
        # (index in q, X rows, Xdot rows).
        indices = [i for i in range(len(coordinates)) if i != self.modal]
        object.__setattr__(self, '_tables', (self.modal, len(coordinates), tuple(
            zip(indices, *tables, strict=True))))
        object.__setattr__(self, '_matrix', _monomial_matrix(*tables)
                           if len(indices) >= MATRIX_MIN else None)

    def _powers(self, name: str, offset: int) -> tuple[tuple[int, int], ...]:
        listed = getattr(self, name)
        try:
            powers = tuple((int(i), int(j)) for i, j in listed)
        except (TypeError, ValueError):
            raise EmbeddingError(f'embedding {name} must be [i, j] pairs, got {listed!r}'
                                 ) from None
        for i, j in powers:
            if i < 0 or j < 0 or i + j > self.order or j % 2 != offset:
                raise EmbeddingError(
                    f'embedding {name}: monomial {[i, j]} is not allowed (i, j >= 0, '
                    f'i + j <= order {self.order}, j {"odd" if offset else "even"})')
        if not powers or len(set(powers)) != len(powers):
            raise EmbeddingError(f'embedding {name} must be distinct monomials, got {listed!r}')
        return powers

    def _coefficients(self, name: str, count: int) -> dict[str, tuple[float, ...]]:
        table = getattr(self, name)
        if not isinstance(table, Mapping) or set(table) != set(self.coordinates[1:]):
            raise EmbeddingError(f'embedding {name} must map each of '
                                 f'{list(self.coordinates[1:])} to coefficients, got {table!r}')
        out = {}
        for coordinate in self.coordinates[1:]:
            values = table[coordinate]
            try:
                values = tuple(values)
            except TypeError:
                raise EmbeddingError(f'embedding {name}[{coordinate!r}] must be a sequence, '
                                     f'got {values!r}') from None
            if len(values) != count:
                raise EmbeddingError(f'embedding {name}[{coordinate!r}]: {count} monomials '
                                     f'need {count} coefficients, got {len(values)}')
            out[coordinate] = tuple(_finite_number(f'embedding {name}[{coordinate!r}]', v)
                                    for v in values)
        return out

    # ------------------------------------------------------------------- evaluation

    def _inputs(self, x_m, x_m_dot):
        if isinstance(x_m, _SCALARS) and isinstance(x_m_dot, _SCALARS):
            x_m, x_m_dot = float(x_m), float(x_m_dot)
            if not (math.isfinite(x_m) and math.isfinite(x_m_dot)):
                raise StateError(
                    f'embedding input must be finite, got {self.coordinates[0]} = {x_m!r}, '
                    f'its rate {x_m_dot!r}')
            return x_m, x_m_dot
        x_m = np.asarray(x_m, dtype=float)
        x_m_dot = np.asarray(x_m_dot, dtype=float)
        if not (np.all(np.isfinite(x_m)) and np.all(np.isfinite(x_m_dot))):
            raise StateError(f'embedding input must be finite, got non-finite '
                             f'{self.coordinates[0]} or its rate')
        return np.broadcast_arrays(x_m, x_m_dot)

    def __call__(self, x_m, x_m_dot):
        """Non-modal coordinates and rates on the manifold at the modal state.

        Parameters
        ----------
        x_m : float or array
            Modal coordinate (units of ``coordinates[0]``).
        x_m_dot : float or array
            Its rate; broadcast with ``x_m``.

        Returns
        -------
        X, X_dot : float, ndarray or tuple
            With one non-modal coordinate its value and rate (floats for scalar input, a few
            microseconds; else arrays of the broadcast shape); with several, tuples of those in
            ``coordinates[1:]`` order.

        Raises
        ------
        StateError
            If an input is not finite.
        """
        X, X_dot = self.reference(x_m, x_m_dot)
        others = [i for i, _, _ in self._tables[2]]
        if len(others) == 1:
            return X[others[0]], X_dot[others[0]]
        return tuple(X[i] for i in others), tuple(X_dot[i] for i in others)

    def reference(self, x_m, x_m_dot):
        """Full reference ``(X, X_dot)`` in the model's coordinate order.

        The modal entries are ``x_m`` and ``x_m_dot`` themselves (the PD term leaves the modal
        coordinate free); the others as :meth:`__call__`. Tuples of ``n`` floats for scalar
        input, else arrays of shape ``(n, ...)``.

        Raises
        ------
        StateError
            If an input is not finite.
        """
        x_m, x_m_dot = self._inputs(x_m, x_m_dot)
        u = x_m - self.modal_equilibrium
        w = x_m_dot * x_m_dot
        modal, n, tables = self._tables
        if self._matrix is not None and isinstance(x_m, float):
            table, rows, columns = self._matrix
            values = (table @ _monomials(u, w, rows, columns)).tolist()
            k = n - 1
            X = values[:k]
            X_dot = [x_m_dot * v for v in values[k:]]
            X.insert(modal, x_m)   # the others are in q order
            X_dot.insert(modal, x_m_dot)
            return tuple(X), tuple(X_dot)
        X = [x_m] * n
        X_dot = [x_m_dot] * n
        for i, x_rows, xd_rows in tables:
            X[i] = _horner(x_rows, u, w)
            X_dot[i] = x_m_dot * _horner(xd_rows, u, w)
        if isinstance(x_m, float):
            return tuple(X), tuple(X_dot)
        return np.stack(X), np.stack(X_dot)

    def horner_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The tables :meth:`reference` evaluates, as arrays for the compiled control step.

        ``(indices, x_rows, x_dot_rows)``: the index in ``q`` of each non-modal coordinate
        (int64, shape (k,)) and its Horner tables, shapes (k, rows, columns), highest powers
        first (:func:`softleg_control.control.kernels.reference` evaluates them with the same
        operations as :meth:`reference`).
        """
        _, _, tables = self._tables
        indices = np.array([i for i, _, _ in tables], dtype=np.int64)
        x_rows = np.array([rows for _, rows, _ in tables], dtype=np.float64)
        x_dot_rows = np.array([rows for _, _, rows in tables], dtype=np.float64)
        return indices, x_rows, x_dot_rows

    # ------------------------------------------------------------------- files

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (lists, floats) for YAML/JSON; :meth:`from_dict` reads it back."""
        return {
            'format': EMBEDDING_FORMAT,
            'version': EMBEDDING_VERSION,
            'model': self.model,
            'parameters': asdict(self.parameters),
            'mode': self.mode,
            'modal': self.modal,
            'coordinates': list(self.coordinates),
            'modal_equilibrium': self.modal_equilibrium,
            'order': self.order,
            'amplitude': self.amplitude,
            'frequency': self.frequency,
            'residual': self.residual,
            'x_powers': [list(p) for p in self.x_powers],
            'x_coefficients': {c: list(v) for c, v in self.x_coefficients.items()},
            'x_dot_powers': [list(p) for p in self.x_dot_powers],
            'x_dot_coefficients': {c: list(v) for c, v in self.x_dot_coefficients.items()},
        }

    @classmethod
    def from_dict(cls, data: Any) -> Embedding:
        """Embedding from :meth:`to_dict` output, validated.

        Version 3, or a version-2 file of a built-in robot, or a version-1 leg file.

        Raises
        ------
        EmbeddingError
            If the format or version is unknown, a key is missing or unknown, or a value is
            malformed.
        """
        if not isinstance(data, dict):
            raise EmbeddingError(f'an embedding must be a mapping, got {type(data).__name__}')
        if data.get('format') != EMBEDDING_FORMAT:
            raise EmbeddingError(
                f'not a softleg embedding: format is {data.get("format")!r}, '
                f'expected {EMBEDDING_FORMAT!r}')
        version = data.get('version')
        if version not in _SAVED_KEYS:
            raise EmbeddingError(
                f'unknown embedding version {version!r}; this softleg reads versions '
                f'{sorted(_SAVED_KEYS)}')
        keys = set(_SAVED_KEYS[version])
        missing = sorted(keys - set(data))
        unknown = sorted(set(data) - keys)
        if missing or unknown:
            raise EmbeddingError(f'embedding keys: missing {missing}, unknown {unknown}')
        if version == 1:
            data = _from_version_1(data)
        try:
            model_type = model_class(data['model'])
        except ParameterError as err:
            raise EmbeddingError(f'embedding {err}') from None
        parameters = data['parameters']
        if not isinstance(parameters, dict):
            raise EmbeddingError(f'embedding parameters must be a mapping, got {parameters!r}')
        try:
            parameters = model_type.Parameters(**parameters)
        except (TypeError, ParameterError) as err:
            raise EmbeddingError(f'embedding parameters: {err}') from None
        return cls(model=data['model'], parameters=parameters, mode=data['mode'],
                   modal=data.get('modal'),
                   coordinates=tuple(data['coordinates']),
                   modal_equilibrium=data['modal_equilibrium'], order=data['order'],
                   amplitude=data['amplitude'], frequency=data['frequency'],
                   x_powers=data['x_powers'], x_coefficients=data['x_coefficients'],
                   x_dot_powers=data['x_dot_powers'],
                   x_dot_coefficients=data['x_dot_coefficients'], residual=data['residual'])

    def save(self, path) -> Path:
        """Write the embedding to ``path`` (``.yaml``/``.yml`` or ``.json``); returns the path.

        Parent directories are created.

        Raises
        ------
        EmbeddingError
            If the suffix is not one of those, or the file cannot be written.
        """
        path = Path(path)
        kind = _file_kind(path)
        data = self.to_dict()
        text = (json.dumps(data, indent=2) + '\n' if kind == 'json'
                else yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        except OSError as err:
            raise EmbeddingError(f'could not write embedding {str(path)!r}: {err}') from None
        return path

    @classmethod
    def load(cls, path) -> Embedding:
        """Read an embedding written by :meth:`save` (format chosen by the suffix).

        A file larger than :data:`EMBEDDING_FILE_LIMIT` is not read, and a term whose largest
        value over the fit domain exceeds :data:`TERM_LIMIT` is refused
        (:func:`_check_terms`): finite but absurd coefficients make every metric of a run
        meaningless, and a huge polynomial makes every control step slow.

        Raises
        ------
        EmbeddingError
            If the file cannot be read or parsed, is too large, or its content is not a valid,
            plausible embedding.
        """
        path = Path(path)
        kind = _file_kind(path)
        try:
            size = path.stat().st_size
            if size > EMBEDDING_FILE_LIMIT:
                raise EmbeddingError(f'{str(path)!r} is {size} bytes, more than an embedding '
                                     f'file holds ({EMBEDDING_FILE_LIMIT}); not read')
            text = path.read_bytes().decode('utf8')
            data = json.loads(text) if kind == 'json' else yaml.safe_load(text)
        except (OSError, UnicodeDecodeError, ValueError, yaml.YAMLError) as err:
            reason = ' '.join(str(err).split())   # one line: YAML errors span several
            raise EmbeddingError(f'could not read embedding {str(path)!r}: {reason}') from None
        try:
            return _check_terms(cls.from_dict(data))
        except EmbeddingError as err:
            raise EmbeddingError(f'{str(path)!r}: {err}') from None

    def fitted_for(self, model: MechanicalModel) -> bool:
        """Whether the embedding belongs to ``model`` (same kind, parameters, coordinates)."""
        names = tuple(model.coordinates)
        return (self.model == model.name and self.parameters == model.params
                and len(names) == len(self.coordinates)
                and names[self.modal] == self.coordinates[0]
                and tuple(c for c in names if c != self.coordinates[0]) == self.coordinates[1:])


class _Unregistered:
    """Stands for the class of a model no registry knows (:class:`Embedding` checks less)."""

    modes: dict[str, int] = {}


EMBEDDING_FILE_LIMIT = 2**20
"""Largest embedding file read [bytes]: a saved fit of order 12 is tens of kilobytes."""

TERM_LIMIT = 1e3
"""Largest value a term of a loaded embedding may take over its fit domain, in the units of
its coordinate (its rate for ``Xdot``): softleg's coordinates are metres and radians of order
one, so a term beyond this is no manifold of theirs."""


def _check_terms(embedding: Embedding) -> Embedding:
    """``embedding`` if every term is plausible over its fit domain (:data:`TERM_LIMIT`).

    A term ``c u^i x_m_dot^j`` reaches at most ``|c| A^i (frequency A)^j`` on the domain
    ``u^2 + (x_m_dot / frequency)^2 <= A^2``.

    Raises
    ------
    EmbeddingError
        Naming the coordinate, the monomial, its coefficient and the bound.
    """
    amplitude, rate = embedding.amplitude, embedding.frequency * embedding.amplitude
    for name, powers, table in (('X', embedding.x_powers, embedding.x_coefficients),
                                ('Xdot', embedding.x_dot_powers, embedding.x_dot_coefficients)):
        for coordinate, coefficients in table.items():
            for (i, j), c in zip(powers, coefficients, strict=True):
                with np.errstate(over='ignore'):
                    largest = abs(c) * np.float64(amplitude) ** i * np.float64(rate) ** j
                if not largest <= TERM_LIMIT:
                    raise EmbeddingError(
                        f'{name}[{coordinate}] coefficient of u^{i} x_m_dot^{j} is {c!r}: it '
                        f'reaches {float(largest):.3g} over the fit domain (amplitude '
                        f'{amplitude:g}), beyond {TERM_LIMIT:g}; not a plausible embedding')
    return embedding


_SAVED_KEYS = {
    1: ('format', 'version', 'order', 'amplitude', 'frequency', 'residual', 'leg', 'x_powers',
        'x_coefficients', 'x_dot_powers', 'x_dot_coefficients'),
    2: ('format', 'version', 'model', 'parameters', 'mode', 'coordinates', 'modal_equilibrium',
        'order', 'amplitude', 'frequency', 'residual', 'x_powers', 'x_coefficients',
        'x_dot_powers', 'x_dot_coefficients'),
    3: ('format', 'version', 'model', 'parameters', 'mode', 'modal', 'coordinates',
        'modal_equilibrium', 'order', 'amplitude', 'frequency', 'residual', 'x_powers',
        'x_coefficients', 'x_dot_powers', 'x_dot_coefficients'),
}


def _from_version_1(data: dict) -> dict:
    """A version-1 file (the massless leg's swing manifold, ``theta* = 0``) in version-2 form."""
    return {**{k: data[k] for k in ('order', 'amplitude', 'frequency', 'residual', 'x_powers',
                                    'x_dot_powers')},
            'model': 'leg', 'parameters': data['leg'], 'mode': 'swing',
            'coordinates': ['theta', 'r'], 'modal_equilibrium': 0.0,
            'x_coefficients': {'r': data['x_coefficients']},
            'x_dot_coefficients': {'r': data['x_dot_coefficients']}}


def _file_kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == '.json':
        return 'json'
    if suffix in ('.yaml', '.yml'):
        return 'yaml'
    raise EmbeddingError(
        f'embedding file {str(path)!r}: suffix must be .yaml, .yml or .json, got {suffix!r}')


# --------------------------------------------------------------------------- Galerkin fit

def _quarter_disk_quadrature(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes ``(u, v)`` and weights of the quarter unit disk ``u, v > 0``, ``u^2 + v^2 <= 1``.

    Polar product rule: Gauss-Legendre with ``n`` nodes in the radius (weights times ``rho``,
    exact for polynomials in ``rho`` up to degree ``2 n - 2``) times the ``n``-point midpoint
    rule in the angle on (0, pi/2). For integrands even in ``u`` and in ``v`` the latter is the
    ``4 n``-point periodic trapezoidal rule on the full circle, exact for trigonometric
    polynomials of degree < ``4 n``. Weights sum to the quarter-disk area pi/4.
    """
    x, wx = np.polynomial.legendre.leggauss(n)
    rho = 0.5 * (x + 1.0)
    w_rho = 0.5 * wx * rho
    angle = (np.arange(n) + 0.5) * (0.5 * math.pi / n)
    w_angle = np.full(n, 0.5 * math.pi / n)
    u = np.outer(rho, np.cos(angle)).ravel()
    v = np.outer(rho, np.sin(angle)).ravel()
    return u, v, np.outer(w_rho, w_angle).ravel()


def _quadrature(n: int, symmetric: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes and weights for the Galerkin integrals over the unit disk.

    Every integrand is even in ``v`` (time reversal), so the upper half disk carries the whole
    integral; with a declared reflection it is even in ``u`` too and the quarter disk does
    (:func:`_quarter_disk_quadrature`). Without one the quarter rule is mirrored to ``u < 0``.
    """
    u, v, w = _quarter_disk_quadrature(n)
    if symmetric:
        return u, v, w
    return np.concatenate([u, -u]), np.concatenate([v, v]), np.concatenate([w, w])


def _basis(powers, u, v, scale_u: float, scale_v: float):
    """Values and ``(x_m, x_m_dot)``-derivatives of ``u^i v^j`` at the nodes, (nodes, terms).

    ``u = (x_m - x_m*) / scale_u``, ``v = x_m_dot / scale_v``.
    """
    values = np.stack([u ** i * v ** j for i, j in powers], axis=1)
    d_u = np.stack([i * u ** max(i - 1, 0) * v ** j for i, j in powers], axis=1) / scale_u
    d_v = np.stack([j * u ** i * v ** max(j - 1, 0) for i, j in powers], axis=1) / scale_v
    return values, d_u, d_v


def fit_embedding(model: MechanicalModel, order: int = 4, amplitude: float = 0.5,
                  mode: int | str | None = None, modal_coordinate: str | None = None
                  ) -> Embedding:
    """Fit the polynomial embedding of a mode's Eigenmanifold in the Galerkin sense.

    Unknowns: the coefficients of every non-modal ``X_k`` and ``Xdot_k`` on their bases
    (module docstring). With ``a = q_ddot(q, q_dot)`` from the model's
    :meth:`~softleg_control.models.base.MechanicalModel.acceleration` (no torque) at
    ``q = (x_m, X)``, ``q_dot = (x_m_dot, Xdot)``, the invariance conditions
    (``docs/MODEL.md`` section 4) are, for each non-modal ``k``::

        R_kin_k = Xdot_k - dX_k/dx_m x_m_dot - dX_k/dx_m_dot a_m                  [q_k/s]
        R_dyn_k = a_k - dXdot_k/dx_m x_m_dot - dXdot_k/dx_m_dot a_m               [q_k/s^2]

    ``R_kin_k`` is projected on the ``Xdot_k`` basis and ``R_dyn_k`` on the ``X_k`` basis: as
    many equations as unknowns.

    Domain: the ellipse ``(x_m - x_m*)^2 + (x_m_dot / omega)^2 <= A^2`` with ``omega`` the
    mode's linear frequency, the phase portrait of a linear oscillation of amplitude ``A``; for
    the leg's swing the exact orbit of amplitude ``A`` touches it at the turning points and
    otherwise stays inside it (to within 0.02 % of ``A``; the swing softens).
    Inner products are area integrals over the ellipse by :func:`_quadrature` with
    ``order + 8`` nodes per direction (the integrands' symmetries folded in).

    Solution: Newton's method on the scaled coefficients (basis ``(u / A)^i
    (x_m_dot / (omega A))^j``), until the step is below 1e-10. The Jacobian is exact in the
    embedding and uses central differences (step 1e-7) of the model's accelerations in each
    non-modal ``q_k`` and ``q_k_dot``. Continuation in the order, orders 2, 4, ..., each seeded
    from the previous, the first from the linear mode (``X_k = q*_k + s_k u``,
    ``Xdot_k = s_k x_m_dot``, ``s_k = v_k / v_m`` of the shape ``v``); if that fails
    (Newton diverges or an iterate reaches a singular state), continuation in the amplitude as
    well, bisecting the amplitude step down to ``A / 64``.

    Parameters
    ----------
    model : MechanicalModel
        The model (e.g. :class:`~softleg_control.models.leg.LegModel`).
    order : int
        Total polynomial degree, even, >= 2.
    amplitude : float
        Amplitude ``A`` of the fit domain, > 0 (units of the modal coordinate).
    mode : int or str, optional
        The mode: its 1-based index in ascending linear frequency or a declared name (default
        the model's first declared name, the leg's ``swing``, else 1;
        :meth:`~softleg_control.models.base.MechanicalModel.mode`).
    modal_coordinate : str, optional
        Name of the modal coordinate; default the mode's own (largest share of its shape).

    Returns
    -------
    Embedding

    Raises
    ------
    ParameterError
        If ``order`` is odd, below 2 or not an integer, ``amplitude`` is not > 0, or the mode
        or the modal coordinate is unknown.
    EmbeddingError
        If the continuation cannot reach the amplitude (the domain is too large for this model:
        the polynomial reaches a singular state, or the manifold folds near an internal
        resonance); the message says how far it got.
    """
    order = _check_order(order)
    amplitude = _check_positive('embedding amplitude', amplitude)
    chosen = model.mode(mode, modal_coordinate)
    modal, omega = chosen.modal, chosen.frequency
    q_star = model.equilibrium()
    parities = _parities(model, modal)
    problem = _Galerkin(model, modal, q_star, omega, parities)
    # Continuation: in the order (each stage seeded by the previous one's polynomials on the
    # shared monomials, the first by the linear mode X_k = q*_k + s_k u, Xdot_k = s_k x_m_dot
    # with s_k = v_k / v_m the shape's slope), and, when a domain is too large to reach that
    # way, in the amplitude (bisecting the step, down to A / 64).
    slope = chosen.shape / chosen.shape[modal]
    seed = {k: {(0, 0): float(q_star[k]), (1, 0): float(slope[k]), (0, 1): float(slope[k])}
            for k in parities}
    seed_order, reached, step = 0, 0.0, amplitude
    while reached < amplitude:
        target = min(amplitude, reached + step)
        try:
            trial = seed
            for stage in range(min(seed_order + 2, order), order + 1, 2):
                trial, rms = problem.solve(stage, target, trial)
        except (EmbeddingError, StateError, np.linalg.LinAlgError) as err:
            step *= 0.5
            if step < amplitude / _AMPLITUDE_BISECTIONS:
                unit = model.units[modal]
                raise EmbeddingError(
                    f'cannot fit an order-{order} embedding of {chosen.label} over amplitude '
                    f'{amplitude!r} {unit} (reached {reached:.4g} {unit}): at {target:.4g} '
                    f'{unit} {err}') from None
            continue
        seed, seed_order, reached = trial, order, target
    names = model.coordinates
    # One list of monomials for every coordinate: the union of their bases.
    bases = [problem.powers(order, k) for k in parities]
    x_union = tuple(p for p in x_powers(order, None) if any(p in b[0] for b in bases))
    xd_union = tuple(p for p in x_dot_powers(order, None) if any(p in b[1] for b in bases))
    return Embedding(
        model=model.name, parameters=model.params, mode=chosen.key,
        coordinates=(names[modal],) + tuple(names[k] for k in parities),
        modal_equilibrium=float(q_star[modal]), order=order, amplitude=amplitude,
        frequency=omega, x_powers=x_union,
        x_coefficients={names[k]: tuple(seed[k].get(p, 0.0) for p in x_union)
                        for k in parities},
        x_dot_powers=xd_union,
        x_dot_coefficients={names[k]: tuple(seed[k].get(p, 0.0) for p in xd_union)
                            for k in parities},
        residual=rms, modal=modal)


class _Galerkin:
    """The Galerkin equations of one model and mode, solved by Newton (:func:`fit_embedding`).

    Parameters
    ----------
    model : MechanicalModel
        The model.
    modal : int
        Index of the modal coordinate.
    q_star : ndarray
        The equilibrium, shape (n,).
    omega : float
        Linear frequency of the mode [rad/s].
    parities : dict of int to (int or None)
        Non-modal coordinate index -> parity of its ``X`` in ``u`` (None: no symmetry).
    """

    def __init__(self, model, modal, q_star, omega, parities) -> None:
        self.model = model
        self.modal = modal
        self.q_star = q_star
        self.omega = omega
        self.parities = parities
        self.others = list(parities)
        n_other = len(self.others)
        # Rows of perturbations: none, then +-h on each q_k, then +-h on each q_k_dot.
        count = 1 + 4 * n_other
        self.q_offsets = np.zeros((n_other, count, 1))
        self.v_offsets = np.zeros((n_other, count, 1))
        for j in range(n_other):
            self.q_offsets[j, 1 + 4 * j] = _FD_STEP
            self.q_offsets[j, 2 + 4 * j] = -_FD_STEP
            self.v_offsets[j, 3 + 4 * j] = _FD_STEP
            self.v_offsets[j, 4 + 4 * j] = -_FD_STEP

    def powers(self, order: int, k: int):
        parity = self.parities[k]
        return x_powers(order, parity), x_dot_powers(order, None if parity is None
                                                     else 1 - parity)

    def solve(self, order: int, amplitude: float, seed: dict) -> tuple[dict, float]:
        """Newton's method on the Galerkin equations of one order and domain.

        Parameters
        ----------
        order : int
            Polynomial order of this stage.
        amplitude : float
            Domain amplitude ``A`` (units of the modal coordinate).
        seed : dict
            Per non-modal coordinate index, starting coefficients by monomial ``(i, j)``
            (units of :class:`Embedding`); absent monomials start at 0. ``X`` and ``Xdot``
            monomials never coincide (``j`` even vs odd), so one dict holds both.

        Returns
        -------
        solution : dict
            Coefficients per coordinate index, by monomial.
        residual : float
            :attr:`Embedding.residual` of the solution.

        Raises
        ------
        EmbeddingError
            If Newton's method does not converge.
        StateError
            If an iterate reaches a singular state.
        """
        model, modal, omega = self.model, self.modal, self.omega
        symmetric = None not in self.parities.values()
        scale_u, scale_v = amplitude, omega * amplitude
        u, v, weights = _quadrature(order + _QUADRATURE_EXTRA, symmetric)
        x_m = self.q_star[modal] + scale_u * u
        x_m_dot = scale_v * v
        blocks = []      # per coordinate: (powers, X basis (3), Xdot basis (3), weighted)
        for k in self.others:
            powers_x, powers_xd = self.powers(order, k)
            phi = _basis(powers_x, u, v, scale_u, scale_v)
            psi = _basis(powers_xd, u, v, scale_u, scale_v)
            blocks.append((powers_x + powers_xd, len(powers_x), phi, psi,
                           (phi[0] * weights[:, None]).T, (psi[0] * weights[:, None]).T))
        sizes = [len(b[0]) for b in blocks]
        starts = np.concatenate([[0], np.cumsum(sizes)])
        n = len(model.coordinates)
        q_base = np.empty((n, 1, u.size))
        v_base = np.empty((n, 1, u.size))
        q_base[modal], v_base[modal] = x_m, x_m_dot

        def galerkin(coefficients):
            refs = []
            for j, (_, n_x, phi, psi, _, _) in enumerate(blocks):
                c = coefficients[starts[j]:starts[j + 1]]
                c_x, c_xd = c[:n_x], c[n_x:]
                refs.append((phi[0] @ c_x, phi[1] @ c_x, phi[2] @ c_x,
                             psi[0] @ c_xd, psi[1] @ c_xd, psi[2] @ c_xd))
            q = np.broadcast_to(q_base, (n, 1 + 4 * len(blocks), u.size)).copy()
            q_dot = np.broadcast_to(v_base, q.shape).copy()
            for j, k in enumerate(self.others):
                q[k] = refs[j][0] + self.q_offsets[j]
                q_dot[k] = refs[j][3] + self.v_offsets[j]
            acc = np.asarray(model.acceleration(tuple(q), tuple(q_dot)), dtype=float)
            a = acc[:, 0]
            alpha = a[modal]
            # d a / d q_l and d a / d q_l_dot for each non-modal l: shape (n, n_other, nodes).
            d_q = (acc[:, 1::4] - acc[:, 2::4]) / (2.0 * _FD_STEP)
            d_v = (acc[:, 3::4] - acc[:, 4::4]) / (2.0 * _FD_STEP)
            residual = np.empty(starts[-1])
            jacobian = np.zeros((starts[-1], starts[-1]))
            kin, dyn = [], []
            for j, k in enumerate(self.others):
                x, x_u, x_v, xd, xd_u, xd_v = refs[j]
                r_kin = xd - x_u * x_m_dot - x_v * alpha
                r_dyn = a[k] - xd_u * x_m_dot - xd_v * alpha
                kin.append(r_kin)
                dyn.append(r_dyn)
                _, n_x, phi, psi, phi_w, psi_w = blocks[j]
                # Equations in the order of the unknowns' count: psi^T R_kin (one per Xdot
                # monomial), then phi^T R_dyn (one per X monomial).
                eq_kin = slice(starts[j], starts[j] + psi[0].shape[1])
                eq_dyn = slice(starts[j] + psi[0].shape[1], starts[j + 1])
                residual[eq_kin] = psi_w @ r_kin
                residual[eq_dyn] = phi_w @ r_dyn
                for i, other in enumerate(self.others):
                    _, n_xl, phi_l, psi_l, _, _ = blocks[i]
                    cols_x = slice(starts[i], starts[i] + n_xl)
                    cols_xd = slice(starts[i] + n_xl, starts[i + 1])
                    kin_x = -(x_v * d_q[modal, i])[:, None] * phi_l[0]
                    kin_xd = -(x_v * d_v[modal, i])[:, None] * psi_l[0]
                    dyn_x = (d_q[k, i] - xd_v * d_q[modal, i])[:, None] * phi_l[0]
                    dyn_xd = (d_v[k, i] - xd_v * d_v[modal, i])[:, None] * psi_l[0]
                    if other == k:
                        kin_x = kin_x - x_m_dot[:, None] * phi[1] - alpha[:, None] * phi[2]
                        kin_xd = kin_xd + psi[0]
                        dyn_xd = dyn_xd - x_m_dot[:, None] * psi[1] - alpha[:, None] * psi[2]
                    jacobian[eq_kin, cols_x] = psi_w @ kin_x
                    jacobian[eq_kin, cols_xd] = psi_w @ kin_xd
                    jacobian[eq_dyn, cols_x] = phi_w @ dyn_x
                    jacobian[eq_dyn, cols_xd] = phi_w @ dyn_xd
            return residual, jacobian, kin, dyn

        scales = np.concatenate([[scale_u ** i * scale_v ** p for i, p in b[0]] for b in blocks])
        coefficients = np.concatenate([[seed[k].get(p, 0.0) for p in b[0]]
                                       for k, b in zip(self.others, blocks, strict=True)])
        coefficients = coefficients * scales
        for _ in range(_NEWTON_STEPS):
            residual, jacobian, _, _ = galerkin(coefficients)
            step = np.linalg.solve(jacobian, -residual)
            coefficients += step
            if np.max(np.abs(step)) <= _NEWTON_TOL:
                break
        else:
            raise EmbeddingError(
                f'the order-{order} Galerkin equations did not converge in {_NEWTON_STEPS} '
                f'Newton steps (last step {np.max(np.abs(step)):.3g})')
        _, _, kin, dyn = galerkin(coefficients)
        square = sum(r_dyn ** 2 + (omega * r_kin) ** 2 for r_kin, r_dyn in zip(kin, dyn,
                                                                             strict=True))
        rms = math.sqrt(float(weights @ square) / float(weights.sum()))
        values = coefficients / scales
        solution = {k: dict(zip(b[0], values[starts[j]:starts[j + 1]].tolist(), strict=True))
                    for j, (k, b) in enumerate(zip(self.others, blocks, strict=True))}
        return solution, rms
