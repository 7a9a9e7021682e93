"""Modal analysis of the hybrid-coordinate models: system modes and the cantilever table.

Method (structured). The first ``n_rigid`` coordinates r (x, theta) carry no stiffness or
damping, so the free motion obeys ``M_rr r'' = -M_re e''`` exactly and the elastic coordinates e
follow ``S e'' + D_e e' + K_e e = 0`` with the Schur complement ``S = M_ee - M_er M_rr^-1 M_re``.
Undamped elastic modes: ``eigh(K_e, S)`` (mass-normalised psi, ``psi^T S psi = 1``); the full
shape is ``phi = [-M_rr^-1 M_re psi; psi]`` (``phi^T M phi = 1``). Rigid modes: ``phi = [r; 0]``
with r the M_rr-orthonormal eigenvectors of M_rr. Damped natural frequencies and damping ratios:
eigenvalues of the 2 n_e state matrix in the undamped modal basis, matched in frequency order.
This equals ``eig(A)`` of (46) (checked in the tests) at a fraction of the cost.

Per mode:

* ``frequency_hz`` = |lambda| / 2 pi of the damped eigenvalue (the natural frequency), ``damping``
  = -Re lambda / |lambda| (0 for rigid modes), ``undamped_frequency_hz`` from (K, M);
* ``translation`` (x, y, z) [m kg^-0.5] and ``rotation`` (roll, pitch, yaw) [rad kg^-0.5 m^-1]:
  body motion in the mass-normalised undamped shape, body frame; sign fixed so that the largest
  elastic component is positive;
* effective mass. With f_hf = [T M^-1 T^T]_aa (body accelerance with the appendages unloaded,
  high frequency) and f_lf = [T_r M_rr^-1 T_r^T]_aa (rigid, low frequency) for body axis a and map
  T (translation or rotation), ``m_eff = (T phi)_a^2 / (f_lf f_hf)`` [kg or kg m^2]. Over the
  elastic modes it sums to ``1/f_lf - 1/f_hf``, the mass carried flexibly; for one spring-mass on
  a rigid body it equals the attached mass. ``participation`` = m_eff / (1/f_lf), the share of the
  axis' total mass (inertia). Rigid modes: ``m_eff = (T phi)_a^2 / f_lf`` (the rigid-body mass or
  inertia they carry);
* coupled-axis labels. Rule: a mode couples with body axis a if its participation there is at
  least ``COUPLING_THRESHOLD`` = 1e-3 (0.1 % of the system mass, or inertia about a);
* name. Elastic coordinates are grouped by cantilever mode. For two appendages of one type the
  pair (eta1_j, eta2_j) is rotated to ``s_j = (eta1_j + c_j eta2_j)/sqrt2`` and
  ``a_j = (eta1_j - c_j eta2_j)/sqrt2``, with the sign c_j = +-1 that minimises the attitude
  coupling ``|delta^1_j + c_j delta^2_j|`` at this gamma (the "symmetric" combination: no effect on
  attitude in the symmetric model). The mode is *symmetric* if at least 2/3 of its elastic
  energy (squared coordinates) is in the s_j, *antisymmetric* if at most 1/3, else *mixed*; its
  cantilever mode is the j with the largest share. Name: ``"<family> <symmetry> <index>"`` from
  the cantilever name ``"<family> <index>"``, e.g. "out-of-plane antisymmetric 1". Otherwise the
  name is ``"<appendage> <cantilever mode>"``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from flexctl.errors import ParameterError
from flexctl.spacecraft.assembly import HybridModel, RotationalModel
from flexctl.spacecraft.description import SpacecraftDescription
from flexctl.spacecraft.paddle_frame import PaddleFrameModel, ReducedModel

__all__ = [
    "COUPLING_THRESHOLD",
    "AXES_TRANSLATION",
    "AXES_ROTATION",
    "SystemMode",
    "ModalTable",
    "CantileverMode",
    "Labelling",
    "modal_table",
    "labelling_for",
    "cantilever_table",
]

Array = NDArray[np.float64]
COUPLING_THRESHOLD = 1e-3
AXES_TRANSLATION = ("x", "y", "z")
AXES_ROTATION = ("roll", "pitch", "yaw")


class SecondOrder(Protocol):
    """What :func:`modal_table` needs from a model."""

    @property
    def M(self) -> Array: ...

    @property
    def D(self) -> Array: ...

    @property
    def K(self) -> Array: ...

    @property
    def n_rigid(self) -> int: ...

    def translation_map(self) -> Array: ...

    def rotation_map(self) -> Array: ...


@dataclass(frozen=True)
class Labelling:
    """How elastic coordinates map to named, symmetry-tagged combinations.

    Attributes
    ----------
    S : ndarray (n_e, n_e)
        Orthogonal; ``c = S e`` are the labelled combinations of the elastic coordinates e.
    group : tuple of str
        Cantilever-mode label of each combination (e.g. ``"out-of-plane 1"``).
    symmetric : tuple of (bool or None)
        True/False for a symmetric/antisymmetric combination, None if not applicable.
    """

    S: Array
    group: tuple[str, ...]
    symmetric: tuple[bool | None, ...]


@dataclass(frozen=True)
class SystemMode:
    """One system mode (see the module docstring for every definition)."""

    index: int
    name: str
    rigid: bool
    frequency_hz: float
    damping: float
    undamped_frequency_hz: float
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float]
    effective_mass: tuple[float, float, float]
    effective_inertia: tuple[float, float, float]
    participation_translation: tuple[float, float, float]
    participation_rotation: tuple[float, float, float]
    translation_axes: tuple[str, ...]
    rotation_axes: tuple[str, ...]
    symmetry: str
    cantilever: str
    symmetric_share: float

    def as_dict(self) -> dict[str, object]:
        """JSON-ready dict with the keys of ``flexctl ets6 modes --json``, plus extras."""
        return {
            "index": self.index,
            "name": self.name,
            "frequency_hz": self.frequency_hz,
            "damping": self.damping,
            "translation": list(self.translation),
            "rotation": list(self.rotation),
            "translation_axes": list(self.translation_axes),
            "rotation_axes": list(self.rotation_axes),
            "undamped_frequency_hz": self.undamped_frequency_hz,
            "effective_mass_kg": list(self.effective_mass),
            "effective_inertia_kg_m2": list(self.effective_inertia),
            "symmetry": self.symmetry,
            "cantilever": self.cantilever,
        }


@dataclass(frozen=True)
class ModalTable:
    """System modes, rigid first then elastic by frequency, plus the shapes.

    Attributes
    ----------
    modes : tuple of SystemMode
    shapes : ndarray (n, n)
        Column k = mass-normalised undamped shape of mode k (``Phi^T M Phi = U``).
    omega : ndarray (n,)
        Undamped angular frequencies [rad/s] (0 for rigid modes).
    eigenvalues : ndarray (n,) complex
        Damped eigenvalues (upper half plane) [1/s]; 0 for rigid modes.
    """

    modes: tuple[SystemMode, ...]
    shapes: Array
    omega: Array
    eigenvalues: NDArray[np.complex128]

    @property
    def elastic(self) -> tuple[SystemMode, ...]:
        """The elastic modes."""
        return tuple(m for m in self.modes if not m.rigid)

    @property
    def frequencies_hz(self) -> Array:
        """Natural frequencies of all modes [Hz]."""
        return np.array([m.frequency_hz for m in self.modes])

    def as_dict(self) -> dict[str, object]:
        """``{"modes": [...]}`` as printed by ``flexctl ets6 modes --json``."""
        return {"modes": [m.as_dict() for m in self.modes]}


_NAME_RE = re.compile(r"^(.*\S)\s+(\d+)$")


def _mode_name(group: str, symmetry: str | None) -> str:
    if symmetry is None:
        return group
    m = _NAME_RE.match(group)
    if m:
        return f"{m.group(1)} {symmetry} {m.group(2)}"
    return f"{group} {symmetry}"


def labelling_for(model: object) -> Labelling:
    """The naming basis of a model (see the module docstring)."""
    if isinstance(model, HybridModel | RotationalModel):
        desc: SpacecraftDescription = model.description
        apps = desc.appendages
        n_tot = desc.n_modes
        if len(apps) == 2 and apps[0].type_name == apps[1].type_name:
            n = apps[0].modes.count
            s = 1.0 / math.sqrt(2.0)
            S = np.zeros((2 * n, 2 * n))
            d1, d2 = model.delta
            groups, sym = [], []
            for j in range(n):
                plus = np.linalg.norm(d1[:, j] + d2[:, j])
                minus = np.linalg.norm(d1[:, j] - d2[:, j])
                c = 1.0 if plus <= minus else -1.0
                S[j, j], S[j, n + j] = s, c * s
                S[n + j, j], S[n + j, n + j] = s, -c * s
                groups.append(apps[0].modes.names[j])
                sym.append(True)
            for j in range(n):
                groups.append(apps[0].modes.names[j])
                sym.append(False)
            return Labelling(S, tuple(groups), tuple(sym))
        groups = [f"{a.name} {nm}" for a in apps for nm in a.modes.names]
        return Labelling(np.eye(n_tot), tuple(groups), tuple([None] * n_tot))
    if isinstance(model, ReducedModel):
        n = len(model.mode_names)
        return Labelling(np.eye(n), model.mode_names, tuple([False] * n))
    if isinstance(model, PaddleFrameModel):
        n = model.n_modes
        t = model.split_matrix()[3:, 3:]
        return Labelling(t, model.mode_names * 2, tuple([True] * n + [False] * n))
    raise ParameterError("model", type(model).__name__, "has no mode-labelling rule")


def _rigid_names(r_shapes: Array, tmap: Array, rmap: Array) -> list[str]:
    names = []
    for k in range(r_shapes.shape[1]):
        t = tmap @ r_shapes[:, k]
        q = rmap @ r_shapes[:, k]
        if np.linalg.norm(t) >= np.linalg.norm(q):
            names.append("rigid translation " + AXES_TRANSLATION[int(np.argmax(np.abs(t)))])
        else:
            names.append("rigid rotation " + AXES_ROTATION[int(np.argmax(np.abs(q)))])
    return names


def _rigid_order(r_shapes: Array, tmap: Array, rmap: Array) -> list[int]:
    """Rigid modes: translations x, y, z first, then rotations roll, pitch, yaw."""
    keys = []
    for k in range(r_shapes.shape[1]):
        t, q = tmap @ r_shapes[:, k], rmap @ r_shapes[:, k]
        if np.linalg.norm(t) >= np.linalg.norm(q):
            keys.append((0, int(np.argmax(np.abs(t)))))
        else:
            keys.append((1, int(np.argmax(np.abs(q)))))
    return sorted(range(len(keys)), key=lambda k: keys[k])


def modal_table(model: SecondOrder, *, labelling: Labelling | None = None) -> ModalTable:
    """System modes of a second-order model (full, rotational, paddle-frame or reduced).

    Parameters
    ----------
    model
        :class:`~flexctl.spacecraft.assembly.HybridModel`, ``RotationalModel``,
        ``PaddleFrameModel`` or ``ReducedModel`` (anything with M, D, K, ``n_rigid``,
        ``translation_map()``, ``rotation_map()``).
    labelling : Labelling, optional
        Naming basis; default :func:`labelling_for` the model.
    """
    mm, dd, kk = model.M, model.D, model.K
    nr = model.n_rigid
    n = mm.shape[0]
    ne = n - nr
    lab = labelling if labelling is not None else labelling_for(model)
    mrr, mre, mee = mm[:nr, :nr], mm[:nr, nr:], mm[nr:, nr:]
    g = np.linalg.solve(mrr, mre)  # M_rr^-1 M_re
    schur = mee - mre.T @ g
    ke = kk[nr:, nr:]
    w2, psi = sla.eigh(ke, schur)
    if np.any(w2 <= 0):
        raise ParameterError("K", float(w2.min()), "elastic stiffness must be positive definite")
    omega_e = np.sqrt(w2)
    # sign convention: largest |component| of psi positive
    big = np.argmax(np.abs(psi), axis=0)
    psi = psi * np.sign(psi[big, np.arange(ne)])
    # damped eigenvalues in the modal basis
    cd = psi.T @ dd[nr:, nr:] @ psi
    a_red = np.block([[np.zeros((ne, ne)), np.eye(ne)], [-np.diag(w2), -cd]])
    lam = np.linalg.eigvals(a_red)
    lam = lam[lam.imag > 0]
    if lam.size != ne:
        raise ParameterError("D", "", "elastic modes must be underdamped", show_value=False)
    lam = lam[np.argsort(np.abs(lam))]
    # rigid shapes
    mu, vr = np.linalg.eigh(mrr)
    r_shapes = vr / np.sqrt(mu)
    r_shapes = r_shapes[:, _rigid_order(r_shapes, model.translation_map(), model.rotation_map())]
    phi = np.zeros((n, n))
    phi[:nr, :nr] = r_shapes
    phi[:nr, nr:] = -g @ psi
    phi[nr:, nr:] = psi
    tmap, rmap = model.translation_map(), model.rotation_map()
    # effective masses
    minv_rr = np.linalg.inv(mrr)
    minv = np.linalg.inv(mm)
    tm = np.zeros((6, n))
    tm[:3, :nr], tm[3:, :nr] = tmap, rmap
    f_lf = np.einsum("ij,jk,ik->i", tm[:, :nr], minv_rr, tm[:, :nr])
    f_hf = np.einsum("ij,jk,ik->i", tm, minv, tm)
    body = tm @ phi  # (6, n) body motion of each mode
    active = f_lf > 1e-300  # axes the model represents (no translation in rotational models)
    scale = np.zeros(6)
    scale[active] = 1.0 / (f_lf[active] * f_hf[active])
    meff = body**2 * scale[:, None]
    # rigid modes: (T phi)^2 / f_lf, the rigid-body mass (inertia) they carry
    lf_inv = np.zeros(6)
    lf_inv[active] = 1.0 / f_lf[active]
    meff[:, :nr] = body[:, :nr] ** 2 * (lf_inv**2)[:, None]
    part = meff * f_lf[:, None]
    # naming
    c = lab.S @ psi
    energy = c**2
    groups = list(dict.fromkeys(lab.group))
    gidx = np.array([groups.index(gname) for gname in lab.group])
    sym_mask = np.array([s is True for s in lab.symmetric])
    has_sym = any(s is not None for s in lab.symmetric)
    rigid_names = _rigid_names(r_shapes, tmap, rmap)
    modes: list[SystemMode] = []
    order_r = list(range(nr))
    for k in order_r:
        b = body[:, k]
        modes.append(_make_mode(len(modes) + 1, rigid_names[k], True, 0.0, 0.0, 0.0, b,
                                meff[:, k], part[:, k], "rigid", "", 0.0))
    for k in range(ne):
        col = nr + k
        e = energy[:, k]
        tot = float(e.sum())
        share = np.bincount(gidx, weights=e, minlength=len(groups))
        j = int(np.argmax(share))
        if has_sym:
            ss = float(e[sym_mask].sum() / tot)
            sym = "symmetric" if ss >= 2 / 3 else "antisymmetric" if ss <= 1 / 3 else "mixed"
            name = _mode_name(groups[j], sym)
        else:
            ss, sym, name = float("nan"), "", groups[j]
        lam_k = lam[k]
        wn = float(abs(lam_k))
        modes.append(_make_mode(len(modes) + 1, name, False, wn / (2 * math.pi),
                                float(-lam_k.real / wn), float(omega_e[k] / (2 * math.pi)),
                                body[:, col], meff[:, col], part[:, col], sym, groups[j],
                                ss if has_sym else 0.0))
    omega = np.concatenate([np.zeros(nr), omega_e])
    eig = np.concatenate([np.zeros(nr, dtype=complex), lam])
    return ModalTable(tuple(modes), phi, omega, eig)


def _make_mode(index: int, name: str, rigid: bool, f: float, zeta: float, f0: float, body: Array,
               meff: Array, part: Array, sym: str, cant: str, share: float) -> SystemMode:
    t_axes = tuple(AXES_TRANSLATION[a] for a in range(3) if part[a] >= COUPLING_THRESHOLD)
    r_axes = tuple(AXES_ROTATION[a] for a in range(3) if part[3 + a] >= COUPLING_THRESHOLD)
    return SystemMode(
        index=index,
        name=name,
        rigid=rigid,
        frequency_hz=f,
        damping=zeta,
        undamped_frequency_hz=f0,
        translation=(float(body[0]), float(body[1]), float(body[2])),
        rotation=(float(body[3]), float(body[4]), float(body[5])),
        effective_mass=(float(meff[0]), float(meff[1]), float(meff[2])),
        effective_inertia=(float(meff[3]), float(meff[4]), float(meff[5])),
        participation_translation=(float(part[0]), float(part[1]), float(part[2])),
        participation_rotation=(float(part[3]), float(part[4]), float(part[5])),
        translation_axes=t_axes,
        rotation_axes=r_axes,
        symmetry=sym,
        cantilever=cant,
        symmetric_share=share,
    )


@dataclass(frozen=True)
class CantileverMode:
    """One cantilever (interface-fixed) mode of an appendage type.

    ``effective_mass`` = delta0 components squared [kg] (per appendage-frame axis),
    ``effective_inertia`` = delta1 components squared [kg m^2] (about the interface point).
    """

    appendage_type: str
    index: int
    name: str
    frequency_hz: float
    damping: float
    translational_coupling: tuple[float, float, float]
    rotational_coupling: tuple[float, float, float]
    effective_mass: tuple[float, float, float]
    effective_inertia: tuple[float, float, float]


def cantilever_table(desc: SpacecraftDescription) -> tuple[CantileverMode, ...]:
    """The cantilever modes of every appendage type in the description."""
    out: list[CantileverMode] = []
    seen: set[str] = set()
    for a in desc.appendages:
        if a.type_name in seen:
            continue
        seen.add(a.type_name)
        md = a.modes
        for j in range(md.count):
            d0 = md.translational_coupling[:, j]
            d1 = md.rotational_coupling[:, j]
            out.append(CantileverMode(
                a.type_name, j + 1, md.names[j], float(md.frequency_hz[j]),
                float(md.damping[j]),
                (float(d0[0]), float(d0[1]), float(d0[2])),
                (float(d1[0]), float(d1[1]), float(d1[2])),
                (float(d0[0] ** 2), float(d0[1] ** 2), float(d0[2] ** 2)),
                (float(d1[0] ** 2), float(d1[1] ** 2), float(d1[2] ** 2)),
            ))
    return tuple(out)
