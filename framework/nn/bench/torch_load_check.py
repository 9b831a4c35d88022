"""Loads rlrt-nn checkpoints into plain PyTorch modules and compares outputs with Rust's.

Usage: python3 torch_load_check.py DIR   (DIR written by `--example export_checkpoint`)
"""

import sys

import torch
import torch.nn as nn
import torch.nn.functional as F
from safetensors.torch import load_file


class NatureCnn(nn.Module):
    def __init__(self, n_actions=20):
        super().__init__()
        self.conv1 = nn.Conv2d(4, 32, 8, 4)
        self.conv2 = nn.Conv2d(32, 64, 4, 2)
        self.conv3 = nn.Conv2d(64, 64, 3, 1)
        self.fc1 = nn.Linear(4096, 512)
        self.out = nn.Linear(512, n_actions)

    def forward(self, x):
        x = F.relu(self.conv3(F.relu(self.conv2(F.relu(self.conv1(x))))))
        return self.out(F.relu(self.fc1(x.flatten(1))))


class Encoder(nn.Module):
    def __init__(self, latent):
        super().__init__()
        self.conv1, self.conv2 = nn.Conv2d(3, 32, 4, 2), nn.Conv2d(32, 64, 4, 2)
        self.conv3, self.conv4 = nn.Conv2d(64, 128, 4, 2), nn.Conv2d(128, 256, 4, 2)
        self.fc_mu, self.fc_logvar = nn.Linear(1024, latent), nn.Linear(1024, latent)

    def forward(self, x):
        for conv in (self.conv1, self.conv2, self.conv3, self.conv4):
            x = F.relu(conv(x))
        x = x.flatten(1)
        return self.fc_mu(x), self.fc_logvar(x)


class Decoder(nn.Module):
    def __init__(self, latent):
        super().__init__()
        self.fc1 = nn.Linear(latent, 1024)
        self.deconv1, self.deconv2 = nn.ConvTranspose2d(1024, 128, 5, 2), nn.ConvTranspose2d(128, 64, 5, 2)
        self.deconv3, self.deconv4 = nn.ConvTranspose2d(64, 32, 6, 2), nn.ConvTranspose2d(32, 3, 6, 2)

    def forward(self, z):
        h = F.relu(self.fc1(z)).view(-1, 1024, 1, 1)
        h = F.relu(self.deconv3(F.relu(self.deconv2(F.relu(self.deconv1(h))))))
        return torch.sigmoid(self.deconv4(h))


class Vae(nn.Module):
    def __init__(self, latent):
        super().__init__()
        self.encoder, self.decoder = Encoder(latent), Decoder(latent)


d = sys.argv[1] if len(sys.argv) > 1 else "."
io = load_file(f"{d}/io.safetensors")
q = NatureCnn()
q.load_state_dict(load_file(f"{d}/qnet.safetensors"))  # strict: every name and shape must match
vae = Vae(32)
vae.load_state_dict(load_file(f"{d}/vae.safetensors"))
with torch.no_grad():
    print("Q-values max |torch - rust|:", (q(io["obs"]) - io["q_values"]).abs().max().item())
    mu, logvar = vae.encoder(io["images"])
    print("mu max |torch - rust|:", (mu - io["mu"]).abs().max().item())
    print("logvar max |torch - rust|:", (logvar - io["logvar"]).abs().max().item())
    print("decode(mu) max |torch - rust|:", (vae.decoder(io["mu"]) - io["recon_of_mu"]).abs().max().item())
