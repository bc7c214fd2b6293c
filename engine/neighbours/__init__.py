"""Neighbour search: which spheres may touch which spheres, walls and tool triangles before the
next rebuild (Verlet lists with a skin per body: cells, skins, pairs, walls, tool), the contact
history carried from list to list, and the Morton order of the particles.
"""
