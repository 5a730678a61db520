#!/usr/bin/env python3
"""A quick feasibility check (docs/results.md, "Mirror averaging"): does the past of stage 1's
keypoints help lifting? A small numpy MLP (not our lifter: pixel coordinates and peak values in,
no rays) trained on stage 1's real keypoints of every training frame, scored on validation, with
the current frame alone and with the keypoints' changes to earlier frames of the same sequence.
Needs numpy (not a project dependency) and keypoint files of consecutive frames:
    ego3dpose keypoints --model M --data D --split train --out train.kpt
    ego3dpose keypoints --model M --data D --split validation --out validation.kpt
    python3 scripts/experiments/temporal_keypoints.py train.kpt validation.kpt
"""
import json, sys, numpy as np
def load(path):
    f = open(path, 'rb'); f.readline(); h = json.loads(f.readline())
    NH, J, L, N = h['heatmaps'], h['joints'], h['limbs'], h['count']
    per = 2 * (NH * 2 + NH + NH * 2 + NH) + J * 3 + L * 3
    d = np.frombuffer(f.read(), dtype=np.float32).reshape(N, per)
    views = []
    o = 0
    for v in range(2):
        uv = d[:, o:o + NH * 2]; o += NH * 2
        conf = d[:, o:o + NH]; o += NH
        o += NH * 2 + NH
        views.append((uv, conf))
    pose = d[:, o:o + J * 3]
    ids = h['ids']
    seq = [i.rsplit('/frame_', 1) for i in ids]
    frame = np.array([int(s[1]) for s in seq]); seqname = [s[0] for s in seq]
    feat = np.concatenate([views[0][0] / 128 - 1, np.clip(views[0][1], 0, 1.5),
                           views[1][0] / 128 - 1, np.clip(views[1][1], 0, 1.5)], 1)
    # index of frame t-k within the same sequence (clamped at the start)
    pos = {(s, fr): i for i, (s, fr) in enumerate(zip(seqname, frame))}
    return feat.astype(np.float32), pose.astype(np.float32), seqname, frame, pos, h['categories']
def history(feat, seqname, frame, pos, lags):
    cols = []
    for k in lags:
        idx = np.array([pos.get((s, max(fr - k, 0)), pos.get((s, fr))) for s, fr in zip(seqname, frame)])
        # fall back to the earliest frame present
        cols.append(feat[idx] if k == 0 else feat[idx] - feat)
    return np.concatenate(cols, 1)
def train(Xtr, Ytr, Xva, Yva, hidden=512, epochs=40, seed=0, lr=1e-3, drop=0.2):
    rng = np.random.default_rng(seed)
    mx, sx = Xtr.mean(0), Xtr.std(0) + 1e-6; my, sy = Ytr.mean(0), Ytr.std(0) + 1e-6
    Xt, Yt = (Xtr - mx) / sx, (Ytr - my) / sy; Xv = (Xva - mx) / sx
    dims = [Xt.shape[1], hidden, hidden, Yt.shape[1]]
    W = [rng.normal(0, np.sqrt(2 / a), (a, b)).astype(np.float32) for a, b in zip(dims[:-1], dims[1:])]
    W[-1] *= 0
    B = [np.zeros(b, np.float32) for b in dims[1:]]
    P = W + B; M = [np.zeros_like(p) for p in P]; V = [np.zeros_like(p) for p in P]
    n = len(Xt); bs = 256; steps = epochs * (n // bs); t = 0
    def fwd(x, train):
        hs = [x]
        for i in range(2):
            h = np.maximum(hs[-1] @ W[i] + B[i], 0)
            if train: h = h * (rng.random(h.shape) > drop) / (1 - drop)
            hs.append(h)
        return hs, hs[-1] @ W[2] + B[2]
    best = 1e9
    for ep in range(epochs):
        perm = rng.permutation(n)
        for b in range(n // bs):
            i = perm[b * bs:(b + 1) * bs]
            hs, out = fwd(Xt[i], True)
            g = 2 * (out - Yt[i]) / bs
            gW = [None] * 3; gB = [None] * 3
            for l in (2, 1, 0):
                gW[l] = hs[l].T @ g; gB[l] = g.sum(0)
                if l: g = (g @ W[l].T) * (hs[l] > 0)
            grads = gW + gB; t += 1
            a = lr * 0.5 * (1 + np.cos(np.pi * t / steps))
            for p, gr, m, v in zip(P, grads, M, V):
                m *= 0.9; m += 0.1 * gr; v *= 0.999; v += 0.001 * gr * gr
                p -= a * (m / (1 - 0.9 ** t)) / (np.sqrt(v / (1 - 0.999 ** t)) + 1e-8)
        _, out = fwd(Xv, False)
        pred = out * sy + my
        err = np.linalg.norm((pred - Yva).reshape(len(Yva), -1, 3), axis=2)
        mp = err.mean() * 1000
        best = min(best, mp)
    return mp, best, err
tr = load(sys.argv[1]); va = load(sys.argv[2])
for name, lags in [('single', [0]), ('lags 1,2,4,8', [0, 1, 2, 4, 8]), ('lags 2,4,8,16', [0, 2, 4, 8, 16])]:
    Xtr = history(tr[0], tr[2], tr[3], tr[4], lags); Xva = history(va[0], va[2], va[3], va[4], lags)
    last, best, err = train(Xtr, tr[1], Xva, va[1])
    pj = err.mean(0) * 1000
    print(f'{name}: val MPJPE last {last:.1f} best {best:.1f} mm; per joint', ' '.join(f'{x:.0f}' for x in pj), flush=True)
