"""The `small` CSE network and its losses written in PyTorch (python3-torch 1.13, the same
libtorch underneath): training images/s with the same batch, input size and thread count as
`canomap train`. Batches are random tensors prepared beforehand (no data loading or augmentation
at all, which favours PyTorch); the points per image and vertex count match the C++ run.

usage: train_pytorch.py WIDTH HEIGHT BATCH THREADS STEPS POINTS_PER_IMAGE VERTICES
"""
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class ConvBnRelu(nn.Module):
    def __init__(self, i, o, stride=1, k=3):
        super().__init__()
        self.conv = nn.Conv2d(i, o, k, stride, k // 2, bias=False)
        self.bn = nn.BatchNorm2d(o)

    def forward(self, x):
        return F.relu(self.bn(self.conv(x)))


class Small(nn.Module):
    def __init__(self, objects=1, dim=16, K=256, width=48):
        super().__init__()
        self.s4 = nn.Sequential(ConvBnRelu(3, 24, 2), ConvBnRelu(24, 32, 2), ConvBnRelu(32, 32))
        self.s8 = nn.Sequential(ConvBnRelu(32, 64, 2), ConvBnRelu(64, 64))
        self.s16 = nn.Sequential(ConvBnRelu(64, 96, 2), ConvBnRelu(96, 96))
        self.s32 = nn.Sequential(ConvBnRelu(96, 128, 2), ConvBnRelu(128, 128))
        self.l4, self.l8, self.l16, self.l32 = (nn.Conv2d(c, width, 1) for c in (32, 64, 96, 128))
        self.smooth = ConvBnRelu(width, width)
        self.head = nn.Conv2d(width, (objects + 1) + dim + objects + 2, 1)
        self.A = nn.Parameter(torch.randn(K, dim) * 0.1)
        self.objects, self.dim = objects, dim

    def forward(self, x):
        c4 = self.s4(x); c8 = self.s8(c4); c16 = self.s16(c8); c32 = self.s32(c16)
        p = self.l32(c32)
        p = self.l16(c16) + F.interpolate(p, size=c16.shape[2:], mode="nearest")
        p = self.l8(c8) + F.interpolate(p, size=c8.shape[2:], mode="nearest")
        p = self.l4(c4) + F.interpolate(p, size=c4.shape[2:], mode="nearest")
        return self.head(self.smooth(p))


def main():
    W, H, B, T, steps, P, N = (int(a) for a in sys.argv[1:8])
    torch.set_num_threads(T)
    torch.manual_seed(0)
    net = Small()
    opt = torch.optim.AdamW(net.parameters(), lr=2e-3, weight_decay=1e-4)
    phi = torch.randn(N, 256)
    s = 1.0 / (1.0 + torch.arange(256) / 8.0)
    G = torch.rand(N, N)
    h4, w4 = H // 4, W // 4
    batches = []
    for _ in range(4):
        batches.append(dict(
            x=torch.randn(B, 3, H, W), seg=torch.randint(0, 2, (B, h4, w4)), centre=torch.rand(B, 1, h4, w4) ** 8,
            size=torch.rand(B, 2, h4, w4), sw=(torch.rand(B, h4, w4) > 0.999).float(),
            pb=torch.arange(B).repeat_interleave(P), xy=torch.rand(B * P, 2) * torch.tensor([W - 1.0, H - 1.0]),
            v=torch.randint(0, N, (B * P,))))
    def step(b):
        out = net(b["x"])
        seg, emb, cen, size = out.split([2, 16, 1, 2], 1)
        loss = F.cross_entropy(seg, b["seg"])
        p = torch.sigmoid(cen).clamp(1e-4, 1 - 1e-4)
        peak = (b["centre"] >= 1 - 1e-6).float()
        loss = loss + ((-torch.log(p) * (1 - p) ** 2 * peak).sum() + (-torch.log(1 - p) * p ** 2 * (1 - b["centre"]) ** 4 * (1 - peak)).sum()) / peak.sum().clamp_min(1)
        w = b["sw"].unsqueeze(1)
        loss = loss + 0.1 * ((size - b["size"]).abs() * w).sum() / w.sum().clamp_min(1)
        grid = torch.stack([(b["xy"][:, 0] + 0.5) / W * 2 - 1, (b["xy"][:, 1] + 0.5) / H * 2 - 1], 1)
        e = torch.cat([F.grid_sample(emb[i:i + 1], grid[b["pb"] == i].view(1, 1, -1, 2), align_corners=False).view(16, -1).t() for i in range(B)])
        e = e / e.norm(dim=1, keepdim=True).clamp_min(1e-6)
        E = phi * s @ net.A
        E = E / E.norm(dim=1, keepdim=True).clamp_min(1e-6)
        logp = torch.log_softmax(-(2 - 2 * e @ E.t()) / 0.1, 1)
        q = torch.softmax(-G[b["v"]] / 0.006, 1)
        loss = loss - (q * logp).sum(1).mean()
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
    for i in range(3):
        step(batches[i % 4])
    start = time.time()
    for i in range(steps):
        step(batches[i % 4])
    t = time.time() - start
    print(f"pytorch_images_per_s {B * steps / t:.2f}  ({steps} steps of {B} at {W}x{H}, {T} threads, {P} points/image, {N} vertices)")


main()
