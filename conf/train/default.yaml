# mestereo train: optimiser, schedule, loss, augmentation, logging and checkpoints (package `train`).
# The train app's own primary config is conf/train_app.yaml (procedural data by default).
defaults:
  - /data@eval_data: sample      # what train.evaluate scores the trained pipeline on (the embedded Motorcycle)
  - _self_

max_steps: 1000
batch_size: 4                    # the global batch (split over the processes under torchrun)
lr: 1.0e-3
betas: [0.9, 0.999]
eps: 1.0e-8                      # AdamW's epsilon
weight_decay: 1.0e-4
warmup_steps: 50                 # linear warm-up, then a cosine down to min_lr * lr at max_steps
min_lr: 0.05                     # a fraction of lr, in [0, 1]
grad_clip: 1.0                   # max global gradient norm (> 0); null: no clipping
precision: 32                    # 32 | 64 (float64: slow; exact comparisons, e.g. DDP vs one process)
amp: true                        # bfloat16 autocast on a GPU (ignored on a CPU)
threads: null                    # torch CPU threads; null: torch's default
num_workers: 0                   # DataLoader worker processes
checkpoint_every: 100            # steps between checkpoints (one is also written at the end)
keep_checkpoints: 2
max_minutes: null                # wall-clock budget: stop (and checkpoint) once it is spent
resume: null                     # a run folder: continue it exactly from its latest checkpoint (give its overrides again)
init: null                       # start the backend from these weights (a shipped name, a file, a run folder), fresh optimiser and schedule
evaluate: true                   # at the end, score the trained pipeline on eval_data (summary.csv / .md)
export: null                     # a .safetensors path: write the trained Du2CNN (+ .json) there at the end

# The objects the loop builds, each a _target_ node (swap one with train.optimizer._target_=... and its keys):
optimizer:                       # given the trainable parameters
  _target_: torch.optim.AdamW
  _partial_: true
  lr: ${..lr}
  betas: ${..betas}
  eps: ${..eps}
  weight_decay: ${..weight_decay}
scheduler:                       # given the optimiser: linear warm-up, then a cosine down to min_lr * lr
  _target_: mestereo.training.loop.warmup_cosine
  _partial_: true
  max_steps: ${..max_steps}
  warmup_steps: ${..warmup_steps}
  min_lr: ${..min_lr}

loss:                            # DenseDepth-style, on valid pixels (mestereo.losses)
  _target_: mestereo.losses.DisparityLoss
  l1: 1.0
  ssim: 1.0
  grad: 1.0
  ssim_window: 7
loss_weights:
  fused: 1.0                     # weight of the same loss on the fused map (when the fusion is learnable)
  sequence: 1.0                  # deep supervision of a refining backend's earlier estimates (L1, mestereo.losses.sequence_loss)
  gamma: 0.9                     # their weights: gamma ** (steps before the output)

augment:                         # mestereo.training.augment.AugmentSettings
  _target_: mestereo.training.augment.AugmentSettings.create
  _convert_: all
  crop: [96, 128]                # [height, width]; null: full images
  exposures: 2                   # exposures kept per item (a random subset, darkest first)
  ev_offset: 1.0                 # EV offset per item, uniform in [-ev_offset, ev_offset]
  ev_jitter: 0.25                # extra EV offset per exposure
  responses: [srgb, gamma, filmic]
  noise: true
  vflip: 0.5
  hflip: 0.5                     # mirrored + swapped views; only items that carry disparity_right
  keep_border: false             # keep the ground truth whose match falls left of the crop (data with a margin)
  # right view only, after the crop (robustness to unequal cameras); each a probability, 0: off
  right_vshift: 0.0              # vertical shift, uniform in [-right_vshift_max, right_vshift_max] px
  right_vshift_max: 1.0
  right_blur: 0.0                # Gaussian blur, sigma uniform in right_blur_sigma (px)
  right_blur_sigma: [0.2, 1.0]
  right_color: 0.0               # gain per channel, contrast, brightness offset
  right_gain: [0.8, 1.2]
  right_contrast: [0.8, 1.2]
  right_brightness: 0.05
  right_eraser: 0.0              # a box of the mean colour, sides this share of the crop's height, width
  right_eraser_size: [0.15, 0.3]
  right_noise: 0.0               # Gaussian noise of sigma right_noise_sigma
  right_noise_sigma: 0.02

validation:
  count: 4                       # held-out items scored and drawn at the end (validation.png)
  seed_offset: 1000000           # their scene seeds: the run's seed + this
