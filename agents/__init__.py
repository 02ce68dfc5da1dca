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
#: The cache's size limit in MB (default XLA_CACHE_MB). A program is about 0.6 MB and a
#: search's wolves are all distinct programs, so a paper-scale search would leave about
#: 1.3 GB per env that no later process loads; each process that turns the cache on first
#: deletes the oldest programs (by file time) until the rest fit. "0" keeps nothing old,
#: "inf" everything.
XLA_CACHE_MB_VAR = "REPRODUCE_XLA_CACHE_MB"
XLA_CACHE_MB = 512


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


#: The names TensorFlow gives its cache files; nothing else in the directory is touched.
XLA_CACHE_PREFIX = "xla_compile_cache"


def prune_xla_cache(directory: str, max_bytes: int) -> list[str]:
    """Delete the oldest of TensorFlow's cache files in `directory` (by modification time,
    then name) until the rest total at most `max_bytes`; return the names deleted. Other
    files are neither counted nor deleted, and files that another process deletes
    meanwhile are skipped: pruning never fails a run."""
    try:
        with os.scandir(directory) as it:
            entries = [(e.name, e.stat()) for e in it
                       if e.name.startswith(XLA_CACHE_PREFIX) and e.is_file()]
        files = [(st.st_mtime, name, st.st_size) for name, st in entries]
    except OSError:
        return []
    total, deleted = sum(size for _, _, size in files), []
    for _, name, size in sorted(files):
        if total <= max_bytes:
            break
        try:
            os.remove(os.path.join(directory, name))
            deleted.append(name)
        except OSError:
            pass
        total -= size
    return deleted


def xla_cache_limit_bytes() -> int | None:
    """REPRODUCE_XLA_CACHE_MB in bytes (XLA_CACHE_MB unless set), None for "inf" (no
    limit); ValueError naming the variable if it is not a number of MB >= 0."""
    setting = os.environ.get(XLA_CACHE_MB_VAR, "").strip() or str(XLA_CACHE_MB)
    try:
        mb = float(setting)
    except ValueError:
        mb = float("nan")
    if not mb >= 0:
        raise ValueError(f"{XLA_CACHE_MB_VAR}={setting!r} is not a number of MB >= 0")
    return None if mb == float("inf") else int(mb * 2**20)


def _use_xla_cache() -> None:
    flags = os.environ.get("TF_XLA_FLAGS", "")
    directory = xla_cache_dir()
    if directory is None or "tf_xla_persistent_cache_directory" in flags:
        return
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError:  # an unwritable home: compile every time, as without the cache
        return
    try:
        limit = xla_cache_limit_bytes()
    except ValueError as exc:  # said once per process; the cache works, unpruned
        import sys

        sys.stderr.write(f"warning: {exc}; the XLA cache is not pruned\n")
        limit = None
    if limit is not None:
        prune_xla_cache(directory, limit)
    os.environ["TF_XLA_FLAGS"] = f"{flags} --tf_xla_persistent_cache_directory={directory}".strip()


_use_xla_cache()
