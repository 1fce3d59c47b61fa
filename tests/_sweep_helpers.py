"""The tiny sweep scene the sweep and file-safety tests share (40 disks, 1,200 frames)."""
from __future__ import annotations

#: a tiny layer (40 disks, 6 d wide): a point simulates and analyses in a few seconds
TINY = """
[scene]
name = "tiny-sweep"

[geometry]
n_particles = 40
width = 6.0

[loading]
preload = 0.2

[protocol]
frames = 1200
transient = 20.0

[store]
chunk_frames = 200

[measures]
names = ["v_x", "f_plr"]

[models.v_x]
trend = "level"
harmonics = 1
delta = 0.6
prior = [2.0, 1e-3]
paths = ["dlm"]

[events]
T_e = "auto"
"""
