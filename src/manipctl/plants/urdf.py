"""Serial revolute arms from a URDF, through Pinocchio: the builder of the serial-chain kind.

``load(path, locked)`` parses the URDF with Pinocchio, locks the named joints (the Panda's
fingers) with ``pin.buildReducedModel`` so that they and every fixed joint are merged into
their parent bodies, and checks that what is left is a serial chain of revolute joints.
``pack`` turns that Pinocchio model into the parameter vector of
``plants.kernels.chain`` (the kind's kernels; layout documented there). ``models(config,
gravity, kind=...)`` returns the (actual, nominal) pair: the nominal arm is the URDF as
published; the actual arm has link masses and rotational inertias scaled by factors drawn
from a seeded generator and a payload at the end effector. The draw is recorded in
``PlantModel.metadata``. ``ARM`` is the scenario model "urdf" (table [plant.urdf]) of
``plants.kinds.ARMS``; the kind number comes in from the list (``kind``).

Imports ``config``, ``errors``, ``extras`` (Pinocchio, example-robot-data), ``io``,
``plants.model`` and the chain kernels' layout; used by ``plants.kinds`` (the list),
``plants.mujoco_plant``, ``figures_arm``, ``verification`` and tests.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import require as rule
from ..errors import ModelError
from ..extras import MissingExtra, require
from .kernels import chain as kchain
from .model import Arm, PlantModel

#: robots of example-robot-data: URDF (relative to its ``robots`` folder), locked joints
ROBOTS = {
    "panda": ("panda_description/urdf/panda.urdf",
              ("panda_finger_joint1", "panda_finger_joint2")),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", ()),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", ()),
}

_REVOLUTE = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
             "JointModelRZ": (0.0, 0.0, 1.0), "JointModelRevoluteUnaligned": None}


def robots_directory() -> Path:
    """example-robot-data's ``robots`` folder, found from the installed distribution."""
    candidates = []
    try:
        from importlib import metadata

        dist = metadata.distribution("example-robot-data")
        for f in dist.files or ():
            parts = Path(str(f)).parts
            if "example-robot-data" in parts and "robots" in parts:
                i = parts.index("robots")
                candidates.append(Path(str(dist.locate_file(Path(*parts[:i + 1])))))
                break
    except Exception:  # noqa: BLE001 -- fall back on the prefixes below
        pass
    for prefix in (sys.prefix, *sys.path):
        candidates.append(Path(prefix) / "cmeel.prefix" / "share" / "example-robot-data"
                          / "robots")
        candidates.append(Path(prefix) / "share" / "example-robot-data" / "robots")
    for c in candidates:
        if c.is_dir():
            return c
    raise MissingExtra("arms", "example-robot-data")


def robot_urdf(robot: str) -> tuple[Path, tuple[str, ...]]:
    """Path and default locked joints of a named example-robot-data arm."""
    if robot not in ROBOTS:
        raise ModelError(f"robot '{robot}': unknown; known: {', '.join(sorted(ROBOTS))}")
    rel, locked = ROBOTS[robot]
    return robots_directory() / rel, locked


@contextlib.contextmanager
def _quiet_stderr():
    """urdfdom prints its parse errors on the C stderr; the caller reports them instead."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            sys.stderr.flush()
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def read_urdf(path: str | Path) -> ET.ElementTree:
    """The URDF's XML with its inertials checked (``check_inertials``), or a one-line
    ModelError naming the file."""
    from ..io import read_input

    path = Path(path)
    where = f"URDF '{path}'"
    data = read_input(path, where, "a URDF file", ModelError)
    try:
        tree = ET.ElementTree(ET.fromstring(data))  # the XML declares its own encoding
    except ET.ParseError as err:
        raise ModelError(f"{where}: not valid XML ({err})") from None
    if tree.getroot().tag != "robot":
        raise ModelError(f"{where}: the root element is <{tree.getroot().tag}>, "
                         "not <robot>")
    check_inertials(tree, where)
    return tree


def _number(element, attribute: str, where: str) -> float:
    text = element.get(attribute, "0")
    try:
        value = float(text)
    except ValueError:
        raise ModelError(f"{where} {attribute}: {text!r} is not a number") from None
    if not np.isfinite(value):
        raise ModelError(f"{where} {attribute}: must be finite (got {text})")
    return value


def check_inertials(tree: ET.ElementTree, where: str) -> None:
    """Every link's <inertial> is a physical body: a finite mass >= 0 and a rotational
    inertia that is positive semi-definite with principal moments obeying the triangle
    inequality (I1 + I2 >= I3: no body has more), zero for a link without mass. Else a
    one-line ModelError naming the file and the link."""
    for link in tree.getroot().iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        here = f"{where}: link '{link.get('name')}'"
        mass_element = inertial.find("mass")
        mass = 0.0 if mass_element is None else _number(mass_element, "value", f"{here} mass")
        if mass < 0:
            raise ModelError(f"{here}: mass must be >= 0 (got {mass:g} kg)")
        element = inertial.find("inertia")
        if element is None:
            continue
        i = {k: _number(element, k, f"{here} inertia") for k in
             ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                           [i["ixz"], i["iyz"], i["izz"]]])
        moments = np.linalg.eigvalsh(tensor)                 # ascending
        tol = 1e-9 * max(float(np.abs(tensor).max()), 1e-300)
        if moments[0] < -tol:
            raise ModelError(f"{here}: the inertia is not positive semi-definite (principal "
                             f"moments {', '.join(f'{m:.4g}' for m in moments)} kg m^2)")
        if moments[0] + moments[1] < moments[2] - tol:
            raise ModelError(f"{here}: the inertia breaks the triangle inequality (principal "
                             f"moments {', '.join(f'{m:.4g}' for m in moments)} kg m^2: "
                             "I1 + I2 < I3)")
        if mass == 0 and np.abs(tensor).max() > 0:
            raise ModelError(f"{here}: a link without mass has no rotational inertia (mass "
                             f"0, inertia up to {np.abs(tensor).max():.4g} kg m^2)")


@functools.lru_cache(maxsize=32)
def load(path: str, locked: tuple[str, ...] = ()):
    """The Pinocchio model of a serial revolute arm, with ``locked`` joints fixed at 0."""
    pin = require("arms", "pinocchio")
    tree = read_urdf(path)
    joints = {j.get("name"): j.get("type") for j in tree.getroot().iter("joint")}
    for name in locked:
        if name not in joints:
            raise ModelError(f"URDF '{path}': locked joint '{name}' does not exist")
    try:
        with _quiet_stderr():
            full = pin.buildModelFromUrdf(str(path))
    except Exception as err:  # noqa: BLE001 -- pinocchio raises ValueError/RuntimeError
        raise ModelError(f"URDF '{path}': Pinocchio cannot build it "
                         f"({str(err).splitlines()[0] if str(err) else type(err).__name__})"
                         ) from None
    ids = [full.getJointId(name) for name in locked]
    model = pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full
    n = model.njoints - 1
    if n < 1:
        raise ModelError(f"URDF '{path}': no movable joint")
    for i in range(1, model.njoints):
        name = model.names[i]
        kind = model.joints[i].shortname()
        if kind not in _REVOLUTE:
            what = joints.get(name) or kind
            raise ModelError(
                f"URDF '{path}': joint '{name}' is {what} ({kind}); the chain plant handles "
                "revolute joints only (lock it with plant.urdf.locked_joints)")
        if model.parents[i] != i - 1:
            raise ModelError(
                f"URDF '{path}': not a serial chain: joint '{name}' hangs from "
                f"'{model.names[model.parents[i]]}', not from '{model.names[i - 1]}'")
    # H(q) must be invertible: a joint that moves neither mass nor inertia about its axis
    # (at q = 0; crba counts the armature) leaves the arm without dynamics
    diag = np.diag(pin.crba(model, model.createData(), pin.neutral(model)))
    if not diag.min() > 0:
        name = model.names[int(np.argmin(diag)) + 1]
        raise ModelError(f"URDF '{path}': joint '{name}' moves no mass or inertia about its "
                         "axis (the arm's mass matrix is singular)")
    if n > kchain.MAX_JOINTS:
        raise ModelError(f"URDF '{path}': {n} joints; the chain plant handles at most "
                         f"{kchain.MAX_JOINTS}")
    return model


def joint_axis(model, i: int) -> np.ndarray:
    """Unit axis of revolute joint ``i`` (1-based, Pinocchio numbering) in its own frame."""
    joint = model.joints[i]
    fixed = _REVOLUTE[joint.shortname()]
    if fixed is not None:
        return np.array(fixed)
    data = joint.createData()
    joint.calc(data, np.zeros(joint.nq))
    s = np.asarray(data.S).ravel()        # Pinocchio motions are (linear, angular)
    return s[3:6] / np.linalg.norm(s[3:6])


def pack(model, gravity: np.ndarray, mass: np.ndarray | None = None,
         com: np.ndarray | None = None, inertia: np.ndarray | None = None) -> np.ndarray:
    """Parameter vector of ``plants.kernels.chain`` for a Pinocchio chain model; ``mass``, ``com``
    (n x 3) and ``inertia`` (n x 3 x 3, about the COM) replace the model's body values."""
    n = model.njoints - 1
    pf = np.zeros(kchain.params_size(n))
    pf[kchain.GRAVITY:kchain.GRAVITY + 3] = gravity
    for i in range(n):
        b = kchain.HEADER + i * kchain.JOINT_WIDTH
        placement = model.jointPlacements[i + 1]
        body = model.inertias[i + 1]
        pf[b + kchain.P_ROT:b + kchain.P_ROT + 9] = np.asarray(placement.rotation).ravel()
        pf[b + kchain.P_POS:b + kchain.P_POS + 3] = placement.translation
        pf[b + kchain.P_AXIS:b + kchain.P_AXIS + 3] = joint_axis(model, i + 1)
        pf[b + kchain.P_MASS] = body.mass if mass is None else mass[i]
        pf[b + kchain.P_COM:b + kchain.P_COM + 3] = body.lever if com is None else com[i]
        pf[b + kchain.P_INERTIA:b + kchain.P_INERTIA + 9] = np.asarray(
            body.inertia if inertia is None else inertia[i]).ravel()
        pf[b + kchain.P_ARMATURE] = model.armature[model.joints[i + 1].idx_v]
    return pf


def body_parameters(model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mass (n,), com (n, 3), inertia about the COM (n, 3, 3)) of the chain's bodies."""
    n = model.njoints - 1
    mass = np.array([model.inertias[i].mass for i in range(1, n + 1)])
    com = np.array([np.asarray(model.inertias[i].lever) for i in range(1, n + 1)])
    inertia = np.array([np.asarray(model.inertias[i].inertia) for i in range(1, n + 1)])
    return mass, com, inertia


def add_payload(mass, com, inertia, payload_mass, offset, radius):
    """Merge a solid sphere (point mass if radius = 0) at ``offset`` (last joint frame)
    into the last body: combined mass, centre of mass and inertia (parallel axes)."""
    mass, com, inertia = mass.copy(), com.copy(), inertia.copy()
    if payload_mass <= 0.0:
        return mass, com, inertia
    m1, c1, i1 = float(mass[-1]), com[-1].copy(), inertia[-1].copy()
    m2, c2 = payload_mass, np.asarray(offset, float)
    i2 = np.eye(3) * 0.4 * m2 * radius * radius      # (an extreme radius: inf, not an error)
    m = m1 + m2
    c = (m1 * c1 + m2 * c2) / m

    def shift(mi, ci):
        d = ci - c
        return mi * (d @ d * np.eye(3) - np.outer(d, d))

    mass[-1], com[-1] = m, c
    inertia[-1] = i1 + shift(m1, c1) + i2 + shift(m2, c2)
    return mass, com, inertia


def _limits(model):
    lo = np.asarray(model.lowerPositionLimit, float)
    hi = np.asarray(model.upperPositionLimit, float)
    return (np.column_stack([lo, hi]), np.asarray(model.velocityLimit, float).copy(),
            np.asarray(model.effortLimit, float).copy())


def _plant(name, model, pf, description, metadata, kind) -> PlantModel:
    n = model.njoints - 1
    position, velocity, effort = _limits(model)
    return PlantModel(
        name=name, header=np.array([kind, n]),
        params=pf, workspace_shape=kchain.workspace_shape(n),
        joint_names=tuple(model.names[1:]), position_limits=position,
        velocity_limits=velocity, effort_limits=effort, description=description,
        metadata=metadata)


@dataclass(frozen=True)
class UrdfConfig:
    """[plant.urdf]: a serial revolute arm from a URDF and how the actual arm differs.

    ``robot`` names an example-robot-data arm (panda, ur5, ur3, ur10), or ``path`` gives a
    URDF file. ``locked_joints`` are fixed at 0 and merged (default: the Panda's fingers).
    The nominal arm is the URDF; the actual arm's link i has mass m_i s_i and rotational
    inertia I_i s_i r_i with s_i ~ U(mass_scale), r_i ~ U(inertia_scale) drawn from ``seed``,
    plus a payload (a solid sphere of ``payload_radius``, m) of ``payload_mass`` (kg) at
    ``payload_offset`` (m) in the last joint frame.
    """

    robot: str | None = None
    path: str | None = None
    locked_joints: tuple[str, ...] | None = None
    payload_mass: float = 0.0
    payload_offset: tuple[float, ...] = (0.0, 0.0, 0.0)
    payload_radius: float = 0.0
    mass_scale: tuple[float, ...] = (1.0, 1.0)
    inertia_scale: tuple[float, ...] = (1.0, 1.0)
    seed: int = 0

    def __post_init__(self):
        rule((self.robot is None) != (self.path is None), "robot",
             "give exactly one of robot and path")
        rule(self.robot is None or self.robot in ROBOTS, "robot",
             f"unknown arm; example-robot-data arms: {', '.join(ROBOTS)}", self.robot)
        locked = self.locked_joints or ()
        twice = sorted({j for j in locked if locked.count(j) > 1})
        rule(not twice, "locked_joints", f"{', '.join(twice)} given twice", locked)
        rule(self.payload_mass >= 0, "payload_mass", "must be >= 0", self.payload_mass)
        rule(self.payload_radius >= 0, "payload_radius", "must be >= 0",
                self.payload_radius)
        rule(len(self.payload_offset) == 3, "payload_offset", "expected 3 values (m)",
                self.payload_offset)
        for name in ("mass_scale", "inertia_scale"):
            lo_hi = getattr(self, name)
            rule(len(lo_hi) == 2 and 0 < lo_hi[0] <= lo_hi[1], name,
                    "expected [low, high] with 0 < low <= high", lo_hi)
        rule(self.seed >= 0, "seed", "must be >= 0", self.seed)


def resolve(config) -> tuple[str, tuple[str, ...], str]:
    """(URDF path, locked joints, label) of a ``UrdfConfig``."""
    if config.robot is not None:
        path, locked = robot_urdf(config.robot)
        label = config.robot
    else:
        path, locked = Path(config.path), ()
        label = path.stem
    if config.locked_joints is not None:
        locked = tuple(config.locked_joints)
    return str(path), locked, label


@functools.lru_cache(maxsize=32)
def models(config, gravity: float = 9.81, *, kind: int) -> tuple[PlantModel, PlantModel]:
    """(actual, nominal) for a ``UrdfConfig``: the seeded draw of the actual arm; ``kind``
    is the number of the serial-chain kind (``plants.kinds.code("serial-chain")``)."""
    path, locked, label = resolve(config)
    model = load(path, locked)
    n = model.njoints - 1
    g = np.array([0.0, 0.0, -gravity])
    mass, com, inertia = body_parameters(model)
    rng = np.random.default_rng(config.seed)
    mass_scale = rng.uniform(*config.mass_scale, size=n)
    inertia_scale = rng.uniform(*config.inertia_scale, size=n)
    a_mass = mass * mass_scale
    a_inertia = inertia * (mass_scale * inertia_scale)[:, None, None]
    a_mass, a_com, a_inertia = add_payload(a_mass, com, a_inertia, config.payload_mass,
                                           config.payload_offset, config.payload_radius)
    draw = {
        "seed": config.seed,
        "mass_scale_range": list(config.mass_scale),
        "inertia_scale_range": list(config.inertia_scale),
        "mass_scale": mass_scale.tolist(),
        "inertia_scale": inertia_scale.tolist(),
        "payload_mass": config.payload_mass,
        "payload_offset": list(config.payload_offset),
        "payload_radius": config.payload_radius,
    }
    common = {"urdf": path, "robot": label, "locked_joints": list(locked),
              "joint_names": list(model.names[1:]), "gravity": gravity}
    nominal = _plant(f"{label}-nominal", model, pack(model, g),
                     f"{label}: the URDF as published (the controller's model)",
                     {**common, "role": "nominal", "link_mass": mass.tolist()}, kind)
    actual = _plant(f"{label}-actual", model, pack(model, g, a_mass, a_com, a_inertia),
                    f"{label}: scaled link masses/inertias and an end-effector payload",
                    {**common, "role": "actual", "link_mass": a_mass.tolist(),
                     "uncertainty": draw}, kind)
    return actual, nominal


def build(plant, kind: int) -> tuple[PlantModel, PlantModel]:
    """(actual, nominal) arms of a [plant] section whose [plant.urdf] table is ``plant.arm``
    (a ``UrdfConfig``), with ``kind`` in their headers."""
    return models(plant.arm, plant.gravity, kind=kind)


def pinocchio_model(plant: PlantModel):
    """The Pinocchio model of a URDF ``PlantModel``, with the plant's own (possibly
    perturbed) bodies: the reference that the compiled chain dynamics are checked against."""
    pin = require("arms", "pinocchio")
    meta = plant.metadata
    model = load(meta["urdf"], tuple(meta["locked_joints"])).copy()
    pf = np.asarray(plant.params)
    for i in range(plant.dof):
        b = kchain.HEADER + i * kchain.JOINT_WIDTH
        model.inertias[i + 1] = pin.Inertia(
            pf[b + kchain.P_MASS], pf[b + kchain.P_COM:b + kchain.P_COM + 3].copy(),
            pf[b + kchain.P_INERTIA:b + kchain.P_INERTIA + 9].reshape(3, 3).copy())
        model.armature[model.joints[i + 1].idx_v] = pf[b + kchain.P_ARMATURE]
    model.gravity.linear = pf[kchain.GRAVITY:kchain.GRAVITY + 3].copy()
    return model


#: [plant.urdf]: the scenario model "urdf" (its kind: the serial chain)
ARM = Arm("urdf", UrdfConfig, build, kchain.KIND, mujoco=True)
