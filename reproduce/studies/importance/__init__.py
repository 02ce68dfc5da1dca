"""The importance study: which searched hyperparameters matter, ranked by PED-ANOVA and fANOVA
from the stored wolves (rank.py), and importance.md with its figure (report.py)."""
