"""Control allocation: drive geometry -> effectiveness matrix (effectiveness.py), matrix -> thrusts (allocator)."""
