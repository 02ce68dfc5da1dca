"""The Keras DDPG agent: networks, OU noise, replay memory, update step and training loop.

Importing this package sets TensorFlow's environment defaults before TF loads: oneDNN's
custom kernels off (its results depend on the CPU; the small networks here run as fast
without it), one thread each for TF's intra- and inter-op pools (the graph engine ran
about twice as fast with one than with TF's default pool on the 2-core machine, and the
gym engine the same; see README, Performance), and TF's C++ info logs off. A user's own
settings of these variables win.
"""

import os

#: TensorFlow's environment defaults (the one home of the thread settings; search
#: workers add the BLAS/OpenMP ones in reproduce.search.wolf.THREAD_ENV).
TF_ENV_DEFAULTS = {
    "TF_ENABLE_ONEDNN_OPTS": "0",
    "TF_NUM_INTRAOP_THREADS": "1",
    "TF_NUM_INTEROP_THREADS": "1",
    "TF_CPP_MIN_LOG_LEVEL": "2",
}
for _key, _value in TF_ENV_DEFAULTS.items():
    os.environ.setdefault(_key, _value)
