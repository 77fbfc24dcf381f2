"""Training: learns on an easy level, resumes, runs data-parallel; evaluation of a policy."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import torch
from script_util import load_script, run_script
from training_util import EASY, TINY, easy_instructions, easy_trainer

from findshape_policy.cli import parse_train_args
from findshape_policy.train import Trainer

ROOT = Path(__file__).resolve().parents[1]


def _train(tmp_path: Path, *extra: str) -> Trainer:
    trainer = easy_trainer(tmp_path, *extra)
    trainer.run()
    return trainer


def test_short_training_beats_random_on_an_easy_level(tmp_path: Path) -> None:
    from findshape_policy.actor import load_actor
    from findshape_sim import WorldConfig
    from findshape_sim.baselines import make_baseline
    from findshape_sim.evaluation import evaluate

    # A fixed frame budget, not a time limit; seeded, so the run is the same every time.
    # (20,480 frames sufficed with a constant learning rate; annealed, it averages half.)
    _train(
        tmp_path,
        "--frames",
        "40960",
        "--num_worlds",
        "32",
        "--train_every_n_iters",
        "16",
        "--algo",
        "ppo",
        "--lr",
        "1e-3",
        "--seed",
        "42",
    )
    world = WorldConfig(size=5, num_agents=1, num_balls=1, num_boxes=1, max_steps=16)
    tasks = easy_instructions(tmp_path)
    learned = evaluate(load_actor(tmp_path / "run" / "checkpoint"), tasks, 200, 7, world)
    chance = evaluate(make_baseline("random", seed=7), tasks, 200, 7, world)
    assert learned.overall.success_rate >= chance.overall.success_rate + 0.25
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["frames"] >= 40960
    for name in ("progress.csv", "log_probs.png", "learning_curve.png"):
        assert (tmp_path / "run" / name).is_file()


def test_resume_continues_from_the_checkpoint(tmp_path: Path) -> None:
    small = ["--num_worlds", "4", "--train_every_n_iters", "4", "--checkpoint_every", "1"]
    _train(tmp_path, "--frames", "32", *small)
    first = json.loads((tmp_path / "run" / "checkpoint" / "config.json").read_text())
    assert first["progress"]["frames"] == 32
    resumed = _train(tmp_path, "--frames", "64", "--resume", "true", *small)
    assert resumed.frames == 64 and resumed.updates == 4
    # --anneal_lr (default): linear decay over --frames; the last update started at frame 48.
    lr = resumed.optimizer.param_groups[0]["lr"]
    assert abs(lr - resumed.cfg.lr * (1 - 48 / 64)) < 1e-12
    assert (tmp_path / "run" / "checkpoint" / "optimizer.safetensors").is_file()


def test_overlapped_collection_learns_from_every_rollout_the_same_way_every_run(
    tmp_path: Path,
) -> None:
    small = ["--num_worlds", "4", "--train_every_n_iters", "4", "--frames", "80"]
    runs = [_train(tmp_path, *small, "--overlap", "true", "--out", str(tmp_path / f"o{i}"))
            for i in range(2)]  # fmt: skip
    plain = _train(tmp_path, *small)
    a, b = (t.model.state_dict() for t in runs)
    assert all(torch.equal(a[k], b[k]) for k in a)  # whatever the threads' timing
    # 80 frames / (4 worlds x 4 steps): five updates, and no rollout collected past them
    assert runs[0].updates == plain.updates == 5 and runs[0].frames == 80
    assert runs[0].episodes == plain.episodes > 0  # 16-step episodes end alike
    # the actions came from another stream and a lagging copy of the weights
    c = plain.model.state_dict()
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_an_update_replayed_in_parts_takes_the_same_step(tmp_path: Path) -> None:
    from findshape_sim.core import BatchedWorld

    # parts of 3 and 1 worlds, gradients unclipped: a part weighted wrongly shows
    small = ["--num_worlds", "4", "--train_every_n_iters", "6", "--ppo_minibatches", "1",
             "--max_grad_norm", "1e9"]  # fmt: skip
    whole = easy_trainer(tmp_path, *small, "--replay_worlds", "0", out="whole")
    parts = easy_trainer(tmp_path, *small, "--replay_worlds", "3", out="parts")
    pairs = list(zip(whole.model.parameters(), parts.model.parameters(), strict=True))
    assert all(torch.equal(a, b) for a, b in pairs)
    before = [a.detach().clone() for a, _ in pairs]
    world = BatchedWorld(4, whole.cfg.world_config(), whole.instructions.tasks, seed=3)
    obs = world.reset()
    memory = whole.model.policy.initial_memory(4)
    rollout, *_ = whole.collect(world, obs, memory, torch.ones(memory.shape[0]))
    stats = []
    for trainer in (whole, parts):
        torch.manual_seed(0)  # the same minibatch order
        stats.append(trainer.update(rollout))
    assert any(not torch.equal(a, a0) for (a, _), a0 in zip(pairs, before, strict=True))
    for a, b in pairs:  # one gradient and one step, the same within float rounding
        assert torch.allclose(a.grad, b.grad, rtol=1e-4, atol=1e-7), (a.grad - b.grad).abs().max()
        assert torch.allclose(a, b, atol=1e-6), (a - b).abs().max()
    for k in stats[0]:
        assert abs(stats[0][k] - stats[1][k]) < 1e-5, k


def test_bad_flags_exit_with_one_line(capsys) -> None:
    from findshape_language.gating import GATING_KINDS
    from findshape_policy import config, model

    # the flags are checked against names kept where no torch is needed
    assert config.GATING_KINDS == GATING_KINDS
    assert (model.VARIANTS, model.GATE_STAGES) == (config.VARIANTS, config.GATE_STAGES)
    for args in (
        ["--variant", "huge"],
        ["--frames", "-3"],
        ["--no_such_flag", "1"],
        ["--agent_view_size", "6"],
        ["--aux_coef", "-1"],
        ["--gate_stage", "pixels"],
        ["--gating", "grammar"],
        ["--gating", "binding", "--variant", "concat"],
        ["--paper_input", "pixels"],
        ["--rewards", "generous"],
    ):
        # scripts/train.py's main in this process: anything but its exit status 2 and one
        # line on stderr (an exception, which would be a traceback) fails the test
        code, _, err = run_script("train", args, capsys)
        assert code == 2, args
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0], err
        assert "Traceback" not in err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_ranks_stay_identical(tmp_path: Path) -> None:
    torchrun = Path(sys.executable).with_name("torchrun")
    out = tmp_path / "ddp"
    cmd = [
        str(torchrun),
        "--nproc_per_node",
        "2",
        "--master_addr",
        "127.0.0.1",
        "--master_port",
        str(_free_port()),
        str(ROOT / "scripts" / "train.py"),
        *TINY,
        *EASY,
        "--instructions_path",
        easy_instructions(tmp_path),
        "--frames",
        "96",
        "--num_worlds",
        "4",
        "--train_every_n_iters",
        "4",
        "--out",
        str(out),
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=280, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    sums = summary["rank_checksums"]
    assert len(sums) == 2 and sums[0] == sums[1]
    assert summary["updates"] == 3  # 96 frames / (2 ranks x 4 worlds x 4 steps)


def test_policy_evaluation_is_deterministic_under_a_seed(tmp_path: Path) -> None:
    from findshape_policy.actor import load_actor
    from findshape_policy.untrained import make_untrained_checkpoint
    from findshape_sim import WorldConfig
    from findshape_sim.evaluation import evaluate

    ckpt = make_untrained_checkpoint(tmp_path / "ck", num_agents=1)
    world = WorldConfig(size=5, num_agents=1, num_balls=1, num_boxes=1, max_steps=16)
    tasks = easy_instructions(tmp_path)
    a = evaluate(load_actor(ckpt, seed=3), tasks, 20, 5, world).to_json()
    b = evaluate(load_actor(ckpt, seed=3), tasks, 20, 5, world).to_json()
    assert a == b


def test_target_head_labels_follow_the_instruction_and_its_loss_falls(tmp_path: Path) -> None:
    import torch

    from findshape_sim import BatchedWorld
    from findshape_sim.constants import BALL, BOX, CH_COLOR, CH_TYPE

    args = [
        *TINY,
        "--instructions_path",
        easy_instructions(tmp_path),
        "--out",
        str(tmp_path / "r"),
        "--aux_coef",
        "1.0",
        "--num_worlds",
        "8",
        "--train_every_n_iters",
        "8",
        "--lr",
        "3e-3",
        "--seed",
        "1",
    ]
    trainer = Trainer(parse_train_args(args))
    assert trainer.model.config.target_head
    # "collect the red ball" wants red balls only; "pick up the blue box" blue boxes only.
    wanted = trainer.wanted
    assert wanted[0, BALL, 1] and not wanted[0, BOX, 1] and not wanted[0, BALL, 2]
    assert wanted[1, BOX, 2] and not wanted[1, BOX, 1] and not wanted[1, BALL, 2]
    world = BatchedWorld(
        8, trainer.cfg.world_config(), trainer.instructions.tasks, seed=0, parallel=False
    )
    obs = world.reset()
    memory = trainer.model.policy.initial_memory(8)
    rollout, *_ = trainer.collect(world, obs, memory, torch.ones(memory.shape[0]))
    kind = rollout.obs[..., CH_TYPE]
    assert ((kind == BALL) | (kind == BOX)).any()
    for i, task in enumerate(trainer.instructions.tasks):
        seen = (rollout.task[:, :, None, None, None] == i) & ((kind == BALL) | (kind == BOX))
        colors = rollout.obs[..., CH_COLOR][seen].tolist()
        for k, c in zip(kind[seen].tolist(), colors, strict=True):
            assert bool(wanted[i, k, c]) == task.matches(c, k)

    def target_loss() -> float:
        with torch.no_grad():
            return float(trainer.replay(rollout, torch.arange(8))[3])

    before = target_loss()
    for _ in range(30):
        trainer.optimizer.zero_grad()
        trainer.replay(rollout, torch.arange(8))[3].backward()
        trainer.optimizer.step()
    assert target_loss() < 0.5 * before


def test_ablation_trains_each_variant_at_one_budget_and_writes_the_table(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    # scripts/ablation.py's main in this process, and the scripts/train.py command it runs
    # per variant too: train.py's main with that command's arguments, its exit status
    # returned as the process's would be (two fresh Pythons importing torch and
    # transformers cost more than the training)
    ablation = load_script("ablation")
    train = load_script("train")
    commands: list[list[str]] = []

    def call(cmd: list[str]) -> int:
        assert cmd[:2] == [sys.executable, str(ROOT / "scripts" / "train.py")], cmd
        commands.append(cmd)
        return train.main(cmd[2:])

    monkeypatch.setattr(subprocess, "call", call)  # study.train_run's
    doc = tmp_path / "ablation.md"
    argv = [
        "--frames",
        "32",
        "--episodes",
        "6",
        "--variants",
        "gated_attention",
        "blind",
        "--out",
        str(tmp_path / "runs"),
        "--doc",
        str(doc),
        "--encoder",
        "tiny-random-bert-0",
        "--num_worlds",
        "4",
        "--train_every_n_iters",
        "4",
        "--probe_steps",
        "20",
    ]
    code, out, err = run_script("ablation", argv, capsys, module=ablation)
    assert code == 0, err[-2000:]
    assert [cmd[cmd.index("--variant") + 1] for cmd in commands] == ["gated_attention", "blind"]
    assert out.count("+ ") == 2  # both variants trained
    table = doc.read_text()
    assert "| `gated_attention` |" in table and "| `blind` |" in table
    assert "| random baseline |" in table
    result = json.loads(doc.with_suffix(".json").read_text())
    assert set(result["variants"]) == {"gated_attention", "blind"}
    for variant in result["variants"].values():
        assert variant["summary"]["frames"] >= 32 and variant["overall"]["episodes"] == 6
    # A finished variant is not trained again.
    code, out, _ = run_script("ablation", argv, capsys, module=ablation)
    assert code == 0 and "+ " not in out and len(commands) == 2


def test_paper_study_trains_each_row_with_the_changes_above_it(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    # scripts/paper.py's main in this process, its train.py commands run as in the ablation's
    paper = load_script("paper")
    train = load_script("train")
    commands: list[list[str]] = []

    def call(cmd: list[str]) -> int:
        commands.append(cmd)
        return train.main(cmd[2:])

    monkeypatch.setattr(subprocess, "call", call)
    doc = tmp_path / "docs" / "paper.md"
    rows = ["as_written", "charged", "per_agent", "per_agent_ppo"]
    argv = [
        *("--frames", "32", "--episodes", "4", "--rows", *rows),
        *("--out", str(tmp_path / "runs"), "--doc", str(doc), "--encoder", "tiny-random-bert-0"),
        *("--num_worlds", "4", "--train_every_n_iters", "4", "--probe_steps", "10"),
    ]
    code, out, err = run_script("paper", argv, capsys, module=paper)
    assert code == 0, err[-2000:]
    assert len(commands) == 4

    def flag(cmd: list[str], name: str) -> str:  # the last occurrence is the one that counts
        return cmd[len(cmd) - 1 - cmd[::-1].index(name) + 1]

    as_written, charged, per_agent, ppo = commands
    assert [flag(as_written, f) for f in ("--variant", "--paper_input", "--rewards")] == [
        "paper",
        "codes",
        "paper",
    ]
    assert (flag(as_written, "--algo"), flag(as_written, "--aux_coef")) == ("a2c", "0")
    # a row keeps the changes above it: charged is one-hot too, per_agent is charged
    assert (flag(charged, "--paper_input"), flag(charged, "--rewards")) == ("onehot", "training")
    assert (flag(per_agent, "--variant"), flag(per_agent, "--rewards")) == (
        "gated_attention",
        "training",
    )
    assert (flag(per_agent, "--algo"), flag(ppo, "--algo")) == ("a2c", "ppo")
    table = doc.read_text()
    for row in rows:
        assert f"| `{row}` |" in table
    assert "| random baseline |" in table and "A2C against PPO at equal wall time" in table
    assert (doc.parent / "paper" / "figures_4_5.png").is_file()
    result = json.loads(doc.with_suffix(".json").read_text())
    probs = result["rows"]["as_written"]["summary"]["action_probabilities"]
    assert abs(sum(probs["after"]) - 1) < 1e-4 and probs["after"][0] == 0  # "still" masked
    code, out, _ = run_script("paper", argv, capsys, module=paper)  # finished rows are kept
    assert code == 0 and "+ " not in out and len(commands) == 4


def test_results_table_is_written_and_reuse_keeps_the_baselines_cells(
    tmp_path: Path, capsys
) -> None:
    from findshape_policy.untrained import make_untrained_checkpoint

    # scripts/results.py's main in this process (its table and --reuse are under test)
    ckpt = make_untrained_checkpoint(tmp_path / "ckpt")
    out = tmp_path / "results.md"
    argv = ["--policy", str(ckpt), "--episodes", "2", "--out", str(out)]
    code, _, err = run_script("results", argv, capsys)
    assert code == 0, err[-2000:]
    table = out.read_text()
    assert table.count("\n| ") == 5 and "not trained yet" in table  # header + 4 splits
    code, stdout, err = run_script("results", [*argv, "--compositional", str(ckpt), "--reuse"],
                                   capsys)  # fmt: skip
    assert code == 0, err[-2000:]
    lines = [line for line in stdout.splitlines() if line.startswith(("seen", "the", "un"))]
    evaluated = [line for line in lines if "(kept)" not in line]
    # the baselines kept; the checkpoint's cells evaluated again, as it acts on what the
    # reader reads, which can change without its weights
    assert len(lines) == 16 and len(evaluated) == 4
    assert all(" ours " in line for line in evaluated)
    assert "not trained yet" not in out.read_text()


def test_make_train_is_one_run_of_the_shipped_checkpoints_config() -> None:
    """``make train`` makes the shipped checkpoint from nothing: its flags start no run from
    another checkpoint, and the shipped checkpoint's training config is that command's
    (issue 13: no --init_from chain, no snapshot picked by hand)."""
    import shlex

    from findshape_policy.checkpoint import DEFAULT_DIR, load_checkpoint

    root = Path(__file__).resolve().parents[1]
    text = (root / "Makefile").read_text().replace("\\\n", " ")  # continued lines
    line = next(x for x in text.splitlines() if x.startswith("TRAIN_FLAGS ="))
    cfg = parse_train_args(shlex.split(line.split("=", 1)[1]))
    assert not cfg.init_from and cfg.gating == "binding" and cfg.gate_pretrain_steps > 0
    for name, instructions in (("default", "train"), ("compositional", "compositional_train")):
        meta = load_checkpoint(DEFAULT_DIR.parent / name).meta
        assert meta["lineage"] == [], name
        trained = meta["train"]
        for key in ("gating", "gate_pretrain_steps", "frames", "init_from", "curriculum",
                    "ppo_epochs", "ppo_minibatches", "lr", "overlap", "seed"):  # fmt: skip
            assert trained[key] == getattr(cfg, key), (name, key)
        assert trained["instructions_path"] == instructions
        assert meta["progress"]["frames"] >= cfg.frames
