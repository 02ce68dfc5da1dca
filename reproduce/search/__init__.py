"""A hyperparameter search: the driver (`reproduce search`), the options' schema and the
settings resolved from them, its env-step budget, one wolf's evaluation, the search
directory's schema and readers, the ETA (eta/), and the backends (local processes or Ray)
that run wolves in parallel."""
