"""The training tests import helpers from their own folder and the app tests' (app_helpers)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parents[1] / "apps"))  # app_helpers: the one-line error rule
