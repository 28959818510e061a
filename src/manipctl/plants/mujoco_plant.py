"""MuJoCo as an independent plant for URDF arms.

``build(plant)`` compiles a MuJoCo model from the same URDF that a ``PlantModel`` of kind
SERIAL_CHAIN was read from: visuals and collision geometry are stripped (no meshes are
needed), the locked joints are turned into fixed joints and MuJoCo fuses every fixed child
into its parent body (``fusestatic``), inertias are taken from the URDF as written
(``inertiafromgeom="false"``, ``balanceinertia="false"``), and damping, friction, joint
limits and contacts are switched off so that MuJoCo integrates the same rigid-body
equation (1) as the chain kernel (the cross-check). For an actual (perturbed) arm, the
bodies' mass, centre of mass and inertia are then overwritten with the plant's own (the
uncertainty draw).

``build(plant, native=True)`` is MuJoCo as the arm's own simulator (``plant.engine =
"mujoco"``): the same bodies and gravity, but the model as MuJoCo compiles the URDF, with
its own integrator and timestep (the URDF's ``<mujoco><option .../></mujoco>`` when it has
one, else MuJoCo's defaults: semi-implicit Euler, 2 ms), the URDF's joint damping and
friction, MuJoCo's armature, and the joint limits as constraints. No contact geometry:
the collision meshes are stripped, so the arm never touches itself or anything else.

``MujocoArm.acceleration(q, v, tau)`` is q'' from ``mj_forward`` with ``qfrc_applied = tau``.

Imports ``errors``, ``extras`` (MuJoCo), ``plants.urdf``, ``plants.kinds`` (the kind of a
model) and the chain kernels' layout; used by ``simulation.mujoco`` (MuJoCo as the simulator) and
``verification.crosscheck``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from ..extras import require
from .kernels import chain as kchain
from .kinds import name_of
from .urdf import read_urdf


def mujoco_urdf(path: str, locked=(), keep_options: bool = False) -> str:
    """The URDF text MuJoCo compiles: no visual/collision elements, locked joints fixed;
    with ``keep_options`` the URDF's own ``<mujoco>`` settings (``<option>`` ...) but its
    compiler settings, which are ours."""
    tree = read_urdf(path)
    root = tree.getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    for joint in root.iter("joint"):
        if joint.get("name") in locked:
            joint.set("type", "fixed")
            for tag in ("axis", "limit", "dynamics", "mimic", "calibration",
                        "safety_controller"):
                for el in joint.findall(tag):
                    joint.remove(el)
    kept = []
    for el in root.findall("mujoco"):
        if keep_options:
            kept += [child for child in el if child.tag != "compiler"]
        root.remove(el)
    ext = ET.SubElement(root, "mujoco")
    ext.extend(kept)
    ET.SubElement(ext, "compiler", {
        "angle": "radian", "discardvisual": "true", "fusestatic": "true",
        "balanceinertia": "false", "inertiafromgeom": "false", "strippath": "true"})
    return ET.tostring(root, encoding="unicode")


@dataclass
class MujocoArm:
    model: object           # mujoco.MjModel
    data: object            # mujoco.MjData
    qpos: np.ndarray         # qpos address of the chain's joint i
    dof: np.ndarray          # dof address of the chain's joint i

    def acceleration(self, q, v, tau) -> np.ndarray:
        """q'' of the MuJoCo arm at (q, q') under the joint torques tau."""
        import mujoco

        d = self.data
        d.qpos[self.qpos] = q
        d.qvel[self.dof] = v
        d.qfrc_applied[self.dof] = tau
        mujoco.mj_forward(self.model, d)
        return np.array(d.qacc[self.dof])

    def mass_matrix(self, q) -> np.ndarray:
        import mujoco

        d = self.data
        d.qpos[self.qpos] = q
        mujoco.mj_forward(self.model, d)
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, d, full)
        return full[np.ix_(self.dof, self.dof)]


def _set_body(model, body: int, mass: float, com, inertia) -> None:
    import mujoco

    values, vectors = np.linalg.eigh(np.asarray(inertia, float).reshape(3, 3))
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(vectors).ravel())
    model.body_mass[body] = mass
    model.body_ipos[body] = com
    model.body_inertia[body] = values
    model.body_iquat[body] = quat


def build(plant, use_urdf_inertia: bool | None = None, native: bool = False) -> MujocoArm:
    """The MuJoCo arm for a URDF ``PlantModel`` (actual or nominal).

    ``use_urdf_inertia`` (default: for the nominal arm) keeps MuJoCo's own reading of the
    URDF's inertials (an independent check of the fusing of fixed links); otherwise every
    body gets the plant's packed mass, centre of mass and inertia. ``native``: the model's
    own integrator, timestep, damping, friction, armature and joint limits (see the module
    docstring); otherwise the rigid-body equation (1) alone, integrated by RK4.
    """
    mujoco = require("mujoco", "mujoco")
    if name_of(plant.header) != kchain.KIND.name or "urdf" not in plant.metadata:
        raise ModelError(f"plant '{plant.name}': MuJoCo needs a URDF arm")
    meta = plant.metadata
    text = mujoco_urdf(meta["urdf"], tuple(meta["locked_joints"]), keep_options=native)
    try:
        model = mujoco.MjModel.from_xml_string(text)
    except Exception as err:  # noqa: BLE001 -- mujoco raises ValueError with its message
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ModelError(f"URDF '{meta['urdf']}': MuJoCo cannot compile it ({first})") from None
    names = meta["joint_names"]
    if model.nv != len(names):
        raise ModelError(f"URDF '{meta['urdf']}': MuJoCo sees {model.nv} degrees of "
                         f"freedom, the chain plant {len(names)}")
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in names]
    if min(ids) < 0:
        raise ModelError(f"URDF '{meta['urdf']}': MuJoCo lost a joint of {names}")
    ids = np.array(ids)
    model.opt.gravity[:] = np.asarray(plant.params[kchain.GRAVITY:kchain.GRAVITY + 3])
    pf = np.asarray(plant.params)
    if not native:
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        model.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
        model.dof_damping[:] = 0.0
        model.dof_frictionloss[:] = 0.0
        model.jnt_stiffness[:] = 0.0
        model.jnt_limited[:] = 0
        for i, jid in enumerate(ids):
            b = kchain.HEADER + i * kchain.JOINT_WIDTH
            model.dof_armature[model.jnt_dofadr[jid]] = pf[b + kchain.P_ARMATURE]
    if use_urdf_inertia is None:
        use_urdf_inertia = meta.get("role") == "nominal"
    if not use_urdf_inertia:
        for i, jid in enumerate(ids):
            b = kchain.HEADER + i * kchain.JOINT_WIDTH
            _set_body(model, model.jnt_bodyid[jid], pf[b + kchain.P_MASS],
                      pf[b + kchain.P_COM:b + kchain.P_COM + 3],
                      pf[b + kchain.P_INERTIA:b + kchain.P_INERTIA + 9])
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
    return MujocoArm(model=model, data=data, qpos=model.jnt_qposadr[ids].copy(),
                     dof=model.jnt_dofadr[ids].copy())
