"""URDF -> Pinocchio: build the coupled-mode multibody model once and describe it.

The URDF (``models/boom_receiver.urdf``) is the single source of kinematics, masses and inertias.
Its six movable joints are named after the paper's coordinates and their values are those
coordinates. Pinocchio's joint order (the tree order) differs from the public order
``kinematics.COORDINATES`` only in the receiver angles; :class:`MultibodyModel` carries the index
map.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import ConfigError
from .kinematics import COORDINATES

G0 = 9.80665  #: standard gravity [m/s^2]
BODIES = ("fixed_boom", "extension_boom", "receiver")


def default_urdf_path() -> Path:
    """The packaged URDF (works from a source checkout and from an installed wheel)."""
    return Path(str(resources.files("boomdyn.data").joinpath("boom_receiver.urdf")))


@dataclass(frozen=True)
class Geometry:
    """Geometry read from the URDF (all in the frames named; [m])."""

    p_TP_T: np.ndarray  #: pivot P from the tanker origin, S_T
    L_FB: float  #: fixed boom length, pivot -> aft end (nozzle at l = 0)
    p_PA_B: np.ndarray  #: fixed boom centre of mass from P, S_B
    p_NE_B: np.ndarray  #: extension boom centre of mass from the nozzle N, S_B
    p_NR_R: np.ndarray  #: receiver centre of mass from N, S_R (paper's r_d)
    masses: tuple  #: (m1, m2, m3) [kg]
    inertias: tuple  #: (J1 in S_B, J2 in S_B, J3 in S_R) about each centre of mass [kg m^2]
    l_travel: tuple  #: (min, max) mechanical travel of the telescope [m]


@dataclass(frozen=True)
class MultibodyModel:
    """A Pinocchio model of the coupled system with its index maps.

    Attributes
    ----------
    model : pin.Model
        gravity (0, 0, +g0) in S_T.
    perm : (6,) int
        ``perm[i]`` is the Pinocchio v-index of public coordinate i.
    body_joint : dict
        body name -> Pinocchio joint id that carries it.
    """

    model: pin.Model
    perm: np.ndarray
    body_joint: dict
    geometry: Geometry
    source: str


def _validate_urdf_inertials(text: str, source: str) -> None:
    """Reject non-physical inertials before Pinocchio sees them (Pinocchio does not check)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ConfigError(source, "<xml>", f"malformed URDF: {exc}") from None
    if root.tag != "robot":
        raise ConfigError(source, "<xml>", "malformed URDF: root element is not <robot>")
    for joint in root.findall("joint"):
        name = joint.get("name", "?")
        lim = joint.find("limit")
        if lim is not None and joint.get("type") in ("revolute", "prismatic"):
            try:
                lo, hi = float(lim.get("lower", "nan")), float(lim.get("upper", "nan"))
            except ValueError:
                raise ConfigError(source, f"joint[{name}].limit", "lower/upper are not numbers") \
                    from None
            if not (np.isfinite(lo) and np.isfinite(hi)):
                raise ConfigError(source, f"joint[{name}].limit", "needs finite lower and upper")
            if lo >= hi:
                raise ConfigError(source, f"joint[{name}].limit",
                                  f"lower {lo:g} must be below upper {hi:g} (wrong order)")
        for tag, attr in (("origin", "xyz"), ("origin", "rpy"), ("axis", "xyz")):
            el = joint.find(tag)
            if el is None or el.get(attr) is None:
                continue
            try:
                vals = [float(x) for x in el.get(attr).split()]
            except ValueError:
                vals = []
            if len(vals) != 3 or not np.all(np.isfinite(vals)):
                raise ConfigError(source, f"joint[{name}].{tag}.{attr}",
                                  f"expected 3 finite numbers, got {el.get(attr)!r}")
            if tag == "axis" and not any(vals):
                raise ConfigError(source, f"joint[{name}].axis", "zero axis")
    for link in root.findall("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        m_el = inertial.find("mass")
        i_el = inertial.find("inertia")
        if m_el is None or i_el is None:
            raise ConfigError(source, f"link[{name}].inertial", "needs <mass> and <inertia>")
        try:
            m = float(m_el.get("value"))
            keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            vals = {k: float(i_el.get(k, "nan")) for k in keys}
        except (TypeError, ValueError):
            raise ConfigError(source, f"link[{name}].inertial", "mass or inertia is not a number") \
                from None
        if not np.isfinite(m) or m <= 0.0:
            raise ConfigError(source, f"link[{name}].mass", f"must be a positive finite number, "
                                                            f"got {m_el.get('value')!r}")
        if not all(np.isfinite(list(vals.values()))):
            raise ConfigError(source, f"link[{name}].inertia", "all six entries must be finite")
        J = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                      [vals["ixy"], vals["iyy"], vals["iyz"]],
                      [vals["ixz"], vals["iyz"], vals["izz"]]])
        ev = np.linalg.eigvalsh(J)
        if ev[0] <= 0.0:
            raise ConfigError(source, f"link[{name}].inertia",
                              f"not positive definite (eigenvalues {ev.round(6).tolist()})")
        a, b, c = ev
        if a + b < c * (1 - 1e-9):
            raise ConfigError(source, f"link[{name}].inertia",
                              "violates the triangle inequality of principal moments")


def load_multibody(path: str | Path | None = None) -> MultibodyModel:
    """Parse the URDF into Pinocchio, check it describes the coupled system, set S_T gravity."""
    p = Path(path) if path is not None else default_urdf_path()
    source = str(p)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(source, "<file>", f"cannot read URDF: {exc.strerror}") from None
    _validate_urdf_inertials(text, source)
    try:
        model = pin.buildModelFromXML(text)
    except Exception as exc:  # pinocchio raises ValueError/RuntimeError with long texts
        raise ConfigError(source, "<urdf>", f"Pinocchio cannot parse it: "
                                            f"{str(exc).splitlines()[0]}") from None
    names = list(model.names)
    for n in COORDINATES:
        if n not in names:
            raise ConfigError(source, f"joint[{n}]", "missing: the six movable joints must be "
                                                     "named phi, theta, l, psi_t, theta_t, phi_t")
    if model.nq != 6 or model.nv != 6:
        raise ConfigError(source, "<joints>", f"expected 6 one-dof joints, got nq={model.nq}, "
                                              f"nv={model.nv} (use revolute, not continuous)")
    perm = np.array([model.joints[model.getJointId(n)].idx_v for n in COORDINATES])
    model.gravity = pin.Motion(np.array([0.0, 0.0, G0]), np.zeros(3))
    jl = model.getJointId("l")
    body_joint = {}
    for body in BODIES:
        if not model.existFrame(body):
            raise ConfigError(source, f"link[{body}]", "missing")
        body_joint[body] = model.frames[model.getFrameId(body)].parentJoint
    jth, jr = body_joint["fixed_boom"], body_joint["receiver"]
    if body_joint["extension_boom"] != jl:
        raise ConfigError(source, "joint[l]", "must carry link extension_boom")
    for body, j in body_joint.items():
        if model.inertias[j].mass <= 0.0:
            raise ConfigError(source, f"link[{body}]", "has no mass")
    pl = model.jointPlacements[jl]
    axis = model.joints[jl].extract().shortname()
    if "Prismatic" not in axis:
        raise ConfigError(source, "joint[l]", "must be prismatic")
    # the nozzle at l = 0 relative to the pivot, along -x_B
    L_FB = float(-pl.translation[0])
    if L_FB <= 0.0 or abs(pl.translation[1]) > 1e-12 or abs(pl.translation[2]) > 1e-12:
        raise ConfigError(source, "joint[l].origin", "must lie on the boom axis aft of the pivot")
    geom = Geometry(
        p_TP_T=np.array(model.jointPlacements[model.getJointId("phi")].translation),
        L_FB=L_FB,
        p_PA_B=np.array(model.inertias[jth].lever),
        p_NE_B=np.array(model.inertias[jl].lever),
        p_NR_R=np.array(model.inertias[jr].lever),
        masses=tuple(float(model.inertias[body_joint[b]].mass) for b in BODIES),
        inertias=tuple(np.array(model.inertias[body_joint[b]].inertia) for b in BODIES),
        l_travel=(float(model.lowerPositionLimit[model.joints[jl].idx_q]),
                  float(model.upperPositionLimit[model.joints[jl].idx_q])),
    )
    return MultibodyModel(model=model, perm=perm, body_joint=body_joint, geometry=geom,
                          source=source)


def build_compound_model(mb: MultibodyModel) -> tuple[pin.Model, np.ndarray]:
    """Rebuild the model with compound joints: a universal joint at the pivot and a composite
    (-x, -y, -z) spherical joint at the nozzle. Exact (placements and inertias copied).

    Returns the model and ``perm`` (public coordinate i -> v index).
    """
    src = mb.model
    m = pin.Model()
    m.gravity = src.gravity
    jphi, jl = src.getJointId("phi"), src.getJointId("l")
    j1 = m.addJoint(0, pin.JointModelUniversal(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])),
                    src.jointPlacements[jphi], "pivot")
    m.appendBodyToJoint(j1, src.inertias[src.getJointId("theta")], pin.SE3.Identity())
    j2 = m.addJoint(j1, src.joints[jl].extract(), src.jointPlacements[jl], "l")
    m.appendBodyToJoint(j2, src.inertias[jl], pin.SE3.Identity())
    comp = pin.JointModelComposite()
    for ax in ([-1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]):
        comp.addJoint(pin.JointModelRevoluteUnaligned(np.array(ax)))
    j3 = m.addJoint(j2, comp, pin.SE3.Identity(), "nozzle")
    m.appendBodyToJoint(j3, src.inertias[mb.body_joint["receiver"]], pin.SE3.Identity())
    # v layout: [phi, theta, l, phi_t, theta_t, psi_t]
    perm = np.array([0, 1, 2, 5, 4, 3])
    return m, perm
