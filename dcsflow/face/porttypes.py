"""The port types of capture and faces: images, depth, calibrations, point clouds, scans,
meshes, landmarks, FAPs and the rest the built-in plugins pass between them. The ``dcs_types``
plugin registers them; a production's plugin may use them as they are.

Each type the store keeps in fixed point (a ``step``) declares its ``Bounds``, the values its data
can take, and what the store does with a value outside them, each with its reason beside it: a
depth outside is a hole (no measurement), a position or a normal outside is refused (clamping it
would put a false point where the bound lies, which fusion, the meshers and the tracker would take
as measured), a score is clamped (past an end it means that end)."""

from __future__ import annotations

from dcsflow import Bounds, Field, PortType

#: the precision the store keeps of measured positions and depths: rounding moves one by at most
#: 0.005 mm, far below stereo's error on a capture rig and a TSDF voxel (docs/store.md gives what
#: it changes downstream); fitted meshes and landmarks are kept exact
DEPTH_STEP_MM = 0.01
#: the precision of unit vectors and confidences in [0, 1] (a normal turns by at most 0.06 degrees)
UNIT_STEP = 0.001
#: the farthest a measured depth or position lies from the rig, in mm: a kilometre, far past any
#: subject of a capture rig (a face at a metre, a room-sized scene of a few metres) and 1e8 steps
#: of 0.01 mm, within the 2.1e9 that 32 bits hold
FARTHEST_MM = 1e6

#: depth along a camera's axis: positive, and 0 is a hole (docs/stereo.md: "0 where unknown"; the
#: synthetic rig's true depth marks unseen pixels so too), so a NaN is stored as 0. Outside is a
#: hole: a negative depth lies behind the camera and one past a kilometre (an infinity among them)
#: is a disparity of almost nothing, the background of a real scene beyond the rig's reach; neither
#: is a measurement, and the warning counts them
DEPTH_BOUNDS = Bounds(0.0, FARTHEST_MM, "hole", hole=0.0)
#: a measured position in the rig frame (a point, a scan's vertex): within a kilometre of the rig
#: each way. Outside is refused: there are no holes, since a point that is not measured is left
#: out of its frame (the types are ragged; the store cannot leave out one element of a frame, which
#: its other fields and the faces that index it go with), so a NaN is refused too
POSITION_BOUNDS = Bounds(-FARTHEST_MM, FARTHEST_MM, "refuse")
#: a unit normal's components lie in [-1, 1]. Outside is refused: such a vector is not a unit one
#: (not normalised, or a zero vector divided by its length), and clamping a component would not
#: make it one; a point without a normal is left out, so a NaN is refused
NORMAL_BOUNDS = Bounds(-1.0, 1.0, "refuse")
#: a confidence in [0, 1]: 0 none, 1 full. Outside is clamped: a weighting that lands past an end
#: means that end, and the warning counts them; a NaN is refused (no confidence is 0)
CONFIDENCE_BOUNDS = Bounds(0.0, 1.0, "clamp")

PORT_TYPES: tuple[PortType, ...] = (
    PortType("table", "static", "a generic JSON value for the whole take"),
    PortType("files", "file", "files written into the run's output folder"),
    PortType("mesh.sequence", "frames", "vertex positions of a fixed-topology mesh per frame",
             "float32", ("V", 3), units="mm"),
    PortType("mesh.topology", "static", "faces (and UVs) of a fixed-topology mesh: a dict of arrays"),
    PortType("mesh.shapes", "static", "blend shapes of a fixed-topology mesh: {deltas: [S, V, 3] float32 mm, and "
             "optionally neutral: [V, 3], the mesh they apply to} (their names are the labels of the weights that "
             "drive them)"),
    PortType("mesh.colours", "static", "an RGB colour per vertex of a fixed-topology mesh: [V, 3] uint8"),
    PortType("landmarks", "frames", "3D landmark positions per frame (NaN where unknown)",
             "float32", ("L", 3), units="mm"),
    PortType("landmarks.frame", "static", "the landmarks of one frame: JSON {frame, labels, xyz [L][3] mm}; from "
             "landmarks.place also its confidence, checks and the head's fit (fit.FitState as a vector)"),
    PortType("landmarks.confidence", "frames", "confidence in [0, 1] of each landmark per frame",
             "float32", ("L",)),
    PortType("landmarks.tracks", "frames", "2D tracks of each landmark per frame [colour cameras, L, 4]: pixel x, y, "
             "its uncertainty (px) and quality in [0, 1]; NaN where a camera has no good track", "float32",
             ("C", "L", 4)),
    PortType("pose", "frames", "rigid head pose per frame: 4x4 matrix, head to rig", "float64", (4, 4), units="mm"),
    PortType("faps", "frames", "MPEG-4 facial animation parameter values per frame (68)", "int32", (68,)),
    PortType("fap.mask", "static", "which of the 68 MPEG-4 FAPs a stream gives: a list of 68 booleans"),
    PortType("fapu", "static", "the neutral face FAPs are measured against: FAP units (mm), pivot, head axes "
             "and the mask of FAPs given (JSON)"),
    PortType("images.mono", "frames", "monochrome camera images per frame [cameras, H, W]", "uint8", ("C", "H", "W")),
    PortType("images.colour", "frames", "colour camera images per frame [cameras, H, W, 3]", "uint8", ("C", "H", "W", 3)),
    PortType("depth", "frames", "depth maps per frame [cameras, H, W], 0 where unknown", "float32", ("C", "H", "W"),
             units="mm", step=DEPTH_STEP_MM, bounds=DEPTH_BOUNDS),
    PortType("texture", "frames", "a UV texture atlas per frame [tiles, S, S, 3] (UDIM tiles, rows from the top of "
             "each tile, sRGB or linear as its node says); uint8, or uint16 for 16-bit", "uint8", ("T", "S", "S", 3)),
    PortType("texture.source", "frames", "where each texel of a texture came from [tiles, S, S]: 0 filled from its "
             "neighbours (or off the mesh), k the colour camera k - 1 with the largest weight", "uint8",
             ("T", "S", "S")),
    PortType("texture.info", "static", "what a texture atlas is: {tiles: its UDIM tiles in order, size, bit_depth, "
             "colour_space: srgb | linear, cameras: the colour cameras its stats name}"),
    PortType("calibration", "static", "camera intrinsics, distortion and extrinsics (docs/sources.md)"),
    PortType("calibration.board", "static", "a calibration board: kind, squares, sizes (dcsflow.face.board)"),
    PortType("board.pose", "frames", "a calibration board's pose per frame: 4x4, board frame to rig", "float64",
             (4, 4), units="mm"),
    PortType("calibration.report", "static", "how well a calibration fits its take: per camera the "
             "reprojection RMS, frames used, coverage and warnings (JSON)"),
    PortType("pointcloud", "ragged", "points per frame with colour, normal and confidence", fields=(
        Field("xyz", "float32", (3,), DEPTH_STEP_MM, POSITION_BOUNDS), Field("rgb", "uint8", (3,)),
        Field("normal", "float32", (3,), UNIT_STEP, NORMAL_BOUNDS),
        Field("confidence", "float32", (), UNIT_STEP, CONFIDENCE_BOUNDS),
        Field("pod", "uint8"))),
    PortType("scan", "ragged", "a triangle mesh per frame with vertex colours", fields=(
        Field("vertices", "float32", (3,), DEPTH_STEP_MM, POSITION_BOUNDS), Field("faces", "int32", (3,)), Field("rgb", "uint8", (3,)))),
    PortType("scan.colours", "ragged", "an RGB colour per vertex of each frame's scan, in the scan's vertex order",
             fields=(Field("rgb", "uint8", (3,)),)),
)


def named(name: str) -> PortType:
    """The port type of that name."""
    return next(t for t in PORT_TYPES if t.name == name)
