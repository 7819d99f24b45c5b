"""Sliding-window online update of the data-driven model G.

A new sample adds one Hankel column (the window ending at it) and the window of T samples
drops its oldest column. With P = (Phi Phi^T + lambda I)^-1 and G = Y_f Phi^T P, both changes
are rank-one, so P and G follow by Sherman-Morrison in O(rows * (rows + p*N)) work per sample
instead of the O(rows^2 * cols) of a batch refit:

* add (phi, y):     k = P phi / (1 + phi^T P phi);  G += (y - G phi) k^T;  P -= k (P phi)^T
* remove (phi, y):  k = P phi / (1 - phi^T P phi);  G += (G phi - y) k^T;  P += k (P phi)^T

The result equals a batch refit of the current window with the same absolute ridge ``lam``
(to rounding); rounding drift is reset by an exact refit every ``refresh_every`` updates.
The Gram matrix must stay invertible: use noisy (real) data or ``ridge`` > 0.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import blas

from core.errors import ConfigError, DataError, NotPersistentlyExciting
from core.hankel import as_signal
from core.model import DataDrivenModel

__all__ = ["OnlineModel"]


class OnlineModel:
    """Data-driven model over a sliding window of the last T samples.

    Args:
        u: Initial inputs, shape (T, m) [m].
        y: Initial outputs, shape (T, p) [m].
        t_ini: Past window T_ini [samples].
        horizon: Prediction horizon N [samples].
        ridge: Relative ridge of the initial fit; lambda is then frozen [-]. Rank-one
            downdates of a nearly singular Gram matrix amplify rounding: on the LIP walking
            data at T=800 (cond(Phi) 6e5) the drift from a batch refit after 150 updates is
            2.5e-5 with ridge 1e-8 and 0.5-3e-6 with the default 1e-6 (below 1e-6 after 50),
            whose predictions are as good.
        lam: Absolute ridge lambda instead of ``ridge`` [m^2].
        refresh_every: Exact refit of the window after this many updates (0: never), which
            bounds the drift; 50 samples is 0.75-1 s, about the paper's 1.5 s rebuild [-].

    Raises:
        NotPersistentlyExciting: The initial window's Gram matrix is not invertible.
    """

    def __init__(
        self,
        u: object,
        y: object,
        t_ini: int,
        horizon: int,
        ridge: float = 1e-6,
        lam: float | None = None,
        refresh_every: int = 50,
    ) -> None:
        ua, ya = as_signal(u, "u"), as_signal(y, "y")
        if refresh_every < 0:
            raise ConfigError(f"refresh_every must be >= 0, got {refresh_every}")
        first = DataDrivenModel.fit(ua, ya, t_ini, horizon, ridge=ridge, lam=lam)
        if first.method != "cholesky":
            raise NotPersistentlyExciting(
                "the Gram matrix of the initial window is singular or too ill-conditioned for "
                "recursive updates (typical of noise-free data); pass ridge > 0 or use data "
                "with measurement noise",
                method=first.method,
            )
        T, self.m = ua.shape
        self.p = ya.shape[1]
        self.t_ini, self.horizon, self.T = t_ini, horizon, T
        self.depth = t_ini + horizon
        gram = first.gram_upper
        self.lam = ridge * float(np.trace(gram)) / gram.shape[0] if lam is None else lam
        self.ridge = ridge if lam is None else 0.0
        self.refresh_every = refresh_every
        # Samples twice over so any window of T samples is contiguous: [start, start+T).
        self._u = np.empty((2 * T, self.m))
        self._y = np.empty((2 * T, self.p))
        self._u[:T] = self._u[T:] = ua
        self._y[:T] = self._y[T:] = ya
        self._start = 0
        self.updates = 0
        self._col = np.empty(first.G.shape[1])
        self._out = np.empty(first.G.shape[0])
        self._refit()

    # ----------------------------------------------------------------- data access
    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """The current T samples (u, y), oldest first (views; do not modify)."""
        s = self._start
        return self._u[s : s + self.T], self._y[s : s + self.T]

    def _column(self, first: int) -> None:
        """Fills the Hankel column starting at window sample ``first`` into _col/_out."""
        u, y = self.window()
        a, b, L = self.m * self.t_ini, (self.m + self.p) * self.t_ini, self.depth
        self._col[:a] = u[first : first + self.t_ini].ravel()
        self._col[a:b] = y[first : first + self.t_ini].ravel()
        self._col[b:] = u[first + self.t_ini : first + L].ravel()
        self._out[:] = y[first + self.t_ini : first + L].ravel()

    # ----------------------------------------------------------------- updates
    def _refit(self) -> None:
        u, y = self.window()
        model = DataDrivenModel.fit(u, y, self.t_ini, self.horizon, lam=self.lam)
        if model.method != "cholesky":
            raise NotPersistentlyExciting(
                "the sliding window lost excitation (Gram matrix singular); pass ridge > 0 "
                "or excite the gait more",
                method=model.method,
            )
        gram = np.triu(model.gram_upper) + np.triu(model.gram_upper, 1).T
        gram.flat[:: gram.shape[0] + 1] += self.lam
        self._P = np.asfortranarray(np.linalg.inv(gram))
        self._G = np.asfortranarray(model.G)
        self._since_refresh = 0

    def update(self, u_new: object, y_new: object) -> None:
        """Appends one sample and drops the oldest; G follows by two rank-one updates.

        Args:
            u_new: New input sample, shape (m,) [m].
            y_new: New output sample, shape (p,) [m].

        Raises:
            DataError: Wrong shape or non-finite sample (the model is left unchanged).
            NotPersistentlyExciting: The window lost excitation (seen at a refresh).
        """
        un = np.asarray(u_new, dtype=float).reshape(-1)
        yn = np.asarray(y_new, dtype=float).reshape(-1)
        if un.shape != (self.m,) or yn.shape != (self.p,):
            raise DataError(
                f"update needs u_new ({self.m},) and y_new ({self.p},), got {un.shape} and "
                f"{yn.shape}"
            )
        if not (np.isfinite(un).all() and np.isfinite(yn).all()):
            raise DataError("update sample contains NaN/inf; it was not applied")
        self._column(0)  # the oldest column, dropped below
        old_col, old_out = self._col.copy(), self._out.copy()
        s, T = self._start, self.T
        self._u[s] = self._u[s + T] = un
        self._y[s] = self._y[s + T] = yn
        self._start = (s + 1) % T
        self._column(T - self.depth)  # the newest column
        # A rank-one step that refits (lost definiteness) already covers the new window.
        if self._rank_one(self._col, self._out, +1.0):
            self._rank_one(old_col, old_out, -1.0)
        self.updates += 1
        self._since_refresh += 1
        if self.refresh_every and self._since_refresh >= self.refresh_every:
            self._refit()

    def _rank_one(self, col: np.ndarray, out: np.ndarray, sign: float) -> bool:
        """Adds (sign +1) or removes (-1) one column; False when it had to refit instead."""
        P, G = self._P, self._G
        Pc = P @ col
        den = 1.0 + sign * float(col @ Pc)
        if den <= 1e-12:
            self._refit()  # downdate lost positive definiteness: exact refit of the window
            return False
        k = Pc / den
        resid = sign * (out - G @ col)
        blas.dger(1.0, resid, k, a=G, overwrite_a=1)
        blas.dger(-sign, k, Pc, a=P, overwrite_a=1)
        return True

    def refresh(self) -> None:
        """Exact batch refit of the current window (resets rounding drift)."""
        self._refit()

    # ----------------------------------------------------------------- results
    @property
    def G(self) -> np.ndarray:
        """Current G (a read-only view, valid until the next update)."""
        view = self._G.view()
        view.setflags(write=False)
        return view

    def model(self) -> DataDrivenModel:
        """A snapshot of the current model (a copy of G), for the planner."""
        return DataDrivenModel(
            G=np.ascontiguousarray(self._G),
            t_ini=self.t_ini,
            horizon=self.horizon,
            m=self.m,
            p=self.p,
            method="online",
            ridge=self.ridge,
            samples=self.T,
        )
