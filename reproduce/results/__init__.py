"""Reading a results tree: stored runs and searches (tree.py), their protocol evaluations
(evals.py), and the statistics every table uses (stats.py: IQM, bootstrap intervals, Wilson
intervals, the probability of improvement)."""
