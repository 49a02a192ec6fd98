"""URDF -> Pinocchio: build the coupled-mode multibody model once and describe it.

The URDF (``models/boom_receiver.urdf``) is the single source of kinematics, masses and inertias.
Its six movable joints are named after the paper's coordinates and their values are those
coordinates. Pinocchio's joint order (the tree order) differs from the public order
``kinematics.COORDINATES`` only in the receiver angles; :class:`MultibodyModel` carries the index
map.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from boomdyn.base.errors import ConfigError
from boomdyn.base.inputs import read_text_input
from boomdyn.dynamics import urdf_xml
from boomdyn.dynamics.kinematics import COORDINATES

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
    joint_limits: dict  #: coordinate name -> (lower, upper) URDF joint limits [rad or m]

    @property
    def l_travel(self) -> tuple:
        """(min, max) mechanical travel of the telescope [m]."""
        return self.joint_limits["l"]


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


#: physical bounds of URDF numbers: lengths [m] (an aircraft is below 100 m), angles [rad],
#: masses [kg] (the heaviest receiver, a C-5, is below 400 t; nonzero masses below 1e-12 kg lose
#: their centre of mass in Pinocchio's arithmetic), inertia entries [kg m^2] (a C-5: 1e8)
MAX_LENGTH, MAX_ANGLE, MAX_MASS, MIN_MASS, MAX_INERTIA = 1000.0, 7.0, 1e6, 1e-12, 1e9
BODY_MIN_MASS = 1.0  #: the boom, extension boom and receiver [kg]

# (tag: {attribute: (count, rule, required)}) for every numeric attribute a URDF may carry
_URDF_NUMBERS = {
    "origin": {"xyz": (3, "length", False), "rpy": (3, "angle", False)},
    "axis": {"xyz": (3, "nonzero", True)},
    "limit": {
        "lower": (1, "length", False),
        "upper": (1, "length", False),
        "effort": (1, "nonnegative", False),
        "velocity": (1, "nonnegative", False),
    },
    "mass": {"value": (1, "nonnegative", True)},
    "inertia": {k: (1, "finite", True) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "cylinder": {"radius": (1, "size", True), "length": (1, "size", True)},
    "sphere": {"radius": (1, "size", True)},
    "box": {"size": (3, "size", True)},
    "color": {"rgba": (4, "unit", True)},
}
_RULES = {
    "finite": (lambda v: True, "finite numbers"),
    "length": (
        lambda v: all(abs(x) <= MAX_LENGTH for x in v),
        f"lengths within +-{MAX_LENGTH:g} m",
    ),
    "angle": (lambda v: all(abs(x) <= MAX_ANGLE for x in v), f"angles within +-{MAX_ANGLE:g} rad"),
    "nonzero": (lambda v: any(x != 0.0 for x in v), "finite numbers, not all zero"),
    "nonnegative": (lambda v: all(x >= 0.0 for x in v), "finite numbers >= 0"),
    "size": (lambda v: all(0.0 < x <= MAX_LENGTH for x in v), f"sizes in (0, {MAX_LENGTH:g}] m"),
    "unit": (lambda v: all(0.0 <= x <= 1.0 for x in v), "numbers in [0, 1]"),
}


def _check_numbers(el, path: str, source: str) -> None:
    """Check the numeric attributes of ``el`` and its descendants (``path`` names ``el``)."""
    for attr, (n, rule, required) in _URDF_NUMBERS.get(el.tag, {}).items():
        raw = el.get(attr)
        key = f"{path}.{attr}"
        if raw is None:
            if required:
                raise ConfigError(source, key, "missing")
            continue
        try:
            vals = [urdf_xml.number(x) for x in raw.split()]
        except ValueError:
            vals = None
        ok, what = _RULES[rule]
        if (
            vals is None
            or len(vals) != n
            or not all(math.isfinite(x) for x in vals)
            or not ok(vals)
        ):
            count = "1 number" if n == 1 else f"{n} numbers"
            raise ConfigError(source, key, f"expected {count} ({what}), got {raw!r}")
    seen: dict = {}
    for child in el:
        if not isinstance(child.tag, str):
            continue  # comments
        k = seen[child.tag] = seen.get(child.tag, -1) + 1
        _check_numbers(
            child,
            f"{path}.{child.tag}"
            + (f"[{k}]" if child.tag == "visual" or child.tag == "collision" else ""),
            source,
        )


def _validate_urdf_xml(text: str, source: str):
    """Reject malformed or non-physical URDF content before Pinocchio sees it (Pinocchio checks
    little, and its parser reports problems on stderr, several lines each); no DTD (entities).
    Returns the parsed root element."""
    urdf_xml.reject_dtd(text, source)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ConfigError(source, "<xml>", f"malformed URDF: {exc}") from None
    if root.tag != "robot":
        raise ConfigError(source, "<xml>", "malformed URDF: root element is not <robot>")
    for joint in root.findall("joint"):
        _check_joint(joint, source)
    for link in root.findall("link"):
        _check_inertial(link, source)
    for el in root:
        if el.tag in ("link", "material"):
            _check_numbers(el, f"{el.tag}[{el.get('name', '?')}]", source)
    return root


def _check_joint(joint, source: str) -> None:
    """One <joint>: finite numbers, ordered limits, the type its coordinate needs, and nothing
    the model does not carry (mimic, damping, friction)."""
    name = joint.get("name", "?")
    _check_numbers(joint, f"joint[{name}]", source)  # origin, axis, limit: finite numbers
    jtype = joint.get("type")
    if jtype not in urdf_xml.JOINT_TYPES:
        raise ConfigError(
            source, f"joint[{name}]", f"type {jtype!r}, must be one of {urdf_xml.JOINT_TYPES}"
        )
    for end in ("parent", "child"):
        if joint.find(end) is None or not joint.find(end).get("link"):
            raise ConfigError(source, f"joint[{name}].{end}", f"missing (<{end} link=...>)")
    lim = joint.find("limit")
    if lim is not None and jtype in ("revolute", "prismatic"):
        if lim.get("lower") is None or lim.get("upper") is None:
            raise ConfigError(source, f"joint[{name}].limit", "needs lower and upper")
        lo, hi = urdf_xml.number(lim.get("lower")), urdf_xml.number(lim.get("upper"))
        if lo >= hi:
            raise ConfigError(
                source,
                f"joint[{name}].limit",
                f"lower {lo:g} must be below upper {hi:g} (wrong order)",
            )
    if name in COORDINATES:
        want = "prismatic" if name == "l" else "revolute"
        if jtype != want:
            raise ConfigError(
                source,
                f"joint[{name}]",
                f"type {jtype!r}, must be {want!r} (it carries the coordinate {name})",
            )
    if joint.find("mimic") is not None:
        raise ConfigError(
            source,
            f"joint[{name}].mimic",
            "mimic joints are not supported: each coordinate is free",
        )
    dyn = joint.find("dynamics")
    for attr in ("damping", "friction") if dyn is not None else ():
        raw = dyn.get(attr, "0")
        try:
            val = urdf_xml.number(raw)
        except ValueError:
            val = math.nan
        if val != 0.0:
            raise ConfigError(
                source,
                f"joint[{name}].dynamics.{attr}",
                f"got {raw!r}; joint damping and friction are not part of the model (the "
                "telescope friction of paper Eq. 14 is [friction] in the parameter file)",
            )


def _check_inertial(link, source: str) -> None:
    """One <link>'s <inertial>, if any: a finite mass (positive for the three bodies, zero only
    with zero inertia) and a positive-definite inertia obeying the triangle inequality."""
    name = link.get("name", "?")
    inertial = link.find("inertial")
    if inertial is None:
        return
    m_el, i_el = inertial.find("mass"), inertial.find("inertia")
    if m_el is None or i_el is None:
        raise ConfigError(source, f"link[{name}].inertial", "needs <mass> and <inertia>")
    try:
        m = urdf_xml.number(m_el.get("value"))
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        vals = {k: urdf_xml.number(i_el.get(k, "nan")) for k in keys}
    except (TypeError, ValueError):
        raise ConfigError(
            source, f"link[{name}].inertial", "mass or inertia is not a number"
        ) from None
    if not np.isfinite(m) or m < 0.0 or (m == 0.0 and name in BODIES):
        raise ConfigError(
            source,
            f"link[{name}].mass",
            f"must be a positive finite number, got {m_el.get('value')!r}",
        )
    lo = BODY_MIN_MASS if name in BODIES else MIN_MASS
    if m > MAX_MASS or 0.0 < m < lo:  # the reason of the bound crossed, not of the other one
        allowed = ("" if name in BODIES else "0 or ") + f"in [{lo:g}, {MAX_MASS:g}] kg"
        if m > MAX_MASS:
            why = "no aircraft weighs 1000 t"
        elif name in BODIES:
            why = (
                "the boom, the extension boom and the receiver are parts of aircraft: none "
                f"weighs less than {lo:g} kg"
            )
        else:
            why = "a smaller nonzero mass loses its centre of mass to rounding"
        raise ConfigError(
            source, f"link[{name}].mass", f"must be {allowed}, got {m_el.get('value')!r} ({why})"
        )
    if not all(np.isfinite(list(vals.values()))):
        raise ConfigError(source, f"link[{name}].inertia", "all six entries must be finite")
    if max(abs(v) for v in vals.values()) > MAX_INERTIA:
        raise ConfigError(
            source,
            f"link[{name}].inertia",
            f"entries must be within +-{MAX_INERTIA:g} kg m^2 (a C-5 transport has 1e8)",
        )
    if m == 0.0:  # an explicitly massless link (the gimbal links): no inertia either
        if any(vals.values()):
            raise ConfigError(
                source, f"link[{name}].inertia", "a massless link must have zero inertia"
            )
        return
    J = np.array(
        [
            [vals["ixx"], vals["ixy"], vals["ixz"]],
            [vals["ixy"], vals["iyy"], vals["iyz"]],
            [vals["ixz"], vals["iyz"], vals["izz"]],
        ]
    )
    ev = np.linalg.eigvalsh(J)
    if ev[0] <= 0.0:
        raise ConfigError(
            source,
            f"link[{name}].inertia",
            f"not positive definite (eigenvalues {ev.round(6).tolist()})",
        )
    a, b, c = ev
    if a + b < c * (1 - 1e-9):
        raise ConfigError(
            source, f"link[{name}].inertia", "violates the triangle inequality of principal moments"
        )


def _build_quietly(text: str):
    """``pin.buildModelFromXML`` with the URDF parser's stderr messages captured (file descriptor
    2), so that a bad file gives one line. Returns (model or None, captured text, exception)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            model, exc = pin.buildModelFromXML(text), None
        except Exception as e:  # pinocchio raises ValueError/RuntimeError with long texts
            model, exc = None, e
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        chatter = tmp.read().decode("utf-8", "replace")
    return model, chatter, exc


#: the paper's tree (section 1.2, conventions.md): joint -> (parent joint, motion axis in the
#: joint frame as (linear, angular), may its origin be translated)
_TREE = {
    "phi": ("universe", (0, 0, 0, 1, 0, 0), True),
    "theta": ("phi", (0, 0, 0, 0, 1, 0), False),
    "l": ("theta", (-1, 0, 0, 0, 0, 0), True),
    "phi_t": ("l", (0, 0, 0, -1, 0, 0), False),
    "theta_t": ("phi_t", (0, 0, 0, 0, -1, 0), False),
    "psi_t": ("theta_t", (0, 0, 0, 0, 0, -1), False),
}
_BODY_ON = {"fixed_boom": "theta", "extension_boom": "l", "receiver": "psi_t"}
_MASSLESS = ("phi", "phi_t", "theta_t")  # gimbal links (paper assumption 4: ideal joints)


def _check_structure(model: pin.Model, body_joint: dict, source: str) -> None:
    """The URDF must be the paper's system: the analytic kinematics, the Kane model and the
    aerodynamics read the same geometry and assume this tree, these axes and aligned frames."""
    data = model.createData()
    q0 = pin.neutral(model)
    pin.computeJointJacobians(model, data, q0)
    for name, (parent, axis, may_translate) in _TREE.items():
        j = model.getJointId(name)
        if model.names[model.parents[j]] != parent:
            raise ConfigError(
                source,
                f"joint[{name}]",
                f"parent must be joint {parent!r}, is {model.names[model.parents[j]]!r}",
            )
        S = pin.getJointJacobian(model, data, j, pin.LOCAL)[:, model.joints[j].idx_v]
        if not np.allclose(S, axis, atol=1e-12):
            want = ("prismatic along " if name == "l" else "revolute about ") + str(
                tuple(int(a) for a in (axis[:3] if name == "l" else axis[3:]))
            )
            raise ConfigError(
                source, f"joint[{name}]", f"must be {want} in its frame (conventions.md)"
            )
        pl = model.jointPlacements[j]
        if not np.allclose(pl.rotation, np.eye(3), atol=1e-12):
            raise ConfigError(
                source,
                f"joint[{name}].origin.rpy",
                "must be 0 0 0: the joint value is the paper's coordinate only with aligned frames",
            )
        if not may_translate and np.any(np.abs(pl.translation) > 1e-12):
            raise ConfigError(
                source,
                f"joint[{name}].origin.xyz",
                "must be 0 0 0 (the axes of an ideal universal or spherical joint "
                "meet in one point)",
            )
    for body, jname in _BODY_ON.items():
        fr = model.frames[model.getFrameId(body)]
        if model.names[body_joint[body]] != jname:
            raise ConfigError(source, f"link[{body}]", f"must be the child of joint {jname!r}")
        if not fr.placement.isIdentity(1e-12):
            raise ConfigError(
                source,
                f"link[{body}]",
                f"its frame must be joint {jname!r}'s frame (no offset or rotation)",
            )
    for jname in _MASSLESS:
        m = model.inertias[model.getJointId(jname)].mass
        if m > 1e-6:
            raise ConfigError(
                source,
                f"joint[{jname}]",
                f"its child link carries {m:g} kg; the "
                "gimbal links must be massless (ideal "
                "joints, paper assumption 4)",
            )


def load_multibody(path: str | Path | None = None) -> MultibodyModel:
    """Parse the URDF into Pinocchio, check it describes the coupled system, set S_T gravity."""
    p = Path(path) if path is not None else default_urdf_path()
    source = str(p)
    text = read_text_input(p, "URDF file").removeprefix("\ufeff")
    root = _validate_urdf_xml(text, source)
    model, chatter, exc = _build_quietly(text)
    if model is None:
        detail = (chatter.strip().splitlines() or str(exc).splitlines() or ["?"])[0].strip()
        raise ConfigError(source, "<urdf>", f"Pinocchio cannot parse it: {detail}")
    names = list(model.names)
    for n in COORDINATES:
        if n not in names:
            raise ConfigError(
                source,
                f"joint[{n}]",
                "missing: the six movable joints must be "
                "named phi, theta, l, psi_t, theta_t, phi_t",
            )
    if model.nq != 6 or model.nv != 6:
        raise ConfigError(
            source,
            "<joints>",
            f"expected 6 one-dof joints, got nq={model.nq}, "
            f"nv={model.nv} (use revolute, not continuous)",
        )
    urdf_xml.check_built(model, root, source)  # the numbers checked are the numbers simulated
    perm = np.array([model.joints[model.getJointId(n)].idx_v for n in COORDINATES])
    model.gravity = pin.Motion(np.array([0.0, 0.0, G0]), np.zeros(3))
    jl = model.getJointId("l")
    body_joint = {}
    for body in BODIES:
        if not model.existFrame(body):
            raise ConfigError(source, f"link[{body}]", "missing")
        body_joint[body] = model.frames[model.getFrameId(body)].parentJoint
    jth, jr = body_joint["fixed_boom"], body_joint["receiver"]
    _check_structure(model, body_joint, source)  # tree, axes, frames, massless gimbals
    for body, j in body_joint.items():
        if model.inertias[j].mass <= 0.0:
            raise ConfigError(source, f"link[{body}]", "has no mass")
    pl = model.jointPlacements[jl]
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
        joint_limits={
            n: (
                float(model.lowerPositionLimit[model.joints[model.getJointId(n)].idx_q]),
                float(model.upperPositionLimit[model.joints[model.getJointId(n)].idx_q]),
            )
            for n in COORDINATES
        },
    )
    return MultibodyModel(
        model=model, perm=perm, body_joint=body_joint, geometry=geom, source=source
    )


def build_compound_model(mb: MultibodyModel) -> tuple[pin.Model, np.ndarray]:
    """Rebuild the model with compound joints: a universal joint at the pivot and a composite
    (-x, -y, -z) spherical joint at the nozzle. Exact (placements and inertias copied).

    Returns the model and ``perm`` (public coordinate i -> v index).
    """
    src = mb.model
    m = pin.Model()
    m.gravity = src.gravity
    jphi, jl = src.getJointId("phi"), src.getJointId("l")
    j1 = m.addJoint(
        0,
        pin.JointModelUniversal(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])),
        src.jointPlacements[jphi],
        "pivot",
    )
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
