"""The instruction parser: a small transformer encoder with one attention-pooled head per field.

Trained from scratch (no pretrained weights can be had here). Input: token ids of
"<goal> goal [<step> step]..." (tokenizer.encode_episode); goal-only inputs simply have no
<step> tokens, so one model serves both of the paper's input modes. Each output field
(task type, object, parent, movable receptacle, toggle, sliced) has its own learned query that
attends over the encoded tokens: the object is usually named in the goal and the first steps,
the parent in the last step, and a per-field query lets each head look where its answer is.
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp

from escape_jax.language.tokenizer import PAD_ID, STEP_ID

MAX_SEGMENTS = 16


@dataclasses.dataclass(frozen=True)
class ParserConfig:
    """Sizes of the parser; `field_sizes` are the label counts per field (from LabelSpace)."""

    vocab_size: int = 0
    field_sizes: tuple[tuple[str, int], ...] = ()
    max_len: int = 256
    d_model: int = 128
    num_heads: int = 4
    num_layers: int = 2
    mlp_dim: int = 256
    dropout: float = 0.1
    word_dropout: float = 0.1  # training only: words replaced by <unk>, for unknown words

    @classmethod
    def tiny(cls, **kw) -> "ParserConfig":
        return dataclasses.replace(cls(d_model=16, num_heads=2, num_layers=1, mlp_dim=32,
                                       max_len=64), **kw)

    @classmethod
    def default(cls, **kw) -> "ParserConfig":
        return dataclasses.replace(cls(), **kw)

    def __post_init__(self):
        if self.d_model % self.num_heads:
            raise ValueError(f"d_model {self.d_model} not divisible by num_heads {self.num_heads}")
        if self.max_len % 32:
            raise ValueError(f"max_len must be a multiple of 32, got {self.max_len}")

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["field_sizes"] = [list(x) for x in self.field_sizes]
        return d

    @classmethod
    def from_json(cls, obj: dict) -> "ParserConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(obj) - names
        if unknown:
            raise ValueError(f"parser config: unknown keys {sorted(unknown)}")
        obj = dict(obj)
        obj["field_sizes"] = tuple((str(k), int(v)) for k, v in obj.get("field_sizes", ()))
        return cls(**obj)


class Block(nn.Module):
    cfg: ParserConfig

    @nn.compact
    def __call__(self, x, mask, train: bool):
        c = self.cfg
        h = nn.LayerNorm()(x)
        h = nn.MultiHeadDotProductAttention(num_heads=c.num_heads, dropout_rate=c.dropout,
                                            deterministic=not train)(h, h, mask=mask)
        x = x + nn.Dropout(c.dropout, deterministic=not train)(h)
        h = nn.LayerNorm()(x)
        h = nn.Dense(c.mlp_dim)(h)
        h = nn.Dense(c.d_model)(nn.gelu(h))
        return x + nn.Dropout(c.dropout, deterministic=not train)(h)


class Parser(nn.Module):
    """ids (B, L) int32 -> {field: logits (B, n_field)}; with `mlm_positions` (K,) flat
    indices into B*L, the encoder alone and a vocabulary classifier at those tokens instead,
    (K, vocab) logits (masked-word pretraining, pretrain.py: scoring only the hidden words
    keeps the 1,529-way classifier off the ~85% of tokens that carry no target). The encoder's
    parameters carry the same names in both uses."""

    cfg: ParserConfig

    @nn.compact
    def __call__(self, ids, train: bool = False, mlm_positions=None):
        c = self.cfg
        mlm = mlm_positions is not None
        if not c.field_sizes and not mlm:
            raise ValueError("ParserConfig.field_sizes is empty: build it from a LabelSpace")
        valid = ids != PAD_ID
        if train and c.word_dropout > 0 and not mlm:
            drop = jax.random.bernoulli(self.make_rng("dropout"), c.word_dropout, ids.shape)
            ids = jnp.where(drop & (ids > STEP_ID), 1, ids)  # 1 = <unk>; specials are kept
        seg = jnp.cumsum(ids == STEP_ID, axis=1)
        last = (seg == jnp.max(seg, axis=1, keepdims=True)) & (seg > 0)
        x = nn.Embed(c.vocab_size, c.d_model)(ids)
        x = x + nn.Embed(c.max_len, c.d_model)(jnp.arange(ids.shape[1]))[None]
        x = x + nn.Embed(MAX_SEGMENTS, c.d_model)(jnp.minimum(seg, MAX_SEGMENTS - 1))
        x = x + nn.Embed(2, c.d_model)(last.astype(jnp.int32))
        x = nn.Dropout(c.dropout, deterministic=not train)(x)
        attn_mask = nn.make_attention_mask(valid, valid)
        for _ in range(c.num_layers):
            x = Block(c)(x, attn_mask, train)
        x = nn.LayerNorm()(x)
        if mlm:
            return nn.Dense(c.vocab_size, name="mlm_out")(x.reshape(-1, c.d_model)[mlm_positions])
        n_fields = len(c.field_sizes)
        queries = self.param("queries", nn.initializers.normal(0.02), (n_fields, c.d_model))
        q = jnp.broadcast_to(queries[None], (ids.shape[0], n_fields, c.d_model))
        pooled = nn.MultiHeadDotProductAttention(num_heads=c.num_heads)(
            q, x, mask=nn.make_attention_mask(jnp.ones(q.shape[:2], bool), valid))
        out = {}
        for i, (name, size) in enumerate(c.field_sizes):
            h = nn.gelu(nn.Dense(c.d_model, name=f"{name}_hidden")(pooled[:, i]))
            h = nn.Dropout(c.dropout, deterministic=not train)(h)
            out[name] = nn.Dense(size, name=f"{name}_out")(h)
        return out
