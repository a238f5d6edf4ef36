"""Figures (matplotlib). Every function takes ``ax=None`` and returns what it drew."""

from premonitor.plotting.replay import plot_obstacles, plot_reach_sets, plot_replay, plot_samples, plot_track, plot_turn_rate

__all__ = ["plot_obstacles", "plot_reach_sets", "plot_replay", "plot_samples", "plot_track", "plot_turn_rate"]
