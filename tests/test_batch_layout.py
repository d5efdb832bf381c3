"""How a campaign's samples are cut into Dask tasks (campaign.engine.batch_layout), and that a
resumed campaign keeps the cut it started with."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

from hypothesis import given, settings
from hypothesis import strategies as st

from stlagc_cli.campaign.engine import _resumed_layout, _write_manifest, batch_layout, batch_size


def test_two_hundred_samples_on_two_workers_end_in_single_samples():
    size = batch_size(None, 200, 2)
    assert size == 4  # about 25 tasks per worker
    sizes = [len(r) for r in batch_layout(size, 200, 2)]
    # full batches while the rest holds 2 workers x 2 batches of 4 (16 samples); then
    # ceil(rest / 4): 12 -> 3, 9 -> 3, 6 -> 2, 4 -> 1, 3 -> 1, 2 -> 1, 1 -> 1
    assert sizes == [4] * 47 + [3, 3, 2, 1, 1, 1, 1]
    assert sum(sizes) == 200


def test_a_batch_size_the_design_fixed_keeps_every_batch_whole():
    assert [len(r) for r in batch_layout(7, 30)] == [7, 7, 7, 7, 2]


@settings(max_examples=300, deadline=None)
@given(samples=st.integers(0, 5000), size=st.integers(1, 60), workers=st.one_of(st.none(), st.integers(1, 64)))
def test_the_batches_cover_every_sample_once_in_order_and_never_grow(samples, size, workers):
    layout = batch_layout(size, samples, workers)
    assert [k for r in layout for k in r] == list(range(samples))
    sizes = [len(r) for r in layout]
    assert all(1 <= n <= size for n in sizes)
    if workers is not None:
        assert sizes == sorted(sizes, reverse=True)  # the large batches go first
        if samples:
            assert sizes[-1] == 1
            # no task is more than 1/(2 workers) of what was left when it was cut
            rest = samples
            for n in sizes:
                assert n <= max(1, math.ceil(rest / (2 * workers)))
                rest -= n


def test_a_resumed_campaign_keeps_its_layout_whatever_the_workers_now(tmp_path):
    ctx = SimpleNamespace(source=("s.yaml", ""), design=SimpleNamespace(seed=3, samples=50, dimensions=[]))
    assert _resumed_layout(tmp_path) is None
    _write_manifest(tmp_path, ctx, 2, 2)
    assert json.loads((tmp_path / "campaign.json").read_text())["tail_workers"] == 2
    assert _resumed_layout(tmp_path) == (2, 2)
    _write_manifest(tmp_path, ctx, 2, 2)  # the same campaign again: accepted
    fixed = tmp_path / "fixed"
    fixed.mkdir()
    _write_manifest(fixed, ctx, 5, None)  # a design's batch: no shrinking tail, as before
    assert "tail_workers" not in json.loads((fixed / "campaign.json").read_text())
    assert _resumed_layout(fixed) == (5, None)
