"""Undoing the water's colour cast before the colour segmentation (docs/water.md, "Restoration").

Through water a surface of radiance J at distance d along the ray reaches the camera, per
channel c, as ``I_c = J_c t_c + B_c (1 - t_c)`` with ``t_c = exp(-c_c d)`` (the model of
``odin_mj.perception.water``). Red is lost first (c_R = 0.35 /m in the ``pool`` water: 17 % of
it left at 5 m), so the red target drifts toward the veiling light's blue-green and a
colour-segmentation detector loses it at 4-5 m, whatever its thresholds (docs/water.md). Given
the water's coefficients (a calibration: c_c and B_c, the level's) and a range, the image is
restored as ``J_c = (I_c - B_c (1 - t_c)) / t_c``, an affine map per channel, one 256-entry
lookup table (``cv2.LUT``) a range.

A camera has no range per pixel, so the detector restores the frame at a ladder of candidate
ranges (``RESTORATION_RANGES_M``: 1 to 16 m, a factor 2^(1/4) apart) and keeps a blob found in
the frame restored at range d only if its own range (from its apparent size, as the detector
measures range) is nearer d than any other rung: the restoration and the blob's size must agree
(``WaterRestoration.rung_of``). What lies nearer than the rung it is restored at is
over-corrected (its red raised most), what lies farther stays veiled, so a wrong rung mostly
yields blobs whose size does not match it.

Assumptions (docs/water.md): the water's coefficients are known to the detector (a calibration
of the pool, the level's own numbers here); the target's range is within the ladder.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from odin_mj.perception.water import WaterLevel

__all__ = ["RESTORATION_RANGES_M", "WaterRestoration"]

#: The candidate ranges, m: 1 to 16 m, 2^(1/4) apart (17 rungs).
RESTORATION_RANGES_M: tuple[float, ...] = tuple(2.0 ** (k / 4.0) for k in range(17))
#: The most a restoration may amplify a channel (1 / t_c): one grey level of the camera's
#: quantization becomes this many. Rungs farther than ``ln(MAX_GAIN) / c_c`` in any channel are
#: left out: there the red of the target is below the image's own noise, and the veil's
#: quantization, amplified, turns the open water red (the false positives that set it:
#: docs/water.md, "Restoration").
MAX_GAIN = 32.0
#: The least saturation (OpenCV's 8-bit HSV) of a restored target pixel: restored at its own
#: range the target is its own saturated red again (about 230 in the pool's light; 150-200 half
#: a rung off), while the pool's walls and floor restored at a range they do not lie at turn a
#: dull red (95-110 measured in the ``dim`` water), which the detector's own threshold (90)
#: lets through.
RESTORED_MIN_SATURATION = 150


class WaterRestoration:
    """The restoration of one water level at each rung of a ladder of ranges (module docstring).

    Attributes:
        level: the water (its beam attenuation c and veiling light B).
        ranges_m: the rungs, m, increasing: those of the ladder given within ``max_gain``.
        max_gain: the largest amplification of a channel allowed (``MAX_GAIN``).
        min_saturation: the least saturation of a restored target pixel
            (``RESTORED_MIN_SATURATION``; the detector's own threshold if that is higher).
        luts: (rungs, 256, 1, 3) uint8: rung k's lookup table per channel (``cv2.LUT``).
    """

    def __init__(
        self,
        level: WaterLevel,
        ranges_m: Sequence[float] = RESTORATION_RANGES_M,
        max_gain: float = MAX_GAIN,
        min_saturation: int = RESTORED_MIN_SATURATION,
    ) -> None:
        if not isinstance(level, WaterLevel):
            raise TypeError(f"level must be a WaterLevel, got {type(level).__name__}")
        if level.is_clear:
            raise ValueError("clear water has nothing to restore")
        r = np.asarray(ranges_m, dtype=float)
        if r.ndim != 1 or r.size < 1 or not np.all(np.isfinite(r)) or not np.all(r > 0):
            raise ValueError(f"ranges_m must be positive finite metres, got {ranges_m}")
        if np.any(np.diff(r) <= 0):
            raise ValueError(f"ranges_m must increase, got {ranges_m}")
        if not 1.0 <= max_gain < math.inf:  # NaN fails this too
            raise ValueError(f"max_gain must be finite and >= 1, got {max_gain}")
        c = np.asarray(level.beam_attenuation_per_m, dtype=float)
        r = r[np.exp(c.max() * r) <= max_gain]
        if r.size == 0:
            raise ValueError(
                f"no range of {ranges_m} restores {level.name!r} water within a gain of {max_gain}"
            )
        if isinstance(min_saturation, bool) or not isinstance(min_saturation, int):
            raise TypeError(f"min_saturation must be an int, got {min_saturation!r}")
        if not 0 <= min_saturation <= 255:
            raise ValueError(f"min_saturation must be in [0, 255], got {min_saturation}")
        self.level, self.max_gain = level, float(max_gain)
        self.min_saturation = min_saturation
        self.ranges_m = tuple(float(x) for x in r)
        veil = 255.0 * np.asarray(level.veiling_rgb, dtype=float)
        values = np.arange(256, dtype=float)[:, None]  # (256, 1) the channel's value
        luts = []
        for d in self.ranges_m:
            t = np.exp(-c * d)  # (3,)
            restored = (values - veil * (1.0 - t)) / t  # (256, 3)
            luts.append(np.clip(np.rint(restored), 0, 255).astype(np.uint8)[:, None, :])
        self.luts = np.stack(luts)
        # Rung k takes the ranges between the geometric midpoints to its neighbours; the last
        # as far beyond it as its midpoint below (a blob farther than that is not restored by
        # any rung: the ladder stops where the gain would pass its limit).
        mids = np.sqrt(r[1:] * r[:-1])
        top = r[-1] * (r[-1] / mids[-1] if mids.size else 2.0**0.125)
        self._edges = np.concatenate([[0.0], mids, [top]])

    def restored(self, rgb: np.ndarray, rung: int) -> np.ndarray:
        """Frame `rgb` (H x W x 3 uint8) restored as if all of it lay at rung `rung`'s range."""
        return cv2.LUT(rgb, self.luts[rung])

    def rung_of(self, range_m: float) -> int:
        """The rung whose band holds `range_m` (m), the nearest rung in ratio; -1 beyond the
        last rung's band."""
        k = int(np.searchsorted(self._edges, range_m, side="right") - 1)
        return k if k < len(self.ranges_m) else -1
