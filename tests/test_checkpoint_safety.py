"""Checkpoint integrity and training safety (issue 11): corrupted files refused before anything is
read, non-finite training stopped, task identity and configuration checked on resume, cadence by
steps and wall time, SIGTERM, orphan temporaries, crafted fields, strict JSON logs."""

from __future__ import annotations

import io
import json
import os
import signal
import struct
import zipfile
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import pytest
import torch
from test_train import (  # the module's fixtures: BookShelf 1 and its reference
    TINY,
    _Zero,
    ref,
    task,
)

from reftraj import CheckpointError, TaskError
from reftraj._io import atomic_write_bytes, remove_orphan_temporaries
from reftraj.errors import ReftrajError, TrainingDivergedError
from reftraj.learners import (
    TrainConfig,
    load_policy,
    make_env_for_task,
    make_learner,
    register_learner,
    save_policy,
    train,
)
from reftraj.learners.checkpoint import FORMAT, load_checkpoint, save_checkpoint, to_storable
from reftraj.planning.path import Path

__all__ = ["ref", "task"]  # (pytest finds the imported fixtures by name)


def small(steps: int = 600, **kw: Any) -> TrainConfig:
    opts = {**TINY, "buffer_size": 3000, **kw.pop("learner_options", {})}
    kw = {"eval_every": 0, "checkpoint_every": 0, "checkpoint_seconds": None, "seed": 5, **kw}
    return TrainConfig(total_steps=steps, learner_options=opts, **kw)


@pytest.fixture(scope="module")
def run_dir(task, ref, tmp_path_factory) -> FsPath:
    """A folder holding the checkpoint of a 600-step run stopped at 300 steps."""
    out = tmp_path_factory.mktemp("run")
    cfg = small()
    train(make_env_for_task(task, ref, cfg), cfg, out_dir=out, stop_after_steps=300)
    return out


def snapshot(folder: FsPath) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def copy_run(src: FsPath, dst: FsPath) -> FsPath:
    dst.mkdir()
    for name, data in snapshot(src).items():
        (dst / name).write_bytes(data)
    return dst


def flat_tensors(state: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(state, dict):
        return {
            k2: v2 for k, v in state.items() for k2, v2 in flat_tensors(v, f"{prefix}.{k}").items()
        }
    if isinstance(state, list):
        return {
            k2: v2
            for i, v in enumerate(state)
            for k2, v2 in flat_tensors(v, f"{prefix}.{i}").items()
        }
    return {prefix: state} if isinstance(state, torch.Tensor) else {}


def same_weights(a: Any, b: Any) -> bool:
    fa, fb = flat_tensors(a.state_dict()), flat_tensors(b.state_dict())
    return bool(fa) and fa.keys() == fb.keys() and all(torch.equal(fa[k], fb[k]) for k in fa)


# ----------------------------------------------------------------------------- 1. integrity


def _flips(data: bytes, rng: np.random.Generator) -> list[tuple[int, int]]:
    """Pairs of positions: in the header line, the payload and the zip directory (the end)."""
    header = data.index(b"\n") + 1
    central = data.find(b"PK\x01\x02", header)
    assert 0 < header < central < len(data)
    regions = [(0, header), (header, central), (central, len(data)), (0, len(data))]
    return [tuple(rng.integers(lo, hi, size=2)) for lo, hi in regions for _ in range(6)]


def test_every_two_byte_flip_is_refused_before_anything_is_read(task, ref, run_dir, tmp_path):
    data = (run_dir / "checkpoint.pt").read_bytes()
    rng = np.random.default_rng(11)
    bad = tmp_path / "bad.pt"
    for i, j in _flips(data, rng):
        b = bytearray(data)
        for pos in {int(i), int(j)}:
            b[pos] = (b[pos] + int(rng.integers(1, 256))) % 256
        bad.write_bytes(bytes(b))
        with pytest.raises(CheckpointError, match=r"corrupted|not a reftraj") as info:
            load_checkpoint(bad, "train")
        assert str(bad) in str(info.value) and info.value.input == str(bad)
    # through train(resume=True): refused, the folder unchanged
    folder = copy_run(run_dir, tmp_path / "flipped")
    b = bytearray(data)
    b[len(data) // 2] ^= 0x10
    b[len(data) // 3] ^= 0x01
    (folder / "checkpoint.pt").write_bytes(bytes(b))
    before = snapshot(folder)
    cfg = small()
    with pytest.raises(CheckpointError, match="corrupted"):
        train(make_env_for_task(task, ref, cfg), cfg, out_dir=folder, resume=True)
    assert snapshot(folder) == before


def test_policy_files_are_protected_and_version_1_files_read_after_testzip(task, ref, tmp_path):
    cfg = small(300)
    res = train(make_env_for_task(task, ref, cfg), cfg)
    save_policy(tmp_path / "policy.pt", "td3", res.learner.policy_state())
    data = (tmp_path / "policy.pt").read_bytes()
    b = bytearray(data)
    b[-30] ^= 0x04  # zip directory
    b[len(data) // 2] ^= 0x40  # payload
    (tmp_path / "policy.pt").write_bytes(bytes(b))
    with pytest.raises(CheckpointError, match="corrupted"):
        load_policy(tmp_path / "policy.pt")
    # a version-1 file (a bare torch archive) is read once every member passes its CRC check
    payload = {"format": FORMAT, "version": 1, "kind": "policy"}
    payload["state"] = to_storable({"learner": "td3", "policy": res.learner.policy_state()})
    buf = io.BytesIO()
    torch.save(payload, buf)
    old = buf.getvalue()
    (tmp_path / "v1.pt").write_bytes(old)
    obs = np.linspace(-0.5, 0.5, 12).astype(np.float32)
    back = load_policy(tmp_path / "v1.pt")
    np.testing.assert_array_equal(back.act_fn(obs), res.learner.policy().act_fn(obs))
    with zipfile.ZipFile(io.BytesIO(old)) as zf:
        big = max(zf.infolist(), key=lambda m: m.file_size)  # the largest tensor
    name_len, extra_len = struct.unpack("<HH", old[big.header_offset + 26 : big.header_offset + 30])
    data_at = big.header_offset + 30 + name_len + extra_len
    b = bytearray(old)
    b[data_at + big.file_size // 2] ^= 0x01  # inside its data: its CRC-32 no longer matches
    (tmp_path / "v1.pt").write_bytes(bytes(b))
    with pytest.raises(CheckpointError, match="corrupted"):
        load_policy(tmp_path / "v1.pt")


# ----------------------------------------------------------------------------- 2. divergence


@pytest.mark.parametrize("prioritized", [False, True])
def test_non_finite_training_stops_and_keeps_the_last_good_checkpoint(
    task, ref, tmp_path, prioritized
):
    """A learning rate of 1e30 blows the weights up at the first gradient steps (the replay
    holds a batch of 512 only after the second episode, so the first one is checkpointed)."""
    opts = {"batch_size": 512, "critic_lr": 1e30, "actor_lr": 1e30, "prioritized": prioritized}
    cfg = small(1500, checkpoint_every=1, learner_options=opts)
    with pytest.raises(TrainingDivergedError, match="diverged at step") as info:
        train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path)
    err = info.value
    assert isinstance(err, ReftrajError) and f"step {err.step}" in str(err)
    assert err.quantity and err.quantity in str(err) and str(tmp_path) in str(err)
    state = load_checkpoint(tmp_path / "checkpoint.pt", "train")
    assert 0 < state["steps"] < err.step
    for name, t in flat_tensors(state["learner"]).items():
        assert torch.isfinite(t).all() or not t.dtype.is_floating_point, name
    logged = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert logged[-1]["step"] == state["steps"]


class _Blowup(_Zero):
    """A learner (the protocol's plug-in point) whose weight turns NaN after two episodes while
    it reports finite losses: the state check at the checkpoint catches it."""

    def __init__(self) -> None:
        super().__init__()
        self.w = torch.zeros(3)

    def end_episode(self, episode):
        super().end_episode(episode)
        if self.episodes > 2:
            self.w[1] = float("nan")

    def state_dict(self):
        return {"w": self.w.clone(), "episodes": self.episodes}

    def load_state_dict(self, state):
        self.w, self.episodes = state["w"].clone(), state["episodes"]


def test_non_finite_parameter_stops_training(task, ref, tmp_path):
    register_learner("blowup-test", lambda env, seed, **kw: _Blowup(), overwrite=True)
    cfg = TrainConfig(total_steps=3000, learner="blowup-test", eval_every=0, checkpoint_every=1)
    with pytest.raises(TrainingDivergedError, match=r"learner\.w") as info:
        train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path)
    assert info.value.quantity == "learner.w"
    assert load_checkpoint(tmp_path / "checkpoint.pt", "train")["steps"] < info.value.step


# ----------------------------------------------------------------------------- 3. task identity


def test_checkpoint_of_another_task_is_refused(task, ref, tmp_path):
    goal = None
    for k in range(12):  # a goal 0.15 rad away along a joint axis, valid for the task
        e = np.zeros(6)
        e[k // 2] = 0.15 if k % 2 == 0 else -0.15
        try:
            other = task.with_goal(task.goal + e, name="moved")
        except TaskError:
            continue
        goal = other.goal
        break
    assert goal is not None and np.isclose(np.linalg.norm(goal - task.goal), 0.15)
    moved_ref = Path(np.vstack([ref.waypoints, goal]))
    cfg = small(600)
    train(make_env_for_task(other, moved_ref, cfg), cfg, out_dir=tmp_path, stop_after_steps=300)
    before = snapshot(tmp_path)
    env = make_env_for_task(task, ref, cfg)
    with pytest.raises(CheckpointError, match=r"another task.*task\.goals|goals") as info:
        train(env, cfg, out_dir=tmp_path, resume=True)
    assert "goals" in str(info.value) and "references_sha256" in str(info.value)
    assert "goals" in " ".join(info.value.value)
    assert snapshot(tmp_path) == before
    fresh = make_env_for_task(task, ref, cfg)
    np.testing.assert_array_equal(env.reference().waypoints, fresh.reference().waypoints)


# ----------------------------------------------------------------------------- 4. config keys


def test_resume_refusal_names_keys_and_free_keys_may_differ(task, ref, tmp_path):
    cfg = small(900)
    full = train(make_env_for_task(task, ref, cfg), cfg)
    train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, stop_after_steps=300)
    other = small(900, seed=6, learner_options={"batch_size": 16})
    with pytest.raises(CheckpointError) as info:
        train(make_env_for_task(task, ref, other), other, out_dir=tmp_path, resume=True)
    msg = str(info.value)
    assert "seed: 5 -> 6" in msg and "learner_options.batch_size: 32 -> 16" in msg
    free = small(900, progress=False, max_wall_time=1e6, checkpoint_every=7, checkpoint_seconds=9.0)
    resumed = train(make_env_for_task(task, ref, free), free, out_dir=tmp_path, resume=True)
    assert resumed.steps == full.steps and same_weights(resumed.learner, full.learner)
    assert [h["return"] for h in resumed.history] == [h["return"] for h in full.history]


# ----------------------------------------------------------------------------- 5. cadence


def test_checkpoint_cadence_by_steps_and_seconds_does_not_change_the_numbers(task, ref, tmp_path):
    rare = small(900)
    often = small(900, checkpoint_every=1)
    timed = small(900, checkpoint_seconds=1e-6)
    a = train(make_env_for_task(task, ref, rare), rare, out_dir=tmp_path / "rare")
    b = train(make_env_for_task(task, ref, often), often, out_dir=tmp_path / "often")
    c = train(make_env_for_task(task, ref, timed), timed, out_dir=tmp_path / "timed")
    assert a.checkpoints == 1  # only at the end
    assert b.checkpoints == len(b.history) and c.checkpoints == len(c.history) > 1
    for r in (b, c):
        assert same_weights(r.learner, a.learner)
        assert repr(r.history) == repr(a.history)  # (NaN losses compare by their text)
    for name in ("log.jsonl", "eval.jsonl", "log.csv"):
        data = (tmp_path / "rare" / name).read_bytes()
        assert (
            data
            == (tmp_path / "often" / name).read_bytes()
            == (tmp_path / "timed" / name).read_bytes()
        )


# ----------------------------------------------------------------------------- 6. SIGTERM


class _TermAfter:
    """The real TD3, with a SIGTERM sent to this process after its second update."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.updates = inner, 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def update(self, n_steps: int) -> dict[str, float]:
        out = self.inner.update(n_steps)
        self.updates += 1
        if self.updates == 2:
            os.kill(os.getpid(), signal.SIGTERM)
        return out


def test_sigterm_checkpoints_like_ctrl_c_and_restores_the_handlers(task, ref, tmp_path):
    register_learner(
        "td3-sigterm-test",
        lambda env, seed, **kw: _TermAfter(make_learner("td3", env, seed, **kw)),
        overwrite=True,
    )
    calls: list[int] = []

    def previous(signum, frame):
        calls.append(signum)

    old_term = signal.signal(signal.SIGTERM, previous)
    old_int = signal.getsignal(signal.SIGINT)
    try:
        cfg = small(3000, learner="td3-sigterm-test")
        res = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path)
        assert signal.getsignal(signal.SIGTERM) is previous
        assert signal.getsignal(signal.SIGINT) is old_int
    finally:
        signal.signal(signal.SIGTERM, old_term)
    assert calls == [] and res.interrupted and res.steps < 3000 and len(res.history) == 2
    assert load_checkpoint(tmp_path / "checkpoint.pt", "train")["steps"] == res.steps


# ----------------------------------------------------------------------------- 7. orphans


def test_orphan_temporaries_are_removed_on_start_and_resume(task, ref, tmp_path):
    orphans = [".checkpoint.pt.a1b2c3d4.tmp", ".log.jsonl.zz_9x8y7.tmp"]
    kept = [".notes.tmp", ".report.md.abcdefgh.tmp", "data.abcdefgh.tmp"]
    for name in orphans + kept:
        (tmp_path / name).write_bytes(b"partial")
    cfg = small(600)
    res = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, stop_after_steps=300)
    assert sorted(p.name for p in res.removed_temporaries) == sorted(orphans)
    assert all(not (tmp_path / n).exists() for n in orphans)
    assert all((tmp_path / n).exists() for n in kept)
    (tmp_path / ".checkpoint.pt.q1w2e3r4.tmp").write_bytes(b"killed mid-write")
    res = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, resume=True)
    assert [p.name for p in res.removed_temporaries] == [".checkpoint.pt.q1w2e3r4.tmp"]
    # the helper: any file's temporaries without names, only the named ones with them
    atomic_write_bytes(tmp_path / "x.bin", b"1")  # leaves no temporary
    assert remove_orphan_temporaries(tmp_path, ["x.bin"]) == []
    assert [p.name for p in remove_orphan_temporaries(tmp_path)] == [".report.md.abcdefgh.tmp"]
    assert remove_orphan_temporaries(tmp_path / "missing") == []


# ----------------------------------------------------------------------------- 8. crafted fields


def _set(state: dict[str, Any], dotted: str, value: Any) -> None:
    *path, last = dotted.split(".")
    cur: Any = state
    for p in path:
        cur = cur[int(p)] if isinstance(cur, list) else cur[p]
    cur[last] = value


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("steps", "abc"),
        ("episodes", -1),
        ("elapsed", "soon"),
        ("history", 5),
        ("evaluations", [1, 2]),
        ("schedule.records", "x"),
        ("best_evaluation", 3.0),
        ("schedule.references", "x"),
        ("schedule.rng", {"state": 1}),
        ("schedule.curriculum", {"goals_reached": "many"}),
        ("schedule.references", [np.zeros((3, 6))]),
        ("schedule.records", [{"steps": 0, "episode_return": 1.0, "radius": 0.3}]),
        ("learner.actor", torch.zeros(3)),
        ("config", [1]),
        ("task", None),
    ],
)
def test_crafted_fields_are_refused_naming_them(task, ref, run_dir, tmp_path, field, value):
    state = load_checkpoint(run_dir / "checkpoint.pt", "train")
    _set(state, field, value)
    folder = copy_run(run_dir, tmp_path / "crafted")
    save_checkpoint(folder / "checkpoint.pt", "train", state)
    before = snapshot(folder)
    cfg = small()
    env = make_env_for_task(task, ref, cfg)
    with pytest.raises(CheckpointError) as info:
        train(env, cfg, out_dir=folder, resume=True)
    assert field.split(".")[-1] in str(info.value) and field in str(info.value.input)
    assert str(folder / "checkpoint.pt") in str(info.value)
    assert snapshot(folder) == before
    np.testing.assert_array_equal(
        env.reference().waypoints, make_env_for_task(task, ref, cfg).reference().waypoints
    )


def test_a_wrong_shaped_reference_is_refused_and_the_env_left_as_it_was(
    task, ref, run_dir, tmp_path
):
    state = load_checkpoint(run_dir / "checkpoint.pt", "train")
    state["schedule"]["references"] = [np.zeros((4, 5))]
    folder = copy_run(run_dir, tmp_path / "crafted")
    save_checkpoint(folder / "checkpoint.pt", "train", state)
    cfg = small()
    env = make_env_for_task(task, ref, cfg)
    before = env.reference().waypoints.copy()
    with pytest.raises(CheckpointError, match=r"schedule\.references\[0\]") as info:
        train(env, cfg, out_dir=folder, resume=True)
    assert info.value.input == "schedule.references[0]"
    np.testing.assert_array_equal(env.reference().waypoints, before)


# ----------------------------------------------------------------------------- 9. strict JSON


def test_logs_are_strict_json(task, ref, tmp_path):
    cfg = small(300)  # no success yet: the evaluation's time to goal is missing (NaN)
    res = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path)
    assert np.isnan(res.evaluations[-1]["eval_time_to_goal"])

    def refuse(token: str) -> None:
        raise ValueError(f"bare {token} in a JSON log")

    for name in ("log.jsonl", "eval.jsonl"):
        rows = [
            json.loads(x, parse_constant=refuse) for x in (tmp_path / name).read_text().splitlines()
        ]
        assert rows
    ev = json.loads((tmp_path / "eval.jsonl").read_text().splitlines()[-1])
    assert ev["eval_time_to_goal"] is None
