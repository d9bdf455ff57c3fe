from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def repo_root() -> Path:
    return ROOT


def pytest_addoption(parser):
    parser.addoption(
        "--break-learner",
        choices=["actor-sign", "reward-free", "frozen-targets", "proposal-unseen"],
        default=None,
        help="run tests/learning with a deliberately broken learner (tests/learning/conftest.py)",
    )
