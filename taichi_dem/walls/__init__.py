"""Walls: the plane and the drum (``plane_and_drum``), their fields on the device
(``wall_fields``), walls turning (``rotation_speeds`` on the host, ``rotation_fields`` on the
device), and the triangle-mesh wall: ``mesh_wall`` (``MeshWall``), its features and triangle
grid (``mesh_topology``), their fields on the device (``mesh_fields``), generated drums
(``mesh_shapes``) and STL/OBJ files (``mesh_files``). The loads walls exert are in
:mod:`taichi_dem.forces`.
"""
from .mesh_wall import MeshWall, cylinder_bounds
from .plane_and_drum import (WALL_TYPES, Drum, PlaneWall, check_wall_material, drum_frame, plane_overlap,
                             rigid_velocity, shell_overlap, wall_from_record, wall_record)
from .wall_fields import WallSet
