"""Figures: the workspace, trajectories, frames and the paper's plots (matplotlib, the ``plot`` extra, imported lazily)."""
