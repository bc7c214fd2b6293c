"""The contact model: geometry gives one contact frame, sub-model slots give its loads.

``geometry`` (sphere-sphere, sphere-plane, sphere-triangle), the slots ``normal``,
``tangential``, ``rolling``, ``twisting``, ``damping`` and ``cohesion``, the ``registry`` of
their models with Yade's combination rules, one ``kernel`` per contact and the three ``passes``.
"""
