"""Command line and experiment running of the DDPG-GWO reproduction (`python -m reproduce`).

Its layers, highest first (pyproject.toml's import-linter contract): the command line
(`cli`), the stored-results pipeline (`pipeline`), the paper's artefacts (`paper`), the
studies and the speed bench (`studies`, `bench`), the readers of a results tree
(`results`), the rendering helpers (`report`), a search (`search`), one run (`run`), and
configs (`config`, `argtypes`)."""
