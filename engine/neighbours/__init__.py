"""Neighbour search: which spheres may touch which spheres, walls and triangles before the next
rebuild (Verlet lists with a skin per body), and the contact history carried from list to list.

``cells`` (grid), ``skins`` (skins and reaches), ``pairs`` (pair search), ``walls``, ``tool``
(the tool's own list), ``history`` (carry-over), ``morton`` (spatial sort), ``rebuild``.
"""
