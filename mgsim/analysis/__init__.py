"""Small-signal analysis (eigen), the paper's experiments (experiments, cases), the
analysis-local controller variant (variant) and the reproduction report (report, repro).
"""
