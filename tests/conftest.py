"""Shared pytest set-up: tests import their helper modules (``_<stage>_helpers``) directly."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("GRANDATA_TEST", "1")
