"""The block-pool neighbour lists (`EdgeLists`) against Python lists doing the same edits, and
the edge arrays' growth."""

import mmap
import sys

import numpy as np

from planner.rrtx.storage import EdgeLists, Graph
from planner.spatial import _mapping


def test_edge_lists_equal_python_lists_under_random_edits():
    # Small blocks and pool, many batches: blocks move often, the pool grows and compacts.
    rng = np.random.default_rng(3)
    n_nodes, n_ids = 40, 5000
    L = EdgeLists(node_capacity=8, pool_capacity=16)
    L.reserve_nodes(n_nodes)
    ref: list[list[int]] = [[] for _ in range(n_nodes)]
    alive = np.ones(n_ids, dtype=bool)
    moves = compactions = 0
    for step in range(300):
        op = rng.integers(6)
        garbage = L.garbage
        if op <= 1:  # a batch of appends, with repeated nodes in random order
            k = int(rng.integers(1, 60))
            nodes = rng.integers(0, n_nodes, k)
            es = rng.integers(0, n_ids, k)
            L.append(nodes, es)
            for v, e in zip(nodes.tolist(), es.tolist()):
                ref[v].append(e)
        elif op == 2:  # replace one list (longer or shorter than its block)
            v = int(rng.integers(n_nodes))
            es = rng.integers(0, n_ids, int(rng.integers(0, 3 * len(ref[v]) + 5)))
            L.set(v, es)
            ref[v] = es.tolist()
        elif op == 3:  # drop dead ids from some lists
            alive = rng.random(n_ids) < 0.8
            vs = rng.choice(n_nodes, int(rng.integers(1, n_nodes)), replace=False)
            L.keep(vs, alive)
            for v in vs.tolist():
                ref[v] = [e for e in ref[v] if alive[e]]
        elif op == 4:  # empty some lists
            vs = rng.choice(n_nodes, 3, replace=False)
            L.clear(vs)
            for v in vs.tolist():
                ref[v] = []
        else:  # lay the pool out again (as a full pool with much garbage does)
            L._compact()
        moves += L.garbage > garbage
        compactions += L.garbage < garbage  # only a compaction frees garbage
        for v in range(n_nodes):
            assert L[v] == ref[v], (step, v)
            assert np.array_equal(L.get(v), np.asarray(ref[v], dtype=np.int64))
        # blocks are disjoint and below top
        used = np.flatnonzero(L.cap)
        span = np.c_[L.start[used], L.start[used] + L.cap[used]]
        span = span[np.argsort(span[:, 0])]
        assert np.all(span[1:, 0] >= span[:-1, 1]) and (span.size == 0 or span[-1, 1] <= L.top)
        assert np.all(L.size <= L.cap)
    assert moves > 10 and compactions > 0  # the test exercised both
    ids, sizes = L.gather(np.arange(n_nodes))
    assert ids.tolist() == sum(ref, []) and sizes.tolist() == [len(r) for r in ref]


def test_edge_lists_compact_a_full_pool_with_garbage():
    """Lists grown one id at a time move block after block; when the pool is full and a third
    of it is abandoned, it is compacted instead of grown, and the lists survive."""
    L = EdgeLists(node_capacity=4, pool_capacity=64)
    compactions, garbage = 0, 0
    for i in range(200):
        L.append(np.array([0, 1]), np.array([i, 1000 + i]))
        compactions += L.garbage < garbage
        garbage = L.garbage
    assert compactions > 0
    assert L[0] == list(range(200)) and L[1] == list(range(1000, 1200))
    assert L.top <= L.pool.shape[0] < 4 * L.top  # the pool did not outgrow its content much


def test_edge_arrays_grown_in_place_hold_what_arrays_reserved_up_front_hold():
    """The edge fields grow in place (``grow_mapped``) past the size of a mapping: a graph
    grown from the default capacity ends with every field, neighbour list and index answer
    of a graph that had the room from the start."""
    rng = np.random.default_rng(5)
    n, batches, k = 60, 11, 100_000  # 1.1 M edges: float64 fields of 8.8 MB (mapped)
    X = rng.uniform(0.0, 10.0, (n, 2))
    grown, reserved = Graph(2), Graph(2, edge_capacity=1 << 22)
    for G in (grown, reserved):
        G.add_nodes(X, X)
    first = None
    for b in range(batches):
        r = np.random.default_rng(b)
        tails, heads = r.integers(0, n, k), r.integers(0, n, k)
        args = (
            tails,
            heads,
            np.linalg.norm(X[tails] - X[heads], axis=1),
            r.random(k) < 0.5,
            r.integers(0, 2, k).astype(np.int32),
            r.random(k) < 0.1,
            r.random(k),
        )
        for G in (grown, reserved):
            G.add_edges(*args)
        if b == 2:  # 300,000 edges: 2^20 rows, a mapping of their own (a copy from np.zeros)
            first = _mapping(grown.tail)
            assert isinstance(first, mmap.mmap)
    assert grown.tail.shape[0] == reserved.tail.shape[0] == 1 << 22
    if sys.platform.startswith("linux"):  # (mremap: the growth to 2^22 rows kept the mapping)
        assert _mapping(grown.tail) is first
    m = grown.m
    for name in ("tail", "head", "length", "spatial_length", "pdi", "static_hits", "cost"):
        np.testing.assert_array_equal(getattr(grown, name)[:m], getattr(reserved, name)[:m])
    for name in ("original", "alive", "human_hit", "waiting", "segment"):
        np.testing.assert_array_equal(getattr(grown, name)[:m], getattr(reserved, name)[:m])
    for i in range(4):
        np.testing.assert_array_equal(grown.box[i][:m], reserved.box[i][:m])
    for v in (0, n // 2, n - 1):
        np.testing.assert_array_equal(grown.n_plus(v), reserved.n_plus(v))
    boxes = [(np.array([5.0, 5.0]), 0.5)]
    np.testing.assert_array_equal(grown.edges_in_boxes(boxes), reserved.edges_in_boxes(boxes))
