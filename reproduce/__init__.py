"""Command line and experiment running of the DDPG-GWO reproduction (`python -m reproduce`).

Its layers, highest first (pyproject.toml's import-linter contract): the command line
(`cli`), the pipeline (`rerun`, and the tuner benchmark's commands, `benchmark`), the
artefacts and the speed benchmark (`artefacts`, `bench`), a search (`search`), one run
(`run`), and configs (`config`, `argtypes`, the tuner benchmark's plan `benchmark_plan`)."""
