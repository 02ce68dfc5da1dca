"""Command line and experiment running of the DDPG-GWO reproduction (`python -m reproduce`)."""
