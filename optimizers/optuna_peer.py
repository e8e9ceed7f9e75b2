"""Bayesian optimization through Optuna (Akiba et al. 2019) as a peer: ``optuna_gp``, ``optuna_tpe``.

Optuna's ask / tell interface on one in-memory study; the harness's loop per generation.

- ``sampler: gp`` is ``optuna.samplers.GPSampler``: a Gaussian process (Matérn 5/2, automatic
  relevance determination, its kernel hyper-parameters fitted by maximum a posteriori each trial)
  over every completed trial, and the next design maximising log expected improvement.
  ``sampler: tpe`` is ``optuna.samplers.TPESampler``: the tree-structured Parzen estimator,
  two kernel densities over the good and the bad trials, the next design maximising their ratio
  among 24 draws (multivariate, Optuna's default for one objective). Both sample at random for
  the first ``n_startup_trials`` (10) trials.
- Space: one ``FloatDistribution`` per design parameter over the objective's normalised box
  (named as the parameters); the start design x0 is enqueued as the first trial.
- Batches: per generation ``popsize`` trials are asked, one after the other, before any is told;
  the harness evaluates them as one batch and tells them together. Trials asked but not told are
  RUNNING, and each sampler has its own rule for them: TPE's ``constant_liar`` (Optuna's default
  ``True``) gives every running trial the worst value seen so that the batch spreads out; the
  GPSampler conditions on the running trials and picks the next with q-batch log EI (qLogEI,
  Optuna's sequential greedy batch), so a batch is not 16 copies of one EI maximum.
- Not Optuna's defaults: only ``seed`` (drawn from the run's generator, so a run is reproducible)
  and ``warn_independent_sampling=False`` for the GP (its warning line is not a result). Every
  other setting is the library's; Optuna's logging is set to WARNING and its warnings are muted.
- Records: the sampling mean is the best trial so far (x0 before the first generation);
  ``sigma`` is the spread of the asked batch (RMS over axes of the per-axis std, normalised), as
  for the Nevergrad peers. The sampler's time (fitting and acquisition happen in ``ask``, the
  study's bookkeeping in ``tell``) is ``time_update_s``; it grows with the trials (docs/optimizers.md).
- Optuna is in the ``[peers]`` extra; without it the error names the extra.
"""
from __future__ import annotations

import importlib
import time
import warnings

import numpy as np

from objectives.base import Evaluation
from objectives.space import ConfigError, DesignSpace
from optimizers.base import Optimizer, batch_spread

EXTRA_HINT = "pip install -e '.[peers]' (optuna)"
SAMPLERS = ("gp", "tpe")


def import_optuna():
    """The optuna module, quiet (WARNING level), or a ConfigError naming the extra."""
    try:
        optuna = importlib.import_module("optuna")
    except ImportError as exc:
        raise ConfigError(f"optimizer=optuna_gp / optuna_tpe need the optional extra 'peers': {EXTRA_HINT}; "
                          f"importing optuna failed: {exc}") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def make_sampler(optuna, sampler: str, seed: int):
    """The Optuna sampler of that name, seeded; every other setting Optuna's default."""
    if sampler == "gp":
        return optuna.samplers.GPSampler(seed=seed, warn_independent_sampling=False)
    return optuna.samplers.TPESampler(seed=seed)


def distributions(optuna, space: DesignSpace) -> dict:
    """One FloatDistribution per design parameter over the normalised box."""
    return {name: optuna.distributions.FloatDistribution(float(lo), float(hi))
            for name, lo, hi in zip(space.names, space.lower, space.upper)}


class OptunaPeer(Optimizer):
    has_mean = False  # its "mean" is its best trial so far: the best design, no second recommendation

    def __init__(self, space: DesignSpace, rng: np.random.Generator, popsize: int = 16, sampler: str = "gp",
                 name: str | None = None):
        super().__init__(space, rng, popsize, name or f"optuna_{sampler}")
        if sampler not in SAMPLERS:
            raise ConfigError(f"optimizer.sampler: must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
        optuna = import_optuna()
        self.sampler_name = sampler
        self.seed = int(rng.integers(0, 2**32))
        self.distributions = distributions(optuna, space)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.study = optuna.create_study(direction="minimize", sampler=make_sampler(optuna, sampler, self.seed))
            self.study.enqueue_trial(dict(zip(space.names, space.x0.tolist())))
        self._trials: list | None = None
        self._mean = space.x0.copy()
        self._spread = float("nan")

    def _ask(self) -> np.ndarray:
        t0 = time.perf_counter()
        if self.study.trials and any(t.value is not None for t in self.study.trials):
            best = self.study.best_trial.params
            self._mean = np.array([best[n] for n in self.space.names], dtype=float)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._trials = [self.study.ask(self.distributions) for _ in range(self.popsize)]
        X = np.array([[t.params[n] for n in self.space.names] for t in self._trials], dtype=float)
        self.own_s += time.perf_counter() - t0
        self._spread = batch_spread(X)
        return self.space.clip(X)

    def _tell(self, X: np.ndarray, evaluation: Evaluation) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for trial, f in zip(self._trials, evaluation.fitness.tolist()):
                self.study.tell(trial, f)
        self._trials = None

    @property
    def sampling_mean(self) -> np.ndarray:
        return self._mean

    @property
    def step_size(self) -> float:
        return self._spread
