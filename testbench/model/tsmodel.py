"""The learned Takagi-Sugeno (TS) model of the car: three MISO sub-systems, one per state (docs/model.md).

Sub-system j (output x_j at k+1) has its own generalized-bell MFs on the scheduling vector
zeta = [vx, vy, omega, delta, a] and vertex rows A_ji (1x3), B_ji (1x2), C_ji per rule i:

    x_j+ = sum_i mu_ji(zeta) (A_ji x + B_ji u + C_ji),   mu_ji normalized over the rules of sub-system j.

`matrices(zeta)` returns the blended affine model (row j from sub-system j), which is what TS-MPC and TS-MHE
instantiate along their horizons; at zeta = [x, u] it reproduces `predict(x, u)` exactly. Everything is in
physical units and vectorized over a batch of scheduling points; MFs are evaluated in the log domain
(`testbench.model.anfis.log_bell_u`), so any finite zeta, however far outside `bounds`, gives finite weights
(as long as |zeta - c| / a itself is a finite float).
Outside `bounds` (the data range) the model extrapolates its edge rules: use it inside.

The model file is versioned JSON (`FORMAT`): MF parameters, vertex systems, the training scaling, provenance,
and an optional "terminal" dict (terminal ingredients written by the MPC design, kept untouched here).
"""
from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from testbench.atomic import write_text
from testbench.envelope import INPUT_NAMES, STATE_NAMES, STEP
from testbench.errors import InputError
from testbench.model.anfis import Anfis, Grid, dlog_bell_dz, log_bell_u
from testbench.model.kernels import ts_blend

FORMAT = "testbench.tsmodel/1"
SCHEDULING = STATE_NAMES + INPUT_NAMES
"""Names of the scheduling variables, in order: zeta = [x, u]."""


def _array(name: str, value: Any) -> np.ndarray:
    """A model array as floats; ValueError naming it when it is not a numeric array of one shape."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} is not a numeric array of the expected shape ({exc})") from None


_NUMBER_LIST = re.compile(r"\[\s+([-+0-9.eE,\s]+?)\s+\]")


def _dumps(doc: dict[str, Any]) -> str:
    """Indented JSON with each innermost list of numbers on one line (one vertex row, one MF set per line)."""
    text = json.dumps(doc, indent=1, allow_nan=False)
    return _NUMBER_LIST.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text)


@dataclass
class TSModel:
    """Takagi-Sugeno model x+ = sum_i mu_i(zeta) (A_i x + B_i u + C_i), per-sub-system weights (see module doc)."""

    counts: tuple[int, ...]
    """MFs per scheduling variable (grid partition, R = prod(counts) rules, last variable fastest)."""
    mf_a: np.ndarray
    """(3, K) MF widths per sub-system, physical units (K = sum(counts), MFs numbered variable by variable)."""
    mf_b: np.ndarray
    """(3, K) MF shapes."""
    mf_c: np.ndarray
    """(3, K) MF centres, physical units."""
    A_vertices: np.ndarray
    """(3, R, 3): row of A of sub-system j, rule i."""
    B_vertices: np.ndarray
    """(3, R, 2)."""
    C_vertices: np.ndarray
    """(3, R)."""
    bounds: np.ndarray
    """(5, 2) scheduling-variable range [min, max] (the training data range)."""
    step: float = STEP
    terminal: dict[str, Any] | None = None
    """Terminal ingredients (P, set, gains) stored by the MPC design; opaque to this class."""
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.counts = tuple(int(n) for n in self.counts)
        for name in ("mf_a", "mf_b", "mf_c", "A_vertices", "B_vertices", "C_vertices", "bounds"):
            setattr(self, name, _array(name, getattr(self, name)))
        self.grid = Grid(self.counts)
        self.mf_input = self.grid.mf_input
        k, r = self.grid.selector.shape
        expect = {"mf_a": (3, k), "mf_b": (3, k), "mf_c": (3, k), "A_vertices": (3, r, 3),
                  "B_vertices": (3, r, 2), "C_vertices": (3, r), "bounds": (len(SCHEDULING), 2)}
        for name, shape in expect.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected {shape}")
        if len(self.counts) != len(SCHEDULING):
            raise ValueError(f"counts needs {len(SCHEDULING)} entries, got {len(self.counts)}")
        if np.any(self.mf_a <= 0) or np.any(self.mf_b < 1):
            raise ValueError("MF widths must be > 0 and shapes >= 1")
        self._theta = np.concatenate([self.A_vertices, self.B_vertices, self.C_vertices[:, :, None]], axis=2)
        self._inv_a, self._c_over_a = 1.0 / self.mf_a, self.mf_c / self.mf_a
        self._one_hot = np.eye(len(SCHEDULING))[self.mf_input]  # (K, 5): MF k belongs to input mf_input[k]
        self._selector_t = np.ascontiguousarray(self.grid.selector.T)
        self._rule_mfs = np.ascontiguousarray(np.nonzero(self._selector_t)[1].reshape(r, -1))  # (R, 5): rule i's MF per input, in order

    @property
    def rules(self) -> int:
        return self.grid.rules

    # ---- evaluation -------------------------------------------------------------------------------------
    def _log_eta(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-MF log memberships (N, 3, K), log u^2, and u = (z - c)/a at z (N, 5)."""
        u = z.take(self.mf_input, axis=1)[:, None, :] * self._inv_a - self._c_over_a
        log_eta, big_l = log_bell_u(u, self.mf_b)
        return log_eta, big_l, u

    def _weights(self, z: np.ndarray) -> np.ndarray:
        return self.grid.weights(self._log_eta(z)[0])

    def weights(self, zeta: np.ndarray) -> np.ndarray:
        """Normalized rule weights mu_ji: zeta (5,) -> (3, R); (N, 5) -> (N, 3, R). Each row sums to 1."""
        zeta = np.asarray(zeta, dtype=float)
        mu = self._weights(np.atleast_2d(zeta))
        return mu[0] if zeta.ndim == 1 else mu

    def _blend(self, z: np.ndarray) -> np.ndarray:
        """Blended consequent rows [A_j | B_j | C_j] (N, 3, 6) (compiled: `testbench.model.kernels`)."""
        out = np.empty((len(z), 3, self._theta.shape[2]))
        ts_blend(np.ascontiguousarray(z, dtype=float), self.mf_input, self._inv_a, self._c_over_a, self.mf_b,
                 self._rule_mfs, self._theta, out)
        return out

    def matrices(self, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Blended affine model at zeta: (5,) -> A (3,3), B (3,2), C (3,); (N,5) -> (N,3,3), (N,3,2), (N,3)."""
        zeta = np.asarray(zeta, dtype=float)
        theta = self._blend(np.atleast_2d(zeta))
        if zeta.ndim == 1:
            theta = theta[0]
        return theta[..., :3], theta[..., 3:5], theta[..., 5]

    @staticmethod
    def _zeta(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Scheduling points (N, 5) from x (3,)/(N,3) and u (2,)/(N,2), broadcasting a single row."""
        if x.ndim == 1 and u.ndim == 1:
            return np.concatenate([x, u])[None, :]
        x2, u2 = np.atleast_2d(x), np.atleast_2d(u)
        if len(x2) != len(u2):
            n = max(len(x2), len(u2))
            x2, u2 = np.broadcast_to(x2, (n, x2.shape[1])), np.broadcast_to(u2, (n, u2.shape[1]))
        return np.concatenate([x2, u2], axis=1)

    def predict(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One step: x (3,) or (N, 3), u (2,) or (N, 2) -> x_next with x's shape."""
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        z = self._zeta(x, u)
        theta = self._blend(z)
        out: np.ndarray = (theta[..., :5] @ z[:, :, None])[..., 0] + theta[..., 5]
        return out[0] if x.ndim == 1 and u.ndim == 1 else out

    def _taylor(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Prediction y (N, 3) and its exact Jacobian d y / d zeta (N, 3, 5) at z (N, 5), in one pass."""
        log_eta, big_l, dist = self._log_eta(z)
        mu = self.grid.weights(log_eta)  # (N, 3, R)
        rule_out = np.matmul(self._theta[None, :, :, :5], z[:, None, :, None])[..., 0] + self._theta[..., 5]
        y = (mu * rule_out).sum(-1)
        spread = (mu * (rule_out - y[..., None])) @ self._selector_t  # (N, 3, K)
        d_eta = dlog_bell_dz(dist, self.mf_a, self.mf_b, log_eta, big_l)  # (N, 3, K)
        jac = (mu[:, :, None, :] @ self._theta[..., :5])[:, :, 0, :] + (d_eta * spread) @ self._one_hot
        return y, jac

    def jacobian(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact d x_next/dx (3,3) and d x_next/du (3,2) at (x, u), including the weights' dependence on zeta.

        Batched: x (N,3), u (N,2) -> (N,3,3), (N,3,2).
        """
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        _, jac = self._taylor(self._zeta(x, u))
        if x.ndim == 1 and u.ndim == 1:
            jac = jac[0]
        return jac[..., :3], jac[..., 3:]

    def linearize(self, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """First-order expansion of `predict` at zeta: x+ ~ A x + B u + C, exact at zeta (the MPC's `taylor`).

        zeta (5,) -> A (3,3), B (3,2), C (3,); (N,5) -> (N,3,3), (N,3,2), (N,3). Unlike `matrices`, B here is the
        model's own input sensitivity, including the weights' dependence on delta and a.
        """
        zeta = np.asarray(zeta, dtype=float)
        z = np.atleast_2d(zeta)
        y, jac = self._taylor(z)
        c = y - (jac @ z[:, :, None])[..., 0]
        if zeta.ndim == 1:
            jac, c = jac[0], c[0]
        return jac[..., :3], jac[..., 3:], c

    def vertex_systems(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The paper's vertex systems (A_i (R,3,3), B_i (R,3,2), C_i (R,3)): row j from rule i of sub-system j.

        With one set of weights for all rows they would span the model's polytope; here each row has its own
        weights, so the blended model lies in the product of the rows' hulls, of which these R systems are
        the "diagonal" (docs/model.md)."""
        return (np.swapaxes(self.A_vertices, 0, 1), np.swapaxes(self.B_vertices, 0, 1),
                np.ascontiguousarray(self.C_vertices.T))

    # ---- construction and files ---------------------------------------------------------------------------
    @classmethod
    def from_anfis(cls, subsystems: Sequence[Anfis], *, change: bool, step: float = STEP,
                   provenance: dict[str, Any] | None = None) -> TSModel:
        """TS form of three trained MISO ANFIS models on zeta (inputs [vx, vy, omega, delta, a]).

        `change`: the ANFIS models predict x_j+ - x_j; the identity is folded into A so x+ = A x + B u + C.
        Bounds are the union of the sub-models' training ranges; the scaling used in training is recorded.
        """
        if len(subsystems) != len(STATE_NAMES):
            raise ValueError(f"need {len(STATE_NAMES)} sub-systems, got {len(subsystems)}")
        phys = [s.physical() for s in subsystems]
        theta = np.stack([p["theta"] for p in phys])  # (3, R, 6)
        if change:
            theta[np.arange(3), :, np.arange(3)] += 1.0
        lo = np.min([s.lo for s in subsystems], axis=0)
        hi = np.max([s.lo + s.scale for s in subsystems], axis=0)
        prov = dict(provenance or {})
        prov.setdefault("scaling", {"offset": subsystems[0].lo.tolist(), "scale": subsystems[0].scale.tolist(),
                                    "note": "training scaled zeta to (zeta - offset) / scale; MFs here are in "
                                            "physical units"})
        return cls(counts=subsystems[0].counts, mf_a=np.stack([p["a"] for p in phys]),
                   mf_b=np.stack([p["b"] for p in phys]), mf_c=np.stack([p["c"] for p in phys]),
                   A_vertices=theta[:, :, :3], B_vertices=theta[:, :, 3:5], C_vertices=theta[:, :, 5],
                   bounds=np.stack([lo, hi], axis=1), step=step, provenance=prov)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document (human-readable: MFs per variable, vertex rows per rule)."""
        subs = []
        for j, out in enumerate(STATE_NAMES):
            mfs = [{"variable": SCHEDULING[o], "a": self.mf_a[j, self.mf_input == o].tolist(),
                    "b": self.mf_b[j, self.mf_input == o].tolist(), "c": self.mf_c[j, self.mf_input == o].tolist()}
                   for o in range(len(SCHEDULING))]
            subs.append({"output": out, "membership": mfs, "A": self.A_vertices[j].tolist(),
                         "B": self.B_vertices[j].tolist(), "C": self.C_vertices[j].tolist()})
        doc = {"format": FORMAT, "step": self.step, "states": list(STATE_NAMES), "inputs": list(INPUT_NAMES),
               "scheduling": list(SCHEDULING), "membership_function": "gbell: 1/(1+|(z-c)/a|^(2b))",
               "rule_order": "grid over the MFs of each scheduling variable, last variable varies fastest",
               "counts": list(self.counts), "bounds": self.bounds.tolist(), "subsystems": subs,
               "provenance": self.provenance}
        if self.terminal is not None:
            doc["terminal"] = self.terminal
        return doc

    @classmethod
    def from_dict(cls, doc: dict[str, Any], source: str = "") -> TSModel:
        if doc.get("format") != FORMAT:
            raise InputError(f"not a TS model file (format {doc.get('format')!r}, expected {FORMAT!r})",
                             file=source or None, key="format")
        try:
            subs = doc["subsystems"]
            if [s["output"] for s in subs] != list(STATE_NAMES):
                raise ValueError(f"subsystems must be {list(STATE_NAMES)} in this order")
            mf = {k: np.array([np.concatenate([m[k] for m in s["membership"]]) for s in subs]) for k in "abc"}
            return cls(counts=tuple(doc["counts"]), mf_a=mf["a"], mf_b=mf["b"], mf_c=mf["c"],
                       A_vertices=_array("A_vertices", [s["A"] for s in subs]),
                       B_vertices=_array("B_vertices", [s["B"] for s in subs]),
                       C_vertices=_array("C_vertices", [s["C"] for s in subs]), bounds=_array("bounds", doc["bounds"]), step=float(doc["step"]),
                       terminal=doc.get("terminal"), provenance=doc.get("provenance", {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"invalid TS model file: {exc}", file=source or None) from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> TSModel:
        path = Path(path)
        try:
            doc = json.loads(path.read_text())
        except OSError as exc:
            raise InputError(f"cannot read TS model: {exc.strerror}", file=str(path)) from None
        except json.JSONDecodeError as exc:
            raise InputError(f"TS model is not valid JSON: {exc.msg}", file=str(path), line=exc.lineno) from None
        return cls.from_dict(doc, str(path))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model file atomically (`testbench.atomic.write_text`)."""
        path = Path(path)
        write_text(path, _dumps(self.to_dict()) + "\n")
        return path
