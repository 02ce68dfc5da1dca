"""Seeding for both engines: the one function that seeds Python, NumPy and TensorFlow before
an agent is built (agents/engines.py's gym engine and agents/graph_engine.py both call it)."""


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and TensorFlow (Keras' global seed: the initial weights), and
    make TF ops deterministic. Both engines seed through this one function."""
    import keras
    import tensorflow as tf

    keras.utils.set_random_seed(int(seed))
    tf.config.experimental.enable_op_determinism()
