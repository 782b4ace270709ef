"""Evaluation against ground truth: global estimates, errors, ATE / RPE, TUM trajectory files."""
