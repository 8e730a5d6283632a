"""Unit conversions of the user interface: the package computes in SI units (radians) and shows
degrees only at the interface (command-line values, report text, plots)."""
from __future__ import annotations

import math

#: One degree in radians.
DEG = math.pi / 180.0
