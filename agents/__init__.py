"""The Keras DDPG agent: networks, OU noise, replay memory, update step and training loop.

Importing this package sets TensorFlow's environment defaults before TF loads: oneDNN's
custom kernels off (its results depend on the CPU; the small networks here run as fast
without it), one thread each for TF's intra- and inter-op pools (the graph engine ran
about twice as fast with one than with TF's default pool on the 2-core machine, and the
gym engine the same; see README, Performance), and TF's C++ info logs off. A user's own
settings of these variables win.
"""

import os

#: The files DDPGAgent.save writes (the Keras weights of the two trained networks); here,
#: where importing them loads no TensorFlow.
WEIGHT_FILES = {"actor": "actor.weights.h5", "critic": "critic.weights.h5"}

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

#: TensorFlow's persistent XLA compilation cache: a compiled program is stored on disk
#: under a key of the whole program (shapes, constants, options), and a later process that
#: compiles the same program (a wolf retrained or verified with its seed, a run verified,
#: a test rerun) loads it instead of compiling it again: about 1 s instead of 4-7 s of
#: set-up (docs/SEARCH.md). The programs and their results are the same either way.
#: REPRODUCE_XLA_CACHE names another directory, or "off" turns it off.
XLA_CACHE_VAR = "REPRODUCE_XLA_CACHE"


def xla_cache_dir() -> str | None:
    """The cache directory in use, or None when it is off. The default is per TensorFlow
    version and per host (a compiled program is code for this CPU; a home directory shared
    by the machines of a cluster must not mix them)."""
    setting = os.environ.get(XLA_CACHE_VAR, "")
    if setting.lower() == "off":
        return None
    if setting:
        return setting
    from importlib import metadata

    version = "unknown"
    for dist in ("tensorflow-cpu", "tensorflow"):
        try:
            version = metadata.version(dist)
            break
        except metadata.PackageNotFoundError:
            continue
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    import socket

    return os.path.join(home, "ddpg-gwo-reproduction", f"xla-tf{version}-{socket.gethostname()}")


def _use_xla_cache() -> None:
    flags = os.environ.get("TF_XLA_FLAGS", "")
    directory = xla_cache_dir()
    if directory is None or "tf_xla_persistent_cache_directory" in flags:
        return
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError:  # an unwritable home: compile every time, as without the cache
        return
    os.environ["TF_XLA_FLAGS"] = f"{flags} --tf_xla_persistent_cache_directory={directory}".strip()


_use_xla_cache()
