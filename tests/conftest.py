"""Test-wide settings: no analytics, no GUI, deterministic hypothesis profile."""

import os
import tempfile

os.environ.setdefault("RERUN_ANALYTICS_ENABLED", "false")
os.environ.setdefault("MPLBACKEND", "Agg")
# generated platform models go to a cache of the test session, not the user's
os.environ.setdefault("HEXBENCH_CACHE_DIR", tempfile.mkdtemp(prefix="hexbench-test-models-"))

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("hexbench", deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("hexbench")
