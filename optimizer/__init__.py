"""The tuners and the space they search: the Grey Wolf Optimizer (gwo.py), random search
(random_search.py), the ask/tell box search both are built on (box.py), Optuna's TPE as a
batch optimizer (tpe.py) and the hyperparameter space (space.py, space.toml). NumPy only:
nothing here knows DDPG, the envs or the command line."""

from optimizer.box import History, SearchResult
from optimizer.gwo import GWO, Leader, gwo
from optimizer.random_search import RandomSearch, random_search
from optimizer.space import Param, SearchSpace

__all__ = [
    "GWO",
    "History",
    "Leader",
    "Param",
    "RandomSearch",
    "SearchResult",
    "SearchSpace",
    "gwo",
    "random_search",
]
