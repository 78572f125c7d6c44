"""The noise streams of a spec's runs (``servo_cli.sim.resolve.seed_sequences``), against their
definition: run j draws from child j of ``SeedSequence(seed).spawn(len(runs))``, where j is the
first run of the spec with the same ``stream`` (or name); replicate r from child r of that
child; a sweep's seed index s goes first (child s, then j)."""

import numpy as np
import pytest

from servo_cli.sim.resolve import seed_sequences
from servo_cli.spec.loading import load, spec_path


def _states(seqs: list[np.random.SeedSequence]) -> list[list[int]]:
    return [s.generate_state(4).tolist() for s in seqs]


def _first_of_stream(spec, run) -> int:
    keys = [r.stream or r.name for r in spec.runs]
    return keys.index(run.stream or run.name)


@pytest.mark.parametrize("exp_id", ["exp9", "exp4"])
@pytest.mark.parametrize("seed_index", [None, 1])
def test_each_run_and_replicate_draws_from_its_child_of_the_spec_seed(exp_id, seed_index):
    spec = load(spec_path(exp_id))
    for run in spec.runs:
        root = np.random.SeedSequence(spec.seed)  # afresh for each run: spawn counts its children
        if seed_index is not None:
            root = root.spawn(seed_index + 1)[seed_index]
        child = root.spawn(len(spec.runs))[_first_of_stream(spec, run)]
        expected = child.spawn(run.replicates) if run.replicates > 1 else [child]
        assert _states(seed_sequences(spec, run, seed_index)) == _states(expected), run.name


def test_paired_runs_share_their_draws_and_no_two_replicates_do():
    """exp9's MV and PP runs of one condition see the same draws (``stream``), the paired
    comparison of Sec. 7; within a run, and between conditions, every draw is its own."""
    spec = load(spec_path("exp9"))
    by_name = {r.name: _states(seed_sequences(spec, r)) for r in spec.runs}
    assert by_name["mv_noise"] == by_name["pp_noise"]
    assert by_name["mv_load"] == by_name["pp_load"]
    assert by_name["mv_noise"] != by_name["mv_load"]
    every = [tuple(s) for states in by_name.values() for s in states]
    distinct = {r.stream or r.name: r.replicates for r in spec.runs}
    assert len(set(every)) == sum(distinct.values())
