"""Sweep analysis: read job records, compare groups statistically, draw the paper's figures, write reports."""
