"""Tests of bacterial transport and the colonisation metrics (MODEL.md §4, §5, §10)."""
