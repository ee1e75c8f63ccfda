"""Procedurally generated simulation assets (URDF + OBJ), built on demand into a cache folder."""
