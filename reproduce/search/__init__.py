"""A hyperparameter search: the driver (`reproduce search`), one wolf's evaluation, and
the backends (local processes or Ray) that run wolves in parallel."""
