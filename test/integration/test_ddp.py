"""Tokenizer training under DDP: two CPU processes (gloo) end with identical weights."""

import os
import socket

import pytest
import torch
import torch.multiprocessing as mp

pytestmark = pytest.mark.integration

TINY = dict(model=dict(width=32, code_dim=32, depth=2, hand_codes=64, object_codes=64,
                       pointnet_dim=32, num_points=128),
            loss=dict(geo_frames=2, geo_object_points=32, geo_hand_points=32),
            train=dict(steps=3, batch_size=8, warmup_steps=1, val_every=2, val_batches=1,
                       ckpt_every=2, log_every=1, threads=1),
            data=dict(synthetic=dict(sequences=6, frames=64)))


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _worker(rank: int, world: int, port: int, out: str) -> None:
    from safetensors.torch import save_file
    import torch.distributed as dist
    from hoigpt_ros.models.trainer import TokenizerTrainer
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE=str(world),
                      RANK=str(rank), LOCAL_RANK=str(rank))
    trainer = TokenizerTrainer(TINY, os.path.join(out, "run"), progress=False)
    initial = {k: v.clone() for k, v in trainer.model.state_dict().items()}
    summary = trainer.run()
    trainer.close()
    assert summary["step"] == 3
    final = {k: v.contiguous() for k, v in trainer.model.state_dict().items()}
    save_file(final, os.path.join(out, f"final{rank}.safetensors"))
    save_file(initial, os.path.join(out, f"initial{rank}.safetensors"))
    dist.destroy_process_group()


def test_two_ranks_hold_identical_changed_weights(tmp_path):
    from safetensors.torch import load_file
    out = str(tmp_path)
    mp.start_processes(_worker, args=(2, _free_port(), out), nprocs=2, join=True,
                       start_method="spawn")
    final = [load_file(os.path.join(out, f"final{r}.safetensors")) for r in range(2)]
    initial = load_file(os.path.join(out, "initial0.safetensors"))
    changed = 0
    for key, value in final[0].items():
        assert torch.equal(value, final[1][key]), f"ranks differ in {key}"
        changed += not torch.equal(value, initial[key])
    assert final[0]["hand_vq.codebook"].abs().sum() > 0  # the EMA codebook was filled
    assert not torch.equal(final[0]["hand_enc.inp.weight"], initial["hand_enc.inp.weight"])
    assert changed > len(final[0]) // 2
    assert os.path.isfile(os.path.join(out, "run", "model.safetensors"))
