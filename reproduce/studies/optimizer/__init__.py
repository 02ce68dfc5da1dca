"""The optimizer study: GWO and random search on shifted and reflected benchmark functions,
no training (shift.py), for whether GWO favours where its box puts the optimum."""
