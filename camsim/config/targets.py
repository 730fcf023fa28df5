"""The targets in the scene: checkerboards, emitters, the ColorChecker, edges and the coded boards (ChArUco,
AprilGrid), each placed by a position and a rotation and optionally moving; ``Target`` is their union, told apart
by ``type``.
"""
from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, field_validator, model_validator

from camsim.optics import boards as board_geometry

from .base import Angle, Place, Problem, Strict
from .scene import IlluminationConfig

class _Placed(Strict):
    position_m: Place = Field((0.0, 0.0, 0.0), description="Origin of the target frame in the world, metres.")
    rotation_deg: tuple[Angle, Angle, Angle] = Field((0.0, 0.0, 0.0), description="Rotation about world x, y, z "
                                                                                  "(applied x first), deg.")
    velocity_m_per_s: tuple[Annotated[float, Field(ge=-1e4, le=1e4)], Annotated[float, Field(ge=-1e4, le=1e4)],
                            Annotated[float, Field(ge=-1e4, le=1e4)]] = Field(
        (0.0, 0.0, 0.0), description="Velocity during the exposure, world frame, m/s (rendered in "
                                     "motion.subframes sub-frames).")


Reflectance = Annotated[float, Field(ge=0, le=1)]
Size = Annotated[float, Field(gt=0, le=1e4)]


class CheckerboardTarget(_Placed):
    """Printed checkerboard; inner corner (i, j) at (i, j) * square in its frame, face towards -z."""

    type: Literal["checkerboard"]
    inner_corners: tuple[Annotated[int, Field(ge=2, le=200)], Annotated[int, Field(ge=2, le=200)]] = Field(
        (9, 6), description="Inner corners [columns, rows]; one even and one odd make the orientation unique.")
    square_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(25.0, description="Square size, millimetres.")
    margin_squares: Annotated[int, Field(ge=1, le=100)] = Field(1, description="White border width, in squares.")
    white_reflectance: Reflectance = Field(0.85, description="Diffuse reflectance of the white squares (flat).")
    black_reflectance: Reflectance = Field(0.04, description="Diffuse reflectance of the black squares (flat).")


class EmitterTarget(_Placed):
    """A uniform Lambertian emitter (flat field, light box) facing -z of its frame."""

    type: Literal["emitter"]
    size_m: tuple[Size, Size] = Field((1.0, 1.0), description="Width and height, metres.")
    illuminant: str = Field("D65", description="colour-science illuminant giving the spectrum.")
    luminance_cd_m2: Annotated[float, Field(ge=1e-6, le=1e9)] = Field(100.0, description="Luminance, cd/m^2 "
                                                                                         "(1e-6 to 1e9).")

    _known_illuminant = field_validator("illuminant")(IlluminationConfig._known_illuminant.__func__)


class ColorCheckerTarget(_Placed):
    """The 24-patch ColorChecker (6 columns x 4 rows, dark skin top-left, face towards -z of its frame, centred on
    its origin): each patch a diffuse rectangle with the chart's spectral reflectance from colour-science."""

    type: Literal["colorchecker"]
    chart: Literal["BabelColor Average", "ColorChecker N Ohta"] = Field(
        "BabelColor Average", description="colour-science spectral reflectance set (colour.SDS_COLOURCHECKERS).")
    patch_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(40.0, description="Patch side, millimetres.")
    gap_mm: Annotated[float, Field(ge=0, le=1e5)] = Field(7.0, description="Gap between patches, millimetres.")
    border_mm: Annotated[float, Field(ge=0, le=1e5)] = Field(12.0, description="Board border around the patches, "
                                                                               "mm.")
    background_reflectance: Reflectance = Field(
        0.03, description="Diffuse reflectance of the (black) board between the patches (flat).")


class EdgeTarget(_Placed):
    """A straight reflectance edge (the slanted-edge target of ISO 12233, and the blur-circle target): a
    rectangle facing -z of its frame, dark on the side x < y tan(edge_angle) and bright on the other."""

    type: Literal["edge"]
    size_m: tuple[Size, Size] = Field((0.2, 0.2), description="Width and height, metres.")
    edge_angle_deg: Annotated[float, Field(gt=-45, lt=45)] = Field(
        5.0, description="Angle of the edge from the target's y axis, degrees, through its centre; the rectangle "
                         "stays axis-aligned (a few degrees: the slanted edge of ISO 12233).")
    dark_reflectance: Reflectance = Field(0.05, description="Diffuse reflectance of the dark half (x < 0, flat).")
    bright_reflectance: Reflectance = Field(0.8, description="Diffuse reflectance of the bright half (x > 0, "
                                                             "flat).")


class _CodedBoard(_Placed):
    """What the coded boards share: a white border and flat black and white reflectances."""

    margin_mm: Annotated[float, Field(ge=0, le=1e5)] = Field(10.0, description="White border, millimetres (rounded "
                                                                               "to whole texels).")
    white_reflectance: Reflectance = Field(0.85, description="Diffuse reflectance of white (flat).")
    black_reflectance: Reflectance = Field(0.04, description="Diffuse reflectance of black (flat).")


class CharucoTarget(_CodedBoard):
    """OpenCV ChArUco board (cv2.aruco.CharucoBoard, OpenCV >= 4.6 layout; camsim.optics.boards): squares of side
    square_mm, the top-left one black, ArUco markers in the white squares; origin at the top-left outer corner,
    chessboard corner ids row by row. Drawn exactly: the marker cells must fall on whole texels."""

    type: Literal["charuco"]
    squares: tuple[Annotated[int, Field(ge=3, le=100)], Annotated[int, Field(ge=3, le=100)]] = Field(
        (10, 7), description="Squares [columns, rows] (OpenCV's squaresX, squaresY).")
    square_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(25.0, description="Square side, millimetres.")
    marker_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(18.75, description="Marker side, millimetres "
                                                                                "(less than square_mm).")
    dictionary: Literal[tuple(board_geometry.ARUCO_DICTIONARIES)] = Field(
        "DICT_4X4_50", description="OpenCV predefined ArUco dictionary of the markers.")
    first_id: Annotated[int, Field(ge=0, le=100000)] = Field(0, description="Id of the first marker.")

    @model_validator(mode="after")
    def _drawable(self):
        if not self.marker_mm < self.square_mm:
            raise Problem(("marker_mm",), f"must be less than square_mm ({self.square_mm:g}); got {self.marker_mm:g}")
        bits, size = board_geometry.ARUCO_DICTIONARIES[self.dictionary]
        need = self.first_id + board_geometry.charuco_marker_count(self.squares)
        if need > size:
            raise Problem(("squares",), f"needs marker ids up to {need - 1}; {self.dictionary} has {size} (ids "
                          f"0-{size - 1}): use fewer squares, a lower first_id or a larger dictionary")
        if board_geometry.charuco_texels_per_square(self.square_mm, self.marker_mm, bits) is None:
            raise Problem(("marker_mm",), f"marker_mm / square_mm = {self.marker_mm / self.square_mm:.6g} puts the "
                          f"marker's {bits + 2} cells off whole texels (up to {board_geometry.MAX_TEXELS} per square); "
                          "use a simple ratio such as 0.75 or 0.8")
        return self


class AprilGridTarget(_CodedBoard):
    """Kalibr's AprilGrid of AprilTag 36h11 tags (camsim.optics.boards: Kalibr's point order and coordinates, in
    camsim's frame (X, -Y, 0) with tag 0 at the bottom-left). Detected with OpenCV's DICT_APRILTAG_36h11."""

    type: Literal["aprilgrid"]
    tags: tuple[Annotated[int, Field(ge=1, le=100)], Annotated[int, Field(ge=1, le=100)]] = Field(
        (6, 5), description="Tags [columns, rows] (Kalibr's tagCols, tagRows).")
    tag_size_mm: Annotated[float, Field(gt=0, le=1e5)] = Field(30.0, description="Tag side edge to edge of its "
                                                                                 "black border (Kalibr's tagSize), mm.")
    tag_spacing: Annotated[float, Field(gt=0, le=10)] = Field(0.3, description="Gap between tags as a fraction of "
                                                                               "the tag size (Kalibr's tagSpacing).")
    first_id: Annotated[int, Field(ge=0, le=586)] = Field(0, description="Id of tag 0 (36h11 has ids 0-586).")
    corner_squares: bool = Field(False, description="Draw Kalibr's black squares in the gaps' crossings. They touch "
                                                    "the tag corners: OpenCV's detector finds the tags when they are "
                                                    "large in the image and loses most when small (fisheye).")

    @model_validator(mode="after")
    def _drawable(self):
        count = self.tags[0] * self.tags[1]
        size = board_geometry.ARUCO_DICTIONARIES[board_geometry.APRILGRID_DICTIONARY][1]
        if self.first_id + count > size:
            raise Problem(("tags",), f"needs tag ids up to {self.first_id + count - 1}; AprilTag 36h11 has ids "
                          f"0-{size - 1}")
        if board_geometry.aprilgrid_texels_per_cell(self.tag_spacing) is None:
            raise Problem(("tag_spacing",), f"{self.tag_spacing:g} x 8 cells is not a whole number of texels (up to "
                          f"{board_geometry.MAX_TEXELS} per cell); use a ratio such as 0.25 or 0.3")
        return self


Target = Annotated[Union[CheckerboardTarget, EmitterTarget, ColorCheckerTarget, EdgeTarget, CharucoTarget,
                         AprilGridTarget], Field(discriminator="type")]
TARGET_TYPES = {"checkerboard": CheckerboardTarget, "emitter": EmitterTarget, "colorchecker": ColorCheckerTarget,
                "edge": EdgeTarget, "charuco": CharucoTarget, "aprilgrid": AprilGridTarget}
CORNER_TARGETS = ("checkerboard", "charuco", "aprilgrid")
