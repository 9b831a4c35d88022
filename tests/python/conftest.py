"""Test settings: one torch thread, so SB3's small networks do not fight the envs for cores."""

import torch

torch.set_num_threads(1)
