"""Training configurations with named presets (frozen, JSON-serialisable into checkpoints)."""

from __future__ import annotations

import dataclasses

from escape_jax.config import with_overrides
from escape_jax.errors import UserError


@dataclasses.dataclass(frozen=True)
class PerceptionTrainConfig:
    """Joint objective L = L_map + lambda * L_img (paper section 3.2), AdamW + warm-up + cosine."""

    mapping: str = "cpu"          # MappingConfig preset
    objective: str = "joint"      # "joint": L_map + lambda L_img over scanned windows (the
                                  # paper); "image": 2D pretraining of the backbone, pixel head
                                  # and class vectors on single frames (`batch` frames a step)
    batch: int = 4                # episodes per step (vmapped; sharded over devices)
    window: int = 4               # consecutive frames per episode (lax.scan)
    steps: int = 2000
    lr: float = 2e-4              # the paper's learning rate
    warmup: int = 100
    weight_decay: float = 0.01
    clip: float = 1.0
    lambda_img: float = 1.0       # the paper's lambda
    pos_weight: float = 4.0       # up-weights the rare positive map cells in the BCE
    img_pos_weight: float = 1.0   # the same for the grounding masks' pixels
    dice_map: float = 0.0         # weight of a soft-Dice term per class present in the map label
                                  # (0: BCE alone, as the paper); counters the ~1e-4 positive rate
    dice_img: float = 0.0         # the same for the grounding masks of the present classes
    classes_per_frame: int = 6    # grounding targets per frame (present classes first)
    dense_sampling: bool = True   # train OME through dense interpolation matrices: the same
                                  # numbers as the gather, half its forward + backward cost on
                                  # CPU at the cpu preset (the gather's backward is a scatter)
    init: str = ""                # an exported perception folder to start from (fine-tuning);
                                  # "" starts from the seed's initialisation
    lambda_depth: float = 1.0     # weight of the depth head's loss (mapping depth_bins > 0)
    readout_lr_scale: float = 1.0  # the lift readout's learning rate over `lr` (mapping
                                  # `lift`): its gains and biases start far from calibrated
    shift_cells: int = 0          # each window's grid origin moves by whole cells, uniform in
                                  # [-shift_cells, shift_cells] per axis (label re-lifted)
    rotate: bool = False          # ... and its world turns by a random number of quarter turns
    control: str = ""             # "black": train on black frames (the no-vision control)
    checkpoint_every: int = 200
    log_every: int = 10
    seed: int = 0

    def __post_init__(self):
        if self.objective not in ("joint", "image"):
            raise UserError(f"objective must be 'joint' or 'image', got {self.objective!r}")
        if self.control not in ("", "black"):
            raise UserError(f"control must be '' or 'black', got {self.control!r}")
        if self.readout_lr_scale <= 0:
            raise UserError(f"readout_lr_scale must be > 0, got {self.readout_lr_scale}")
        if self.shift_cells < 0:
            raise UserError(f"shift_cells must be >= 0, got {self.shift_cells}")

    def step_config(self) -> "PerceptionTrainConfig":
        """This config with the fields only the host's batches read at their defaults: runs
        that differ only in their data share one compiled step."""
        return dataclasses.replace(self, shift_cells=0, rotate=False, control="",
                                   checkpoint_every=200, log_every=10, init="")

    @classmethod
    def tiny(cls, **kw):
        return with_overrides(cls(mapping="tiny", batch=2, window=2, steps=4, warmup=1,
                                  checkpoint_every=2, log_every=1, classes_per_frame=3), **kw)

    @classmethod
    def cpu(cls, **kw):
        return with_overrides(cls(), **kw)

    @classmethod
    def paper(cls, **kw):
        # 25 epochs at batch 64 and lr 2e-4 on 8 GPUs in the paper; the step count here is
        # the equivalent for ~330k frames with 4-frame windows.
        return with_overrides(cls(mapping="paper", batch=64, window=4, steps=32_000,
                                  warmup=1000, checkpoint_every=1000, dense_sampling=False), **kw)


@dataclasses.dataclass(frozen=True)
class MonitorTrainConfig:
    """The reactive local monitor: ResNet over RGB + a local map crop -> 87 manipulable logits."""

    width: int = 16               # ResNet stem width
    image_size: int = 96
    crop: int = 16                # cells of the predicted map around the agent
    batch: int = 32
    steps: int = 1500
    lr: float = 5e-4
    warmup: int = 50
    weight_decay: float = 0.01
    clip: float = 1.0
    pos_weight: float = 3.0       # positives: ~3.7 manipulable classes of 87 per frame (1 in
                                  # 23, valid_seen); 30 suited the subgoal-action labels' 1 in 500
    map_source: str = "predicted" # the crop's map: "predicted" by a perception model, or "label"
    crop_trajectories: int = 120  # predicted crops are computed once for this many trajectories
    crop_frames: int = 48         # ... from their first frames
    checkpoint_every: int = 250
    log_every: int = 10
    seed: int = 0

    def __post_init__(self):
        if self.map_source not in ("predicted", "label"):
            raise UserError(f"map_source must be 'predicted' or 'label', got {self.map_source!r}")

    @classmethod
    def tiny(cls, **kw):
        return with_overrides(cls(width=8, image_size=32, crop=8, batch=4, steps=4, warmup=1,
                                  checkpoint_every=2, log_every=1, crop_trajectories=3,
                                  crop_frames=4), **kw)

    @classmethod
    def cpu(cls, **kw):
        return with_overrides(cls(), **kw)

    @classmethod
    def paper(cls, **kw):
        # ResNet-50 class width, 40 epochs, batch 128, lr 5e-5 (paper appendix)
        return with_overrides(cls(width=64, image_size=300, crop=24, batch=128, steps=100_000,
                                  lr=5e-5, warmup=1000, checkpoint_every=2000), **kw)


PRESETS = {"tiny": "tiny", "cpu": "cpu", "paper": "paper"}


def preset(cls, name: str, **kw):
    if name not in PRESETS:
        raise UserError(f"unknown preset {name!r}; known: {sorted(PRESETS)}")
    return getattr(cls, name)(**kw)
