"""Scoring tracks against ground truth: the 0/1/2 table of evaluation-protocol.md.

``scoring`` rates one sequence (Track against GroundTruth -> SequenceScore), ``labels`` reads the
classes a person rated, ``report`` writes Table I as evaluation.md, .csv and .json.
"""
