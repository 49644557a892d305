"""Fixtures shared by the training tests."""

import pytest

ROOM = '''
name = "room"
description = "5 x 5, one random walker, for checkpoint and selection tests."
max_steps = 12
lidar_range = 3
map = """
....G
.....
..o..
.....
S....
"""
[obstacles]
policy = "random_walk"
speed = 1
'''


@pytest.fixture(scope="module")
def room(tmp_path_factory) -> str:
    """Path of a 5 x 5 scenario with one random walker (episodes of at most 12 steps)."""
    path = tmp_path_factory.mktemp("scenario") / "room.toml"
    path.write_text(ROOM)
    return str(path)
