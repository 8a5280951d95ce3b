"""Evaluation of fitted multi-output surrogates: every output at once, on standardised inputs.

- :class:`IsoPredictor`: the paper's LS-SVM and SVR (one isotropic RBF width per output); outputs
  that share a width share one kernel matrix.
- :class:`ARDPredictor`: the ARD kernels (GP, LS-SVM-ARD), one kernel matrix per output, and the
  GP's predictive standard deviation.

The GP variance is var = c + s - q, q = k*^T (K + s I)^-1 k*. With the eigendecomposition
K = V diag(lambda) V^T (noise-free kernel matrix of the training inputs), q = sum_i p_i^2 /
(lambda_i + s), p = V^T k*. Only the r leading eigenvectors are kept (``std_basis``): the rest
of q lies in [t / (lambda_r+1 + s), t / s] with t = |k*|^2 - sum_{i<=r} p_i^2 computable, so
q is taken at the low end (the variance is never underestimated) and the error is at most
t (1/s - 1/(lambda_r+1 + s)). r is chosen at fit time so that this bound is below the relative
tolerance at the training points; at prediction the bound is computed for every point, and a point
where it exceeds the tolerance (one far from everything the training set resolves) gets the exact
variance from a Cholesky factor (built once, on first need). The cost is n * L * r per output
instead of n * L^2 for the exact form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from railtwin.surrogate.gp import kernel_from_d2, squared_distances_scaled
from railtwin.surrogate.lssvr import squared_distances

_BLAS = None


def blas_controller():
    """One threadpoolctl controller for the process (creating one costs milliseconds)."""
    global _BLAS
    if _BLAS is None:
        from threadpoolctl import ThreadpoolController

        _BLAS = ThreadpoolController()
    return _BLAS


#: Rows evaluated at a time: bounds the kernel buffer (rows x L doubles, 16 MB at L = 496).
CHUNK_ROWS = 4096

#: Multiply-adds of a matrix product below which OpenBLAS runs it on the calling thread anyway
#: (its GEMM_MULTITHREAD_THRESHOLD 4 x 65536): limiting the BLAS threads around such products
#: only costs the limiter's own 30-120 us (the twin's LS-SVM products on 18 wagons are ~0.2e6).
SINGLE_THREAD_WORK = 4 * 65536


def blas_limit(work: int):
    """A context that keeps BLAS on one thread for products of ``work`` multiply-adds (see the
    IsoPredictor notes), or does nothing when the product is too small to be threaded."""
    import contextlib

    if work < SINGLE_THREAD_WORK:
        return contextlib.nullcontext()
    return blas_controller().limit(limits=1, user_api="blas")


def _chunked(fn, Xs: np.ndarray, n_out: int, with_std: bool):
    if Xs.shape[0] <= CHUNK_ROWS:
        return fn(Xs)
    parts = [fn(Xs[i : i + CHUNK_ROWS]) for i in range(0, Xs.shape[0], CHUNK_ROWS)]
    if with_std:
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))
    return np.concatenate(parts)


class IsoPredictor:
    """Isotropic RBF outputs (LS-SVM, SVR): outputs that share a kernel width share one kernel
    matrix, and the squared distances to the training points are computed once per call.

    Speed notes (measured on the 2-core machine under load, 500 x 496 points): the distance product
    takes 16 ms with OpenBLAS's threads contending and 0.8 ms on one thread, so prediction runs
    with BLAS limited to one thread (15 us to switch); the kernel is computed in one reused buffer
    (an exp into a fresh 2 MB array costs 4x more, in page faults)."""

    def __init__(self, X_train: np.ndarray, models: list) -> None:
        L = X_train.shape[0]
        self.X_train = np.ascontiguousarray(X_train)
        self.m = len(models)
        self.intercept = np.array([mo.intercept for mo in models])
        # (coefficient of d2, rows or None for all, coefficients (rows, outs), output columns)
        self.groups: list[tuple[float, np.ndarray | None, np.ndarray, np.ndarray]] = []
        for sigma in sorted({mo.sigma for mo in models}):
            outs = np.array([j for j, mo in enumerate(models) if mo.sigma == sigma])
            rows = np.unique(np.concatenate([models[j].support for j in outs]))
            # A gather of most columns costs as much as computing them: use all rows then.
            if len(rows) > 0.6 * L:
                rows = np.arange(L)
            A = np.zeros((len(rows), len(outs)))
            for c, j in enumerate(outs):
                A[np.searchsorted(rows, models[j].support), c] = models[j].dual_coef
            self.groups.append((-0.5 / (sigma * sigma), None if len(rows) == L else rows, A, outs))

    CHUNK_ROWS = CHUNK_ROWS

    def __call__(self, Xs: np.ndarray) -> np.ndarray:
        return _chunked(self._mean, Xs, self.m, False)

    def mean_and_nearest(self, Xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean (n, m), distance (n,) to the nearest training point): the distances come from
        the squared distances the kernel needs anyway, so the twin's extrapolation flag costs
        no k-d tree query (the expansion |a|² + |b|² - 2 a.b is accurate to ~1e-8 absolute
        near a training point, far below the flag's threshold of a few sample spacings)."""
        parts = [self._mean(Xs[i : i + CHUNK_ROWS], True) for i in range(0, len(Xs), CHUNK_ROWS)]
        if not parts:
            return np.empty((0, self.m)), np.empty(0)
        mean = np.concatenate([p[0] for p in parts])
        return mean, np.sqrt(np.concatenate([p[1] for p in parts]))

    def _mean(self, Xs: np.ndarray, nearest: bool = False):
        L = self.X_train.shape[0]
        with blas_limit(Xs.shape[0] * L * max(Xs.shape[1], self.m)):
            d2 = squared_distances(Xs, self.X_train)
            d2_min = d2.min(axis=1) if nearest else None
            out = np.empty((Xs.shape[0], self.m))
            buf = np.empty_like(d2)
            for coef, rows, A, outs in self.groups:
                if rows is None:
                    K = np.multiply(d2, coef, out=buf)
                else:
                    # a contiguous view of the front of the buffer
                    K = buf.reshape(-1)[: d2.shape[0] * len(rows)].reshape(d2.shape[0], -1)
                    np.take(d2, rows, axis=1, out=K)
                    np.multiply(K, coef, out=K)
                np.exp(K, out=K)
                out[:, outs] = K @ A
        out += self.intercept
        return (out, d2_min) if nearest else out


@dataclass
class ARDOutput:
    """What :class:`ARDPredictor` needs of one output (standardised units)."""

    length_scale: np.ndarray  #: (d,)
    amplitude: float  #: c (1 for LS-SVM-ARD)
    dual_coef: np.ndarray  #: (L,)
    intercept: float  #: b (0 for the GP)
    noise: float = 0.0  #: s (GP only)
    std_basis: np.ndarray | None = None  #: (L, r) leading eigenvectors of K (GP only)
    std_eigenvalues: np.ndarray | None = None  #: (r + 1,) their eigenvalues, then the next one


class ARDPredictor:
    """ARD-kernel outputs, all at once: one product of augmented inputs gives log k of every
    output (log K*_il = x_i . x_l / l^2 - |x_i / l|^2 / 2 - |x_l / l|^2 / 2 + log c, the columns
    of all outputs side by side), one exp, one contraction with the dual coefficients; the std as
    in the module docstring, with one product per output and the reductions over all outputs at
    once. Rows go in blocks of BLOCK_ROWS so that a block (BLOCK_ROWS x L x outputs doubles)
    stays in the core's cache; per-output loops of small numpy calls cost more in call overhead
    than in arithmetic at the twin's 18 wagons."""

    #: Rows per block: 32 x 496 x 20 doubles = 2.5 MB.
    BLOCK_ROWS = 32
    CHUNK_ROWS = CHUNK_ROWS

    def __init__(
        self,
        X_train: np.ndarray,
        outputs: list[ARDOutput],
        kernel: str = "rbf",
        std_rtol: float = 1e-3,
    ) -> None:
        self.X_train = np.ascontiguousarray(X_train, dtype=float)
        self.L, self.d = self.X_train.shape
        L = self.L
        self.kernel = kernel
        self.outputs = outputs
        self.m = len(outputs)
        self.std_rtol = float(std_rtol)
        self.intercept = np.array([o.intercept for o in outputs])
        self.amplitude = np.array([o.amplitude for o in outputs])
        log_c = np.log(self.amplitude)
        right = []
        for o, lc in zip(outputs, log_c):
            inv2 = 1.0 / (o.length_scale * o.length_scale)
            zl2 = (self.X_train * self.X_train) @ inv2
            right.append(
                np.column_stack(
                    [self.X_train * inv2, np.broadcast_to(-0.5 * inv2, (L, self.d)), lc - 0.5 * zl2]
                )
            )
        self._right_t = np.ascontiguousarray(np.vstack(right).T)  # (2d + 1, m L)
        self._log_c_cols = np.repeat(log_c, L)
        self._dual = np.array([o.dual_coef for o in outputs])  # (m, L)
        bases = [o.std_basis for o in outputs if o.std_basis is not None]
        eigs = [o.std_eigenvalues for o in outputs if o.std_eigenvalues is not None]
        self.has_std = len(bases) == len(eigs) == len(outputs)
        self._bases = bases
        if self.has_std:
            ranks = [b.shape[1] for b in bases]
            self._offsets = np.concatenate([[0], np.cumsum(ranks)])
            self._w = np.concatenate(
                [1.0 / (e[:r] + o.noise) for o, e, r in zip(outputs, eigs, ranks)]
            )
            self.noise = np.array([o.noise for o in outputs])
            nxt = np.array([e[r] for e, r in zip(eigs, ranks)])
            self._w_next = 1.0 / (nxt + self.noise)
            self._w_gap = 1.0 / self.noise - self._w_next
        self._chol: dict[int, np.ndarray] = {}
        self.n_exact_rows = 0  #: points that needed the exact variance so far (diagnostics)

    def __call__(self, Xs: np.ndarray, return_std: bool = False):
        if return_std and not self.has_std:
            raise ValueError("these outputs carry no predictive variance")
        n = Xs.shape[0]
        mean = np.empty((n, self.m))
        std = np.empty((n, self.m)) if return_std else None
        B = self.BLOCK_ROWS
        with blas_controller().limit(limits=1, user_api="blas"):
            left = np.column_stack([Xs, Xs * Xs, np.ones(n)])
            buf = np.empty((min(n, B), self.m * self.L))
            P = np.empty((min(n, B), self._offsets[-1])) if return_std else np.empty((0, 0))
            for i in range(0, n, B):
                rows = slice(i, min(n, i + B))
                k = rows.stop - rows.start
                E = self._kernel_block(left[rows], buf[:k])
                E3 = E.reshape(k, self.m, self.L)
                np.einsum("nml,ml->nm", E3, self._dual, out=mean[rows])
                if std is not None:
                    std[rows] = self._std(E3, P[:k])
        mean += self.intercept
        if std is not None:
            return mean, std
        return mean

    def _kernel_block(self, left: np.ndarray, buf: np.ndarray) -> np.ndarray:
        K = np.matmul(left, self._right_t, out=buf)
        if self.kernel == "rbf":
            # rounding can leave log K a few ulps above log c (r^2 slightly below 0): harmless
            # here, one pass saved
            return np.exp(K, out=K)
        # Matern: r^2 = -2 (log K_rbf - log c) >= 0 before its square root
        np.minimum(K, self._log_c_cols, out=K)
        d2 = np.multiply(np.subtract(K, self._log_c_cols, out=K), -2.0, out=K)
        k, _ = kernel_from_d2(d2, self.kernel)
        k3 = k.reshape(k.shape[0], self.m, self.L)
        k3 *= self.amplitude[None, :, None]
        buf[...] = k
        return buf

    def _std(self, E3: np.ndarray, P: np.ndarray) -> np.ndarray:
        off = self._offsets
        for j, basis in enumerate(self._bases):
            # (a product into a column slice of P would bypass BLAS: assign instead)
            P[:, off[j] : off[j + 1]] = E3[:, j, :] @ basis
        P *= P
        kept = np.add.reduceat(P, off[:-1], axis=1)
        P *= self._w
        q = np.add.reduceat(P, off[:-1], axis=1)
        tail = np.einsum("nml,nml->nm", E3, E3)
        tail -= kept
        np.maximum(tail, 0.0, out=tail)
        q += tail * self._w_next
        var = self.amplitude + self.noise - q
        # the error of var is at most tail * w_gap (var errs high); a relative tolerance on std
        bad = tail * self._w_gap > 2.0 * self.std_rtol * np.maximum(var, self.noise)
        if bad.any():
            self._fill_exact(var, bad, E3)
        return np.sqrt(np.maximum(var, 0.0))

    def _fill_exact(self, var: np.ndarray, bad: np.ndarray, E3: np.ndarray) -> None:
        """``var[bad]`` = the exact variance, from the kernel rows E3 (n, m, L)."""
        # one triangular solve per output over all its flagged rows (many right-hand sides
        # in one BLAS-3 call instead of one call per point)
        for j in np.flatnonzero(bad.any(axis=0)).tolist():
            rows = np.flatnonzero(bad[:, j])
            var[rows, j] = self._exact_var(j, E3[rows, j, :])
        self.n_exact_rows += int(bad.any(axis=1).sum())

    def exact_var(self, Xs: np.ndarray, bad: np.ndarray) -> np.ndarray:
        """The exact variance (n, m), standardised units, at the entries ``bad`` (n, m) of the
        standardised points ``Xs`` (n, d), NaN elsewhere: what :meth:`_std` computes where the
        low-rank bound exceeds the tolerance, for the twin's native engine
        (:class:`railtwin._core.ArdTwinKernel`), which evaluates everything else and flags
        those entries."""
        n = Xs.shape[0]
        var = np.full((n, self.m), np.nan)
        B = self.BLOCK_ROWS
        with blas_controller().limit(limits=1, user_api="blas"):
            left = np.column_stack([Xs, Xs * Xs, np.ones(n)])
            buf = np.empty((min(n, B), self.m * self.L))
            for i in range(0, n, B):
                rows = slice(i, min(n, i + B))
                k = rows.stop - rows.start
                E3 = self._kernel_block(left[rows], buf[:k]).reshape(k, self.m, self.L)
                self._fill_exact(var[rows], bad[rows], E3)
        return var

    def _exact_var(self, j: int, Ks: np.ndarray) -> np.ndarray:
        o = self.outputs[j]
        chol = self._chol.get(j)
        if chol is None:
            Z = self.X_train / o.length_scale
            Kt, _ = kernel_from_d2(squared_distances_scaled(Z, Z), self.kernel)
            Kt *= o.amplitude
            Kt[np.diag_indices(self.L)] = o.amplitude + o.noise
            chol = self._chol[j] = scipy.linalg.cholesky(Kt, lower=True, check_finite=False)
        v = scipy.linalg.solve_triangular(chol, Ks.T, lower=True, check_finite=False)
        return o.amplitude + o.noise - np.einsum("ij,ij->j", v, v)
