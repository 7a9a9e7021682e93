"""Paddle accelerometers (PACC): the six outputs from the model's accelerations, eq. (107).

For accelerometer ``n`` on appendage ``i`` (south = 0, north = 1 for ETS-VI):

.. code-block:: text

    a^n = s^nT [ C_i x'' + C_i (theta'' x rho^n) + phi^{i n} eta_i'' ],
    rho^n = R_i + C_i^T (r_i + p^n)          (body frame, satellite origin -> sensor)

which is linear in the generalised accelerations ``z'' = [x''; theta''; eta_1''; eta_2''; ...]``
(20 entries for ETS-VI). :func:`pacc_output_matrix` builds that linear map (rows = sensors), so the
outputs are ``a = P(gamma) z''`` (:func:`pacc_outputs`). Small-motion model, as in the source: no
centripetal or gravity terms, sensitive axes fixed in the undeformed paddle frame.

Parameters come from the raw constants (:meth:`PaccParams.from_constants`, with the ETS-VI
direction-cosine matrices of ``ets6.md`` section 2) or from a validated spacecraft description
(:meth:`PaccParams.from_description`, reusing its appendages' direction-cosine laws).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexctl import _validate as v
from flexctl.errors import ParameterError

__all__ = ["PaccParams", "ets6_paddle_dcms", "pacc_output_matrix", "pacc_outputs"]

DcmLaw = Callable[[float], NDArray[np.float64]]


def ets6_paddle_dcms(gamma_rad: float) -> NDArray[np.float64]:
    """ETS-VI paddle direction-cosine matrices ``[C1, C2]`` (``{a} = C {b}``), shape (2, 3, 3).

    ``C1 = [[-sin g, 0, -cos g], [0, 1, 0], [cos g, 0, -sin g]]`` (south),
    ``C2 = [[sin g, 0, cos g], [0, -1, 0], [cos g, 0, -sin g]]`` (north), ``ets6.md`` section 2.
    """
    g = v.finite("gamma_rad", gamma_rad)
    s, c = np.sin(g), np.cos(g)
    c1 = np.array([[-s, 0.0, -c], [0.0, 1.0, 0.0], [c, 0.0, -s]])
    c2 = np.array([[s, 0.0, c], [0.0, -1.0, 0.0], [c, 0.0, -s]])
    return np.stack([c1, c2])


def _frozen(a: ArrayLike) -> NDArray[np.float64]:
    out = np.array(a, dtype=float, copy=True)
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class PaccParams:
    """Accelerometer set (frozen, validated).

    Parameters
    ----------
    mounts : tuple of int
        Appendage index of each sensor (0-based, in the order of the model's modal blocks).
    positions : array_like, shape (S, 3)
        ``p^n`` relative to the undeformed appendage CG, appendage frame [m].
    sensitive_axes : array_like, shape (S, 3)
        ``s^n`` unit vectors, appendage frame.
    mode_shapes : array_like, shape (S, 3, n_modes)
        ``phi`` at each sensor, appendage frame [m per unit modal coordinate].
    interface_points : array_like, shape (A, 3)
        ``R_i`` satellite origin -> interface of appendage ``i``, body frame [m].
    cg_offsets : array_like, shape (A, 3)
        ``r_i`` interface -> undeformed appendage CG, appendage frame [m].
    dcm : callable
        ``gamma [rad] -> (A, 3, 3)`` direction-cosine matrices (default :func:`ets6_paddle_dcms`).
    """

    mounts: tuple[int, ...]
    positions: NDArray[np.float64]
    sensitive_axes: NDArray[np.float64]
    mode_shapes: NDArray[np.float64]
    interface_points: NDArray[np.float64]
    cg_offsets: NDArray[np.float64]
    dcm: DcmLaw = ets6_paddle_dcms

    def __post_init__(self) -> None:
        n = len(self.mounts)
        pos = v.matrix_shape("accelerometers.positions", self.positions, (n, 3))
        axes = v.matrix_shape("accelerometers.sensitive_axes", self.sensitive_axes, (n, 3))
        norms = np.linalg.norm(axes, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-9):
            raise ParameterError("accelerometers.sensitive_axes", axes.tolist(),
                                 "rows must be unit vectors")
        shapes = v.finite_array("accelerometers.mode_shapes", self.mode_shapes, ndim=3)
        if shapes.shape[:2] != (n, 3):
            raise ParameterError("accelerometers.mode_shapes", shapes.shape,
                                 f"expected {n} x 3 x n_modes", show_value=True)
        ip = v.finite_array("accelerometers.interface_points", self.interface_points, ndim=2)
        cg = v.matrix_shape("accelerometers.cg_offsets", self.cg_offsets, ip.shape)
        if ip.shape[1] != 3:
            raise ParameterError("accelerometers.interface_points", ip.shape, "expected A x 3")
        for k, m in enumerate(self.mounts):
            if isinstance(m, bool) or not isinstance(m, int | np.integer) or not 0 <= m < len(ip):
                raise ParameterError(f"accelerometers.mounts[{k}]", m,
                                     f"must be an appendage index in [0, {len(ip) - 1}]")
        object.__setattr__(self, "mounts", tuple(int(m) for m in self.mounts))
        for name, arr in (("positions", pos), ("sensitive_axes", axes), ("mode_shapes", shapes),
                          ("interface_points", ip), ("cg_offsets", cg)):
            object.__setattr__(self, name, _frozen(arr))
        if not callable(self.dcm):
            raise ParameterError("accelerometers.dcm", self.dcm, "must be callable")

    @property
    def n_modes(self) -> int:
        """Modes per appendage."""
        return int(self.mode_shapes.shape[2])

    @property
    def n_dof(self) -> int:
        """Generalised coordinates of the hybrid model: 6 + A * n_modes."""
        return 6 + len(self.interface_points) * self.n_modes

    @classmethod
    def from_constants(cls, constants: Mapping[str, Any]) -> PaccParams:
        """From the parsed ETS-VI constants (``[accelerometers]`` and ``[paddle]``): sensors
        #1-#3 on the south paddle (index 0), #4-#6 on the north paddle (index 1)."""
        acc = constants.get("accelerometers")
        pad = constants.get("paddle")
        if not isinstance(acc, Mapping) or not isinstance(pad, Mapping):
            raise ParameterError("accelerometers", None,
                                 "the constants need [accelerometers] and [paddle] tables",
                                 show_value=False)
        for key in ("positions", "sensitive_axes", "mode_shapes"):
            if key not in acc:
                raise ParameterError(f"accelerometers.{key}", None, "is missing", show_value=False)
        for key in ("interface_point_south", "interface_point_north", "cg_offset"):
            if key not in pad:
                raise ParameterError(f"paddle.{key}", None, "is missing", show_value=False)
        n = len(acc["positions"])
        if n != 6:
            raise ParameterError("accelerometers.positions", n, "expected 6 sensors")
        return cls(
            mounts=(0, 0, 0, 1, 1, 1),
            positions=v.finite_array("accelerometers.positions", acc["positions"]),
            sensitive_axes=v.finite_array("accelerometers.sensitive_axes", acc["sensitive_axes"]),
            mode_shapes=v.finite_array("accelerometers.mode_shapes", acc["mode_shapes"]),
            interface_points=v.finite_array(
                "paddle.interface_point",
                [pad["interface_point_south"], pad["interface_point_north"]],
            ),
            cg_offsets=v.finite_array("paddle.cg_offset", [pad["cg_offset"], pad["cg_offset"]]),
        )

    @classmethod
    def from_description(cls, desc: Any) -> PaccParams:
        """From a :class:`flexctl.spacecraft.description.SpacecraftDescription` (duck-typed:
        ``appendages`` with ``name``, ``interface_point``, ``cg_offset``, ``dcm(gamma)``;
        ``accelerometers`` with ``mount``, ``position``, ``sensitive_axis``, ``mode_shape``)."""
        apps = tuple(desc.appendages)
        names = [a.name for a in apps]
        accs = tuple(desc.accelerometers)
        if not accs:
            raise ParameterError("accelerometers", (), "the description has no accelerometers")
        mounts = []
        for k, a in enumerate(accs):
            if a.mount not in names:
                raise ParameterError(f"accelerometers[{k}].mount", a.mount,
                                     "must name an appendage")
            mounts.append(names.index(a.mount))

        def law(gamma: float) -> NDArray[np.float64]:
            return np.stack([np.asarray(a.dcm(gamma), dtype=float) for a in apps])

        return cls(
            mounts=tuple(mounts),
            positions=np.array([a.position for a in accs]),
            sensitive_axes=np.array([a.sensitive_axis for a in accs]),
            mode_shapes=np.array([a.mode_shape for a in accs]),
            interface_points=np.array([a.interface_point for a in apps]),
            cg_offsets=np.array([a.cg_offset for a in apps]),
            dcm=law,
        )


def _cross_matrix(r: NDArray[np.float64]) -> NDArray[np.float64]:
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    o = np.zeros_like(x)
    return np.stack([np.stack([o, -z, y], -1), np.stack([z, o, -x], -1),
                     np.stack([-y, x, o], -1)], -2)


def pacc_output_matrix(params: PaccParams, gamma_rad: float) -> NDArray[np.float64]:
    """Linear map from generalised accelerations to PACC outputs at paddle angle ``gamma``.

    Parameters
    ----------
    params : PaccParams
    gamma_rad : float
        Paddle angle [rad].

    Returns
    -------
    ndarray, shape (S, n_dof)
        ``P`` with ``a = P z''`` [m/s^2 per unit of z''];
        ``z'' = [x'' (m/s^2); theta'' (rad/s^2); eta_1''; eta_2''; ...]``.
    """
    c = np.asarray(params.dcm(gamma_rad), dtype=float)
    n_app = len(params.interface_points)
    if c.shape != (n_app, 3, 3):
        raise ParameterError("accelerometers.dcm", c.shape, f"must return {n_app} x 3 x 3")
    nm = params.n_modes
    out = np.zeros((len(params.mounts), params.n_dof))
    for k, i in enumerate(params.mounts):
        ci = c[i]
        rho = params.interface_points[i] + ci.T @ (params.cg_offsets[i] + params.positions[k])
        s_c = params.sensitive_axes[k] @ ci  # s^T C  (3,)
        out[k, 0:3] = s_c
        out[k, 3:6] = -s_c @ _cross_matrix(rho)  # s^T C (theta'' x rho) = -s^T C rho~ theta''
        out[k, 6 + i * nm: 6 + (i + 1) * nm] = params.sensitive_axes[k] @ params.mode_shapes[k]
    return out


def pacc_outputs(matrix: ArrayLike, accelerations: ArrayLike) -> NDArray[np.float64]:
    """PACC outputs ``a = P z''`` [m/s^2].

    Parameters
    ----------
    matrix : array_like, shape (S, n_dof) or (N, S, n_dof)
        From :func:`pacc_output_matrix` (stack per run when gamma differs).
    accelerations : array_like, shape (N, n_dof)
        Generalised accelerations ``z''`` of each run.

    Returns
    -------
    ndarray, shape (N, S)
    """
    p = np.asarray(matrix, dtype=float)
    zdd = np.asarray(accelerations, dtype=float)
    if p.ndim == 2:
        return np.asarray(zdd @ p.T)
    return np.asarray(np.einsum("nsk,nk->ns", p, zdd))
