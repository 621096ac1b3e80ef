"""Scoring tracks against ground truth: the 0/1/2 table of evaluation-protocol.md."""
