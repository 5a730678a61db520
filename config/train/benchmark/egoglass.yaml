# Benchmark training of the lite preset, variant "egoglass" (the paper's Table 1 baseline,
# reference §5.5), at the equal budget of docs/results.md. EgoGlass trains in one stage, every
# network at once, for as many epochs as the others' stage 1 (the reference: 5 + 5 epochs for
# both): two epochs of the 21,920 training frames (2 x 1,370 steps; the second at half rate),
# batch 16, Adam 1e-3 over every network. One thread, so that two variants train side by side:
#   scripts/train_benchmark.sh egoglass
#   (or: ego3dpose train --config THIS --data BENCH --out DIR)
# Losses: joint heatmaps and body-part masks (MSE, lambda 1 per view; the masks are lines 30 px
# thick at 256 px along each arm and leg, drawn from the 2D joints at the lite preset's 128x128
# branch output, model.egoglass.body_part_stages 1) plus the UnrealEgo baseline's stage-2 terms,
# with the pose loss reaching the heatmap networks. As the other variants: decoder_batchnorm (a
# plain decoder from scratch dies), poses in metres with lambda_mpjpe 10, the pose decoder's
# standardised targets and mean-pose start.
model:
  preset: lite
  variant: egoglass
  normalisation: {pose_unit_m: 1.0}
  heatmap: {decoder_batchnorm: true}
losses: {mpjpe: 10.0, segmentation: 1.0}
train:
  batch_size: 16
  seed: 1
  threads: 1
  # Channels-last memory: 2.6x faster steps for the per-view nets with their body-part branch.
  channels_last: true
  device: cpu
  log_every: 25
  # The only stage; EgoGlass has no auto-restart in the reference either.
  stage1: {niter: 1, niter_decay: 1, lr: 1.0e-3, auto_restart: false}
# The dataset's folder is not named here: pass it with --data (scripts/train_benchmark.sh does).
data:
  kind: dataset
