"""Test-wide settings. Under CI (CI=true) hypothesis runs derandomized, so a CI run is
repeatable and cannot fail on an example no earlier run drew; locally it keeps exploring
new examples (and replays the failures it has found from its database)."""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI") == "true":
    settings.load_profile("ci")
