"""A hyperparameter search: the driver (`reproduce search`), its options and settings, its
env-step budget, one wolf's evaluation, the search directory's schema and readers, and the
backends (local processes or Ray) that run wolves in parallel."""
