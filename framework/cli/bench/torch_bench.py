"""PyTorch reference for `rlrt bench nn`: the same workloads, CPU, a given number of threads.

Usage: python3 torch_bench.py WORKLOAD THREADS ITERS [CONFIG]
WORKLOAD is dqn_train_step_b128, dqn_forward_b1 or vae_train_step_b128. CONFIG is how PyTorch
runs it: `f32` (the default: f32, NCHW tensors), `f32_channels_last` (f32, the networks and inputs
in `torch.channels_last` memory format, which lets oneDNN pick its blocked kernels),
`bf16_autocast` (`torch.autocast("cpu", dtype=torch.bfloat16)` around the forward passes and
the loss) or `bf16_autocast_channels_last` (both). Prints one JSON object:
{"ms": median milliseconds per iteration, "peak_rss_mb": peak resident memory of this process}.
"""

import contextlib

import json
import resource
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class NatureCnn(nn.Module):
    def __init__(self, n_actions=20):
        super().__init__()
        self.conv1 = nn.Conv2d(4, 32, 8, 4)
        self.conv2 = nn.Conv2d(32, 64, 4, 2)
        self.conv3 = nn.Conv2d(64, 64, 3, 1)
        self.fc1 = nn.Linear(4096, 512)
        self.out = nn.Linear(512, n_actions)

    def forward(self, x):
        x = F.relu(self.conv1(x))
        x = F.relu(self.conv2(x))
        x = F.relu(self.conv3(x))
        x = F.relu(self.fc1(x.flatten(1)))
        return self.out(x)


class Vae(nn.Module):
    def __init__(self, latent=128):
        super().__init__()
        self.latent = latent
        self.enc = nn.ModuleList([nn.Conv2d(c, o, 4, 2) for c, o in [(3, 32), (32, 64), (64, 128), (128, 256)]])
        self.fc = nn.Linear(1024, 2 * latent)
        self.fc1 = nn.Linear(latent, 1024)
        self.dec = nn.ModuleList(
            [nn.ConvTranspose2d(c, o, k, 2) for c, o, k in [(1024, 128, 5), (128, 64, 5), (64, 32, 6), (32, 3, 6)]]
        )

    def forward(self, x, eps):
        for conv in self.enc:
            x = F.relu(conv(x))
        mu, logvar = self.fc(x.flatten(1)).chunk(2, dim=1)
        z = mu + (0.5 * logvar).exp() * eps
        h = F.relu(self.fc1(z)).view(-1, 1024, 1, 1)
        for i, deconv in enumerate(self.dec):
            h = deconv(h)
            h = torch.sigmoid(h) if i == 3 else F.relu(h)
        return h, mu, logvar


def median_ms(step, iters, warmup=3):
    for _ in range(warmup):
        step()
    times = []
    for _ in range(iters):
        t = time.perf_counter()
        step()
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    return times[len(times) // 2]


CONFIGS = ("f32", "f32_channels_last", "bf16_autocast", "bf16_autocast_channels_last")


def main():
    workload, threads, iters = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    config = sys.argv[4] if len(sys.argv) > 4 else "f32"
    if config not in CONFIGS:
        raise SystemExit(f"unknown config {config}; one of {', '.join(CONFIGS)}")
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    fmt = torch.channels_last if config.endswith("channels_last") else torch.contiguous_format

    def layout(t):
        """A module or a 4-d input in the config's memory format."""
        return t.to(memory_format=fmt)

    def precision():
        """The context of the forward passes and the loss."""
        if config.startswith("bf16"):
            return torch.autocast("cpu", dtype=torch.bfloat16)
        return contextlib.nullcontext()
    if workload == "dqn_train_step_b128":
        online, target = layout(NatureCnn()), layout(NatureCnn())
        target.load_state_dict(online.state_dict())
        opt = torch.optim.Adam(online.parameters(), lr=4e-4)
        n = 128
        s, s2 = layout(torch.rand(n, 4, 96, 96)), layout(torch.rand(n, 4, 96, 96))
        a = torch.randint(0, 20, (n,))
        r = torch.rand(n)
        done = (torch.arange(n) % 5 == 0).float()

        def step():
            with torch.no_grad(), precision():
                y = r + 0.95 * (1 - done) * target(s2).float().max(1).values
            with precision():
                q = online(s).float().gather(1, a[:, None]).squeeze(1)
                loss = F.smooth_l1_loss(q, y)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(online.parameters(), 10.0)
            opt.step()
            with torch.no_grad():
                for pt, po in zip(target.parameters(), online.parameters()):
                    pt.mul_(0.99).add_(po, alpha=0.01)

        ms = median_ms(step, iters)
    elif workload == "dqn_forward_b1":
        net = layout(NatureCnn())
        obs = layout(torch.rand(1, 4, 96, 96))

        def step():
            with torch.no_grad(), precision():
                int(net(obs).argmax())

        ms = median_ms(step, iters, warmup=20)
    elif workload == "vae_train_step_b128":
        vae = layout(Vae())
        opt = torch.optim.Adam(vae.parameters(), lr=1e-3)
        n = 128
        x = layout(torch.rand(n, 3, 64, 64))
        eps = torch.randn(n, vae.latent)

        def step():
            with precision():
                recon, mu, logvar = vae(x, eps)
            recon, mu, logvar = recon.float(), mu.float(), logvar.float()
            rec = (recon - x).pow(2).sum() / n
            kl = 0.5 * (logvar.exp() + mu.pow(2) - logvar - 1).sum() / n
            loss = rec + kl
            opt.zero_grad()
            loss.backward()
            opt.step()

        ms = median_ms(step, iters)
    else:
        raise SystemExit(f"unknown workload {workload}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"ms": ms, "peak_rss_mb": peak}))


if __name__ == "__main__":
    main()
