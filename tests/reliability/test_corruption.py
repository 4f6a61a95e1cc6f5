"""Corrupted inputs through every reader the CLI uses: never a traceback, hang or blow-up.

Each input runs in the harness's worker subprocess under a 2 GiB address-space cap and a
timeout (:mod:`harness`). The default suite draws a fixed hypothesis budget of inputs;
the slow job runs the harness over every reader and kind.
"""

from __future__ import annotations

import random
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from .harness import BUGS, KINDS, Pool, build_bases, corrupt, run

READERS = ("ulog", "ros1", "ros2_db3", "ros2_mcap", "flight", "params", "sources")


@pytest.fixture(scope="module")
def bases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("bases")
    found: dict[str, Path] = {}
    for reader, _, path in build_bases(root):
        found.setdefault(reader, path)  # the first ULog crop (handheld) stands for ULogs
    return found


@pytest.fixture(scope="module")
def pool() -> Iterator[Pool]:
    p = Pool(timeout_s=30.0)
    yield p
    p.close()


def test_sound_bases_parse(bases: dict[str, Path], pool: Pool) -> None:
    assert sorted(bases) == sorted(READERS)
    for reader, path in bases.items():
        assert pool.run(reader, path) == ("parsed", ""), reader


@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    reader=st.sampled_from(READERS),
    kind=st.sampled_from((*KINDS, "hostile")),
    seed=st.integers(0, 2**32 - 1),
)
def test_corrupted_input_is_parsed_or_one_line_error(
    bases: dict[str, Path], pool: Pool, tmp_path: Path, reader: str, kind: str, seed: int
) -> None:
    rng = random.Random(seed)
    base = bases[reader]
    case = tmp_path / f"case-{seed}"
    shutil.rmtree(case, ignore_errors=True)
    case.mkdir()
    target = case / base.name
    if base.is_dir():
        shutil.copytree(base, target)
        victim = next(p for p in sorted(target.iterdir()) if p.name != "metadata.yaml")
    else:
        shutil.copy(base, target)
        victim = target
    victim.write_bytes(corrupt(reader, victim.read_bytes(), kind, rng))
    outcome, detail = pool.run(reader, target)
    assert outcome in ("parsed", "error"), f"{reader}/{kind}/{seed}: {outcome}: {detail}"
    shutil.rmtree(case, ignore_errors=True)


@pytest.mark.slow
def test_harness_over_every_reader() -> None:
    """60 inputs per base (9 bases: 540 inputs, 93 s on 2 cores at load 9)."""
    res = run(per_base=60, seed=11, timeout_s=30.0)
    bugs = res["bugs"]
    assert not bugs, bugs[:3]
    tally = res["tally"]
    assert {r for r, k, _ in tally if k != "none"} == set(READERS)
    assert all(o == "parsed" for _, k, o in tally if k == "none")
    assert sum(n for (_, k, o), n in tally.items() if k != "none" and o in BUGS) == 0
