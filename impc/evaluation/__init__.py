"""Closed-loop evaluation of the trained variants: the paper's scenario grid and wind sweep."""
