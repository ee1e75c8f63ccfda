"""The recipe's checks on MaskCLIP's dense encoders with tiny random open_clip models (ViT and ResNet)."""

from __future__ import annotations

import math

import open_clip
import pytest
import torch
import torch.nn.functional as F
from open_clip.model import resize_pos_embed

from progport.backends.grounding.maskclip.dense import dense_encoder
from progport.backends.grounding.maskclip.dense_resnet import DenseResNet
from progport.backends.grounding.maskclip.dense_vit import DenseViT, map_to_tokens, split_qkv, tokens_to_map
from progport.backends.grounding.maskclip.posembed import resize_positional_embedding
from progport.errors import ConfigError
from progport.testing.tiny_clip import tiny_architecture, tiny_clip

ATOL = 1e-5


@pytest.fixture(scope="module")
def vit() -> open_clip.CLIP:
    return tiny_clip("vit", seed=0)


@pytest.fixture(scope="module")
def resnet() -> open_clip.CLIP:
    return tiny_clip("resnet", seed=0)


def images(batch: int, height: int, width: int, seed: int = 0) -> torch.Tensor:
    return torch.randn(batch, 3, height, width, generator=torch.Generator().manual_seed(seed))


@pytest.mark.parametrize("size", [(224, 224), (160, 320)])
def test_vit_dense_equals_self_attention_only_last_block(vit: open_clip.CLIP, size: tuple[int, int]) -> None:
    """Check 1: the value path = open_clip's last block with each token attending only to itself."""
    dense = DenseViT(vit.visual)
    with torch.no_grad():
        tokens = dense.before_last_block(images(2, *size))
        length = tokens.shape[1]
        self_only = torch.full((length, length), float("-inf"))
        self_only.fill_diagonal_(0.0)
        block = vit.visual.transformer.resblocks[-1]
        reference = vit.visual.ln_post(block(tokens, attn_mask=self_only))[:, 1:] @ vit.visual.proj
        grid = (size[0] // 16, size[1] // 16)
        ours = dense.value_path(tokens, grid)
    assert ours.shape == (2, 32, *grid)
    assert torch.allclose(map_to_tokens(ours), reference, atol=ATOL)


def test_vit_uniform_image_dense_equals_global_embedding() -> None:
    """Check 2: zero positions, constant colour, class token = patch embedding -> dense == encode_image."""
    model = tiny_clip("vit", seed=1)
    visual = model.visual
    colour = torch.tensor([0.3, -0.5, 1.2]).view(1, 3, 1, 1)
    with torch.no_grad():
        visual.positional_embedding.zero_()
        patch = visual.conv1(colour.expand(1, 3, 16, 16)).flatten()
        visual.class_embedding.copy_(patch)
        global_embedding = model.encode_image(colour.expand(1, 3, 224, 224))[0]
        dense = DenseViT(visual)
        for height, width in [(224, 224), (160, 320)]:
            out = dense(colour.expand(1, 3, height, width))[0]
            assert torch.allclose(out, global_embedding.view(-1, 1, 1).expand_as(out), atol=ATOL)


def test_hand_split_qkv_reproduces_multihead_attention(vit: open_clip.CLIP) -> None:
    """Check 3: q, k, v split from in_proj (rows q, k, v) give the block's attention output (open_clip 3 and 4)."""
    block = vit.visual.transformer.resblocks[-1]
    attn = block.attn
    x = torch.randn(2, 7, 64, generator=torch.Generator().manual_seed(3))
    q, k, v = (F.linear(x, p.weight, p.bias) for p in split_qkv(attn))
    heads, head_dim = attn.num_heads, 64 // attn.num_heads

    def split(t: torch.Tensor) -> torch.Tensor:
        return t.reshape(2, 7, heads, head_dim).transpose(1, 2)

    weights = (split(q) @ split(k).transpose(-1, -2) / math.sqrt(head_dim)).softmax(dim=-1)
    merged = (weights @ split(v)).transpose(1, 2).reshape(2, 7, 64)
    with torch.no_grad():
        expected = block.attention(q_x=x)
        assert torch.allclose(attn.out_proj(merged), expected, atol=ATOL)


def test_vit_handwritten_forward_at_224_equals_visual(vit: open_clip.CLIP) -> None:
    """Check 4: embedding + blocks + the unchanged last block + pooling reproduce ``visual(x)``."""
    dense = DenseViT(vit.visual)
    x = images(2, 224, 224, seed=4)
    with torch.no_grad():
        tokens = vit.visual.transformer.resblocks[-1](dense.before_last_block(x))
        pooled = vit.visual.ln_post(tokens[:, 0]) @ vit.visual.proj
        assert torch.allclose(pooled, vit.visual(x), atol=ATOL)


def test_positional_resize_identity_constant_class_row_and_shapes() -> None:
    """Check 5: same size is identity, constants stay constant, class row untouched, 197x768 -> 201x768."""
    table = torch.randn(197, 768, generator=torch.Generator().manual_seed(5))
    assert resize_positional_embedding(table, (14, 14), (14, 14)) is table
    resized = resize_positional_embedding(table, (14, 14), (10, 20))
    assert resized.shape == (201, 768)
    assert torch.equal(resized[0], table[0])
    constant = torch.cat([table[:1], torch.full((196, 768), 0.37)])
    assert torch.allclose(
        resize_positional_embedding(constant, (14, 14), (10, 20))[1:], torch.tensor(0.37), atol=1e-5
    )
    assert resize_positional_embedding(table, (14, 14), (20, 40)).shape == (801, 768)


def test_positional_resize_is_pinned_to_bicubic_without_antialias() -> None:
    """Check 5 (pinned choice): MaskCLIP's bicubic, align_corners=False, antialias=False; not open_clip's."""
    table = torch.randn(197, 16, generator=torch.Generator().manual_seed(6))
    grid = table[1:].reshape(1, 14, 14, 16).permute(0, 3, 1, 2)
    expected = F.interpolate(grid, size=(10, 20), mode="bicubic", align_corners=False, antialias=False)
    ours = resize_positional_embedding(table, (14, 14), (10, 20))
    assert torch.allclose(ours[1:], expected.permute(0, 2, 3, 1).reshape(200, 16), atol=1e-6)

    architecture = tiny_architecture("vit")
    architecture["vision_cfg"]["image_size"] = [160, 320]  # open_clip resizes a loaded table to its grid
    state = {"visual.positional_embedding": table.clone()}
    resize_pos_embed(state, open_clip.CLIP(**architecture))
    assert not torch.allclose(state["visual.positional_embedding"], ours, atol=1e-3)


def test_one_by_one_convolutions_equal_linear_layers(vit: open_clip.CLIP, resnet: open_clip.CLIP) -> None:
    """Check 6: C_l (ViT proj), C_v and C_l (ResNet v_proj, c_proj) as 1x1 convs equal the linear maps."""
    tokens = torch.randn(2, 12, 64, generator=torch.Generator().manual_seed(7))
    dense_vit = DenseViT(vit.visual)
    with torch.no_grad():
        vit_value = map_to_tokens(dense_vit.c_v(tokens_to_map(tokens, (3, 4))))
        assert torch.allclose(
            vit_value, F.linear(tokens, *split_qkv(vit.visual.transformer.resblocks[-1].attn).v)
        )
        projected = map_to_tokens(dense_vit.c_l(tokens_to_map(tokens, (3, 4))))
        assert torch.allclose(projected, tokens @ vit.visual.proj, atol=ATOL)
        pool = resnet.visual.attnpool
        features = torch.randn(2, 256, 3, 4, generator=torch.Generator().manual_seed(8))
        dense_rn = DenseResNet(resnet.visual)
        as_tokens = map_to_tokens(features)
        assert torch.allclose(map_to_tokens(dense_rn.c_v(features)), pool.v_proj(as_tokens), atol=ATOL)
        assert torch.allclose(map_to_tokens(dense_rn.c_l(features)), pool.c_proj(as_tokens), atol=ATOL)


def test_resnet_uniform_features_pooled_equals_dense(resnet: open_clip.CLIP) -> None:
    """Check 7: zero attention-pool positions and a uniform layer4 map -> pooled == dense everywhere."""
    pool = resnet.visual.attnpool
    dense = DenseResNet(resnet.visual)
    vector = torch.randn(2, 256, 1, 1, generator=torch.Generator().manual_seed(9))
    uniform = vector.expand(2, 256, 7, 7)
    with torch.no_grad():
        pool.positional_embedding.zero_()
        pooled = pool(uniform)
        out = dense.head(uniform)
    assert torch.allclose(out, pooled.view(2, -1, 1, 1).expand_as(out), atol=ATOL)


def test_vit_last_block_is_local(vit: open_clip.CLIP) -> None:
    """Check 8: changing one token entering the last block changes only that location's output."""
    dense = DenseViT(vit.visual)
    with torch.no_grad():
        tokens = dense.before_last_block(images(1, 160, 320, seed=10))
        base = dense.value_path(tokens, (10, 20))
        changed = tokens.clone()
        changed[:, 1 + 47] += torch.randn(64, generator=torch.Generator().manual_seed(11))
        changed[:, 0] += 5.0  # the class token is dropped: no effect anywhere
        diff = (dense.value_path(changed, (10, 20)) - base).abs().amax(dim=1)[0].flatten()
    assert diff[47] > 1e-3
    assert torch.count_nonzero(diff > 1e-6) == 1


@pytest.mark.slow
def test_real_architecture_grids_at_heightmap_size() -> None:
    """ViT-B/16 gives a 10x20 grid and RN50 a 5x10 grid of 512 / 1024-d features at 160x320 (random weights)."""
    with torch.random.fork_rng(devices=[]), torch.no_grad():
        torch.manual_seed(0)
        for name, grid, dim in [("ViT-B-16-quickgelu", (10, 20), 512), ("RN50-quickgelu", (5, 10), 1024)]:
            encoder = dense_encoder(open_clip.create_model(name, pretrained=None).visual).eval()
            assert encoder(torch.zeros(1, 3, 160, 320)).shape == (1, dim, *grid)


def test_resnet_dense_shape_and_bad_sizes(resnet: open_clip.CLIP, vit: open_clip.CLIP) -> None:
    with torch.no_grad():
        assert DenseResNet(resnet.visual)(images(2, 160, 320)).shape == (2, 32, 5, 10)
    with pytest.raises(ConfigError, match="multiple of 32"):
        DenseResNet(resnet.visual)(images(1, 160, 300))
    with pytest.raises(ConfigError, match="patch size"):
        DenseViT(vit.visual)(images(1, 168, 320))
    with pytest.raises(ConfigError, match="no dense encoder"):
        dense_encoder(torch.nn.Linear(2, 2))
