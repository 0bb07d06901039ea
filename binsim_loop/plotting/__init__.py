"""Plots (matplotlib, Agg backend): each function takes ``ax=None`` and returns the axes."""
