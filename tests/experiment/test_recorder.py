"""The recorder's snapshot stacks: lean types, no σ stack without σ, streamed when large."""

import numpy as np

import fieldseek as fs
from fieldseek.experiment import recorder
from fieldseek.experiment.recorder import Recorder, SnapshotStack


def test_a_streamed_stack_holds_what_a_memory_one_does():
    rng = np.random.default_rng(0)
    fields = rng.normal(size=(3, 6, 5))
    kept, streamed = (SnapshotStack(4, (6, 5), np.dtype("float32"), s) for s in (False, True))
    for slot, f in enumerate(fields):
        kept.put(slot, f)
        streamed.put(slot, f)
    assert streamed.streamed and not kept.streamed
    out = streamed.first(3)
    assert isinstance(out, np.memmap) and out.dtype == np.float32 and not out.flags.writeable
    np.testing.assert_array_equal(out, kept.first(3))
    np.testing.assert_array_equal(out, fields.astype(np.float32))


def test_stacks_stream_only_above_the_threshold(monkeypatch):
    small = Recorder.allocate(30, 4, (20, 20), 10, "float32", with_std=False)
    assert not small.truth_snapshots.streamed and small.std_snapshots is None
    monkeypatch.setattr(recorder, "STREAM_SNAPSHOT_BYTES", 2 * 5 * 20 * 20 * 4 - 1)
    big = Recorder.allocate(30, 4, (20, 20), 10, "float32", with_std=False)  # 5 slots × 2
    assert big.truth_snapshots.streamed and big.estimate_snapshots.streamed


def test_an_episode_with_streamed_snapshots_equals_one_held_in_memory(small_scenario,
                                                                       monkeypatch, tmp_path):
    held = fs.run_episode(small_scenario, seed=4)
    monkeypatch.setattr(recorder, "STREAM_SNAPSHOT_BYTES", 0)
    streamed = fs.run_episode(small_scenario, seed=4)
    assert isinstance(streamed.truth_snapshots, np.memmap)
    assert streamed.equals(held)
    back = fs.EpisodeResult.load(streamed.save(tmp_path / "s.nc"))
    assert back.equals(held)
    timing = {"wall_seconds", "steps_per_second"}

    def untimed(res):
        return {k: v for k, v in res.summary().items() if k not in timing}

    assert untimed(streamed) == untimed(held)
