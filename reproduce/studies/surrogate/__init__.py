"""The surrogate study: a model of DDPG's hyperparameter landscape fitted from every stored
training, standing in for training so that tuners can be compared over many search seeds.
The wolves it learns from, per env and observation (data.py); the model, a seeded tree
ensemble from a wolf's unit-cube position to its return (model.py); how well it predicts
the searches it did not see (fidelity.py); how much one training varies with its seed
alone (noise.py); and surrogate.md (report.py, `reproduce
surrogate fit`)."""
