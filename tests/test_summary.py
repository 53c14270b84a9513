"""The stage summary: which modules a stage trains, which it keeps frozen and which stage trains them."""

from __future__ import annotations

import logging
from types import SimpleNamespace

import pytest

from hypermd.lit.stages import STAGES
from hypermd.lit.summary import StageSummary, describe_stage, stage_rows


def _trainable(module) -> int:
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


@pytest.mark.parametrize("stage", [1, 2, 3])
def test_rows_match_what_the_stage_trains(stage):
    lit = STAGES[stage](model="hyper_md")
    rows = {name: (n, role) for name, n, role in stage_rows(lit.net, stage)}
    assert set(rows) == {"denoiser", "candidates", "hypernet"}
    trained = [name for name, (_, role) in rows.items() if role == "trained in this stage"]
    assert len(trained) == 1
    # the one module marked as trained holds exactly the parameters that get gradients
    assert rows[trained[0]][0] == _trainable(lit) > 0
    assert sum(n for n, _ in rows.values()) == sum(p.numel() for p in lit.net.parameters())
    for name, (_, role) in rows.items():
        if name != trained[0]:
            assert role.startswith("frozen")


def test_stage_one_names_the_later_stages():
    lit = STAGES[1](model="hyper_md")
    text = describe_stage(lit.net, 1)
    assert text.splitlines()[0].startswith("stage 1 trains ")
    assert "candidates" in text and "trained later, in stage 2" in text
    assert "hypernet" in text and "trained later, in stage 3" in text
    assert "Non-trainable" not in text


@pytest.mark.parametrize("model, what", [
    ("hyper_md", "(the 12 per-category candidates of M_NI)"),
    ("gcn_denoiser_head_retrained", "(one copy of M_NI, no per-category candidates)"),  # the control: it has none
    ("hyper_md_no_coarse", "(one copy of M_NI, no per-category candidates)"),
])
def test_the_candidates_row_says_how_many_the_model_has(model, what):
    lit = STAGES[2 if model != "hyper_md_no_coarse" else 3](model=model)
    (line,) = [row for row in describe_stage(lit.net, lit.stage).splitlines() if row.lstrip().startswith("candidates")]
    assert line.endswith(what), line


def test_gcn_denoiser_has_only_n_d():
    lit = STAGES[1](model="gcn_denoiser")
    rows = stage_rows(lit.net, 1)
    assert [r[0] for r in rows] == ["denoiser"]
    assert rows[0][1] == _trainable(lit)


def test_callback_logs_the_stage_table(caplog):
    lit = STAGES[3](model="hyper_md")
    with caplog.at_level(logging.INFO, logger="hypermd.fit"):
        StageSummary().on_fit_start(SimpleNamespace(is_global_zero=True), lit)
    assert "stage 3 trains" in caplog.text
    assert "frozen: trained in stage 1" in caplog.text and "frozen: trained in stage 2" in caplog.text
