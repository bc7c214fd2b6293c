"""Analysis of finished campaigns: measured data, conditions, relative errors, the analytic
baseline and sensitivity studies.
"""
