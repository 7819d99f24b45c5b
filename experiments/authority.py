"""How much CoP authority a fitted G has, across ridges: the check behind the DDPC tuning.

G's CoP authority (:func:`store.fitting.cop_authority`) is the CoM change it predicts at the
horizon end for a CoP held 1 cm further along x or y, against the linear inverted pendulum's
(negative: the CoM is pushed away from the CoP). DDPC plans through exactly this gain: a G
with a weak or wrong-signed one plans almost nothing (or the wrong thing).

On closed-loop collection data the CoP is largely a function of the CoM state (the low-level
controller makes it so), and what varies independently of the state is mostly the sensors'
noise, which does not move the CoM: least squares then attenuates the gain, and the ridge
(which damps the weakly excited directions) removes what is left. An exogenous excitation of
the CoM target (:mod:`sim.excitation`) moves the CoP independently of the state and restores
it. :func:`authority_rows` measures that, one fit per ridge, with the fit's held-out error,
ranks and conditioning beside the gain (``scripts/g_authority.py`` runs it on tuning models).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from sim.collect import Samples
from store.fitting import FitSpec, fit_episodes

__all__ = ["AuthorityRow", "authority_rows"]


@dataclass(frozen=True)
class AuthorityRow:
    """One fit of G: its CoP authority and the fit's diagnostics."""

    ridge: float
    """Relative ridge of the fit [-]."""
    g_x: float
    """G's CoM x change at the horizon end for a held 1 cm CoP step in x [m]."""
    g_y: float
    """The same in y [m]."""
    lip: float
    """The LIP's value (both axes) [m]."""
    holdout_rms_xy: float
    """Held-out N-step prediction RMS of the x/y outputs (nan: no held-out window) [m]."""
    input_rank: int
    """Rank of the input Hankel rows [-] (persistency of excitation needs ``input_rows``)."""
    input_rows: int
    """m * (T_ini + N) [-]."""
    phi_rank: int
    """Numerical rank of Phi = [U_p; Y_p; U_f] [-]."""
    phi_rows: int
    """Rows of Phi [-]."""
    cond: float
    """sigma_max / sigma_rank of Phi [-]."""

    @property
    def ratio_x(self) -> float:
        """g_x / lip (1: the LIP's authority; negative: the wrong sign) [-]."""
        return self.g_x / self.lip

    @property
    def ratio_y(self) -> float:
        """g_y / lip [-]."""
        return self.g_y / self.lip

    def as_dict(self) -> dict:
        """JSON-ready dict (the ratios included)."""
        return {**asdict(self), "ratio_x": self.ratio_x, "ratio_y": self.ratio_y}


def authority_rows(samples: list[Samples], ridges: tuple[float, ...],
                   base: FitSpec | None = None) -> list[AuthorityRow]:
    """One fit of G per ridge on the same episodes; the authority and diagnostics of each.

    Args:
        samples: Collection episodes on the fit's dt grid (:func:`store.pipeline.samples_of`).
        ridges: The relative ridges to fit with [-].
        base: Every other fit setting (default :class:`store.fitting.FitSpec`).

    Raises:
        DataError: The episodes cannot be fitted (too few samples, mixed dt).
        NotPersistentlyExciting: Their input rows are rank-deficient.
    """
    base = base or FitSpec()
    rows = []
    for ridge in ridges:
        rep = fit_episodes(samples, replace(base, ridge=ridge))
        a, h = rep.authority, rep.holdout
        rows.append(AuthorityRow(
            ridge=ridge, g_x=a.g_x, g_y=a.g_y, lip=a.lip,
            holdout_rms_xy=float("nan") if h is None else h.rms_xy,
            input_rank=rep.input_rank, input_rows=rep.input_rows, phi_rank=rep.phi_rank,
            phi_rows=rep.phi_rows, cond=rep.cond))
    return rows
