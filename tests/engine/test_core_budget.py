"""The machine-wide core budget: max-min fair shares, live and stale announcements, and the
time loop running on its share."""
import fcntl
import os

import numba
import pytest

from soilbin.engine import core_budget
from soilbin.engine.core_budget import fair_shares, share


@pytest.fixture
def budget(tmp_path, monkeypatch):
    """A private budget folder with 2 cores to share."""
    monkeypatch.setenv(core_budget.ENV_DIR, str(tmp_path))
    monkeypatch.setenv(core_budget.ENV, "2")
    return tmp_path


def hold(folder, name):
    """Announce a foreign time loop: the lock file held through an open file."""
    f = open(folder / name, "wb")
    fcntl.flock(f, fcntl.LOCK_EX)
    return f


@pytest.mark.parametrize("cores, wants, shares", [
    (2, [2], [2]), (2, [2, 2], [1, 1]), (2, [1, 2], [1, 1]), (4, [1, 4], [1, 3]),
    (4, [4, 4], [2, 2]), (2, [2, 2, 2], [1, 1, 1]), (8, [2, 8, 8], [2, 3, 3])])
def test_fair_shares_are_max_min_fair_and_at_least_one(cores, wants, shares):
    assert fair_shares(cores, wants) == shares


def test_shares_of_all_holders_add_up_whoever_computes_them():
    wants = [3, 3]
    assert sum(fair_shares(3, wants)) == 3  # the same list order in every process


def held(path):
    """Whether some process holds the lock file ``path``."""
    with open(path, "rb") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
    return False


def test_alone_a_loop_gets_what_it_wants_and_withdraws_on_exit(budget):
    with share(2) as threads:
        assert threads == 2
        (mine,) = budget.glob("*.lock")
        assert held(mine)
    assert not held(mine)  # kept for the next loop, but no longer counted


def test_a_live_holder_halves_the_share(budget):
    other = hold(budget, "1-1-w2.lock")
    try:
        with share(2) as threads:
            assert threads == 1
    finally:
        other.close()
    with share(2) as threads:
        assert threads == 2


def test_announcements_of_ended_processes_are_removed_and_idle_ones_kept(budget):
    dead = budget / f"{2**22 + 1}-1-w2.lock"  # above Linux's largest pid: no such process
    idle = budget / f"{os.getppid()}-1-w2.lock"  # alive, between two loops
    dead.write_bytes(b"")
    idle.write_bytes(b"")
    with share(2) as threads:
        assert threads == 2
    assert not dead.exists() and idle.exists()


def test_budget_off_gives_what_is_wanted(budget, monkeypatch):
    monkeypatch.setenv(core_budget.ENV, "off")
    other = hold(budget, "1-1-w2.lock")
    try:
        with share(2) as threads:
            assert threads == 2
    finally:
        other.close()


def test_the_budget_is_off_unless_asked_for(monkeypatch):
    monkeypatch.delenv(core_budget.ENV, raising=False)
    assert core_budget.budget_cores() == 0
    monkeypatch.setenv(core_budget.ENV, "on")
    assert core_budget.budget_cores() == core_budget.machine_cores()


def test_bad_budget_value_names_the_variable_and_the_allowed_values(monkeypatch):
    monkeypatch.setenv(core_budget.ENV, "lots")
    with pytest.raises(ValueError, match="SOILBIN_CORE_BUDGET='lots'.*allowed"):
        core_budget.budget_cores()


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
def test_time_loop_runs_on_its_share_and_restores_the_thread_count(budget, monkeypatch):
    from soilbin.engine import Material, SceneBuilder, Simulation

    b = SceneBuilder()
    m = b.add_material(Material(1e5, 0.3, 0.5, 2600.0))
    b.add_sphere((0, 0, 0.1), 0.01, m)
    sim = Simulation(b.build(), gravity=(0, 0, -9.81), threads=2)
    calls = []
    real = numba.set_num_threads
    monkeypatch.setattr(numba, "set_num_threads", lambda n: (calls.append(n), real(n)))
    other = hold(budget, f"{os.getpid() + 1}-1-w2.lock")
    previous = numba.get_num_threads()
    try:
        sim.run(10)
        assert calls == [2, 1, 2]  # asked for 2, ran on its share 1, left at 2
        calls.clear()
        other.close()
        sim.run(10)
        assert calls == [2, 2, 2]
    finally:
        other.close()
        real(previous)
