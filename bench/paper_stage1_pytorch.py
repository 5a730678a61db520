#!/usr/bin/env python3
"""The paper preset's stage 1 (Net_J and Net_P) in PyTorch from Python, timed the way
`ego3dpose bench model --preset paper --stage1-only` times ours, for issue 18's comparison.

The two networks are built here from the reference specification (shared/reference,
§5.1 ResNet-18 encoder, §5.2 stereo decoder), not from the released code, and run as the released
code runs them at test time: eval mode, no autograd, the shared encoder called once per view,
NCHW tensors, default threads unless --threads. Weights are random (timing only).

Needs Debian's python3-torch (the same libtorch 1.13 our C++ links):
    sudo apt-get install python3-torch
    bench/paper_stage1_pytorch.py --threads 2 --iterations 20
bench/compare_paper_pytorch.sh runs it beside `ego3dpose bench model`, alternating, in one run.
"""
import argparse
import statistics
import time

import torch
from torch import nn
import torch.nn.functional as F


class BasicBlock(nn.Module):
    def __init__(self, cin, cout, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                            nn.BatchNorm2d(cout))

    def forward(self, x):
        out = F.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return F.relu(out + (x if self.downsample is None else self.downsample(x)))


class ResNet18Encoder(nn.Module):
    """torchvision's ResNet-18 layout; returns layer1..layer4 (§5.1)."""

    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        widths = [(64, 64, 1), (64, 128, 2), (128, 256, 2), (256, 512, 2)]
        self.layers = nn.ModuleList(
            nn.Sequential(BasicBlock(cin, cout, s), BasicBlock(cout, cout, 1))
            for cin, cout, s in widths)
        self.fc = nn.Linear(512, 1000)  # in the module, unused (§5.1)

    def forward(self, x):
        x = F.max_pool2d(F.relu(self.bn1(self.conv1(x))), 3, 2, 1)
        features = []
        for layer in self.layers:
            x = layer(x)
            features.append(x)
        return features


def convrelu(cin, cout, k, pad):
    return nn.Sequential(nn.Conv2d(cin, cout, k, 1, pad), nn.ReLU(inplace=True))


class StereoDecoder(nn.Module):
    """§5.2: 1×1 laterals on the stereo-concatenated levels, three 3×3 up convs, a 1×1 head."""

    def __init__(self, per_view):
        super().__init__()
        self.layer1_1x1 = convrelu(128, 128, 1, 0)
        self.layer2_1x1 = convrelu(256, 256, 1, 0)
        self.layer3_1x1 = convrelu(512, 516, 1, 0)
        self.layer4_1x1 = convrelu(1024, 1024, 1, 0)
        self.conv_up3 = convrelu(1024 + 516, 1024, 3, 1)
        self.conv_up2 = convrelu(1024 + 256, 512, 3, 1)
        self.conv_up1 = convrelu(512 + 128, 512, 3, 1)
        self.conv_last = nn.Conv2d(512, 2 * per_view, 1)

    @staticmethod
    def up(x):
        return F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=True)

    def forward(self, left, right):
        level = [torch.cat([a, b], 1) for a, b in zip(left, right)]
        x = self.up(self.layer4_1x1(level[3]))
        x = self.up(self.conv_up3(torch.cat([x, self.layer3_1x1(level[2])], 1)))
        x = self.up(self.conv_up2(torch.cat([x, self.layer2_1x1(level[1])], 1)))
        x = self.conv_up1(torch.cat([x, self.layer1_1x1(level[0])], 1))
        return self.conv_last(x)


class HeatmapNet(nn.Module):
    def __init__(self, per_view):
        super().__init__()
        self.encoder = ResNet18Encoder()
        self.decoder = StereoDecoder(per_view)

    def forward(self, left, right):
        # One call per view, as the released code does.
        return self.decoder(self.encoder(left), self.encoder(right))


def gemm_gflops(repeats=10):
    a = torch.randn(2048, 2048)
    b = torch.randn(2048, 2048)
    torch.mm(a, b)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        torch.mm(a, b)
        times.append(time.perf_counter() - t0)
    return 2 * 2048 ** 3 / statistics.median(times) / 1e9


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--batch", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    net_j = HeatmapNet(15).eval()  # Net_J: 15 joint heatmaps per view
    net_p = HeatmapNet(28).eval()  # Net_P: 14 limbs × 2 (trig) per view
    left = torch.randn(args.batch, 3, 256, 256)
    right = torch.randn(args.batch, 3, 256, 256)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, "
          f"GEMM 2048² fp32: {gemm_gflops():.1f} GFLOP/s")
    times = []
    with torch.no_grad():
        for i in range(args.warmup + args.iterations):
            t0 = time.perf_counter()
            joint = net_j(left, right)
            pe = net_p(left, right)
            float(joint[0, 0, 0, 0]) + float(pe[0, 0, 0, 0])  # results exist before the clock stops
            if i >= args.warmup:
                times.append((time.perf_counter() - t0) * 1000)
    median = statistics.median(times)
    print(f"pytorch paper stage 1: median {median / args.batch:.2f} ms per stereo pair "
          f"(batch {args.batch}, {args.iterations} iterations, min {min(times) / args.batch:.2f}, "
          f"max {max(times) / args.batch:.2f})")


if __name__ == "__main__":
    main()
