"""Speed measurements (`reproduce bench`): the engines side by side (paths.py) against the
keras.io-style baseline loop (kerasio_loop.py), the update's GFLOP/s (flops.py), TF's thread
pools (threads.py), the search mix (searchmix.py), the report (report.py), and how a
search's ETA did at earlier iterations (eta_replay.py)."""
