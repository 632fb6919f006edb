"""Evaluation harness: tasks as data, a ground-truth oracle, trials in parallel, reports."""
