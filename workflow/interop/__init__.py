"""Interoperability: Yade scripts exported from engine scenes, and Yade's records read back.
"""
