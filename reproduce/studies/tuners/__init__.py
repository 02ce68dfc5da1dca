"""The tuner study: GWO against random search and TPE at equal env steps. Its plan (plan.py:
which searches, budgets and held-out seeds), the command lines that run it (commands.py), its
readers (results.py: searches at a budget, held-out runs, learners; fitness_proxy.py), its
verdicts in prose (verdicts.py), what compare.md says of it (summary.py) and its report,
tuners.md with its figures (report.py)."""
