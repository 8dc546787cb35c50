"""The `small` CSE network, its losses and its data pipeline written in PyTorch (python3-torch
1.13, the same libtorch underneath), to compare training images/s with `canomap train` at the
same batch, input size, thread count and data.

Two PyTorch figures, both printed:
- `pipeline`: what a PyTorch user would write: a Dataset that reads the BOP frames (RGB with
  OpenCV, BOP mask_visib PNGs, canomap's vertex EXR and instance PNG for the dense points) and
  applies the same augmentation (scale/translate, flip through the symmetry map, colour jitter,
  blur, noise), a DataLoader with LOADER_WORKERS worker processes (canomap uses as many loader
  threads), and the same losses (soft geodesic embedding loss over the same number of sampled
  vertices, segmentation, centre focal, size);
- `random`: the same step on random batches made beforehand (no data loading at all).

usage: train_pytorch.py DATASET BUNDLE WIDTH HEIGHT BATCH THREADS STEPS LOADER_WORKERS LOSS_VERTICES
"""
import json
import os
import sys
import time

import cv2
import numpy as np
import OpenImageIO as oiio
import torch
import torch.nn as nn
import torch.nn.functional as F

STRIDE = 4
DENSE_POINTS = 128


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

    def forward(self, x):
        c4 = self.s4(x); c8 = self.s8(c4); c16 = self.s16(c8); c32 = self.s32(c16)
        p = self.l32(c32)
        p = self.l16(c16) + F.interpolate(p, size=c16.shape[2:], mode="nearest")
        p = self.l8(c8) + F.interpolate(p, size=c8.shape[2:], mode="nearest")
        p = self.l4(c4) + F.interpolate(p, size=c4.shape[2:], mode="nearest")
        return self.head(self.smooth(p))


class BopCse(torch.utils.data.Dataset):
    """One canomap/BOP scene: images, visible masks, CSE keypoints and dense vertex maps."""

    def __init__(self, scene, symmetry, W, H, seed=0):
        self.scene, self.symmetry, self.W, self.H, self.seed = scene, symmetry, W, H, seed
        coco = json.load(open(os.path.join(scene, "scene_gt_coco.json")))
        self.images = {im["id"]: dict(im, instances=[]) for im in coco["images"]}
        for a in coco["annotations"]:
            if not a.get("ignore", False):
                self.images[a["image_id"]]["instances"].append(a)
        self.ids = sorted(i for i, im in self.images.items() if im["instances"])
        self.epoch = 0

    def __len__(self):
        return len(self.ids)

    def __getitem__(self, k):
        im = self.images[self.ids[k]]
        rng = np.random.default_rng([self.seed, self.epoch, k])
        bgr = cv2.imread(os.path.join(self.scene, im["file_name"]), cv2.IMREAD_COLOR)
        h, w = bgr.shape[:2]
        labels = np.zeros((h, w), np.uint8)
        for i, a in enumerate(im["instances"]):
            m = cv2.imread(os.path.join(self.scene, "mask_visib", f"{im['id']:06d}_{a['gt_id']:06d}.png"), cv2.IMREAD_GRAYSCALE)
            labels[m > 0] = i + 1
        flip = rng.random() < 0.5
        base = min(self.W / w, self.H / h)
        s = base * rng.uniform(0.75, 1.3)
        x0, y0, bw, bh = im["instances"][0]["bbox"]
        cx, cy = x0 + bw / 2, y0 + bh / 2
        jx, jy = abs(self.W - w * s) / 2 + 0.25 * self.W, abs(self.H - h * s) / 2 + 0.25 * self.H
        tx, ty = self.W / 2 - cx * s + rng.uniform(-jx, jx) * 0.5, self.H / 2 - cy * s + rng.uniform(-jy, jy) * 0.5
        M = np.array([[-s, 0, self.W - 1 - tx], [0, s, ty]]) if flip else np.array([[s, 0, tx], [0, s, ty]])
        img = cv2.warpAffine(bgr, M, (self.W, self.H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT101)
        lab = cv2.warpAffine(labels, M, (self.W, self.H), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
        rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(np.float32) / 255
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)[..., None]
        rgb = grey + (rgb - grey) * (1 + rng.uniform(-0.3, 0.3))
        mean = rgb.reshape(-1, 3).mean(0)
        rgb = (rgb - mean) * (1 + rng.uniform(-0.3, 0.3)) + mean + rng.uniform(-0.3, 0.3) * 0.4
        if rng.random() < 0.2:
            rgb = cv2.GaussianBlur(rgb, (0, 0), rng.uniform(0.3, 1.5))
        rgb = rgb + rng.normal(0, rng.uniform(0, 0.02), rgb.shape).astype(np.float32)
        rgb = (np.clip(rgb, 0, 1) - np.array([0.485, 0.456, 0.406], np.float32)) / np.array([0.229, 0.224, 0.225], np.float32)
        image = torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))

        h4, w4 = self.H // STRIDE, self.W // STRIDE
        seg = lab[STRIDE // 2::STRIDE, STRIDE // 2::STRIDE][:h4, :w4]
        seg = torch.from_numpy((seg > 0).astype(np.int64))
        centre = np.zeros((1, h4, w4), np.float32)
        size = np.zeros((2, h4, w4), np.float32)
        size_w = np.zeros((h4, w4), np.float32)
        yy, xx = np.mgrid[0:h4, 0:w4]
        pts, verts = [], []
        def add(x, y, v):
            u, vv = M[0, 0] * x + M[0, 2], M[1, 1] * y + M[1, 2]
            keep = (u >= 0) & (vv >= 0) & (u <= self.W - 1) & (vv <= self.H - 1)
            pts.append(np.stack([u[keep], vv[keep]], 1))
            verts.append(self.symmetry[v[keep]] if flip else v[keep])
        for a in im["instances"]:
            x0, y0, bw, bh = a["bbox"]
            ax, bx = sorted([M[0, 0] * x0 + M[0, 2], M[0, 0] * (x0 + bw) + M[0, 2]])
            ay, by = M[1, 1] * y0 + M[1, 2], M[1, 1] * (y0 + bh) + M[1, 2]
            ax, bx, ay, by = max(0, ax), min(self.W, bx), max(0, ay), min(self.H, by)
            if bx - ax >= 2 and by - ay >= 2:
                c_x, c_y = (ax + bx) / 2 / STRIDE - 0.5, (ay + by) / 2 / STRIDE - 0.5
                sig = max(0.8, np.sqrt((bx - ax) * (by - ay)) / STRIDE / 6)
                centre[0] = np.maximum(centre[0], np.exp(-((xx - c_x) ** 2 + (yy - c_y) ** 2) / (2 * sig * sig)))
                px, py = int(np.clip(round(c_x), 0, w4 - 1)), int(np.clip(round(c_y), 0, h4 - 1))
                centre[0, py, px] = 1
                size[:, py, px] = ((bx - ax) / self.W, (by - ay) / self.H)
                size_w[py, px] = 1
            add(x0 + np.array(a["dp_x"]) * bw / 256 - 0.5, y0 + np.array(a["dp_y"]) * bh / 256 - 0.5, np.array(a["dp_vertex"]))
        vmap = oiio.ImageInput.open(os.path.join(self.scene, "canomap", "vertex", f"{im['id']:06d}.exr"))
        vertex = vmap.read_image(oiio.UINT32)[..., 0]
        vmap.close()
        inst = cv2.imread(os.path.join(self.scene, "canomap", "instance", f"{im['id']:06d}.png"), cv2.IMREAD_GRAYSCALE)
        for a in im["instances"]:
            ys, xs = np.nonzero((inst == a["gt_id"] + 1) & (vertex > 0))
            if len(xs):
                pick = rng.integers(0, len(xs), DENSE_POINTS)
                add(xs[pick].astype(np.float64), ys[pick].astype(np.float64), vertex[ys[pick], xs[pick]].astype(np.int64) - 1)
        return dict(image=image, seg=seg, centre=torch.from_numpy(centre), size=torch.from_numpy(size), sw=torch.from_numpy(size_w),
                    xy=torch.from_numpy(np.concatenate(pts).astype(np.float32)), v=torch.from_numpy(np.concatenate(verts).astype(np.int64)))


def collate(samples):
    out = {k: torch.stack([s[k] for s in samples]) for k in ("image", "seg", "centre", "size", "sw")}
    out["xy"] = torch.cat([s["xy"] for s in samples])
    out["v"] = torch.cat([s["v"] for s in samples])
    out["pb"] = torch.cat([torch.full((len(s["v"]),), i, dtype=torch.long) for i, s in enumerate(samples)])
    return out


def make_step(net, opt, phi, geodesics, sigma_g, W, H, B, loss_vertices, seed=0):
    N = phi.shape[0]
    s = 1.0 / (1.0 + torch.arange(phi.shape[1]) / 8.0)
    gen = torch.Generator().manual_seed(seed)

    def step(b):
        out = net(b["image"])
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
        cols = torch.randperm(N, generator=gen)[:loss_vertices].sort().values if 0 < loss_vertices < N else torch.arange(N)
        E = phi[cols] * s @ net.A
        E = E / E.norm(dim=1, keepdim=True).clamp_min(1e-6)
        logp = torch.log_softmax(-(2 - 2 * e @ E.t()) / 0.1, 1)
        G = torch.from_numpy(np.ascontiguousarray(geodesics[b["v"].numpy()][:, cols.numpy()], dtype=np.float32))
        q = torch.softmax(-G / sigma_g, 1)
        loss = loss - (q * logp).sum(1).mean()
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
    return step


def main():
    data, bundle = sys.argv[1], sys.argv[2]
    W, H, B, T, steps, workers, loss_vertices = (int(a) for a in sys.argv[3:10])
    torch.set_num_threads(T)
    torch.manual_seed(0)
    info = json.load(open(os.path.join(bundle, "object.json")))
    phi = torch.from_numpy(np.load(os.path.join(bundle, "lbo_basis.npy")).astype(np.float32))
    geodesics = np.load(os.path.join(bundle, "geodesics.npy"), mmap_mode="r")
    symmetry = np.load(os.path.join(bundle, "symmetry.npy")).astype(np.int64)
    sigma_g = 0.0125 * info["diameter_m"]
    scene = os.path.join(data, "train_pbr", "000000")
    dataset = BopCse(scene, symmetry, W, H)
    loader = torch.utils.data.DataLoader(dataset, batch_size=B, shuffle=True, num_workers=workers, collate_fn=collate,
                                         drop_last=True, persistent_workers=workers > 0, prefetch_factor=2 if workers > 0 else None)

    def batches():
        while True:
            for b in loader:
                yield b
            dataset.epoch += 1

    net = Small(K=phi.shape[1])
    opt = torch.optim.AdamW(net.parameters(), lr=2e-3, weight_decay=1e-4)
    step = make_step(net, opt, phi, geodesics, sigma_g, W, H, B, loss_vertices)
    it = batches()
    fixed = [next(it) for _ in range(3)]
    for b in fixed:  # warm-up
        step(b)
    start = time.time()
    for _ in range(steps):
        step(next(it))
    t_pipe = time.time() - start
    start = time.time()
    for i in range(steps):
        step(fixed[i % len(fixed)])
    t_random = time.time() - start
    points = sum(len(b["v"]) for b in fixed) / (len(fixed) * B)
    print(f"pytorch_pipeline_images_per_s {B * steps / t_pipe:.2f}  pytorch_ready_batches_images_per_s {B * steps / t_random:.2f}  "
          f"({steps} steps of {B} at {W}x{H}, {T} threads, {workers} loader workers, {points:.0f} points/image, {phi.shape[0]} vertices, {loss_vertices} per step)")


main()
