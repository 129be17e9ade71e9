"""experiments/bench/peers.py: every peer's call timed beside our tick (no timing
asserted)."""

import pytest

from redres.diagrams.config import Config

pytest.importorskip("pinocchio", reason="the 'peers' extra")


def test_the_peers_bench_times_every_call_beside_ours():
    """experiments/bench/peers.py on a few states: every call timed, the ratios ours /
    theirs of this run's medians (no timing asserted)."""
    from redres.experiments.bench.peers import peers_table, run_peers_bench

    data = run_peers_bench(Config(), count=5, rounds=2)
    names = {"ours", "pink", "pink_tick", "diffik_system", "diffik_system_tick", "diffik"}
    assert names <= set(data)
    # The keys the peer table reads: <name>.tick_us.{median, p90}, ratio_tick_vs_<name>.
    for name in names:
        st = data[name]["tick_us"]
        assert 0 < st["p10"] <= st["median"] <= st["p90"]
        if name != "ours":
            ratio = data[f"ratio_tick_vs_{name}"]
            assert ratio == data["ours"]["tick_us"]["median"] / st["median"]
    assert "| pr2 | pink |" in peers_table(data)
    assert "| panda | pink |" in peers_table({**data, "arms": {"panda": data}})
