"""iCEM+TL: iCEM guided by a solved upstream task (the paper's transfer learning).

Two transfers, both zero-shot (nothing is trained downstream; the online optimisation runs as in
iCEM):

1. At t = 0 the sampling mean and std start from the upstream elite distribution of its first
   step instead of the box centre.
2. At every step the best upstream elite sequences of the aligned upstream step are evaluated
   with the downstream reward and compete for the elite set, with quotas
   (shifted, transferred, sampled) = (6, 10, 4) by default: counts cut at K
   (``elite_split_mode = "counts"``, K = 10 keeps no fresh sample) or scaled to K
   (``"scaled"``, at least one fresh sample unless the sampled share is 0).

Alignment in time (not stated in the paper) is an option: ``stop`` (default) transfers upstream
step t while the upstream episode lasts and nothing after; ``clamp`` keeps transferring the last
upstream step's elites; ``phase`` matches the same fraction of the episode.
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.planners.base import ORIGIN_REUSED, ORIGIN_SAMPLED, ORIGIN_TRANSFERRED, Array, Planner
from franka_icem.planners.config import PlannerConfig
from franka_icem.planners.problem import RolloutProblem
from franka_icem.planners.rollout import Rollout
from franka_icem.planners.transfer import TransferLibrary, fit_horizon

__all__ = ["ICEMTL"]

log = logging.getLogger(__name__)


class ICEMTL(Planner):
    """iCEM with transfer from an upstream :class:`TransferLibrary`.

    Args:
        problem: the downstream planning problem.
        library: the upstream library.
        config: planner settings (``config.transfer`` holds the TL options).
        seed: seed or generator.
        episode_length: downstream episode length (needed by the ``phase`` alignment).
        rollout: the component that simulates the candidates (None: a ``BatchRollout``).
    """

    name = "icem-tl"

    def __init__(
        self,
        problem: RolloutProblem,
        library: TransferLibrary,
        config: PlannerConfig | None = None,
        seed: int | np.random.Generator | None = 0,
        episode_length: int | None = None,
        rollout: Rollout | None = None,
    ) -> None:
        if library.elites.shape[-1] != problem.action_dim:
            raise ConfigError(
                f"transfer library {library.task!r} has {library.elites.shape[-1]}-D actions, "
                f"the problem has {problem.action_dim}-D actions"
            )
        self.library = library
        self.episode_length = episode_length
        cfg = config or PlannerConfig(elites=20)
        if cfg.transfer.alignment == "phase" and not episode_length:
            raise ConfigError("transfer alignment 'phase' needs episode_length")
        super().__init__(problem, cfg, seed, extra_capacity=cfg.transfer.num_transferred, rollout=rollout)
        self._note_cut_split()

    def _note_cut_split(self) -> None:
        """Log when ``"counts"`` quotas leave no elite place to a fresh sample at this K."""
        cfg = self.config
        split = cfg.transfer.quotas(cfg.elites)
        if split is None or cfg.transfer.elite_split_mode != "counts" or split[2] == 0:
            return
        shifted = int(cfg.elites * cfg.fraction_elites_reused) if cfg.shift_elites else 0
        if min(split[0], shifted) + min(split[1], cfg.transfer.num_transferred) >= cfg.elites:
            log.info("elite_split %s at K = %d leaves no elite place to a fresh sample while "
                     "upstream elites are transferred (transfer.elite_split_mode = 'scaled' "
                     "scales it to K)", split, cfg.elites)

    def initial_distribution(self) -> tuple[Array, Array]:
        mean, std = self.default_distribution()
        if not self.config.transfer.init_distribution:
            return mean, std
        h = self.config.horizon
        up_mean = fit_horizon(self.library.mean[0], h)
        up_std = fit_horizon(self.library.std[0], h)
        floor = self.config.transfer.std_floor * self._half
        return np.clip(up_mean, self.low, self.high), np.maximum(up_std, floor)

    def injected_sequences(self) -> Array | None:
        tcfg = self.config.transfer
        if tcfg.num_transferred == 0:
            return None
        k = self.library.step_index(self.step_index, tcfg.alignment, self.episode_length)
        if k is None:
            return None
        seqs = self.library.elites[k, : tcfg.num_transferred]
        return fit_horizon(seqs, self.config.horizon)

    def select_elites(self, returns: Array, origins: NDArray[np.int8]) -> NDArray[np.intp]:
        k = min(self.config.elites, returns.size)
        split = self.config.transfer.quotas(k)
        if split is None:
            return super().select_elites(returns, origins)
        order = np.argsort(-returns, kind="stable")
        chosen: list[int] = []
        for tag, quota in zip((ORIGIN_REUSED, ORIGIN_TRANSFERRED, ORIGIN_SAMPLED), split, strict=True):
            members = order[origins[order] == tag]
            chosen.extend(int(j) for j in members[:quota])
        taken = set(chosen)
        for j in order:  # fill unfilled quotas with the best remaining candidates
            if len(chosen) >= k:
                break
            if int(j) not in taken:
                chosen.append(int(j))
                taken.add(int(j))
        sel = np.asarray(chosen[:k], dtype=np.intp)
        return sel[np.argsort(-returns[sel], kind="stable")]
