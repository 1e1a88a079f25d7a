"""The RL layer: adapters to RL libraries (the ``rl`` extra). Policies, evaluation and training live in ``baselines``."""
