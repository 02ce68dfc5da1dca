"""Speed measurements: the engines side by side, and the keras.io-style baseline loop."""
