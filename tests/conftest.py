"""Shared test fixtures and settings.

Hypothesis draws the same examples on every run (`derandomize`): CI results repeat, and a rare
failing draw found while exploring is kept as an explicit case rather than showing up as a flaky
CI run. Explore with fresh random draws: `pytest --hypothesis-profile=explore`.
"""

from hypothesis import settings

settings.register_profile("repeatable", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile("repeatable")
