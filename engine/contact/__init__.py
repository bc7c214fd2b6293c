"""The contact model: geometry gives a contact's frame, the sub-model slots (normal, tangential,
rolling, twisting, damping, cohesion) its loads; a registry maps the slots' model names to
integer ids with Yade's combination rules, one kernel applies them in the three force passes.
"""
