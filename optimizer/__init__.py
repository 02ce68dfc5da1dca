"""Grey Wolf Optimizer package: the search algorithm and the hyperparameter space it searches."""

from optimizer.gwo import (
    GWO,
    History,
    Leader,
    RandomSearch,
    SearchResult,
    gwo,
    random_search,
)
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
