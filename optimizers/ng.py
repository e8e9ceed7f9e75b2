"""Any Nevergrad optimizer (Rapin & Teytaud 2018) as a peer baseline on the harness's ask -> tell loop.

``optimizer=nevergrad optimizer.method=<name>`` takes any name of ``nevergrad.optimizers.registry``
(``ng_de`` = TwoPointsDE, ``ng_ngopt`` = NgIohTuned, ``ng_cma`` = CMA are named configs). Per
generation the plugin asks ``popsize`` candidates, the harness evaluates them as one batch, and all
of them are told back (``num_workers = popsize``, budget = popsize × generations), so evaluations
are counted by the base class exactly as for every other method.

- Space: ``ng.p.Array(init=x0, lower, upper)`` on the objective's normalised box (nevergrad's
  default bouncing bounds), mutation scale ``sigma0`` (0.2, the harness's σ0; ``null`` keeps
  nevergrad's own default, which for a bounded ``Array`` is (upper − lower) / 6 per axis, e.g.
  0.33 / 0.083 / 0.10 / 0.17 on the MUPS box). Candidates are evaluated as nevergrad gives them,
  projected onto the box (a no-op up to rounding). Differential evolution (``ng_de``) starts from
  a cloud of this scale around x0, not from points drawn uniformly over the box (nevergrad's DE
  initialises through the parametrization's mutation); a re-check that started it uniformly found
  no measurable difference (Mann–Whitney p 0.85 / 0.47).
- Records: the sampling mean is the optimizer's current recommendation (``recommend()``, taken
  before the generation is asked); ``sigma`` is the spread of the asked population, the RMS over
  axes of the per-axis standard deviation (normalised units) — nevergrad has no common step size.
- Seeding: the parametrization's ``random_state`` is a ``np.random.RandomState`` seeded from the
  run's generator. Some nevergrad optimizers also draw from numpy's *global* RNG (optimizerlib's
  lognormal / super-radii (1+1) mutations and rescaled portfolios, e.g. inside NgIohTuned). Every
  nevergrad call therefore runs with the global RNG swapped to a stream of this run's own and
  restored afterwards: runs are deterministic and the process's global state is left as it was
  (joblib reuses worker processes). The recommendation is read on a throw-away copy of that
  stream, so recording it never changes the search.
- Failures made clear: nevergrad absent -> the ``[peers]`` extra is named; an unknown name lists
  close matches; a method that cannot take ``popsize`` candidates at once says so.
- MetaModel under numpy ≥ 2.4 (facebookresearch/nevergrad#1612): nevergrad 1.0.12's
  ``learn_on_k_best`` calls ``float()`` on a 1-element array, a TypeError since numpy 2.4. The
  installed package is not patched. A method whose selected optimizer is a MetaModel (NGOpt picks
  one for the 4-D MUPS problem at 16 per generation) fails before the run with a message naming
  the issue and working alternatives; a MetaModel nested deeper (e.g. in NGOptRW's portfolio) is
  caught when it first fails, with the same message. This is why ``ng_ngopt`` runs NgIohTuned,
  the adaptive wizard nevergrad's documentation now leads with, which here chains a (1+1)
  warm-up into CMA and needs no meta-model. MetaModel also needs scikit-learn (in ``[peers]``).

Written here by hand: only the adapter (nevergrad's ``minimize`` owns the loop; the harness needs
ask / evaluate / tell per generation with its own records).
"""
from __future__ import annotations

import difflib
import gc
import importlib
import logging
import sys
import traceback
import warnings
from collections import deque
from contextlib import contextmanager

import numpy as np

from objectives.base import Evaluation
from objectives.space import ConfigError, DesignSpace
from optimizers.base import Optimizer, batch_spread, require_positive

log = logging.getLogger("surge_bench")

EXTRA_HINT = "pip install -e '.[peers]' (nevergrad, scikit-learn)"
METAMODEL_ISSUE = "facebookresearch/nevergrad#1612"
ALTERNATIVES = "TwoPointsDE (ng_de), NgIohTuned (ng_ngopt), CMA (ng_cma)"


def import_nevergrad():
    """The nevergrad module, or a ConfigError naming the extra that provides it. (Its first import
    draws from numpy's global RNG; the global state is put back.)"""
    saved = np.random.get_state()
    try:
        return importlib.import_module("nevergrad")
    except ImportError as exc:
        raise ConfigError(f"optimizer=nevergrad needs the optional extra 'peers': {EXTRA_HINT}; "
                          f"importing nevergrad failed: {exc}") from None
    finally:
        np.random.set_state(saved)


def sklearn_available() -> bool:
    """Whether scikit-learn imports (Nevergrad's MetaModel needs it)."""
    try:
        importlib.import_module("sklearn")
        return True
    except ImportError:
        return False


def metamodel_broken_by_numpy() -> bool:
    """True where numpy refuses ``float()`` of a 1-element array (numpy ≥ 2.4): the call
    nevergrad 1.0.12's MetaModel makes on every model prediction."""
    try:
        float(np.ones(1))
        return False
    except TypeError:
        return True


def close_matches(name: str, names) -> list[str]:
    """Registered names close to ``name``: a case-insensitive equal first, then difflib's."""
    names = sorted(names)
    lower = {n.lower(): n for n in names}
    out = [lower[name.lower()]] if name.lower() in lower else []
    out += [lower[m] for m in difflib.get_close_matches(name.lower(), list(lower), n=6, cutoff=0.6)]
    return list(dict.fromkeys(out))[:6]


def _components(optimizer):
    """The optimizer and the sub-optimizers nevergrad has built inside it (wizard selections,
    chains, portfolios, meta-model inner optimizers), outermost first."""
    queue, seen = deque([optimizer]), set()
    while queue:
        o = queue.popleft()
        if id(o) in seen:
            continue
        seen.add(id(o))
        yield o
        if hasattr(o, "_select_optimizer_cls") and hasattr(o, "optim"):  # NGOptBase wizards: select now
            queue.append(o.optim)
        for attr in ("_optim", "optimizers", "optims"):
            inner = getattr(o, attr, None)
            for sub in inner if isinstance(inner, (list, tuple)) else [inner]:
                if sub is not None and hasattr(sub, "ask") and hasattr(sub, "tell"):
                    queue.append(sub)


def _is_metamodel(optimizer) -> bool:
    return "MetaModel" in type(optimizer).__name__


def _metamodel_message(method: str, where: str) -> str:
    return (f"optimizer.method: '{method}' {where} and nevergrad's MetaModel fails under numpy "
            f"{np.__version__} ({METAMODEL_ISSUE}: float() of a 1-element array); the installed package is "
            f"not patched; choose another method, e.g. {ALTERNATIVES}")


@contextmanager
def _quiet_unraisable():
    """Swallow the AttributeError nevergrad's RecastOptimizer.__del__ raises for an optimizer whose
    __init__ failed (a method that refuses num_workers > 1): the ConfigError is the message."""
    previous = sys.unraisablehook

    def hook(unraisable):
        source = str(getattr(unraisable.object, "__module__", "") or "")
        if not (isinstance(unraisable.exc_value, AttributeError) and source.startswith("nevergrad")):
            previous(unraisable)

    sys.unraisablehook = hook
    try:
        yield
    finally:
        sys.unraisablehook = previous


class Nevergrad(Optimizer):
    def __init__(self, space: DesignSpace, rng: np.random.Generator, popsize: int = 16, method: str = "TwoPointsDE",
                 generations: int = 50, sigma0: float | None = 0.2, name: str | None = None,
                 display: dict | None = None):  # display: the analysis's label / colour / order, unused here
        super().__init__(space, rng, popsize, name or "nevergrad")
        ng = import_nevergrad()
        if isinstance(generations, bool) or not isinstance(generations, (int, np.integer)) or generations < 1:
            raise ConfigError(f"optimizer.generations: must be an integer >= 1, got {generations!r}")
        if sigma0 is not None:
            require_positive("optimizer.sigma0", sigma0, "> 0 (or null for nevergrad's default, (upper - lower) / 6 per axis)")
        registry = ng.optimizers.registry
        if not isinstance(method, str) or method not in registry:
            near = close_matches(str(method), registry) if isinstance(method, str) else []
            raise ConfigError(
                f"optimizer.method: unknown Nevergrad optimizer {method!r}; "
                + (f"close matches: {', '.join(near)}; " if near else "")
                + f"any of the {len(registry)} names of nevergrad.optimizers.registry, e.g. {ALTERNATIVES}")
        self.method = method
        self.budget = int(self.popsize * generations)
        self.sigma0 = None if sigma0 is None else float(sigma0)
        seeds = rng.integers(0, 2**32, size=2, dtype=np.uint64)
        self._global_stream = np.random.RandomState(int(seeds[1])).get_state()  # for nevergrad's global draws

        failure = None
        with _quiet_unraisable(), self._nevergrad():  # ng.p.Array draws from the global RNG too
            parametrization = ng.p.Array(init=space.x0.copy(), lower=space.lower.copy(), upper=space.upper.copy())
            if self.sigma0 is not None:
                parametrization.set_mutation(sigma=self.sigma0)
            parametrization.random_state = np.random.RandomState(int(seeds[0]))
            try:
                self.opt = registry[method](parametrization=parametrization, budget=self.budget,
                                            num_workers=self.popsize)
                parts = list(_components(self.opt))
            except ConfigError:
                raise
            except (ValueError, TypeError, NotImplementedError) as exc:
                failure = f"{exc}"
            gc.collect()  # a half-built nevergrad optimizer may complain in __del__; let it do so here
        if failure is not None:
            raise ConfigError(f"optimizer.method: '{method}' cannot run with {self.popsize} candidates per "
                              f"generation (num_workers = popsize) and budget {self.budget}: {failure}")
        self.selected = " > ".join(type(p).__name__.lstrip("_") for p in parts)
        if any(_is_metamodel(p) for p in parts):
            if not sklearn_available():
                raise ConfigError(f"optimizer.method: '{method}' uses nevergrad's MetaModel, which needs "
                                  f"scikit-learn: {EXTRA_HINT}")
            if metamodel_broken_by_numpy():
                raise ConfigError(_metamodel_message(method, f"selects a MetaModel for this problem "
                                                             f"({space.dim}-D, budget {self.budget}, "
                                                             f"{self.popsize} per generation: {self.selected}),"))
        log.info("nevergrad %s: %s, budget %d, %d per generation", method, self.selected, self.budget, self.popsize)
        self._asked: list | None = None
        self._mean = space.x0.copy()
        self._spread = float("nan")

    # -- nevergrad calls, with numpy's global RNG swapped to this run's stream -------------------
    @contextmanager
    def _nevergrad(self, keep_stream: bool = True):
        saved = np.random.get_state()
        np.random.set_state(self._global_stream)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # nevergrad's efficiency hints, numpy deprecations in its code
                yield
        except (TypeError, ImportError) as exc:
            clear = self._explain(exc)
            if clear is exc:
                raise
            raise clear from exc
        finally:
            if keep_stream:
                self._global_stream = np.random.get_state()
            np.random.set_state(saved)

    def _explain(self, exc: Exception) -> Exception:
        """A clear error for the known failures inside nevergrad; anything else unchanged."""
        files = [frame.filename.replace("\\", "/") for frame in traceback.extract_tb(exc.__traceback__)]
        if isinstance(exc, TypeError) and any(f.endswith("nevergrad/optimization/metamodel.py") for f in files):
            return ConfigError(_metamodel_message(self.method, "ran into a MetaModel,"))
        if isinstance(exc, ImportError) and "sklearn" in str(exc):
            return ConfigError(f"optimizer.method: '{self.method}' needs scikit-learn: {EXTRA_HINT}")
        return exc

    # -- the harness's template ------------------------------------------------------------------
    def _ask(self) -> np.ndarray:
        with self._nevergrad(keep_stream=False):  # reading the recommendation never moves the search
            self._mean = self.space.clip(np.asarray(self.opt.recommend().value, dtype=float))
        with self._nevergrad():
            self._asked = [self.opt.ask() for _ in range(self.popsize)]
        X = self.space.clip(np.stack([np.asarray(c.value, dtype=float) for c in self._asked]))
        self._spread = batch_spread(X)
        return X

    def _tell(self, X: np.ndarray, evaluation: Evaluation) -> None:
        fitness = np.asarray(evaluation.fitness, dtype=float)
        if not np.all(np.isfinite(fitness)):  # the objective contract says finite; never pass NaN on
            raise ValueError(f"nevergrad: non-finite fitness {fitness[~np.isfinite(fitness)][:3].tolist()} "
                             f"from the objective; refusing to tell it")
        with self._nevergrad():
            for candidate, f in zip(self._asked, fitness):
                self.opt.tell(candidate, float(f))
        self._asked = None

    @property
    def sampling_mean(self) -> np.ndarray:
        return self._mean

    @property
    def step_size(self) -> float:
        return self._spread
