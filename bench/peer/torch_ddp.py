#!/usr/bin/env python3
"""The PyTorch peer of bench_dist (bench/README.md, "Data parallelism"): torch_drnet.py's network
and step, data parallel with torch's own DistributedDataParallel over the gloo backend on loopback.

  torch_ddp.py --graph FILE --case id|exp|fusion|e2e [--nproc N] [--threads T] [--batch B]
               [--warmup W] [--steps S]

--batch is the global batch: each of the N processes steps on its contiguous part (the first B % N
one sample more, as bench_dist). --nproc 1 is the plain single-process step of torch_drnet.py (no
DDP), as bench_dist alone runs without GradSync. Prints one JSON line (rank 0), the fields of
bench_dist's where they mean the same.
"""
import argparse
import json
import os
import socket
import statistics
import sys

import torch
import torch.distributed as tdist
import torch.multiprocessing as mp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import torch_drnet as peer  # noqa: E402


class Stage(torch.nn.Module):
    """DDP wants a Module: the peer's parameters registered in one, forward = the stage's L_total."""

    def __init__(self, model, stage):
        super().__init__()
        self.model, self.stage = model, stage
        self.params = torch.nn.ParameterList(list(model.store.p.values()))

    def forward(self, batch):
        return self.model.losses(self.stage, batch)["L_total"]


def part(n, rank, ranks):
    base, extra = divmod(n, ranks)
    return rank * base + min(rank, extra), base + (1 if rank < extra else 0)


def worker(rank, args, port, out):
    torch.set_num_threads(args.threads)
    if args.nproc > 1:
        os.environ.update({"MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port)})
        tdist.init_process_group("gloo", rank=rank, world_size=args.nproc)
    t, meta = peer.read_safetensors(args.graph)
    net = json.loads(meta["network"])
    L = peer.make_operator(t, net["V"], "coo")
    torch.manual_seed(1)
    gen = torch.Generator().manual_seed(7)
    model = peer.DrNet(net, L)
    whole = peer.random_batch(net, args.batch, gen)  # the global batch on every rank, as bench_dist
    begin, count = part(args.batch, rank, args.nproc)
    batch = {k: v[begin:begin + count].contiguous() for k, v in whole.items()}
    opt = model.optimizer(args.case)  # sets requires_grad, which DDP reads
    module = Stage(model, args.case)
    step_module = torch.nn.parallel.DistributedDataParallel(module) if args.nproc > 1 else module

    def step():
        opt.zero_grad(set_to_none=True)
        step_module(batch).backward()  # DDP: the bucketed allreduce (mean over ranks) overlaps this
        opt.step()

    t = peer.time_runs(args.warmup, args.steps, step)
    med = statistics.median(t)
    if args.nproc > 1:
        all_med = [None] * args.nproc
        tdist.all_gather_object(all_med, med)
        tdist.destroy_process_group()
    else:
        all_med = [med]
    if rank == 0:
        out.put({"impl": "torch", "kind": "step", "case": args.case, "V": net["V"], "B": args.batch,
                 "ranks": args.nproc, "threads": torch.get_num_threads(), "warmup": args.warmup,
                 "steps": args.steps, "median_s": med, "times": t, "median_s_per_rank": all_med,
                 "parameters": sum(p.numel() for p in model.store.p.values()), "backend": "gloo",
                 "torch": torch.__version__})


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--graph", required=True)
    ap.add_argument("--case", choices=["id", "exp", "fusion", "e2e"], required=True)
    ap.add_argument("--nproc", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--steps", type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault("GLOO_SOCKET_IFNAME", "lo")
    ctx = mp.get_context("spawn")
    out = ctx.SimpleQueue()
    if args.nproc == 1:
        worker(0, args, 0, out)
    else:
        mp.start_processes(worker, args=(args, free_port(), out), nprocs=args.nproc, join=True, start_method="spawn")
    print(json.dumps(out.get()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
