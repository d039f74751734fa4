"""Search and geometry: exact collision checks, weighted A*, Bi-RRT and path smoothing.

This package never imports PyBullet; it depends only on ``maps``.
"""
