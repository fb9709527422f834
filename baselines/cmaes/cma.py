"""A short pycma wrapper (the EvoJAX ``cma_wrapper`` pattern): ask -> evaluate -> tell, maximising.

pycma minimises, so fitness is negated on ``tell``. Its normal draws come from our own seeded
``numpy.random.Generator`` (pycma's ``randn`` option) instead of NumPy's global state, so a pickled
``CMAES`` carries its whole random state and a resumed run draws exactly what an uninterrupted one
would. ``diagonal=True`` (pycma's ``CMA_diagonal``) by default: at the MLP's ~6.7k dimensions full
CMA costs seconds per iteration and its covariance learning rates (~4e-8) learn nothing.
"""

from __future__ import annotations

import math
from typing import Any

import cma
import numpy as np


class _Randn:
    """``randn(n, dim)`` for pycma from a private generator (picklable, unlike a lambda)."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


class CMAES:
    """Maximise a fitness over parameter vectors.

    Args:
        x0: initial mean.
        sigma0: initial step size (paper: 0.1).
        popsize: candidates per iteration (paper: 256).
        seed: seeds the sampling generator.
        diagonal: diagonal covariance (separable CMA); ``False`` for full CMA.
        mirrored: mirrored (antithetic) sampling, unconditional: candidates ``2k`` and ``2k + 1``
            are ``mean + sigma z`` and ``mean - sigma z`` (pycma's ``CMA_mirrors``, method 0).
        mean_lr: learning rate of the mean (pycma's ``CMA_cmean``; 1 is standard CMA-ES).
    """

    def __init__(
        self,
        x0: np.ndarray,
        sigma0: float,
        popsize: int,
        seed: int,
        diagonal: bool = True,
        mirrored: bool = False,
        mean_lr: float = 1.0,
    ) -> None:
        opts = {
            "popsize": int(popsize),
            "CMA_diagonal": bool(diagonal),
            "CMA_cmean": float(mean_lr),
            "randn": _Randn(seed),
            "seed": math.nan,  # pycma's global seeding is off: the generator above is the seed
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "tolx": 0,
            "tolfun": 0,
            "tolflatfitness": 10**9,
            "tolfunhist": 0,
            "tolstagnation": 10**9,
            "maxiter": math.inf,
        }
        # the constructor's arguments: a checkpoint stores them to rebuild this strategy (cmaes_from_tree)
        self.args = {
            "x0": np.array(x0, dtype=np.float64),
            "sigma0": float(sigma0),
            "popsize": int(popsize),
            "seed": int(seed),
            "diagonal": bool(diagonal),
            "mirrored": bool(mirrored),
            "mean_lr": float(mean_lr),
        }
        if mirrored:  # otherwise pycma's default (no mirrors from population 6 up) stays
            opts.update(CMA_mirrors=int(popsize) // 2, CMA_mirrormethod=0)
        self.es = cma.CMAEvolutionStrategy(np.asarray(x0, dtype=np.float64), sigma0, opts)
        self._pending: list[np.ndarray] | None = None

    @property
    def popsize(self) -> int:
        return self.es.popsize

    def ask(self) -> np.ndarray:
        """``(popsize, dim)`` candidates."""
        self._pending = self.es.ask()
        return np.array(self._pending)

    def tell(self, fitness: np.ndarray) -> None:
        """Fitness of the last ``ask``'s candidates, higher is better."""
        if self._pending is None:
            raise RuntimeError("CMAES.tell() without a preceding ask()")
        fitness = np.asarray(fitness, dtype=np.float64)
        if fitness.shape != (len(self._pending),):
            raise ValueError(f"CMAES.tell: expected {len(self._pending)} fitness values, got shape {fitness.shape}")
        self.es.tell(self._pending, (-fitness).tolist())
        self._pending = None

    @property
    def mean(self) -> np.ndarray:
        """The distribution mean (pycma's ``xfavorite``), what we evaluate and deploy."""
        return np.array(self.es.mean)

    @property
    def sigma(self) -> float:
        return float(self.es.sigma)


# --- the strategy's state as plain data (checkpoints that are data, not code) ----------------------
# pycma keeps its state in attributes of its own objects. A checkpoint stores every numeric leaf of
# that object graph (arrays, numbers, lists of them) by its path; a resumed CMAES is built from the
# trusted constructor arguments and these numbers are written back into the same places. Options,
# the logger and timers are rebuilt, never read from the file (pycma evaluates option strings).
_NOT_STATE = {"opts", "inopts", "inputargs", "logger", "timer", "randn", "_es_opts", "sp0"}
_NUMBER = (bool, int, float, np.generic)


def _is_leaf(value: object) -> bool:
    if value is None or isinstance(value, _NUMBER) or isinstance(value, np.ndarray):
        return not isinstance(value, np.ndarray) or value.dtype.kind in "biuf"
    return type(value) is list and all(_is_leaf(v) and not isinstance(v, list) for v in value)


def _numeric_leaves(obj: Any, path: list[str], out: list, seen: set[int]) -> None:
    """Append ``[path, value]`` for every numeric leaf under ``obj``; a path step is ``".name"`` (an
    attribute of a pycma object) or ``"[key"`` (a dict item)."""
    if id(obj) in seen:
        return
    seen.add(id(obj))
    is_dict = type(obj) is dict
    for name, value in obj.items() if is_dict else vars(obj).items():
        if not isinstance(name, str) or name in _NOT_STATE or name.startswith("__"):
            continue
        step = ("[" if is_dict else ".") + name
        if _is_leaf(value):
            out.append([[*path, step], value])
        elif type(value) is dict or type(value).__module__.split(".")[0] == "cma":
            _numeric_leaves(value, [*path, step], out, seen)


def _write_leaf(root: Any, path: list[str], value: object) -> None:
    def bad() -> ValueError:
        return ValueError(f"not a CMA-ES state entry: {''.join(map(str, path))}")

    if not (path and all(isinstance(s, str) and s[:1] in ".[" for s in path)) or not _is_leaf(value):
        raise bad()
    node = root
    for i, step in enumerate(path):
        kind, name = step[0], step[1:]
        if kind == "[":
            if type(node) is not dict:
                raise bad()
        elif not (type(node).__module__.split(".")[0] == "cma" and name.isidentifier() and not name.startswith("__")):
            raise bad()
        if i == len(path) - 1:
            break
        child = node.get(name) if kind == "[" else getattr(node, name, None)
        if child is None:  # a dict pycma makes lazily (e.g. a sampler's parameters)
            if path[i + 1][0] != "[":
                raise bad()
            child = {}
            if kind == "[":
                node[name] = child
            else:
                setattr(node, name, child)
        node = child
    if kind == "[":
        node[name] = value
    else:
        setattr(node, name, value)


def cmaes_to_tree(cma_es: CMAES) -> dict:
    """``cma_es`` as plain data (:mod:`..common.checkpoint_format`): its constructor arguments, every numeric
    leaf of pycma's state, its generator's state and a pending ``ask``."""
    leaves: list = []
    _numeric_leaves(cma_es.es, [], leaves, set())
    pending = None if cma_es._pending is None else np.array(cma_es._pending)
    return {"args": dict(cma_es.args), "leaves": leaves, "rng": cma_es.es.opts["randn"].rng.bit_generator.state,
            "pending": pending}  # fmt: skip


def cmaes_from_tree(tree: dict) -> CMAES:
    """The :class:`CMAES` of :func:`cmaes_to_tree`, continuing bit for bit."""
    args = tree["args"]
    cma_es = CMAES(np.asarray(args["x0"], dtype=np.float64), float(args["sigma0"]), int(args["popsize"]),
                   int(args["seed"]), bool(args["diagonal"]), bool(args["mirrored"]),
                   float(args["mean_lr"]))  # fmt: skip
    leaves = tree["leaves"]
    if any(path == [".countiter"] and value > 0 for path, value in leaves):
        # pycma makes some objects (timers, fitness records) in its first iterations: one throwaway
        # ask / tell creates them; every number it changed is overwritten below
        cma_es.ask()
        cma_es.tell(np.zeros(cma_es.popsize))
    for path, value in leaves:
        _write_leaf(cma_es.es, path, value)
    cma_es.es.opts["randn"].rng.bit_generator.state = tree["rng"]
    pending = tree["pending"]
    cma_es._pending = None if pending is None else list(np.asarray(pending, dtype=np.float64))
    return cma_es
