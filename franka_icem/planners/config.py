"""Planner configuration: one frozen dataclass for the whole CEM family.

Defaults are the iCEM reference implementation's settings for Fetch Pick&Place (Pinneri et al.
2020): N = 40 samples, K = 10 elites, 3 iterations, horizon 30, momentum 0.1, init_std 0.5,
colored noise beta = 3, population decay 1.25, 30 % of the elites shifted, elites kept, the mean
as a candidate. The iCEM+TL paper uses K = 20 with 6 shifted + 10 transferred + 4 sampled.

Three defaults depart from the reference (docs/planners.md, "Where we depart from the
reference"): all K elites are kept between iterations (``fraction_elites_kept = 1``; the
reference keeps 30 %), the colored noise has unit variance (``noise_normalisation = "unit"``;
the reference's ``colorednoise`` package gives more) and iCEM+TL's elite quotas are counts cut at
K (``TransferConfig.elite_split_mode = "counts"``; K = 10 keeps no fresh sample). They stay the
defaults until the results table is rerun with the reference's settings; the ``reference``
preset (:meth:`PlannerConfig.with_preset`, ``preset = "reference"`` in the config readers) sets
all three to the reference's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from franka_icem.errors import ConfigError

__all__ = [
    "LATER_DEFAULTS",
    "MAX_EPISODE_STEPS",
    "MAX_HORIZON",
    "MAX_ITERATIONS",
    "MAX_ROBUST_TRIALS",
    "MAX_ROLLOUT_STEPS",
    "MAX_SAMPLES",
    "MAX_THREADS",
    "NOISE_NORMALISATIONS",
    "PLANNER_PRESETS",
    "EliteSplitMode",
    "NoiseNormalisation",
    "PlannerConfig",
    "RobustScore",
    "TransferConfig",
]

MAX_SAMPLES = 10_000
"""Largest population size N."""
MAX_HORIZON = 1_000
"""Largest planning horizon [control steps] (40 s at 25 Hz)."""
MAX_ITERATIONS = 100
"""Largest number of CEM iterations per control step."""
MAX_ROLLOUT_STEPS = 1_000_000
"""Largest ``samples * horizon``: the control steps simulated (and kept) in one iteration."""
MAX_THREADS = 1_024
"""Largest number of physics threads."""
MAX_EPISODE_STEPS = 10_000
"""Largest episode limit [control steps] (400 s at 25 Hz)."""

TransferAlignment = Literal["clamp", "stop", "phase"]
RobustScore = Literal["mean", "quantile"]
NoiseNormalisation = Literal["unit", "colorednoise_v1", "colorednoise_v2"]
EliteSplitMode = Literal["counts", "scaled"]

NOISE_NORMALISATIONS: tuple[str, ...] = ("unit", "colorednoise_v1", "colorednoise_v2")
"""Valid ``PlannerConfig.noise_normalisation`` values (see :mod:`~franka_icem.planners.colored_noise`)."""

MAX_ROBUST_TRIALS = 64
"""Largest number of robust-planning trials per candidate."""


@dataclass(frozen=True)
class TransferConfig:
    """How iCEM+TL reuses an upstream task's solution.

    Attributes:
        num_transferred: upstream elite sequences injected at every step (paper: 10).
        elite_split: (shifted, transferred, sampled) quotas of the elite set (paper: 6, 10, 4).
            The K elites of an iteration are the best ``shifted`` of the reused (shifted or
            kept) sequences, the best ``transferred`` of the upstream sequences and the best
            ``sampled`` of the fresh samples; a quota that cannot be filled is filled from the
            best remaining candidates. ``None`` lets all candidates compete for the K places.
            How the quotas meet K is ``elite_split_mode``.
        elite_split_mode: ``"counts"`` (default): the quotas are counts, filled in the order
            shifted, transferred, sampled and cut at K, so at K = 10 the paper's (6, 10, 4)
            leaves 3 shifted (all there are) + 7 transferred + 0 fresh samples;
            ``"scaled"``: the quotas are proportions of K (largest remainders), and a sampled
            share > 0 keeps at least one fresh sample (K = 10: 3 + 5 + 2, K = 40: 12 + 20 + 8).
            Zero fresh samples in ``"scaled"`` mode only when asked: ``elite_split = (s, t, 0)``.
            :meth:`quotas` gives the quotas at a K.
        init_distribution: initialise mean and std at t = 0 from the upstream elite
            distribution (the paper's first transfer).
        alignment: which upstream step's elites serve downstream step t:
            ``"stop"`` (default): upstream step t while t < T_up, none after (the upstream task
            solves the first sub-task; after it the downstream search runs on its own);
            ``"clamp"``: upstream step min(t, T_up - 1) (its last elites keep guiding; measured
            on stack seed 0: 399 steps to success against 86 with ``stop``);
            ``"phase"``: upstream step round(t * T_up / T_down), i.e. the same fraction of
            the episode (needs the downstream episode length).
        std_floor: lower bound on the std initialised from the upstream distribution, so the
            search does not collapse on an upstream solution [-].
    """

    num_transferred: int = 10
    elite_split: tuple[int, int, int] | None = (6, 10, 4)
    elite_split_mode: EliteSplitMode = "counts"
    init_distribution: bool = True
    alignment: TransferAlignment = "stop"
    std_floor: float = 0.05

    def __post_init__(self) -> None:
        if self.num_transferred < 0:
            raise ConfigError(f"num_transferred must be >= 0, got {self.num_transferred}")
        if self.elite_split is not None:
            split = tuple(int(v) for v in self.elite_split)
            if len(split) != 3 or min(split) < 0:
                raise ConfigError(
                    f"elite_split must be three counts >= 0 (shifted, transferred, sampled), "
                    f"got {self.elite_split!r}"
                )
            object.__setattr__(self, "elite_split", split)
            if self.elite_split_mode == "scaled" and sum(split) == 0:
                raise ConfigError("elite_split_mode 'scaled' needs an elite_split with a share > 0, "
                                  f"got {self.elite_split!r}")
        if self.elite_split_mode not in ("counts", "scaled"):
            raise ConfigError(f"elite_split_mode must be 'counts' or 'scaled', got {self.elite_split_mode!r}")
        if self.alignment not in ("clamp", "stop", "phase"):
            raise ConfigError(
                f"transfer alignment must be one of 'clamp', 'stop', 'phase', got {self.alignment!r}"
            )
        if not 0.0 <= self.std_floor <= 1.0:
            raise ConfigError(f"std_floor must lie in [0, 1], got {self.std_floor!r}")

    def quotas(self, elites: int) -> tuple[int, int, int] | None:
        """The (shifted, transferred, sampled) quotas of an elite set of size ``elites`` (K).

        ``"counts"``: ``elite_split`` as given (the selection cuts it at K). ``"scaled"``:
        ``K * share / sum(shares)`` rounded by largest remainders (ties to the earlier quota),
        summing to K; a sampled share > 0 gets at least one place (taken from the largest
        quota). None without ``elite_split``.
        """
        split = self.elite_split
        if split is None or self.elite_split_mode == "counts":
            return split
        total = sum(split)
        exact = [elites * v / total for v in split]
        out = [math.floor(x) for x in exact]
        order = sorted(range(3), key=lambda i: -(exact[i] - out[i]))  # stable: ties to the earlier
        for i in order[: elites - sum(out)]:
            out[i] += 1
        if split[2] > 0 and out[2] == 0:
            out[out.index(max(out))] -= 1
            out[2] = 1
        return out[0], out[1], out[2]


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of Random Shooting, CEM, iCEM and iCEM+TL.

    Attributes:
        samples: population size N of the first iteration.
        elites: elite set size K.
        iterations: CEM iterations I per control step.
        horizon: planning horizon h [control steps].
        momentum: alpha in ``mean = (1 - alpha) * elite_mean + alpha * mean`` (same for std).
        init_std: initial std as a fraction of the half action range.
        noise_beta: colored-noise exponent beta (0 = white).
        noise_normalisation: the colored noise's scale (``beta > 0``): ``"unit"`` (default)
            unit variance; ``"colorednoise_v1"`` the reference's (the ``colorednoise`` package
            before 2.1, which the iCEM code of 2020 installed: variance 1.21 at beta 3, h 30);
            ``"colorednoise_v2"`` the package from 2.1 on (1.42 there). See
            :func:`~franka_icem.planners.colored_noise.colored_noise`.
        population_decay: gamma; iteration i samples ``max(2K, N / gamma^i)`` sequences.
        fraction_elites_reused: share of the previous step's elites shifted into iteration 0
            (the best ``int(K * fraction)``).
        keep_elites: carry elites of iteration i into iteration i + 1 (not re-simulated).
        fraction_elites_kept: share of iteration i's elites that ``keep_elites`` carries into
            iteration i + 1, the best ``int(K * fraction)``. 1 (default): all K, as every
            result so far was measured; the reference keeps ``fraction_elites_reused`` (0.3).
        shift_elites: shift the previous step's elites one step in time into the next step.
        use_mean_actions: add the mean itself as a candidate in the last iteration.
        shift_mean: shift the mean one step in time between control steps (else reset it).
        reset_std: reset the std to ``init_std`` between control steps.
        execute_best: execute the first action of the best sequence seen in the step (iCEM);
            False executes the first action of the final mean (plain CEM).
        threads: physics threads for the batched rollouts (0 = all cores).
        robust_trials: robust planning: every candidate is simulated from this many start
            states, the true one and ``robust_trials - 1`` perturbed by the problem's
            ``perturb`` (the twin moves free objects by a millimetre or so), and ranked by
            ``robust_score`` over them; 1 (default) plans on the true state alone.
        robust_score: how the trials' returns rank a candidate: ``"mean"`` or ``"quantile"``
            (the ``robust_quantile`` quantile, e.g. 0.25: the return three trials in four beat).
        robust_quantile: the quantile of ``robust_score = "quantile"`` in [0, 1].
        transfer: iCEM+TL settings (ignored by the other planners).
    """

    samples: int = 40
    elites: int = 10
    iterations: int = 3
    horizon: int = 30
    momentum: float = 0.1
    init_std: float = 0.5
    noise_beta: float = 3.0
    noise_normalisation: NoiseNormalisation = "unit"
    population_decay: float = 1.25
    fraction_elites_reused: float = 0.3
    keep_elites: bool = True
    fraction_elites_kept: float = 1.0
    shift_elites: bool = True
    use_mean_actions: bool = True
    shift_mean: bool = True
    reset_std: bool = True
    execute_best: bool = True
    threads: int = 0
    robust_trials: int = 1
    robust_score: RobustScore = "mean"
    robust_quantile: float = 0.25
    transfer: TransferConfig = dataclasses.field(default_factory=TransferConfig)

    def __post_init__(self) -> None:
        def bad(name: str, rule: str) -> ConfigError:
            return ConfigError(f"{name} must be {rule}, got {getattr(self, name)!r}")

        for name, most in (("samples", MAX_SAMPLES), ("elites", MAX_SAMPLES),
                           ("iterations", MAX_ITERATIONS), ("horizon", MAX_HORIZON)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= most:
                raise bad(name, f"an integer >= 1 and <= {most}")
        if self.samples * self.horizon > MAX_ROLLOUT_STEPS:
            raise ConfigError(
                f"samples x horizon must be at most {MAX_ROLLOUT_STEPS} (the control steps simulated "
                f"in one iteration), got {self.samples} x {self.horizon}"
            )
        if self.elites > self.samples:
            raise ConfigError(
                f"elites ({self.elites}) must not exceed samples ({self.samples}): "
                "the elite set is chosen from the samples"
            )
        if not 0.0 <= self.momentum < 1.0:
            raise bad("momentum", "in [0, 1)")
        if not 0.0 < self.init_std < math.inf:
            raise bad("init_std", "a finite number > 0")
        if not 0.0 <= self.noise_beta < math.inf:
            raise bad("noise_beta", "a finite number >= 0")
        if not 1.0 <= self.population_decay < math.inf:
            raise bad("population_decay", "a finite number >= 1")
        if self.noise_normalisation not in NOISE_NORMALISATIONS:
            raise bad("noise_normalisation", f"one of {', '.join(map(repr, NOISE_NORMALISATIONS))}")
        for name in ("fraction_elites_reused", "fraction_elites_kept"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 <= value <= 1.0:
                raise bad(name, "a number in [0, 1]")
        if not 0 <= self.threads <= MAX_THREADS:
            raise bad("threads", f">= 0 (0 = all cores) and <= {MAX_THREADS}")
        trials = self.robust_trials
        if not isinstance(trials, int) or isinstance(trials, bool) or not 1 <= trials <= MAX_ROBUST_TRIALS:
            raise bad("robust_trials", f"an integer >= 1 and <= {MAX_ROBUST_TRIALS}")
        if self.robust_score not in ("mean", "quantile"):
            raise bad("robust_score", "'mean' or 'quantile'")
        if not 0.0 <= self.robust_quantile <= 1.0:
            raise bad("robust_quantile", "in [0, 1]")

    def replace(self, **changes: Any) -> PlannerConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_preset(self, name: str) -> PlannerConfig:
        """A copy with the settings of preset ``name`` (:data:`PLANNER_PRESETS`) applied.

        ``"reference"``: the iCEM reference's and the paper's choices where our defaults depart
        from them (30 % of the elites kept, the ``colorednoise`` package's noise scale, elite
        quotas scaled to K); every other field is left as it is.

        Raises:
            ConfigError: for an unknown preset.
        """
        if name not in PLANNER_PRESETS:
            raise ConfigError(f"unknown planner preset {name!r}; valid: {', '.join(PLANNER_PRESETS)}")
        changes = dict(PLANNER_PRESETS[name])
        transfer = changes.pop("transfer", {})
        return dataclasses.replace(self, **changes, transfer=dataclasses.replace(self.transfer, **transfer))

    def population(self, iteration: int) -> int:
        """Number of fresh samples in ``iteration`` (population decay)."""
        n = self.samples / (self.population_decay**iteration)
        return max(2 * self.elites, int(n)) if iteration > 0 else self.samples

    def max_population(self, extra: int = 0) -> int:
        """Largest number of sequences simulated in one iteration, with ``extra`` injected."""
        reused = int(self.elites * self.fraction_elites_reused) if self.shift_elites else 0
        return max(self.population(i) for i in range(self.iterations)) + reused + 1 + extra

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (for plan metadata)."""
        return dataclasses.asdict(self)

    def identity(self) -> dict[str, Any]:
        """What of this configuration decides a plan, as a plain dictionary: :meth:`to_dict`
        without ``threads``, and without the options of :data:`LATER_DEFAULTS` where they hold
        the value that every earlier run had, so an experiment episode keeps the id it had
        before those options existed (its results file resumes)."""
        out = self.to_dict()
        out.pop("threads", None)
        for key, default in LATER_DEFAULTS.items():
            if key.startswith("transfer."):
                if out["transfer"].get(key.removeprefix("transfer.")) == default:
                    del out["transfer"][key.removeprefix("transfer.")]
            elif out.get(key) == default:
                del out[key]
        return out


PLANNER_PRESETS: dict[str, dict[str, Any]] = {
    "reference": {
        "fraction_elites_kept": 0.3,
        "noise_normalisation": "colorednoise_v1",
        "transfer": {"elite_split_mode": "scaled"},
    },
}
"""Named sets of settings (:meth:`PlannerConfig.with_preset`; ``preset = "reference"`` in a
``[planner]`` or experiment ``[settings]`` table, ``--set preset=reference``). ``reference``: the
iCEM reference implementation's kept-elite fraction (0.3) and noise scale (``colorednoise`` as
the 2020 code installed it), and the paper's elite split scaled to K."""

LATER_DEFAULTS: dict[str, Any] = {
    "noise_normalisation": "unit",
    "fraction_elites_kept": 1.0,
    "transfer.elite_split_mode": "counts",
}
"""Options added after results were recorded, with the default that reproduces those results
(:meth:`PlannerConfig.identity` leaves them out at these values)."""
