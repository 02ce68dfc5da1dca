"""The Keras DDPG agent: networks, OU noise, replay memory, update step and training loop.

Importing this package sets TensorFlow's environment defaults before TF loads: oneDNN's
custom kernels off (its results depend on the CPU; the small networks here run as fast
without it) and TF's C++ info logs off. A user's own settings of these variables win.
"""

import os

os.environ.setdefault("TF_ENABLE_ONEDNN_OPTS", "0")
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
