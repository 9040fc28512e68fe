"""ANFIS (Jang 1993): first-order Sugeno fuzzy inference learned from data, our own numpy implementation.

One MISO model y = f(z): grid partition of the inputs with generalized-bell membership functions (MFs)
`eta(z) = 1 / (1 + |(z - c)/a|^(2b))`, one rule per MF combination (rule weight = product of its MFs,
normalized over the rules) and a first-order consequent per rule, `y = sum_i mu_i(z) [z, 1] . theta_i`.

Numerics (what keeps this robust on real data):
- inputs are scaled to [0, 1] by the training range; MF parameters live in those units and are clipped to
  `AnfisSettings` bounds after every update (widths and centres stay sane, shapes stay smooth, b >= 1);
- MFs are evaluated in the log domain (`log_bell`) and normalized by a log-sum-exp per input (`Grid`), so
  nothing over- or underflows however far z is from the data;
- consequents are ridge-regularized toward the global affine (ARX) least-squares fit: we solve for the
  deviation theta_i - theta_arx, so rules the data barely covers fall back to the ARX model, not to zero;
- control-oriented final solve: once the premises are trained, the consequents are solved once more on all
  training samples with a derivative-consistency penalty (`AnfisSettings.consistency`), so the blended
  consequents are close to the model's local linearization and not only reproduce its output.

Training methods (`AnfisSettings.method`):
- `hybrid`: Jang's hybrid learning as in MATLAB's `anfis` (the paper's tool): each epoch, least squares for
  the consequents, then one normalized gradient step on the premises; step size x1.1 after 4 consecutive error
  decreases, x0.9 after two up-down alternations (at least 4 epochs between changes);
- `lm` (default): Levenberg-Marquardt on the premises with the consequents re-solved by least squares at
  every trial point (variable projection, Kaufman's Jacobian). Converges in far fewer epochs.
Both stop early on the checking set (the best checking-error epoch is kept) and are deterministic.
"""
from __future__ import annotations

import contextlib
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg import cho_factor, cho_solve

try:  # optional: limits BLAS to one thread while training (see `_one_blas_thread`)
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - without it BLAS keeps its own thread count
    threadpool_limits = None

_TINY = 1e-150
"""Added to |u| before its log so an input exactly at an MF centre gives a finite (very negative) log."""


@dataclass(frozen=True)
class AnfisSettings:
    """How one ANFIS sub-model is structured and trained (inputs scaled to [0, 1] by the training range)."""

    mfs: int | tuple[int, ...] = 2
    """Generalized-bell MFs per input: one count for all inputs, or one per input (grid partition:
    the rules are all MF combinations, prod(counts) of them)."""
    method: str = "lm"
    """`lm` (Levenberg-Marquardt + least squares, default) or `hybrid` (Jang's method, the paper's)."""
    epochs: int = 40
    """Largest number of premise updates (LM iterations or hybrid epochs)."""
    patience: int = 6
    """Early stopping: stop after this many epochs without a new best checking error."""
    ridge: float = 1e-7
    """Ridge weight pulling each rule's consequent toward the ARX fit, relative to the mean diagonal of the
    least-squares normal matrix at uniform rule weights (independent of the data size and the rule count)."""
    step_size: float = 0.01
    """Hybrid: initial length of the normalized gradient step (MATLAB's default)."""
    step_increase: float = 1.1
    step_decrease: float = 0.9
    damping: float = 1.0
    """LM: initial Marquardt damping (relative to the diagonal of the Gauss-Newton matrix); a cautious start
    keeps the first steps in the initial basin (small values jump to poorer local minima)."""
    consistency: float = 1e-5
    """Weight of the derivative-consistency penalty in the final consequent solve (after the premises are
    trained): the part of the model's derivative that comes from the rule weights (rather than from the
    consequents) is penalized, so the blended consequents approximate the local linearization (what a
    TS-MPC predicting with A(zeta), B(zeta) relies on). 0: plain ANFIS.
    Without it, ANFIS is free to model, e.g., the yaw response to steering through the steering MFs, and the
    blended B(zeta) then misses most of d omega+/d delta although x+ itself is accurate."""
    consistency_samples: int = 4000
    """The penalty is evaluated on at most this many training samples (an even stride)."""
    premise_samples: int | None = 20000
    """Premises are trained on at most this many training samples (an even stride through the set); the
    final consequents are then solved on all of them. Premises are few (3 per MF) and need far less data
    than the consequents (6 per rule); this keeps training time flat in the data size. None: every sample."""
    tol: float = 1e-6
    """Stop when an epoch lowers the training cost by less than this fraction."""
    width_bounds: tuple[float, float] = (0.05, 2.0)
    """Bounds of the MF widths a (scaled units, the training range is 1)."""
    shape_bounds: tuple[float, float] = (1.0, 8.0)
    """Bounds of the MF shapes b (b >= 1 keeps every MF continuously differentiable)."""
    centre_margin: float = 0.25
    """MF centres stay inside [-margin, 1 + margin]."""

    def __post_init__(self) -> None:
        if self.method not in ("lm", "hybrid"):
            raise ValueError(f"method must be 'lm' or 'hybrid', not {self.method!r}")
        if (min(np.atleast_1d(self.mfs)) < 1 or self.epochs < 0 or self.patience < 1 or self.ridge < 0
                or self.consistency < 0):
            raise ValueError("need mfs >= 1, epochs >= 0, patience >= 1, ridge >= 0, consistency >= 0")
        if not 1.0 <= self.shape_bounds[0] <= self.shape_bounds[1]:
            raise ValueError("shape_bounds must satisfy 1 <= low <= high")
        if not 0.0 < self.width_bounds[0] <= self.width_bounds[1]:
            raise ValueError("width_bounds must satisfy 0 < low <= high")

    def counts(self, n_inputs: int) -> tuple[int, ...]:
        """MFs per input for n_inputs inputs."""
        if isinstance(self.mfs, int):
            return (self.mfs,) * n_inputs
        if len(self.mfs) != n_inputs:
            raise ValueError(f"mfs has {len(self.mfs)} counts for {n_inputs} inputs")
        return tuple(int(n) for n in self.mfs)


@dataclass(frozen=True)
class Grid:
    """Grid partition of the inputs: which input each MF belongs to, and which MFs each rule combines.

    MFs are numbered input by input; rules enumerate the MF combinations with the last input varying fastest.
    """

    counts: tuple[int, ...]
    """MFs per input."""

    mf_input: np.ndarray = field(init=False, repr=False, compare=False)
    """(K,) input index of each MF."""
    offsets: np.ndarray = field(init=False, repr=False, compare=False)
    """(n,) index of each input's first MF."""
    selector: np.ndarray = field(init=False, repr=False, compare=False)
    """(K, R) 0/1: rule r uses MF k; rule r's log weight is `log_eta @ selector[:, r]`."""

    def __post_init__(self) -> None:
        combos = np.array(list(itertools.product(*(range(n) for n in self.counts))))  # (R, n_inputs)
        offsets = np.concatenate([[0], np.cumsum(self.counts)[:-1]]).astype(int)
        selector = np.zeros((sum(self.counts), len(combos)))
        for o, off in enumerate(offsets):
            selector[off + combos[:, o], np.arange(len(combos))] = 1.0
        object.__setattr__(self, "mf_input", np.repeat(np.arange(len(self.counts)), self.counts))
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "selector", selector)

    @property
    def rules(self) -> int:
        return self.selector.shape[1]

    def weights(self, log_eta: np.ndarray) -> np.ndarray:
        """Normalized rule weights (..., R) from per-MF log memberships (..., K).

        For a grid the normalization factorizes over the inputs: each input's memberships are normalized
        by their log-sum-exp, and a rule's weight is the product of its inputs' normalized memberships.
        Every factor is <= 1 and one MF per input is >= 1/counts, so nothing over- or underflows.
        """
        lse = np.logaddexp.reduceat(log_eta, self.offsets, axis=-1)
        return np.exp((log_eta - lse.take(self.mf_input, axis=-1)) @ self.selector)


def log_bell(z: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """log eta(z) of generalized-bell MFs, and L = log u^2 with u = (z - c)/a (both broadcast)."""
    return log_bell_u((z - c) / a, b)


def log_bell_u(u: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """log eta = -log(1 + |u|^(2b)) and L = log u^2 at normalized distances u = (z - c)/a.

    Evaluated as -logaddexp(0, b L): finite for any finite u (about -2b log|u| far out, 0 at the centre).
    """
    big_l = 2.0 * np.log(np.abs(u) + _TINY)  # log|u| cannot overflow, unlike log(u^2)
    return -np.logaddexp(0.0, b * big_l), big_l


def dlog_bell_dz(u: np.ndarray, a: np.ndarray, b: np.ndarray, log_eta: np.ndarray,
                 big_l: np.ndarray) -> np.ndarray:
    """d log eta / dz = -(2b/a) sign(u) |u|^(2b-1) eta at u = (z - c)/a, from `log_bell_u`'s outputs.

    Evaluated in the log domain: no overflow far out, exactly 0 at the centre (b >= 1)."""
    return -(2.0 * b / a) * np.sign(u) * np.exp((b - 0.5) * big_l + log_eta)


@dataclass
class Anfis:
    """A trained MISO ANFIS. Parameters are in scaled input units: z_s = (z - lo) / scale."""

    lo: np.ndarray
    """(n,) input offsets (training minimum)."""
    scale: np.ndarray
    """(n,) input scales (training range)."""
    counts: tuple[int, ...]
    """MFs per input."""
    a: np.ndarray
    """(K,) MF widths."""
    b: np.ndarray
    """(K,) MF shapes."""
    c: np.ndarray
    """(K,) MF centres."""
    theta: np.ndarray
    """(R, n+1) consequents on the scaled regressor [z_s, 1]."""
    theta_arx: np.ndarray
    """(n+1,) the global affine fit the consequents are regularized toward."""
    history: dict = field(default_factory=dict)
    """Training record: per-epoch train/check RMSE, chosen epoch, method."""
    consequents: Consequents | None = field(default=None, repr=False, compare=False)
    """The final least-squares system of the consequents (the premises fixed), to solve again with more ridge on
    chosen rules (`Consequents.solve`); None for a model not trained here."""

    def __post_init__(self) -> None:
        self.grid = Grid(tuple(self.counts))

    def scaled(self, z: np.ndarray) -> np.ndarray:
        return (np.asarray(z, dtype=float) - self.lo) / self.scale

    def weights(self, z: np.ndarray) -> np.ndarray:
        """Normalized rule weights (N, R) at inputs z (N, n)."""
        zs = self.scaled(z)
        log_eta, _ = log_bell(zs[:, self.grid.mf_input], self.a, self.b, self.c)
        return self.grid.weights(log_eta)

    def predict(self, z: np.ndarray) -> np.ndarray:
        """Model output (N,) at inputs z (N, n)."""
        zs = self.scaled(z)
        phi = np.hstack([zs, np.ones((len(zs), 1))])
        return np.einsum("nr,nr->n", self.weights(z), phi @ self.theta.T)

    def physical(self) -> dict[str, np.ndarray]:
        """MFs and consequents in the inputs' own units (what the TS model stores).

        Returns a, b, c (K,) with (z - c)/a unchanged, and theta (R, n+1) on the regressor [z, 1].
        """
        s, lo = self.scale[self.grid.mf_input], self.lo[self.grid.mf_input]
        lin = self.theta[:, :-1] / self.scale
        const = self.theta[:, -1] - lin @ self.lo
        return {"a": self.a * s, "b": self.b.copy(), "c": lo + self.c * s, "theta": np.hstack([lin, const[:, None]])}


@dataclass(frozen=True, eq=False)
class Consequents:
    """The normal equations of the consequent deviations theta - theta_arx at fixed premises (ridge and
    consistency penalty included): `solve(extra)` adds a ridge of `extra[i]` times the mean diagonal on the
    coefficients of rule i, pulling those rules toward the ARX fit (identification bounds the vertex systems
    this way)."""

    gram: np.ndarray
    """(R (n+1), R (n+1)) normal matrix."""
    rhs: np.ndarray
    """(R (n+1),) right-hand side."""
    theta_arx: np.ndarray
    """(n+1,) the global affine fit."""

    def solve(self, extra: np.ndarray | None = None) -> np.ndarray:
        """Consequents theta (R, n+1) with the extra per-rule ridge (R,) (relative to the mean diagonal)."""
        n_coef = len(self.theta_arx)
        gram = self.gram
        if extra is not None and np.any(extra):
            gram = gram.copy()
            gram[np.diag_indices_from(gram)] += np.repeat(extra, n_coef) * np.trace(self.gram) / len(self.gram)
        dev = cho_solve(cho_factor(gram, lower=True, check_finite=False), self.rhs, check_finite=False)
        return self.theta_arx + dev.reshape(-1, n_coef)


class _Problem:
    """The separable least-squares problem of one training set: premises p -> optimal consequents, cost."""

    def __init__(self, zs: np.ndarray, y: np.ndarray, counts: tuple[int, ...], ridge: float,
                 consistency: float = 0.0, consistency_samples: int = 4000):
        self.zs, self.y = zs, y
        self.grid = Grid(counts)
        self.mf_input, self.selector = self.grid.mf_input, self.grid.selector
        self.phi = np.hstack([zs, np.ones((len(zs), 1))])
        self.theta_arx = np.linalg.lstsq(self.phi, y, rcond=None)[0]
        self.y0 = y - self.phi @ self.theta_arx
        self.k, self.r_count = self.selector.shape
        # mean diagonal of the normal matrix with uniform rule weights (a fixed scale for the ridge weight)
        self.reg = ridge * float(np.sum(self.phi ** 2)) / (self.r_count ** 2 * self.phi.shape[1])
        stride = max(1, math.ceil(len(y) / consistency_samples))
        self.z_cons, self.phi_cons = zs[::stride], self.phi[::stride]
        self.cons = consistency * len(y) / max(len(self.z_cons), 1)  # per-sample weight, like the residual

    def split(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return p[: self.k], p[self.k: 2 * self.k], p[2 * self.k:]

    def evaluate(self, p: np.ndarray, consistent: bool = False) -> dict:
        """Solve the consequents at premises p: weights, design matrix, its factor, theta (R, n+1), residual.

        consistent: add the derivative-consistency penalty (`consistency_gram`) to the least squares.
        """
        a, b, c = self.split(p)
        log_eta, big_l = log_bell(self.zs[:, self.mf_input], a, b, c)
        mu = self.grid.weights(log_eta)
        design = (mu[:, :, None] * self.phi[:, None, :]).reshape(len(mu), -1)
        gram = design.T @ design
        gram[np.diag_indices_from(gram)] += self.reg + 1e-12 * np.trace(gram) / len(gram)
        penalty = self.consistency_gram(p) if consistent and self.cons > 0 else None
        if penalty is not None:
            gram += penalty
        factor = cho_factor(gram, lower=True, check_finite=False)
        rhs = design.T @ self.y0
        dev = cho_solve(factor, rhs, check_finite=False)
        theta = self.theta_arx + dev.reshape(self.r_count, -1)
        rule_out = self.phi @ theta.T  # (N, R)
        y_hat = np.einsum("nr,nr->n", mu, rule_out)
        resid = self.y - y_hat
        cost = float(resid @ resid + self.reg * dev @ dev + (dev @ penalty @ dev if penalty is not None else 0.0))
        return {"p": p, "log_eta": log_eta, "L": big_l, "mu": mu, "design": design, "factor": factor,
                "system": (gram, rhs), "theta": theta, "rule_out": rule_out, "y_hat": y_hat, "resid": resid, "cost": cost}

    def consistency_gram(self, p: np.ndarray) -> np.ndarray:
        """Quadratic penalty (on the consequents) of the part of the model's derivative that comes from the
        weights: sum_i d mu_i/d z_o [z, 1] . theta_i, for every input o, on a subsample.

        Where it vanishes, the blended consequents are the model's local linearization, which is what a
        controller using the blended matrices A(zeta), B(zeta) needs. The term is linear in theta and zero for
        the ARX part (the weights sum to 1), so it penalizes the deviations only.
        """
        a, b, c = self.split(p)
        zk = self.z_cons[:, self.mf_input]
        log_eta, big_l = log_bell(zk, a, b, c)
        mu = self.grid.weights(log_eta)
        d_dz = dlog_bell_dz((zk - c) / a, a, b, log_eta, big_l)  # (M, K)
        one_hot = np.eye(self.zs.shape[1])[self.mf_input]  # (K, n)
        g = np.einsum("mk,ko,kr->omr", d_dz, one_hot, self.selector)  # d log w_r / d z_o
        dmu = mu * (g - np.sum(mu * g, axis=-1, keepdims=True))  # (n, M, R)
        rows = (dmu[..., None] * self.phi_cons[None, :, None, :]).reshape(-1, self.grid.rules * self.phi.shape[1])
        return self.cons * (rows.T @ rows)

    def output_jacobian(self, ev: dict) -> np.ndarray:
        """d y_hat / d p (N, 3K) at fixed consequents: [d/da, d/db, d/dc]."""
        a, b, c = self.split(ev["p"])
        log_eta, big_l = ev["log_eta"], ev["L"]
        spread = (ev["mu"] * (ev["rule_out"] - ev["y_hat"][:, None])) @ self.selector.T  # (N, K)
        d_dz = dlog_bell_dz((self.zs[:, self.mf_input] - c) / a, a, b, log_eta, big_l)
        d_da = (2.0 * b / a) * np.exp(b * big_l + log_eta)  # 2b (1 - eta) / a
        d_db = -np.exp(b * big_l + log_eta) * big_l  # -(1 - eta) log u^2
        return np.hstack([d_da * spread, d_db * spread, -d_dz * spread])


def _initial_premises(counts: tuple[int, ...], settings: AnfisSettings) -> np.ndarray:
    """MATLAB genfis1-like start: centres evenly over [0, 1], widths half the spacing, shape 2."""
    a, c = [], []
    for n in counts:
        c.append(np.linspace(0.0, 1.0, n) if n > 1 else np.array([0.5]))
        a.append(np.full(n, 0.5 / max(n - 1, 1)))
    a_arr, c_arr = np.concatenate(a), np.concatenate(c)
    return _clip(np.concatenate([a_arr, np.full_like(a_arr, 2.0), c_arr]), len(a_arr), settings)


def _clip(p: np.ndarray, k: int, s: AnfisSettings) -> np.ndarray:
    lo = np.concatenate([np.full(k, s.width_bounds[0]), np.full(k, s.shape_bounds[0]), np.full(k, -s.centre_margin)])
    hi = np.concatenate([np.full(k, s.width_bounds[1]), np.full(k, s.shape_bounds[1]), np.full(k, 1 + s.centre_margin)])
    return np.clip(p, lo, hi)


def _rmse(problem_check: _Problem, ev_theta: np.ndarray, p: np.ndarray) -> float:
    """Checking RMSE of premises p with consequents theta."""
    a, b, c = problem_check.split(p)
    log_eta, _ = log_bell(problem_check.zs[:, problem_check.mf_input], a, b, c)
    mu = problem_check.grid.weights(log_eta)
    y_hat = np.einsum("nr,nr->n", mu, problem_check.phi @ ev_theta.T)
    return float(np.sqrt(np.mean((problem_check.y - y_hat) ** 2)))


def _one_blas_thread() -> contextlib.AbstractContextManager:
    """Training does many small factorizations (R(n+1) = 192 unknowns): BLAS threads barely help them, and on
    a machine whose cores are busy their spin-waits make training several times slower. One thread, then."""
    return threadpool_limits(1, user_api="blas") if threadpool_limits else contextlib.nullcontext()


def fit(z: np.ndarray, y: np.ndarray, z_check: np.ndarray, y_check: np.ndarray,
        settings: AnfisSettings = AnfisSettings()) -> Anfis:
    """Train one MISO ANFIS on (z (N, n), y (N,)) with early stopping on (z_check, y_check)."""
    z, y = np.asarray(z, dtype=float), np.asarray(y, dtype=float)
    lo = z.min(axis=0)
    scale = np.where(np.ptp(z, axis=0) > 0, np.ptp(z, axis=0), 1.0)
    counts = settings.counts(z.shape[1])
    full = _Problem((z - lo) / scale, y, counts, settings.ridge, settings.consistency, settings.consistency_samples)
    stride = 1 if settings.premise_samples is None else max(1, math.ceil(len(y) / settings.premise_samples))
    train = full if stride == 1 else _Problem(full.zs[::stride], y[::stride], counts, settings.ridge)
    check = _Problem((np.asarray(z_check, dtype=float) - lo) / scale, np.asarray(y_check, dtype=float),
                     counts, 0.0)
    run = _train_lm if settings.method == "lm" else _train_hybrid
    with _one_blas_thread():
        best, history = run(train, check, _initial_premises(counts, settings), settings)
        if train is not full or full.cons > 0:
            best = full.evaluate(best["p"], consistent=True)
            history["check_rmse_final"] = _rmse(check, best["theta"], best["p"])
    a, b, c = train.split(best["p"])
    return Anfis(lo=lo, scale=scale, counts=counts, a=a, b=b, c=c, theta=best["theta"],
                 theta_arx=full.theta_arx, history=history,
                 consequents=Consequents(best["system"][0], best["system"][1], theta_arx=full.theta_arx))


class _EarlyStop:
    """Keeps the evaluation with the best checking error; says when patience is exhausted."""

    def __init__(self, check: _Problem, patience: int):
        self.check, self.patience = check, patience
        self.best: dict[str, Any] = {}
        self.best_err, self.best_epoch, self.since = np.inf, -1, 0
        self.train_rmse: list[float] = []
        self.check_rmse: list[float] = []

    def record(self, ev: dict, epoch: int) -> bool:
        """Record epoch `epoch`; True when training should stop."""
        err = _rmse(self.check, ev["theta"], ev["p"])
        self.train_rmse.append(float(np.sqrt(np.mean(ev["resid"] ** 2))))
        self.check_rmse.append(err)
        if err < self.best_err:
            self.best, self.best_err, self.best_epoch, self.since = ev, err, epoch, 0
        else:
            self.since += 1
        return self.since >= self.patience

    def history(self, method: str, **extra) -> dict:
        return {"method": method, "train_rmse": self.train_rmse, "check_rmse": self.check_rmse,
                "best_epoch": self.best_epoch, "epochs": len(self.train_rmse) - 1, **extra}


def _train_lm(train: _Problem, check: _Problem, p0: np.ndarray, s: AnfisSettings) -> tuple[dict, dict]:
    """Levenberg-Marquardt on the premises, consequents by least squares at every trial (variable projection)."""
    ev = train.evaluate(p0)
    stop = _EarlyStop(check, s.patience)
    stop.record(ev, 0)
    damping = s.damping
    for epoch in range(1, s.epochs + 1):
        jac = train.output_jacobian(ev)
        w = ev["design"].T @ jac
        hess = jac.T @ jac - w.T @ cho_solve(ev["factor"], w, check_finite=False)  # Kaufman: J' P_perp J
        grad = jac.T @ ev["resid"]
        diag = np.maximum(np.diag(hess), 1e-12 * np.max(np.diag(hess)) + 1e-300)
        accepted = None
        for _ in range(12):
            try:
                step = np.linalg.solve(hess + damping * np.diag(diag), grad)
            except np.linalg.LinAlgError:
                damping *= 4.0
                continue
            trial = train.evaluate(_clip(ev["p"] + step, train.k, s))
            if trial["cost"] < ev["cost"]:
                accepted = trial
                damping = max(damping / 3.0, 1e-9)
                break
            damping *= 4.0
        if accepted is None:
            break
        gain = (ev["cost"] - accepted["cost"]) / ev["cost"]
        ev = accepted
        if stop.record(ev, epoch) or gain < s.tol:
            break
    return stop.best, stop.history("lm")


def _train_hybrid(train: _Problem, check: _Problem, p0: np.ndarray, s: AnfisSettings) -> tuple[dict, dict]:
    """Jang's hybrid learning: least squares forward, normalized gradient step backward, adaptive step size."""
    p, kappa, last_change = p0, s.step_size, 0
    stop = _EarlyStop(check, s.patience)
    errors: list[float] = []
    steps: list[float] = []
    for epoch in range(s.epochs + 1):
        ev = train.evaluate(p)
        errors.append(ev["cost"])
        steps.append(kappa)
        if stop.record(ev, epoch) or epoch == s.epochs:
            break
        e, i = errors, epoch
        if i - last_change >= 4 and e[i] < e[i - 1] < e[i - 2] < e[i - 3] < e[i - 4]:
            kappa, last_change = kappa * s.step_increase, i
        elif (i - last_change >= 4 and e[i] < e[i - 1] and e[i - 1] > e[i - 2]
              and e[i - 2] < e[i - 3] and e[i - 3] > e[i - 4]):
            kappa, last_change = kappa * s.step_decrease, i
        grad = -2.0 * train.output_jacobian(ev).T @ ev["resid"]
        norm = np.linalg.norm(grad)
        if norm == 0.0:
            break
        p = _clip(p - kappa * grad / norm, train.k, s)
    return stop.best, stop.history("hybrid", step_size=steps)
