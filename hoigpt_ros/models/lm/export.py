"""ONNX graphs of the language model: the encoder and one decoder step with a KV cache.

* ``lm_encoder.onnx``: ``embeds`` (B, S, D) and ``mask`` (B, S) -> every decoder
  layer's cross-attention keys and values ``cross_k_i`` / ``cross_v_i`` (B, H, S, dk);
  the encoder runs once per request.
* ``lm_decoder.onnx``: ``token`` (B, 1), ``mask`` (B, S), the cross keys/values and the
  self-attention cache ``past_k_i`` / ``past_v_i`` (B, H, P, dk; P = 0 at the first
  step) -> ``logits`` (B, 1, V) and the cache grown by one position.

:class:`DecoderStep` computes exactly what ``transformers``' T5 decoder computes for the
newest position (pre-norm RMS layers, unscaled dot-product attention, the decoder's
relative position bias from its first block, ``d_model ** -0.5`` before the head when
the config scales), so greedy decoding through the graphs gives torch's tokens; a test
checks this. The prompt's embeddings (reader projection + embedding table) are assembled
by the runtime in numpy, so the graphs take embeddings, not ids.
"""

from __future__ import annotations

import os
from typing import Any, List, Tuple

ENCODER_FILE = "lm_encoder.onnx"
DECODER_FILE = "lm_decoder.onnx"
LM_ONNX_FILES = (ENCODER_FILE, DECODER_FILE)
OPSET = 17


def _classes():
    import torch
    from torch import nn

    def heads(x: torch.Tensor, n: int, dk: int) -> torch.Tensor:
        return x.view(x.shape[0], x.shape[1], n, dk).transpose(1, 2)

    class EncoderKV(nn.Module):
        def __init__(self, t5: Any) -> None:
            super().__init__()
            self.encoder, self.blocks = t5.encoder, t5.decoder.block
            self.n, self.dk = t5.config.num_heads, t5.config.d_kv

        def forward(self, embeds: torch.Tensor, mask: torch.Tensor) -> Tuple[torch.Tensor, ...]:
            hidden = self.encoder(inputs_embeds=embeds, attention_mask=mask).last_hidden_state
            out: List[torch.Tensor] = []
            for block in self.blocks:
                att = block.layer[1].EncDecAttention
                out += [heads(att.k(hidden), self.n, self.dk),
                        heads(att.v(hidden), self.n, self.dk)]
            return tuple(out)

    class DecoderStep(nn.Module):
        def __init__(self, t5: Any) -> None:
            super().__init__()
            cfg = t5.config
            self.decoder, self.head = t5.decoder, t5.lm_head
            self.n, self.dk = cfg.num_heads, cfg.d_kv
            scale = getattr(cfg, "scale_decoder_outputs", cfg.tie_word_embeddings)
            self.out_scale = cfg.d_model ** -0.5 if scale else 1.0
            self.layers = len(self.decoder.block)

        def position_bias(self, keys: torch.Tensor) -> torch.Tensor:
            att = self.decoder.block[0].layer[0].SelfAttention
            rel = torch.arange(keys.shape[2], dtype=torch.long) - (keys.shape[2] - 1)
            bucket = att._relative_position_bucket(
                rel, bidirectional=False, num_buckets=att.relative_attention_num_buckets,
                max_distance=att.relative_attention_max_distance)
            return att.relative_attention_bias(bucket).transpose(0, 1)[None, :, None, :]

        def attend(self, att: Any, x: torch.Tensor, k: torch.Tensor, v: torch.Tensor,
                   bias: torch.Tensor) -> torch.Tensor:
            q = heads(att.q(x), self.n, self.dk)
            w = torch.softmax((q @ k.transpose(2, 3) + bias).float(), dim=-1).type_as(q)
            out = (w @ v).transpose(1, 2).reshape(x.shape[0], 1, self.n * self.dk)
            return att.o(out)

        def forward(self, token: torch.Tensor, mask: torch.Tensor, *caches: torch.Tensor
                    ) -> Tuple[torch.Tensor, ...]:
            cross, past = caches[:2 * self.layers], caches[2 * self.layers:]
            h = self.decoder.embed_tokens(token)
            cross_bias = (1.0 - mask.to(h.dtype))[:, None, None, :] * torch.finfo(h.dtype).min
            new: List[torch.Tensor] = []
            bias = None
            for i, block in enumerate(self.decoder.block):
                sa = block.layer[0]
                x = sa.layer_norm(h)
                k = torch.cat([past[2 * i], heads(sa.SelfAttention.k(x), self.n, self.dk)], 2)
                v = torch.cat([past[2 * i + 1], heads(sa.SelfAttention.v(x), self.n,
                                                      self.dk)], 2)
                if bias is None:
                    bias = self.position_bias(k)
                h = h + self.attend(sa.SelfAttention, x, k, v, bias)
                ca = block.layer[1]
                h = h + self.attend(ca.EncDecAttention, ca.layer_norm(h), cross[2 * i],
                                    cross[2 * i + 1], cross_bias)
                h = block.layer[2](h)
                new += [k, v]
            h = self.decoder.final_layer_norm(h) * self.out_scale
            return (self.head(h),) + tuple(new)

    return EncoderKV, DecoderStep


def step_modules(t5: Any):
    """(encoder-with-cross-KV, decoder step) torch modules over ``t5``'s weights."""
    enc_cls, dec_cls = _classes()
    return enc_cls(t5).eval(), dec_cls(t5).eval()


def io_names(layers: int) -> Tuple[List[str], List[str], List[str]]:
    """(cross cache names, past names, present names) for ``layers`` decoder layers."""
    cross = [f"cross_{kv}_{i}" for i in range(layers) for kv in ("k", "v")]
    past = [f"past_{kv}_{i}" for i in range(layers) for kv in ("k", "v")]
    present = [f"present_{kv}_{i}" for i in range(layers) for kv in ("k", "v")]
    return cross, past, present


def export_lm(model: Any, directory: str) -> List[str]:
    """Write the two graphs of ``model`` (an HOILanguageModel) into ``directory``."""
    import torch
    t5 = model.t5
    cfg = t5.config
    enc, dec = step_modules(t5)
    layers = len(t5.decoder.block)
    cross, past, present = io_names(layers)
    embeds = torch.zeros(1, 5, cfg.d_model)
    mask = torch.ones(1, 5, dtype=torch.int64)
    enc_path = os.path.join(directory, ENCODER_FILE)
    dyn = {"embeds": {0: "batch", 1: "source"}, "mask": {0: "batch", 1: "source"}}
    dyn.update({n: {0: "batch", 2: "source"} for n in cross})
    with torch.no_grad():
        torch.onnx.export(enc, (embeds, mask), enc_path, input_names=["embeds", "mask"],
                          output_names=cross, dynamic_axes=dyn, opset_version=OPSET,
                          dynamo=False)
        kv = enc(embeds, mask)
        empty = [torch.zeros(1, cfg.num_heads, 0, cfg.d_kv) for _ in past]
        token = torch.zeros(1, 1, dtype=torch.int64)
        dec_path = os.path.join(directory, DECODER_FILE)
        dyn = {"token": {0: "batch"}, "mask": {0: "batch", 1: "source"},
               "logits": {0: "batch"}}
        dyn.update({n: {0: "batch", 2: "source"} for n in cross})
        dyn.update({n: {0: "batch", 2: "past"} for n in past})
        dyn.update({n: {0: "batch", 2: "length"} for n in present})
        torch.onnx.export(dec, (token, mask, *kv, *empty), dec_path,
                          input_names=["token", "mask"] + cross + past,
                          output_names=["logits"] + present, dynamic_axes=dyn,
                          opset_version=OPSET, dynamo=False)
    return [enc_path, dec_path]
