import numpy as np
import pytest

from pursuit_physics.maps import bundled_maps


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


BUNDLED = bundled_maps()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # Every Ray test in one xdist group: they run one after another in the same test process.
    for item in items:
        if item.get_closest_marker("ray") is not None:
            item.add_marker(pytest.mark.xdist_group("ray"))


def twin_games(game_map, start: np.ndarray):
    """A batch of K games and K lone games, each at its twin's world origin, all placed at ``start``."""
    from pursuit_physics.env.core import Game

    k = len(start)
    batched = Game(game_map, n_games=k)
    singles = [Game(game_map, offsets=batched.world.offsets[g]) for g in range(k)]
    batched.world.set_poses(start)
    for g, s in enumerate(singles):
        s.world.set_poses(start[g : g + 1])
    return batched, singles


def step_twins(batched, singles, actions: np.ndarray):
    """Step the batch and each lone twin with the same actions; return the batch's result and theirs."""
    return batched.step(actions), [s.step(actions[g : g + 1]) for g, s in enumerate(singles)]


def fill_disk_at_checkpoint(monkeypatch, n: int) -> None:
    """From now on the ``n``-th checkpoint written fails as on a full disk (ENOSPC); the others succeed."""
    import errno

    from pursuit_physics.learning import runs

    module_os = runs.atomic_write.__globals__["os"]
    real_replace = module_os.replace
    calls = {"checkpoints": 0}

    def full_disk(src, dst):
        if str(dst).endswith("checkpoint.npz"):
            calls["checkpoints"] += 1
            if calls["checkpoints"] == n:
                raise OSError(errno.ENOSPC, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(module_os, "replace", full_disk)
