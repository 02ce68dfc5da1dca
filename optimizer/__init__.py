"""The tuners and the space they search: the Grey Wolf Optimizer (gwo.py), random search
(random_search.py), the ask/tell box search both are built on (box.py), Optuna's TPE as a
batch optimizer (tpe.py), CMA-ES over the unit cube (cma.py: the surrogate study's reference,
not a search method) and the hyperparameter space (space.py, space.toml). NumPy (and Optuna
for TPE, cmaes for CMA-ES) only: nothing here knows DDPG, the envs or the command line.

All three tuners answer one interface, the one the search driver uses: ``new(lower, upper,
wolves, iterations, seed)``; ``open(directory, create)`` for the files kept beside the state
(``FILES``: none for a box search, the Optuna journal for TPE); ``ask()``, and
``pending_positions()`` without asking; ``pruning()``, what a batch's wolves are judged
against while they train (None unless ``PRUNES``); ``report(wolf, values)``;
``tell(fitness, statuses)`` (GWO also takes the exploration factor ``a``); and
``state_dict()`` / ``from_state()``, saved after every tell and, where ``ASK_CHANGES_STATE``,
after every ask."""

from optimizer.box import History, SearchResult
from optimizer.gwo import GWO, Leader, gwo
from optimizer.random_search import RandomSearch, random_search
from optimizer.space import Param, SearchSpace
from optimizer.tpe import TPESearch

__all__ = [
    "GWO",
    "History",
    "Leader",
    "Param",
    "RandomSearch",
    "SearchResult",
    "SearchSpace",
    "TPESearch",
    "gwo",
    "random_search",
]
