"""How long a search takes: the cost model and ETA of a search (cost.py) and `reproduce search
--estimate`, which times a few sample wolves and projects the whole search (estimate.py)."""
