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

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from flexctl.errors import ParameterError
from flexctl.spacecraft.assembly import HybridModel, RotationalModel, SecondOrderModel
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
    "modal_arrays",
    "labelling_for",
    "cantilever_table",
]

Array = NDArray[np.float64]
COUPLING_THRESHOLD = 1e-3
AXES_TRANSLATION = ("x", "y", "z")
AXES_ROTATION = ("roll", "pitch", "yaw")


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
            d1, d2 = model.delta
            plus = ((d1 + d2) ** 2).sum(axis=0)
            minus = ((d1 - d2) ** 2).sum(axis=0)
            c = np.where(plus <= minus, 1.0, -1.0)
            eye = np.eye(n)
            S = np.block([[s * eye, s * np.diag(c)], [s * eye, -s * np.diag(c)]])
            names = apps[0].modes.names
            return Labelling(S, names + names, (True,) * n + (False,) * n)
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


def _rigid_classes(r_shapes: Array, tmap: Array, rmap: Array) -> tuple[list[int], list[str]]:
    """Order (translations x, y, z, then rotations roll, pitch, yaw) and names of rigid modes."""
    t, q = tmap @ r_shapes, rmap @ r_shapes
    is_rot = (q**2).sum(axis=0) > (t**2).sum(axis=0)
    axis = np.where(is_rot, np.argmax(np.abs(q), axis=0), np.argmax(np.abs(t), axis=0))
    keys = [(int(r), int(a)) for r, a in zip(is_rot, axis, strict=True)]
    order = sorted(range(len(keys)), key=lambda k: keys[k])
    names = [("rigid rotation " + AXES_ROTATION[keys[k][1]]) if keys[k][0]
             else ("rigid translation " + AXES_TRANSLATION[keys[k][1]]) for k in order]
    return order, names


def modal_table(model: SecondOrderModel, *, labelling: Labelling | None = None) -> ModalTable:
    """System modes of a second-order model (full, rotational, paddle-frame or reduced).

    Parameters
    ----------
    model
        :class:`~flexctl.spacecraft.assembly.HybridModel`, ``RotationalModel``,
        ``PaddleFrameModel`` or ``ReducedModel`` (any
        :class:`~flexctl.spacecraft.assembly.SecondOrderModel`).
    labelling : Labelling, optional
        Naming basis; default :func:`labelling_for` the model.
    """
    nr = model.n_rigid
    lab = labelling if labelling is not None else labelling_for(model)
    tmap, rmap = model.translation_map(), model.rotation_map()
    omega_e, lam, phi = modal_arrays(model.M, model.D, model.K, nr)
    r_order, rigid_names = _rigid_classes(phi[:nr, :nr], tmap, rmap)
    phi[:, :nr] = phi[:, r_order]
    n = phi.shape[0]
    ne = n - nr
    tm = np.zeros((6, nr))
    tm[:3], tm[3:] = tmap, rmap
    body = tm @ phi[:nr]  # (6, n) body motion of each mode
    b2 = body**2
    # Phi Phi^T = M^-1: the body accelerances are sums of squared body amplitudes
    f_hf = b2.sum(axis=1)
    f_lf = b2[:, :nr].sum(axis=1)
    active = f_lf > 1e-300  # axes the model represents (no translation in rotational models)
    scale = np.zeros(6)
    scale[active] = 1.0 / (f_lf[active] * f_hf[active])
    meff = b2 * scale[:, None]
    lf_inv = np.zeros(6)
    lf_inv[active] = 1.0 / f_lf[active]
    meff[:, :nr] = b2[:, :nr] * (lf_inv**2)[:, None]  # rigid: the rigid-body mass they carry
    part = meff * f_lf[:, None]
    coupled = part >= COUPLING_THRESHOLD
    # naming
    energy = (lab.S @ phi[nr:, nr:]) ** 2
    groups = list(dict.fromkeys(lab.group))
    gpos = {gname: i for i, gname in enumerate(groups)}
    onehot = np.zeros((len(groups), ne))
    onehot[[gpos[gname] for gname in lab.group], np.arange(ne)] = 1.0
    dominant = np.argmax(onehot @ energy, axis=0)
    has_sym = any(x is not None for x in lab.symmetric)
    sym_mask = np.array([x is True for x in lab.symmetric], dtype=float)
    sym_share = (sym_mask @ energy) / energy.sum(axis=0)
    body_l, meff_l, part_l, coup_l = body.T.tolist(), meff.T.tolist(), part.T.tolist(), \
        coupled.T.tolist()
    wn = np.abs(lam)
    f_l = (wn / (2 * math.pi)).tolist()
    z_l = (-lam.real / wn).tolist()
    f0_l = (omega_e / (2 * math.pi)).tolist()
    ss_l = sym_share.tolist()
    modes: list[SystemMode] = []
    for k in range(n):
        if k < nr:
            name, f, zeta, f0, sym, cant, share = rigid_names[k], 0.0, 0.0, 0.0, "rigid", "", 0.0
        else:
            e = k - nr
            cant = groups[int(dominant[e])]
            f, zeta, f0 = f_l[e], z_l[e], f0_l[e]
            if has_sym:
                share = ss_l[e]
                sym = "symmetric" if share >= 2 / 3 else "antisymmetric" if share <= 1 / 3 \
                    else "mixed"
                name = _mode_name(cant, sym)
            else:
                share, sym, name = 0.0, "", cant
        modes.append(_make_mode(k + 1, name, k < nr, f, zeta, f0, body_l[k], meff_l[k],
                                part_l[k], coup_l[k], sym, cant, share))
    omega = np.concatenate([np.zeros(nr), omega_e])
    eig = np.concatenate([np.zeros(nr, dtype=complex), lam])
    return ModalTable(tuple(modes), phi, omega, eig)


def modal_arrays(
    M: Array, D: Array, K: Array, n_rigid: int
) -> tuple[Array, NDArray[np.complex128], Array]:
    """Kernel of :func:`modal_table` (see the module docstring for the method).

    Returns
    -------
    omega_e : ndarray (n - n_rigid,)
        Undamped elastic angular frequencies [rad/s], ascending.
    lam : ndarray (n - n_rigid,) complex
        Damped eigenvalues (upper half plane), matched to ``omega_e`` [1/s].
    phi : ndarray (n, n)
        Mass-normalised undamped shapes, rigid first (eigenvectors of M_rr order).
    """
    nr = n_rigid
    n = M.shape[0]
    ne = n - nr
    mrr, mre, mee = M[:nr, :nr], M[:nr, nr:], M[nr:, nr:]
    g = np.linalg.solve(mrr, mre)  # M_rr^-1 M_re
    schur = mee - mre.T @ g
    w2, psi = sla.eigh(K[nr:, nr:], schur, check_finite=False)
    if np.any(w2 <= 0):
        raise ParameterError("K", float(w2.min()), "elastic stiffness must be positive definite")
    omega_e = np.sqrt(w2)
    big = np.argmax(np.abs(psi), axis=0)  # sign: largest |component| positive
    psi = psi * np.sign(psi[big, np.arange(ne)])
    cd = psi.T @ D[nr:, nr:] @ psi
    a_red = np.zeros((2 * ne, 2 * ne))
    a_red[:ne, ne:] = np.eye(ne)
    a_red[ne:, :ne] = -np.diag(w2)
    a_red[ne:, ne:] = -cd
    lam = np.linalg.eigvals(a_red)
    lam = lam[lam.imag > 0]
    if lam.size != ne:
        raise ParameterError("D", "", "elastic modes must be underdamped", show_value=False)
    lam = lam[np.argsort(np.abs(lam))]
    mu, vr = np.linalg.eigh(mrr)
    phi = np.zeros((n, n))
    phi[:nr, :nr] = vr / np.sqrt(mu)
    phi[:nr, nr:] = -g @ psi
    phi[nr:, nr:] = psi
    return omega_e, np.asarray(lam, dtype=complex), phi


def _make_mode(index: int, name: str, rigid: bool, f: float, zeta: float, f0: float,
               body: list[float], meff: list[float], part: list[float], coupled: list[bool],
               sym: str, cant: str, share: float) -> SystemMode:
    return SystemMode(
        index=index,
        name=name,
        rigid=rigid,
        frequency_hz=f,
        damping=zeta,
        undamped_frequency_hz=f0,
        translation=(body[0], body[1], body[2]),
        rotation=(body[3], body[4], body[5]),
        effective_mass=(meff[0], meff[1], meff[2]),
        effective_inertia=(meff[3], meff[4], meff[5]),
        participation_translation=(part[0], part[1], part[2]),
        participation_rotation=(part[3], part[4], part[5]),
        translation_axes=tuple(AXES_TRANSLATION[a] for a in range(3) if coupled[a]),
        rotation_axes=tuple(AXES_ROTATION[a] for a in range(3) if coupled[3 + a]),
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
