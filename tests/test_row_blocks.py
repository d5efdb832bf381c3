"""outputs/row_blocks.py: blocks of rows read from a chunked store equal the direct reads, and
each chunk is read once."""

import numpy as np
import pytest

from stlagc_cli.outputs.row_blocks import RowBlocks


class CountingChunked:
    """A (K, w) array chunked by rows that counts the chunks its reads touch (as zarr decompresses them)."""

    def __init__(self, data: np.ndarray, chunk_rows: int):
        self.data, self.chunks, self.shape = data, (chunk_rows, data.shape[1]), data.shape
        self.chunk_reads = 0

    def __getitem__(self, rows: slice) -> np.ndarray:
        lo, hi, _ = rows.indices(self.shape[0])
        if hi > lo:
            c = self.chunks[0]
            self.chunk_reads += (hi - 1) // c - lo // c + 1
        return self.data[rows].copy()


@pytest.mark.parametrize("K, chunk, step", [(405, 83, 6), (405, 83, 83), (405, 83, 100), (17, 8, 1), (50, 8, 3),
                                            (1, 8, 5), (0, 8, 3)])
def test_blocks_equal_direct_reads_and_each_chunk_is_read_once(K, chunk, step):
    data = np.random.default_rng(K + step).normal(size=(K, 7))
    store = CountingChunked(data, chunk)
    rows = RowBlocks(store)
    for lo in range(0, K, step):
        block = rows(lo, lo + step)
        assert block.dtype == np.float64
        np.testing.assert_array_equal(block, data[lo:lo + step])
    assert store.chunk_reads == -(-K // chunk)
    direct = CountingChunked(data, chunk)  # what the scans did before: a chunk read for every block touching it
    for lo in range(0, K, step):
        direct[lo:lo + step]
    if step < chunk and K > step:
        assert direct.chunk_reads > store.chunk_reads


def test_rows_asked_again_or_out_of_order_are_still_right():
    data = np.arange(200.0).reshape(40, 5)
    rows = RowBlocks(CountingChunked(data, 8))
    for lo, hi in [(0, 3), (2, 10), (30, 41), (5, 9), (5, 9), (39, 40)]:
        np.testing.assert_array_equal(rows(lo, hi), data[lo:hi])


def test_a_numpy_array_is_sliced_without_a_copy():
    data = np.arange(12.0).reshape(4, 3)
    block = RowBlocks(data)(1, 3)
    assert np.shares_memory(block, data)
    np.testing.assert_array_equal(block, data[1:3])


def test_a_zarr_store_read_in_blocks_equals_its_direct_reads(tmp_path):
    import zarr

    data = np.random.default_rng(3).normal(size=(101, 37))
    group = zarr.open_group(store=str(tmp_path / "g"), mode="w", zarr_format=3)
    arr = group.create_array("x", shape=data.shape, dtype="float64", chunks=(16, 10))
    arr[:, :] = data
    rows = RowBlocks(group["x"])
    assert rows.chunk_rows == 16
    for lo in range(0, 101, 5):
        np.testing.assert_array_equal(rows(lo, lo + 5), np.asarray(group["x"][lo:lo + 5]))
