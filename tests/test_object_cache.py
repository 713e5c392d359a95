"""The object cache shared by processes (Ray actors): one conversion per mesh, nothing corrupt."""

import multiprocessing
import os
from pathlib import Path

import trimesh

from vhdrake.objects import primitives


def _load_in_child(mesh_path: str, cache_root: str, barrier, results) -> None:
    """Load ``mesh_path`` (default CoACD collision) into ``cache_root``, counting the work done."""
    os.environ["VHDRAKE_CACHE"] = cache_root
    import coacd

    from vhdrake import objects
    from vhdrake.objects import cache

    counts = {"coacd_runs": 0, "cache_writes": 0}
    run_coacd, atomic_write = coacd.run_coacd, cache.atomic_write

    def counting_run(*args, **kwargs):
        counts["coacd_runs"] += 1
        return run_coacd(*args, **kwargs)

    def counting_write(*args):
        counts["cache_writes"] += 1
        atomic_write(*args)

    coacd.run_coacd, cache.atomic_write = counting_run, counting_write
    barrier.wait()  # both processes start loading at the same moment
    obj = objects.load(mesh_path)
    results.put((counts, [s.path for s in obj.collision], obj.visual[0].path, obj.mass))


def test_two_processes_convert_the_same_mesh_once(tmp_path):
    mesh = primitives.l_profile_mesh(
        {"leg_y": 0.07, "leg_z": 0.05, "thickness": 0.015, "length": 0.12}
    )
    mesh_path = tmp_path / "angle.stl"
    mesh.export(mesh_path)
    cache_root = tmp_path / "cache"  # fresh: both processes find nothing cached
    ctx = multiprocessing.get_context("spawn")
    barrier, results = ctx.Barrier(2), ctx.Queue()
    workers = [
        ctx.Process(target=_load_in_child, args=(str(mesh_path), str(cache_root), barrier, results))
        for _ in range(2)
    ]
    for w in workers:
        w.start()
    try:
        outcomes = [results.get(timeout=300) for _ in workers]
    finally:
        for w in workers:
            w.join(timeout=60)
    assert [w.exitcode for w in workers] == [0, 0]
    (counts_a, pieces_a, visual_a, mass_a), (counts_b, pieces_b, visual_b, mass_b) = outcomes
    # The mesh was converted (meta.json + visual.obj) and decomposed exactly once in total.
    assert counts_a["coacd_runs"] + counts_b["coacd_runs"] == 1
    assert counts_a["cache_writes"] + counts_b["cache_writes"] == 2
    # Both see the same, complete cache entry.
    assert pieces_a == pieces_b and len(pieces_a) >= 2 and visual_a == visual_b
    assert mass_a == mass_b
    for path in [visual_a, *pieces_a]:
        assert len(trimesh.load_mesh(path).faces) > 0
    leftovers = [p for p in cache_root.rglob("*") if p.name.startswith(".coacd-")]
    leftovers += [p for p in cache_root.rglob("*.tmp")]
    assert leftovers == []
    assert Path(pieces_a[0]).parent.name.startswith("collision-coacd-")
