"""A serial arm's rigid-body dynamics from its URDF, through Pinocchio.

:class:`UrdfArm` offers the textbook API of :class:`planar_arm_sim.arm.model.ArmModel` for any
serial arm of revolute and continuous joints (fixed joints are merged into their links):

    M(q) q'' + C(q, q') q' + G(q) = D U

on numpy arrays of size ``n``, in the coordinates ``q = T theta`` chosen at construction:

- ``theta`` are the URDF's joint angles (radians, joint order, the ``joint_states`` order);
- ``T`` is a constant invertible ``n x n`` matrix, identity by default (``q = theta``);
  :func:`link_angles_map` gives the paper's absolute link angles of a planar arm;
- ``U`` are always the joint motor torques of the URDF's joints (N m, joint order), whatever
  ``T`` is; ``D = T^-T`` maps them to generalized forces on ``q`` (the paper's eq. 101d for the
  two-link arm). A law that computes ``U = D^-1 (...)`` drives this plant as it drives ArmModel.

Every quantity transforms with the constant ``T`` (the kinetic and potential energy are the
same in both coordinates): ``M_q = T^-T M_theta T^-1``, ``C_q = T^-T C_theta T^-1``,
``G_q = T^-T G_theta``, ``dG_q/dq = T^-T (dG_theta/dtheta) T^-1``, ``q'' = T theta''``.
Pinocchio is imported when the first arm is built, so the paper's two-link path never loads it.
One instance keeps one ``pinocchio.Data``: use it from one thread at a time.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any
import xml.etree.ElementTree as ET

import numpy as np

from planar_arm_sim.errors import exact, ModelError
from planar_arm_sim.limits import DEFAULT_EFFORT_LIMIT, EFFORT_LIMIT_RANGE, \
    MAX_COORDINATE_CONDITION

# URDF joint types the model takes: the moving ones have one rotational degree of freedom.
MOVING_TYPES = ('revolute', 'continuous')
ACCEPTED_TYPES = MOVING_TYPES + ('fixed',)


def link_angles_map(n: int) -> np.ndarray:
    """Return ``T`` with ``q = T theta``: absolute link angles from relative joint angles.

    ``q_i = theta_1 + ... + theta_i`` (lower-triangular ones). This is the paper's convention
    for a planar arm whose joint axes are all parallel; for n = 2 it is ``JOINT_TO_LINK``.
    """
    return np.tril(np.ones((n, n)))


def _pinocchio() -> Any:
    try:
        import pinocchio
    except ImportError as err:
        raise ModelError('a URDF arm needs Pinocchio (the Python package pin, the rosdep key '
                         f'pinocchio), which is not installed: {err}') from None
    return pinocchio


def _read_source(source: str | os.PathLike) -> tuple[str, str]:
    """Return (URDF XML, a label for messages): ``source`` is XML text or a file path."""
    if isinstance(source, str) and source.lstrip().startswith('<'):
        return source, 'robot_description'
    if not isinstance(source, (str, os.PathLike)):
        raise ModelError(f'a URDF arm is built from a file path or URDF XML text; got '
                         f'{type(source).__name__}')
    path = Path(source)
    try:
        return path.read_text(encoding='utf-8'), str(path)
    except (OSError, UnicodeDecodeError) as err:
        raise ModelError(f'cannot read the URDF file {path}: {err}') from None


def _check_joints(xml: str, label: str) -> None:
    """Parse the URDF and refuse what the model does not take, naming the joint and its type."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as err:
        raise ModelError(f'{label} is not well-formed XML: {err}') from None
    if root.tag != 'robot':
        raise ModelError(f'{label} is not a URDF: its root element is <{root.tag}>, not <robot>')
    # Only the robot's own <joint>s: a <ros2_control> or <transmission> block has joints too.
    for joint in root.findall('joint'):
        name, kind = joint.get('name'), joint.get('type')
        if kind not in ACCEPTED_TYPES:
            raise ModelError(f'{label}: joint {name!r} is of type {kind!r}; a URDF arm takes '
                             f'{", ".join(ACCEPTED_TYPES)} joints only')
        if joint.find('mimic') is not None:
            raise ModelError(f'{label}: joint {name!r} mimics another joint; a URDF arm takes '
                             'independent joints only')


class UrdfArm:
    """A serial arm of revolute and continuous joints from a URDF, with ArmModel's API.

    ``source`` is a URDF file path or the URDF XML text (``robot_description``); ``coordinates``
    the constant invertible ``T`` of ``q = T theta`` (default identity: joint coordinates).
    Arrays in, arrays out, all of size ``n`` (or ``n x n``), in the coordinates ``q``; ``u`` is
    the joint torques. ``joint_names``, ``effort_limit`` (N m) and ``velocity_limit`` (rad/s)
    are the URDF's, per joint and in joint order: they bound ``U`` and ``theta'``, not ``q'``.
    A joint without a ``<limit>`` has an infinite one.
    """

    def __init__(self, source: str | os.PathLike,
                 coordinates: np.ndarray | None = None) -> None:
        pin = _pinocchio()
        xml, label = _read_source(source)
        _check_joints(xml, label)
        try:
            model = pin.buildModelFromXML(xml)
        except (ValueError, RuntimeError) as err:
            detail = ' '.join(str(err).split())
            raise ModelError(f'{label}: Pinocchio cannot build a model from it: {detail}') \
                from None
        self._pin = pin
        self._model = model
        self._data = model.createData()
        self.name: str = model.name
        # what the model is built from: equal digests, equal dynamics (a cache key)
        self.source_digest: str = hashlib.sha256(xml.encode('utf-8')).hexdigest()
        names = list(model.names)[1:]  # 0 is the universe
        if not names:
            raise ModelError(f'{label}: the URDF has no revolute or continuous joint')
        self._check_serial(model, names, label)
        self.joint_names: tuple[str, ...] = tuple(names)
        self.n: int = len(names)
        joints = [model.joints[i] for i in range(1, model.njoints)]
        # continuous joints store (cos, sin) in Pinocchio's configuration (nq = 2, nv = 1)
        self._angle_slots = np.array([j.idx_q for j in joints if j.nq == 1], dtype=int)
        self._angle_joints = np.array([k for k, j in enumerate(joints) if j.nq == 1], dtype=int)
        self._circle_slots = np.array([j.idx_q for j in joints if j.nq == 2], dtype=int)
        self._circle_joints = np.array([k for k, j in enumerate(joints) if j.nq == 2], dtype=int)
        self._x = pin.neutral(model)
        # per joint (nv order is joint order here); an absent <limit> reads as inf
        self.effort_limit: np.ndarray = np.array(model.effortLimit, dtype=float)
        self.velocity_limit: np.ndarray = np.array(model.velocityLimit, dtype=float)
        self._set_coordinates(coordinates, label)
        self._tip_frame = self._deepest_frame(model)

    @property
    def pinocchio_model(self) -> Any:
        """The ``pinocchio.Model`` of the URDF (joint angles theta; read it, do not change it)."""
        return self._model

    # --- construction ------------------------------------------------------------------------

    @staticmethod
    def _check_serial(model: Any, names: list[str], label: str) -> None:
        """Refuse a tree: every moving joint but the first hangs from the one before it."""
        parents = list(model.parents)
        for parent in range(model.njoints):
            children = [names[j - 1] for j in range(1, model.njoints) if parents[j] == parent]
            if len(children) > 1:
                where = 'the root' if parent == 0 else f'joint {names[parent - 1]!r}'
                raise ModelError(
                    f'{label} is not a serial chain: joints {", ".join(map(repr, children))} '
                    f'all move from {where}; a URDF arm takes one chain of joints')

    @staticmethod
    def _deepest_frame(model: Any) -> int:
        """Return the frame of the link with the most frames above it: the chain's tip.

        The first of a tie, so a sensor frame beside the tool does not win.
        """
        def depth(i: int) -> int:
            d = 0
            while i != 0:  # frame 0 is the universe, its own parent
                i, d = model.frames[i].parentFrame, d + 1
            return d
        bodies = [i for i, f in enumerate(model.frames) if str(f.type).endswith('BODY')]
        return max(bodies, key=lambda i: (depth(i), -i))

    def _set_coordinates(self, coordinates: np.ndarray | None, label: str) -> None:
        n = self.n
        if coordinates is None:
            t = np.eye(n)
        else:
            t = np.array(coordinates, dtype=float)
            if t.shape != (n, n):
                raise ModelError(f'coordinates must be a {n} x {n} matrix (q = T theta) for the '
                                 f'{n} joints of {label}; got shape {t.shape}')
            if not np.all(np.isfinite(t)):
                raise ModelError(f'coordinates must be finite; got {t.tolist()}')
            cond = float(np.linalg.cond(t))
            if not cond <= MAX_COORDINATE_CONDITION:
                raise ModelError(
                    f'coordinates must be invertible: condition number {exact(cond)} > '
                    f'{exact(MAX_COORDINATE_CONDITION)} for {t.tolist()}')
        self.identity_coordinates: bool = bool(np.array_equal(t, np.eye(n)))
        self.joint_to_coordinates: np.ndarray = t  # T: q = T theta
        self.coordinates_to_joint: np.ndarray = np.linalg.solve(t, np.eye(n))  # T^-1
        # D = T^-T: joint torques -> generalized forces on q
        self.input_matrix: np.ndarray = self.coordinates_to_joint.T.copy()
        # the same dynamics without the argument checks (UrdfDynamics)
        self.unchecked: UrdfDynamics = UrdfDynamics(self)

    # --- coordinates -------------------------------------------------------------------------

    def checked(self, value: Any, label: str) -> np.ndarray:
        """Return ``value`` as n finite floats (a float array); ModelError naming ``label``."""
        try:
            v = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ModelError(f'{label} must be {self.n} numbers; got {value!r}') from None
        if v.shape != (self.n,):
            raise ModelError(f'{label} must be {self.n} numbers (the joints of {self.name}); '
                             f'got shape {v.shape}')
        if not np.isfinite(v).all():
            raise ModelError(f'{label} must be finite; got {v.tolist()}')
        return v

    def to_joint(self, q: Any, label: str = 'q') -> np.ndarray:
        """Map coordinates (angles, rates or accelerations) to joint ones: theta = T^-1 q."""
        return self.unchecked.to_joint(self.checked(q, label))

    def from_joint(self, theta: Any, label: str = 'theta') -> np.ndarray:
        """Map joint angles, rates or accelerations to the coordinates: q = T theta."""
        v = self.checked(theta, label)
        return v if self.identity_coordinates else self.joint_to_coordinates @ v

    # --- dynamics ----------------------------------------------------------------------------

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """M(q), symmetric positive definite (Pinocchio's CRBA)."""
        return self.unchecked.inertia(self.checked(q, 'q'))

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, q'): C q' is the centrifugal/Coriolis vector and M' - 2C is skew-symmetric."""
        return self.unchecked.coriolis(self.checked(q, 'q'), self.checked(dq, 'dq'))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) = dV/dq, the generalized gravity forces on q."""
        return self.unchecked.gravity(self.checked(q, 'q'))

    def gravity_jacobian(self, q: np.ndarray) -> np.ndarray:
        """dG/dq (Property 3's Lipschitz constant is the max of its spectral norm)."""
        return self.unchecked.gravity_jacobian(self.checked(q, 'q'))

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """U, the joint torques that give q'' at (q, q') (Pinocchio's RNEA)."""
        return self.unchecked.inverse_dynamics(self.checked(q, 'q'), self.checked(dq, 'dq'),
                                               self.checked(ddq, 'ddq'))

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return q'' from M q'' = D U - C q' - G, U the joint torques (Pinocchio's ABA)."""
        return self.unchecked.forward_dynamics(self.checked(q, 'q'), self.checked(dq, 'dq'),
                                               self.checked(u, 'u'))

    def energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Return the kinetic plus potential energy in J (potential 0: every CoM at z = 0)."""
        return self.unchecked.energy(self.checked(q, 'q'), self.checked(dq, 'dq'))

    def tip_position(self, q: np.ndarray) -> tuple[float, float, float]:
        """Return the tip's (x, y, z) in the base frame, m.

        The tip is the origin of the link deepest in the chain (a fixed tool or tip frame
        included).
        """
        pin = self._pin
        pin.forwardKinematics(self._model, self._data,
                              self.unchecked._configuration(self.checked(q, 'q')))
        placement = pin.updateFramePlacement(self._model, self._data, self._tip_frame)
        return tuple(float(v) for v in placement.translation)

    def effort_saturation(self) -> np.ndarray:
        """Return |U_i| <= limit_i of the plant, N m per joint: the URDF's ``<limit effort>``.

        A joint without one (or with effort 0, which URDF readers take as "not given") gets
        ``DEFAULT_EFFORT_LIMIT``; none exceeds the plant's range.
        """
        given = np.isfinite(self.effort_limit) & (self.effort_limit > 0)
        limits = np.where(given, self.effort_limit, DEFAULT_EFFORT_LIMIT)
        return np.minimum(limits, EFFORT_LIMIT_RANGE[1])


class UrdfDynamics:
    """:class:`UrdfArm`'s dynamics without the argument checks, for loops that check once.

    The same methods and results as the arm's, for callers that have checked their arrays
    already (the integrator checks the initial state and every step's, the n-joint laws their
    (q, q')): each argument must be a float array of the arm's n finite numbers, and nothing
    is checked again (a NaN comes out as NaN). It shares the arm's ``pinocchio.Data``. In the
    default coordinates (T = I) of an arm of revolute joints, the arrays go to Pinocchio as
    they are: no transform, no configuration vector to fill.
    """

    def __init__(self, arm: UrdfArm) -> None:
        pin, model, data = arm._pin, arm._model, arm._data
        self._model, self._data = model, data
        self._crba, self._coriolis, self._gravity = (
            pin.crba, pin.computeCoriolisMatrix, pin.computeGeneralizedGravity)
        self._gravity_derivatives = pin.computeGeneralizedGravityDerivatives
        self._rnea, self._aba, self._energy = pin.rnea, pin.aba, pin.computeMechanicalEnergy
        self._identity = arm.identity_coordinates
        self._t, self._t_inv = arm.joint_to_coordinates, arm.coordinates_to_joint
        self._d = arm.input_matrix
        n = arm.n
        self._angle_slots, self._angle_joints = arm._angle_slots, arm._angle_joints
        self._circle_slots, self._circle_joints = arm._circle_slots, arm._circle_joints
        self._x = arm._x
        # revolute joints in order: Pinocchio's configuration vector is theta itself
        self._theta_is_configuration = (model.nq == n and np.array_equal(
            self._angle_slots, np.arange(n)) and np.array_equal(self._angle_joints, np.arange(n)))
        self._lower = np.tril_indices(n, -1)

    def to_joint(self, q: np.ndarray) -> np.ndarray:
        """Return theta = T^-1 q (q itself when T = I)."""
        return q if self._identity else self._t_inv @ q

    def _configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration vector for coordinates q."""
        theta = q if self._identity else self._t_inv @ q
        if self._theta_is_configuration:
            return theta
        x = self._x
        x[self._angle_slots] = theta[self._angle_joints]
        angles = theta[self._circle_joints]
        x[self._circle_slots] = np.cos(angles)
        x[self._circle_slots + 1] = np.sin(angles)
        return x

    def _congruent(self, a: np.ndarray) -> np.ndarray:
        """T^-T A T^-1: a joint-space matrix (inertia, Coriolis, gravity Jacobian) on q."""
        if self._identity:
            return a
        t_inv = self._t_inv
        return t_inv.T @ a @ t_inv

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """Return M(q) (Pinocchio's CRBA)."""
        m = np.array(self._crba(self._model, self._data, self._configuration(q)))
        # crba's documented result is the upper triangle: mirror it into the lower one
        m[self._lower] = m.T[self._lower]
        return self._congruent(m)

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Return C(q, q')."""
        c = self._coriolis(self._model, self._data, self._configuration(q), self.to_joint(dq))
        return self._congruent(np.array(c))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Return G(q) = dV/dq."""
        g = np.array(self._gravity(self._model, self._data, self._configuration(q)))
        return g if self._identity else self._d @ g

    def gravity_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Return dG/dq."""
        j = self._gravity_derivatives(self._model, self._data, self._configuration(q))
        return self._congruent(np.array(j))

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Return U, the joint torques giving q'' at (q, q') (RNEA): D^-1 (M q'' + C q' + G)."""
        return np.array(self._rnea(self._model, self._data, self._configuration(q),
                                   self.to_joint(dq), self.to_joint(ddq)))

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Return q'' under the joint torques u (ABA)."""
        ddtheta = np.array(self._aba(self._model, self._data, self._configuration(q),
                                     self.to_joint(dq), u))
        return ddtheta if self._identity else self._t @ ddtheta

    def energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Return the kinetic plus potential energy, J."""
        return float(self._energy(self._model, self._data, self._configuration(q),
                                  self.to_joint(dq)))
