"""Regression of tiny nominal runs against stored results."""
