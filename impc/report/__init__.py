"""Figures and tables for people: attitude responses, learning curves, metric tables."""
