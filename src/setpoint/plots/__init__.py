"""Figures (matplotlib, imported lazily, Agg backend): SVG by default, PNG by suffix."""
