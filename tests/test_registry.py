import pytest
import torch

from hypermd.models import HyperMD, create_model, list_models, model_config, model_info, register_model, table3_rows
from hypermd.models.hyper_md import STAGE_MODULES, trained_modules
from hypermd.models.hypernet import ANGLES
from hypermd.models.presets import PRESETS

# The paper's Table 3 semantics of each row label: (uses_candidates, uses_offsets, needs_stages, N_M's angles).
TABLE3 = {
    "Hyper-MD": (True, True, (1, 2, 3), ("n", "g")),
    "w/o N_M": (False, False, (1,), None),
    "w/o coarse-grained": (False, True, (1, 3), ("n", "g")),
    "w/o fine-grained": (True, False, (1, 2), None),
    "w/o alpha^n": (True, True, (1, 2, 3), ("g",)),
    "w/o alpha^g": (True, True, (1, 2, 3), ("n",)),
    "w/o N_M, M_NI retrained (control)": (False, False, (1, 2), None),  # not the paper's: the head budget's control
}
TINY = dict(static_widths=(4, 4, 4), dynamic_widths=(4, 4, 4), fusion_width=4, head_widths=(4, 4, 4), hyper_width=4, hyper_rank=2)


def test_list_models_filters_and_every_table3_row_is_registered_once():
    names = list_models()
    assert names == sorted(names) and "gcn_denoiser" in names
    assert list_models("hyper_md_no_*") == [n for n in names if n.startswith("hyper_md_no_")]
    assert list_models("nothing*") == []
    rows = table3_rows()
    assert sorted(rows.values()) == sorted(TABLE3) and list(rows.values())[-1] == "Hyper-MD"
    assert model_info("gcn_denoiser").table3 is None and model_info("hyper_md").summary.startswith("Hyper-MD")


def test_duplicate_name_is_an_error():
    before = list_models()

    def hyper_md(preset="cpu", **overrides):
        raise AssertionError("never built")

    with pytest.raises(ValueError, match="'hyper_md' is already registered"):
        register_model(hyper_md)
    with pytest.raises(ValueError, match="'hyper_md' is already registered"):
        register_model(table3="again")(hyper_md)
    assert list_models() == before


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(KeyError, match="unknown model 'hyper_mdx'.*gcn_denoiser.*hyper_md_no_fine"):
        create_model("hyper_mdx")


@pytest.mark.parametrize("name", list_models())
def test_factories_configure_one_class(name):
    model = create_model(name, **TINY)
    assert type(model) is HyperMD and model.config == model_config("cpu", **TINY)
    label = model_info(name).table3
    if label is not None:  # a Table 3 row behaves as the paper describes it
        uses_candidates, uses_offsets, stages, angles = TABLE3[label]
        assert (model.uses_candidates, model.uses_offsets, model.needs_stages) == (uses_candidates, uses_offsets, stages)
        if angles is not None:
            assert tuple(ANGLES[c] for c in model.hypernet.columns) == angles
    # every variant: the modules exist exactly as its switches say, and each stage trains its STAGE_MODULES entry
    assert model.needs_stages == (1,) + ((2,) if model.uses_candidates or model.retrains_head else ()) + ((3,) if model.uses_offsets else ())
    assert (model.candidates is not None) == (model.uses_candidates or model.uses_offsets or model.retrains_head)
    assert (model.hypernet is not None) == model.uses_offsets
    if model.candidates is not None:
        assert model.candidates.n == (12 if model.uses_candidates else 1)
    for stage in model.needs_stages:
        assert f"{STAGE_MODULES[stage]}." in trained_modules(stage)
        own = {q.data_ptr() for q in getattr(model, STAGE_MODULES[stage]).parameters()}
        assert all(p.data_ptr() in own for p in model.stage_parameters(stage))


def test_no_hypernet_is_gcn_denoiser_architecturally():
    a, b = create_model("gcn_denoiser"), create_model("hyper_md_no_hypernet")
    assert {k: v.shape for k, v in a.state_dict().items()} == {k: v.shape for k, v in b.state_dict().items()}


@pytest.mark.parametrize(("name", "ignored"), [("hyper_md_no_alpha_n", 0), ("hyper_md_no_alpha_g", 1)])
def test_angle_ablations_ignore_that_angle(name, ignored):
    model = create_model(name, **TINY).eval()
    with torch.no_grad():
        for p in model.hypernet.weight_basis:
            p.normal_()
    h = torch.randn(6, model.denoiser.feature_width)
    alpha = torch.rand(6, 2) * 60.0
    category = torch.arange(1, 7)
    other = alpha.clone()
    other[:, ignored] += 25.0
    torch.testing.assert_close(model.head_forward(h, alpha, category), model.head_forward(h, other, category))
    other = alpha.clone()
    other[:, 1 - ignored] += 25.0
    assert not torch.allclose(model.head_forward(h, alpha, category), model.head_forward(h, other, category))


def test_presets_and_overrides():
    paper = create_model("gcn_denoiser", preset="paper")
    assert [layer.out_channels for layer in [*paper.denoiser.static, *paper.denoiser.dynamic]] == [64, 64, 128, 256, 256, 256]
    assert paper.denoiser.fusion.weight.shape == (1024, 64 + 64 + 128 + 256 * 3)
    assert [lin.out_features for lin in paper.denoiser.head.linears] == [512, 256, 64, 3]
    assert paper.denoiser.head.linears[0].in_features == 2048
    assert paper.denoiser.head.dropout == (0.5, 0.5, 0.0)
    model = create_model("hyper_md", preset="cpu", fusion_width=24, head_widths=[20, 10, 5])  # lists, as from Hydra
    assert model.config.head_widths == (20, 10, 5) and model.denoiser.feature_width == 48
    assert model.hypernet.weight_basis[0].shape == (PRESETS["cpu"].hyper_rank + 1, 20, 48)
    with pytest.raises(ValueError, match="unknown model config fields \\['fusion'\\]"):
        create_model("hyper_md", fusion=3)
    with pytest.raises(ValueError, match="unknown preset 'gpu'.*'cpu', 'large', 'mid', 'paper'"):
        create_model("hyper_md", preset="gpu")
    with pytest.raises(ValueError, match="one rate per hidden layer"):
        model_config("cpu", head_widths=(8, 8))


def test_node_features_match_the_patch_contract():
    from hypermd.data.patches import NODE_FEATURES

    assert all(preset.in_channels == NODE_FEATURES for preset in PRESETS.values())
