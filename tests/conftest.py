import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    max_examples=60,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile("dev", max_examples=30, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


#: Test files that take minutes, started first so that the workers of ``-n auto --dist loadfile``
#: (pyproject.toml) end together: longest first, the rest in collection order.
LONGEST_FIRST = ("test_spaceex_hyst.py", "test_recheck.py", "test_cli.py", "test_arena.py", "test_lemmas.py",
                 "test_certify.py")


def pytest_collection_modifyitems(session, config, items):
    """Order the collected tests: the files of :data:`LONGEST_FIRST` first (a stable sort)."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
