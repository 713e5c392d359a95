"""The grasp-metric network (pose branch, VoxNet-style CNN, fusion): shapes and config."""

from __future__ import annotations

import pytest
import torch

from vhdrake.learning.network import NetworkConfig, build_network, count_parameters


def test_forward_gives_one_logit_per_grasp_and_the_layers_of_the_design():
    torch.manual_seed(0)
    net = build_network()
    c = net.config
    assert c.cnn_side() == 6 and c.cnn_features() == 32 * 6**3  # 32³ → 14³ → 12³ → 6³
    convs = [m for m in net.cnn if isinstance(m, torch.nn.Conv3d)]
    assert [(m.kernel_size, m.stride) for m in convs] == [
        ((5, 5, 5), (2, 2, 2)),
        ((3,) * 3, (1,) * 3),
    ]
    assert [m.p for m in net.cnn if isinstance(m, torch.nn.Dropout)] == [0.5]
    assert [m.in_features for m in net.pose if isinstance(m, torch.nn.Linear)] == [14, 64]
    assert count_parameters(net) < 2_000_000  # a few MB of float32 weights
    grid, pose, pre = torch.rand(5, 2, 32, 32, 32), torch.rand(5, 3, 4), torch.rand(5, 2)
    net.eval()
    out = net(grid, pose, pre)
    assert out.shape == (5, 1) and out.dtype == torch.float32 and torch.isfinite(out).all()
    # eval is deterministic; the pose and the pre-shape both change the logit
    assert torch.equal(out, net(grid, pose, pre))
    assert not torch.allclose(out, net(grid, pose, pre + 0.5))
    assert not torch.allclose(out, net(grid, pose + 0.1, pre))
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        bf = net(grid.contiguous(memory_format=torch.channels_last_3d), pose, pre)
    assert bf.dtype == torch.float32 and torch.allclose(bf, out, atol=0.05)
    net.train()
    assert not torch.equal(net(grid, pose, pre), net(grid, pose, pre))  # dropout


def test_bad_inputs_and_configs_are_refused():
    net = build_network(NetworkConfig(pose_inputs=12))
    assert net(torch.rand(2, 2, 32, 32, 32), torch.rand(2, 3, 4)).shape == (2, 1)
    with pytest.raises(ValueError, match="grid"):
        net(torch.rand(2, 2, 16, 16, 16), torch.rand(2, 3, 4))
    with pytest.raises(ValueError, match="pose"):
        net(torch.rand(2, 2, 32, 32, 32), torch.rand(3, 12))
    with pytest.raises(ValueError, match="preshape"):
        build_network()(torch.rand(2, 2, 32, 32, 32), torch.rand(2, 3, 4))
    with pytest.raises(ValueError, match="dropout"):
        NetworkConfig(dropout=1.0)
    with pytest.raises(ValueError, match="grid_size"):
        NetworkConfig(grid_size=8)
    with pytest.raises(ValueError, match="unknown"):
        NetworkConfig.from_dict({"layers": 3})
    assert NetworkConfig.from_dict(NetworkConfig().to_dict()) == NetworkConfig()
    for bad in (("pfc_env",), ("pfc", "pfc"), ("pfc", "epsilon"), (), "pfc"):
        with pytest.raises(ValueError, match="outputs"):
            NetworkConfig(outputs=bad)
    with pytest.raises(ValueError, match="predicts"):
        NetworkConfig().output_index("pfc_env")


def test_a_second_head_adds_one_logit_and_shares_every_other_layer():
    """outputs=("pfc", "pfc_env"): one more row of the last layer, nothing else; a config
    written before the field existed (no "outputs") reads as the single P(FC) head."""
    one, two = build_network(), build_network(NetworkConfig(outputs=["pfc", "pfc_env"]))
    assert two.config.outputs == ("pfc", "pfc_env") and two.config.output_index("pfc_env") == 1
    shapes = {k: tuple(v.shape) for k, v in one.state_dict().items()}
    shapes2 = {k: tuple(v.shape) for k, v in two.state_dict().items()}
    assert {k for k in shapes if shapes[k] != shapes2[k]} == {"head.weight", "head.bias"}
    assert shapes2["head.weight"] == (2, 128)
    out = two.eval()(torch.rand(3, 2, 32, 32, 32), torch.rand(3, 3, 4), torch.rand(3, 2))
    assert out.shape == (3, 2) and torch.isfinite(out).all()
    old = {k: v for k, v in NetworkConfig().to_dict().items() if k != "outputs"}
    assert NetworkConfig.from_dict(old).outputs == ("pfc",)
