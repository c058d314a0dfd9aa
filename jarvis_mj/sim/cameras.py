"""Depth camera models as data: the sensors people build handover cells with (issue 30).

Each :class:`CameraModel` is a resolution, a pinhole (square pixels, the principal point at the
image centre: MuJoCo's camera), range limits and a noise model (:class:`~jarvis_mj.sim.sensors.
DepthNoise`) from a cited characterisation. A scenario picks one with ``[scene.camera] model =
"..."``; explicit ``width``/``height``/``fy_px`` and ``[depth_noise]`` fields still override the
preset's. The focal length is the one the datasheet's vertical field of view gives at that
resolution (``fy = h / 2 / tan(VFOV / 2)``).

Noise forms (:class:`DepthNoise`): structured light and active stereo measure disparity, so
the axial error grows with depth squared (``sigma_at_1m_m · z²``) and so does the depth step
(``quantization_at_1m_m · z²``); time-of-flight error grows slowly with depth
(``sigma_const_m + sigma_linear_m · z + sigma_at_1m_m · z²``, Fankhauser et al.'s form).
Holes: a stereo camera loses the band beside a near edge that one imager cannot see
(``edge_dropout`` high), a time-of-flight camera loses or smears its mixed pixels at depth
jumps (modelled as dropout).

Sources:

* Kinect v1 (structured light, 640 × 480 and the QVGA mode 320 × 240): f = 525 px at VGA, the
  OpenNI/ROS default calibration; the random error grows quadratically with depth, about 1.5 mm
  at 1 m to 4 cm at 5 m (Khoshelham & Oude Elberink, "Accuracy and resolution of Kinect depth
  data for indoor mapping applications", Sensors 12(2), 2012). This is the project's default
  camera, unchanged.
* Kinect v2 (time of flight, 512 × 424, 70.6° × 60° FoV, 0.5-4.5 m): Microsoft's specification;
  axial noise σ = 1.5 − 0.5 z + 0.3 z² mm (z in m; the angle term left out): Fankhauser et al.,
  "Kinect v2 for mobile robot navigation: evaluation and modeling", ICAR 2015.
* Azure Kinect DK (time of flight): NFOV unbinned 640 × 576 (75° × 65°, 0.5-3.86 m) and NFOV
  2 × 2 binned 320 × 288 (0.5-5.46 m): Microsoft, "Azure Kinect DK hardware specifications";
  its random error bound (σ ≤ 17 mm) is a worst case, measured noise is millimetres
  (Tölgyessy et al., "Evaluation of the Azure Kinect and its comparison to Kinect V1 and Kinect
  V2", Sensors 21(2), 2021): here Kinect v2's form, binning's 4-pixel average halving it.
* Intel RealSense D435 (active stereo, 848 × 480, 87° × 58°, baseline 50 mm) and D415 (1280 ×
  720, 65° × 40°, baseline 55 mm): Intel RealSense D400 series datasheet; depth RMS error =
  z² · subpixel / (f · baseline) with the typical subpixel 0.08 (Grunnet-Jepsen et al., Intel,
  "Tuning depth cameras for best performance"): 3.6 mm at 1 m for the D435 at 848 × 480, 1.5 mm
  for the D415 at 1280 × 720; minimum depth 0.2 m (D435) and 0.45 m (D415); holes beside edges.
* Orbbec Astra (structured light, 640 × 480, 60° × 49.5°, 0.6-8 m, ±3 mm at 1 m): Orbbec Astra
  series datasheet; quadratic growth as the Kinect v1's.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from jarvis_mj.errors import ConfigError
from jarvis_mj.sim.sensors import DepthNoise

__all__ = ["CAMERA_MODELS", "DEFAULT_CAMERA_MODEL", "CameraModel", "camera_model"]


def _fy(height: int, vfov_deg: float) -> float:
    return 0.5 * height / math.tan(math.radians(0.5 * vfov_deg))


@dataclass(frozen=True)
class CameraModel:
    """One depth sensor: resolution [px], focal length [px], noise and range, and its kind
    (``structured_light``, ``time_of_flight``, ``active_stereo``); ``source`` cites them."""

    name: str
    kind: str
    width: int
    height: int
    fy_px: float
    noise: DepthNoise = field(default_factory=DepthNoise)
    source: str = ""

    def camera_fields(self) -> dict[str, Any]:
        """The ``[scene.camera]`` fields this model sets."""
        return {"width": self.width, "height": self.height, "fy_px": self.fy_px}

    def noise_fields(self) -> dict[str, Any]:
        """The ``[depth_noise]`` fields this model sets."""
        return asdict(self.noise)


def _stereo_sigma_1m(
    width: int, hfov_deg: float, baseline_m: float, subpixel: float = 0.08
) -> float:
    f = 0.5 * width / math.tan(math.radians(0.5 * hfov_deg))
    return subpixel / (f * baseline_m)


CAMERA_MODELS: dict[str, CameraModel] = {
    m.name: m
    for m in (
        CameraModel(
            "kinect_v1", "structured_light", 640, 480, 525.0, DepthNoise(),
            "Khoshelham & Oude Elberink 2012; OpenNI's 525 px",
        ),
        CameraModel(
            "kinect_v1_qvga", "structured_light", 320, 240, 262.5, DepthNoise(),
            "Kinect v1 at 320 x 240 (the same optics, half the focal length in pixels)",
        ),
        CameraModel(
            "kinect_v2", "time_of_flight", 512, 424, _fy(424, 60.0),
            DepthNoise(
                sigma_at_1m_m=0.0003, sigma_linear_m=-0.0005, sigma_const_m=0.0015,
                quantization_at_1m_m=0.0, edge_dropout=0.5, min_range_m=0.5, max_range_m=4.5,
            ),
            "Microsoft Kinect v2 specification; Fankhauser et al. 2015",
        ),
        CameraModel(
            "azure_kinect_nfov", "time_of_flight", 640, 576, _fy(576, 65.0),
            DepthNoise(
                sigma_at_1m_m=0.0003, sigma_linear_m=-0.0005, sigma_const_m=0.0015,
                quantization_at_1m_m=0.0, edge_dropout=0.5, min_range_m=0.5, max_range_m=3.86,
            ),
            "Azure Kinect DK hardware specifications (NFOV unbinned); Tölgyessy et al. 2021",
        ),
        CameraModel(
            "azure_kinect_nfov_binned", "time_of_flight", 320, 288, _fy(288, 65.0),
            DepthNoise(
                sigma_at_1m_m=0.00015, sigma_linear_m=-0.00025, sigma_const_m=0.00075,
                quantization_at_1m_m=0.0, edge_dropout=0.5, min_range_m=0.5, max_range_m=5.46,
            ),
            "Azure Kinect DK hardware specifications (NFOV 2x2 binned); Tölgyessy et al. 2021",
        ),
        CameraModel(
            "realsense_d435", "active_stereo", 848, 480, _fy(480, 58.0),
            DepthNoise(
                sigma_at_1m_m=_stereo_sigma_1m(848, 87.0, 0.050), quantization_at_1m_m=0.0,
                edge_dropout=0.8, min_range_m=0.2, max_range_m=10.0,
            ),
            "Intel RealSense D400 datasheet; Grunnet-Jepsen et al. (Intel), depth RMS error",
        ),
        CameraModel(
            "realsense_d415", "active_stereo", 1280, 720, _fy(720, 40.0),
            DepthNoise(
                sigma_at_1m_m=_stereo_sigma_1m(1280, 65.0, 0.055), quantization_at_1m_m=0.0,
                edge_dropout=0.8, min_range_m=0.45, max_range_m=10.0,
            ),
            "Intel RealSense D400 datasheet; Grunnet-Jepsen et al. (Intel), depth RMS error",
        ),
        CameraModel(
            "orbbec_astra", "structured_light", 640, 480, _fy(480, 49.5),
            DepthNoise(sigma_at_1m_m=0.002, min_range_m=0.6, max_range_m=8.0),
            "Orbbec Astra series datasheet (+-3 mm at 1 m)",
        ),
    )
}  # fmt: skip
"""The presets, by the name ``[scene.camera] model`` takes."""

DEFAULT_CAMERA_MODEL = "kinect_v1"


def camera_model(name: str) -> CameraModel:
    """The preset named ``name``; a :class:`ConfigError` naming the accepted ones otherwise."""
    try:
        return CAMERA_MODELS[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"scene.camera.model must be one of {sorted(CAMERA_MODELS)}; got {name!r}"
        ) from None
