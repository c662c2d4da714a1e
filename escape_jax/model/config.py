"""`MappingConfig`: the episodic spatial memory's static settings, with named presets.

Every field fixes a shape or a code path, so the config is hashable and travels as static data
(it rides in `Memory` as a non-pytree field). Presets: `tiny` (tests), `cpu` (trainable on two
CPU cores), `paper` (ESCAPE as published: ResNet-50, 300x300, 100x100x256 memory).
The ablations of the paper's Table 2 are switches: `use_ome`, `use_mru`, `static_queries`,
and `grid_size` 80 / 100 / 120 over the same 25 m extent.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from escape_jax.config import CAMERA_HEIGHT, FOV_DEG, with_overrides
from escape_jax.errors import UserError

BACKBONES = ("resnet18", "resnet50")
POOLINGS = ("hard", "soft")


@dataclasses.dataclass(frozen=True)
class MappingConfig:
    # camera and input
    image_size: int = 128          # square model input; frames of other sizes are resized
    fov_deg: float = FOV_DEG
    camera_height: float = CAMERA_HEIGHT   # metres above the floor
    # backbone
    backbone: str = "resnet18"
    width: int = 32                # channels of the stem; ResNet's standard is 64
    # memory grid
    grid_size: int = 100           # G x G cells
    map_extent: float = 25.0       # metres covered by the grid side (cell = extent / G)
    n_ref: int = 4                 # pillar anchor heights per cell
    pillar_lo: float = 0.0         # pillar span, metres above the floor
    pillar_hi: float = 2.5
    # encoder
    embed_dim: int = 64            # C
    num_heads: int = 4
    num_layers: int = 1
    ffn_dim: int = 128
    dropout: float = 0.1
    ome_points: int = 2            # sampling points per pillar anchor per level (BEVFormer: 2)
    mru_points: int = 4            # sampling points per memory slot (BEVFormer TSA: 4)
    ome_capacity: float = 1.0      # fraction of cells OME attends for (the nearest visible
                                   # ones); 1.0 = all cells, exact BEVFormer semantics
    ome_ring: float = 1.0          # scale of OME's sampling offsets (learned + initial ring,
                                   # radii 1..8 feature cells): the ring was sized for
                                   # BEVFormer's ~100-cell-wide maps; < 1 keeps the samples
                                   # near their anchors on 16x16..4x4 maps (not in the paper)
    ome_anchor_prior: float = 0.0  # added to OME's attention logits of head h's points on
                                   # anchor h mod n_ref, so that heads start on distinct
                                   # pillar heights instead of averaging them (not in the paper)
    dense_sampling: bool = False   # OME samples through dense interpolation matrices instead
                                   # of gathers: same numbers, a slower forward but a cheap
                                   # backward on CPU (the trainer's choice, see train.config)
    # heads and grounding
    num_classes: int = 87
    mask_dim: int = 64             # width of the 2D object features and object queries
    pooling: str = "hard"          # object queries from memory cells: "hard" (the paper: cells
                                   # predicted > 0.5) or "soft" (softmax over cells), grounding.py
    class_embed: bool = False      # add a learned per-class vector to each object query
    # no cell-identity shortcut, camera geometry, depth (issue 22; off in the paper and in
    # the shipped model, whose parameters they would change)
    shared_query: bool = False     # one learned query for every cell instead of G*G: a cell's
                                   # index can no longer hold a memorised layout
    ome_geometry: bool = False     # OME's queries are told where their cell lies relative to
                                   # the camera (distance, bearing, anchors' image coordinates,
                                   # in-view flags and depths), and so is the memory
    depth_bins: int = 0            # > 0: a per-pixel depth-distribution head on the stride-8
                                   # features, trained on the simulator's depth (training only)
    depth_max: float = 6.0         # metres the depth bins span (farther falls in the last)
    depth_weighting: bool = False  # OME weights each anchor's samples by the predicted chance
                                   # that the pixel's content lies at the anchor's depth
                                   # (Lift-Splat style; needs depth_bins)
    depth_evidence: bool = False   # OME's geometry also gets, per anchor, the predicted shares
                                   # of its pixel at and nearer than its depth (hit / hidden /
                                   # free space; needs depth_bins and ome_geometry)
    fine_masks: bool = False       # the 2D object features (so the masks and the lifted
                                   # evidence) at stride 4: the pixel head also reads the
                                   # ResNet's stride-4 stage (issue 22, item 4)
    lift: bool = False             # the map also reads lifted class evidence: each cell's probes
                                   # (anchors + floor point) see the class masks where the
                                   # predicted depth puts the pixel at the probe, kept as a
                                   # running maximum in the memory (model/lift.py; needs
                                   # depth_bins and class_embed)
    lift_mean: bool = False        # the lifted evidence is the mean over the frames that saw
                                   # the cell (a probe in view and not hidden) instead of the
                                   # running maximum: a surface smeared along each ray in a
                                   # different direction from each viewpoint averages out
    lift_share: bool = False       # the evidence read is the running maximum times the class's
                                   # share of all the evidence the cell has had (summed over
                                   # frames): a class one frame misread into a cell that
                                   # others show as something else fades (FILM's map with a
                                   # share rule: dev_unseen map mIoU 0.094 -> 0.119,
                                   # benchmarks/map_votes.py)
    lift_width: float = 0.0        # > 0: a lift probe's depth weight is a triangle of this
                                   # half-width (metres) around its pixel's expected depth
                                   # (FILM's point depth) instead of the predicted share of
                                   # the 0.5 m bin triangle at the probe's depth
    lift_slots: int = 1536         # cells whose lift probes are read per frame: those on the
                                   # image within the depth the bins reach, nearest first (at
                                   # most 1,000 of 0.25 m for any pose of the shipped camera,
                                   # tests/model/test_lift.py; so exact); 0 = every cell
    lift_heights: int = 0          # > 0: the lift's probes are this many heights over the
                                   # pillar span (and the floor point) instead of OME's n_ref
                                   # anchors: 4 anchors 0.625 m apart step over a small
                                   # object on a counter, 20 (0.125 m) do not
    lift_columns: int = 1          # the lift's probes on columns x columns pillars per cell
                                   # (2: at quarter-cell offsets) instead of its centre alone
    lift_winner: bool = False      # a pixel evidences only its likeliest class (FILM's argmax)
                                   # instead of every class by its own sigmoid: noise of
                                   # small classes then no longer piles up in the running max
    lift_winner_margin: float = 0.0  # with lift_winner: also the classes whose logit is within
                                   # this much of the likeliest one's (a class the 2D head
                                   # often ranks second stays evidenced)
    lift_splat: int = 0            # > 0: the frame's pixels (class masks and expected depth
                                   # resized to this side) are put in the cells their depth
                                   # places them in, as the map label is built (FILM's and
                                   # Lift-Splat's direction), instead of each cell's probes
                                   # reading the pixels under them
    film_share: float = 0.0        # the FILM-style source (--perception film) keeps a class in
                                   # a cell only where it holds at least this share of the
                                   # frames that lifted anything there (0: any frame once,
                                   # FILM's cumulative map); a frame's misread pixels then fade
                                   # (benchmarks/map_votes.py: 0.34 scores best)
    # ablations
    use_ome: bool = True
    use_mru: bool = True
    static_queries: bool = False   # the paper's "w/ SQ": 87 learned queries instead of memory

    num_levels = 3                 # strides 8, 16, 32 (class constant, not a field)

    def __post_init__(self):
        if self.backbone not in BACKBONES:
            raise UserError(f"backbone must be one of {BACKBONES}, got {self.backbone!r}")
        if self.pooling not in POOLINGS:
            raise UserError(f"pooling must be one of {POOLINGS}, got {self.pooling!r}")
        if self.embed_dim % self.num_heads:
            raise UserError(f"embed_dim {self.embed_dim} is not divisible by num_heads "
                             f"{self.num_heads}")
        if self.embed_dim % 2:
            raise UserError(f"embed_dim must be even (row + column position tables), got "
                             f"{self.embed_dim}")
        if self.image_size < 32:
            raise UserError(f"image_size must be >= 32 (stride-32 level), got {self.image_size}")
        if self.ome_ring < 0.0 or self.ome_anchor_prior < 0.0:
            raise UserError(f"ome_ring and ome_anchor_prior must be >= 0, got "
                             f"{self.ome_ring}, {self.ome_anchor_prior}")
        if not 0.0 < self.ome_capacity <= 1.0:
            raise UserError(f"ome_capacity must be in (0, 1], got {self.ome_capacity}")
        if self.depth_bins < 0 or ((self.depth_weighting or self.depth_evidence)
                                   and not self.depth_bins):
            raise UserError(f"depth_weighting and depth_evidence need depth_bins > 0 (got "
                             f"depth_bins={self.depth_bins})")
        if self.lift and not (self.depth_bins and self.class_embed and not self.static_queries):
            raise UserError("lift reads the class vectors' masks where the depth head puts "
                            "each pixel: needs depth_bins > 0 and class_embed=True (not "
                            "static_queries)")
        if self.lift_slots < 0:
            raise UserError(f"lift_slots must be >= 0 (0: every cell), got {self.lift_slots}")
        if self.lift_winner_margin < 0:
            raise UserError(f"lift_winner_margin must be >= 0 (logits), got "
                            f"{self.lift_winner_margin}")
        if self.lift_columns < 1:
            raise UserError(f"lift_columns must be >= 1, got {self.lift_columns}")
        if self.lift_heights < 0:
            raise UserError(f"lift_heights must be >= 0 (0: OME's anchors), got "
                            f"{self.lift_heights}")
        if self.lift_splat < 0:
            raise UserError(f"lift_splat must be >= 0 (pixels a side; 0: the probes read the "
                            f"frame), got {self.lift_splat}")
        if self.lift_splat and (self.lift_mean or self.lift_width or self.lift_heights
                                or self.lift_columns > 1):
            raise UserError("lift_splat puts pixels in cells; lift_mean, lift_width, "
                            "lift_heights and lift_columns shape the probes it does not use")
        if self.lift_share and self.lift_mean:
            raise UserError("lift_share and lift_mean are two ways to accumulate the evidence; "
                            "set one")
        if not 0.0 <= self.film_share <= 1.0:
            raise UserError(f"film_share must be in [0, 1] (a share of the cell's frames), got "
                            f"{self.film_share}")
        if self.lift_width < 0:
            raise UserError(f"lift_width must be >= 0 metres, got {self.lift_width}")
        if self.depth_evidence and not self.ome_geometry:
            raise UserError("depth_evidence reaches OME through its geometry: needs "
                             "ome_geometry=True")
        for name in ("grid_size", "n_ref", "num_layers", "ome_points", "mru_points", "width"):
            if getattr(self, name) < 1:
                raise UserError(f"{name} must be >= 1, got {getattr(self, name)}")

    @property
    def cell(self) -> float:
        """Metres per memory cell."""
        return self.map_extent / self.grid_size

    @property
    def num_cells(self) -> int:
        return self.grid_size * self.grid_size

    @property
    def ome_slots(self) -> int:
        """How many cells OME attends for per frame (static)."""
        return max(1, min(self.num_cells, int(round(self.ome_capacity * self.num_cells))))

    def feature_shapes(self) -> tuple[tuple[int, int], ...]:
        """(H, W) of the stride 8, 16 and 32 levels for this input size (ceil division)."""
        out, s = [], -(-self.image_size // 4)  # after the stride-2 stem and stride-2 pool
        for _ in range(3):
            s = -(-s // 2)
            out.append((s, s))
        return tuple(out)

    @classmethod
    def tiny(cls, **kw: Any) -> "MappingConfig":
        """Unit tests: 32x32 input, 16x16 grid of 0.25 m, C=16, one layer."""
        return with_overrides(cls(image_size=32, width=8, grid_size=16, map_extent=4.0,
                                  embed_dim=16, num_heads=2, ffn_dim=32, mask_dim=16,
                                  ome_points=1, mru_points=2), **kw)

    @classmethod
    def cpu(cls, **kw: Any) -> "MappingConfig":
        """Trainable on two CPU cores: ResNet-18 at half width, 128 px, 100x100x64, 1 layer.

        OME attends for the nearest 40% of cells: at most 32% are in view anywhere within 6 m
        of the start (all yaws x horizons -30..60 on a 1 m lattice), so this is exact there.
        Grounding pools softly and adds a per-class vector to the queries (grounding.py): a map
        trained this briefly predicts few objects.
        """
        return with_overrides(cls(ome_capacity=0.4, pooling="soft", class_embed=True), **kw)

    @classmethod
    def paper(cls, **kw: Any) -> "MappingConfig":
        """ESCAPE as published: ResNet-50, 300x300 frames, 100x100x256 memory, 8 heads.

        The paper does not give the number of encoder layers; 3 follows BEVFormer-small/tiny.
        """
        return with_overrides(cls(image_size=300, backbone="resnet50", width=64,
                                  embed_dim=256, num_heads=8, num_layers=3, ffn_dim=512,
                                  mask_dim=256, ome_capacity=0.4), **kw)

    @classmethod
    def preset(cls, name: str, **kw: Any) -> "MappingConfig":
        """A preset by name ('tiny', 'cpu', 'paper')."""
        if name not in ("tiny", "cpu", "paper"):
            raise UserError(f"unknown mapping preset {name!r}; known: tiny, cpu, paper")
        return getattr(cls, name)(**kw)
