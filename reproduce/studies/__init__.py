"""Studies beyond the paper's own tables, each in a package of its own with its plan, its
readers, its verdicts and its report: which tuner to use (tuners/), which hyperparameters
matter (importance/), what blocks learning on 2DRobot (robotarm/), whether the optimizer
favours where its box puts the optimum (optimizer/), and a surrogate of the hyperparameter
landscape fitted from every stored training (surrogate/)."""
