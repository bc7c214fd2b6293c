"""Reporting: figures and the Markdown/HTML report of a campaign.
"""
