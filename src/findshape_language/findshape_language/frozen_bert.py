"""Inference-only forward pass of a frozen BERT-style encoder, for one short sentence at a time.

On this kind of CPU a reading's cost is the encoder's matrix products, and those are bound by
reading the weights: ``x @ w`` with ``w`` stored (in, out) runs about twice as fast as
``F.linear`` on the (out, in) layout Hugging Face keeps, for the 10-30 token inputs an
instruction gives. ``FrozenBert`` keeps a transposed copy of each block's weights (query, key
and value fused into one product) and runs the same arithmetic as ``BertModel`` in eval mode;
``tests/test_language_encoder.py`` holds it to the model's own forward.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional


class _Block:
    def __init__(self, layer: nn.Module) -> None:
        att = layer.attention
        q, k, v = att.self.query, att.self.key, att.self.value
        self.heads = int(att.self.num_attention_heads)
        self.qkv_w = torch.cat([q.weight, k.weight, v.weight]).t().contiguous()
        self.qkv_b = torch.cat([q.bias, k.bias, v.bias])
        self.out_w = att.output.dense.weight.t().contiguous()
        self.out_b = att.output.dense.bias
        self.norm1 = att.output.LayerNorm
        self.up_w = layer.intermediate.dense.weight.t().contiguous()
        self.up_b = layer.intermediate.dense.bias
        self.down_w = layer.output.dense.weight.t().contiguous()
        self.down_b = layer.output.dense.bias
        self.norm2 = layer.output.LayerNorm

    def __call__(self, x: torch.Tensor, keep: torch.Tensor | None) -> torch.Tensor:
        b, n, d = x.shape
        flat = x.reshape(b * n, d)
        q, k, v = (
            torch.addmm(self.qkv_b, flat, self.qkv_w)
            .view(b, n, 3, self.heads, d // self.heads)
            .permute(2, 0, 3, 1, 4)
        )
        ctx = functional.scaled_dot_product_attention(q, k, v, attn_mask=keep)
        ctx = ctx.transpose(1, 2).reshape(b * n, d)
        h = self.norm1(torch.addmm(self.out_b, ctx, self.out_w) + flat)
        up = functional.gelu(torch.addmm(self.up_b, h, self.up_w))
        return self.norm2(torch.addmm(self.down_b, up, self.down_w) + h).view(b, n, d)


class FrozenBert:
    """``FrozenBert.of(model)``: the fast forward of a ``BertModel`` (absolute positions, exact
    GELU), or None for any other architecture (callers then use the model itself). Weights are
    copied at construction: build it after the model is final (loaded, layers cut)."""

    def __init__(self, model: nn.Module) -> None:
        emb = model.embeddings
        self.words = emb.word_embeddings
        self.positions = emb.position_embeddings
        self.token_types = emb.token_type_embeddings
        self.norm = emb.LayerNorm
        self.blocks = [_Block(layer) for layer in model.encoder.layer]

    @classmethod
    def of(cls, model: nn.Module) -> FrozenBert | None:
        config = getattr(model, "config", None)
        if type(model).__name__ != "BertModel" or config is None:
            return None
        if getattr(config, "position_embedding_type", "absolute") != "absolute":
            return None
        if config.hidden_act != "gelu":
            return None
        return cls(model)

    @torch.inference_mode()
    def __call__(
        self,
        input_ids: torch.Tensor,
        attention_mask: torch.Tensor,
        token_type_ids: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """(B, L) ids and mask -> (B, L, D) last hidden states, as ``BertModel`` returns."""
        n = input_ids.shape[1]
        types = torch.zeros_like(input_ids) if token_type_ids is None else token_type_ids
        x = self.words(input_ids) + self.token_types(types) + self.positions.weight[:n]
        x = self.norm(x)
        keep = None
        if not bool(attention_mask.all()):
            keep = attention_mask.bool()[:, None, None, :]
        for block in self.blocks:
            x = block(x, keep)
        return x
