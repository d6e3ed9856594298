"""The port types of maps in a mesh's UV atlas that are not colour: a displacement map and the
mask of where it was measured (``texture.displacement``).

A displacement is kept to a micrometre, a tenth of the finest detail a stereo scan holds and far
below its noise (0.1 to 0.2 mm). Its bounds are a decimetre each way, twice the farthest a node
may look along the normal (``texture.displacement``'s ``max_mm`` reaches 50 mm); outside is
refused: a filled map only holds values of hits, so one beyond is the node's mistake, and the map
has no holes to make of it (the mask says where it was measured)."""

from dcsflow import Bounds, PortType

#: the precision the store keeps of a displacement (mm)
DISPLACEMENT_STEP_MM = 0.001
DISPLACEMENT_BOUNDS = Bounds(-100.0, 100.0, "refuse")

MAP_TYPES = (
    PortType("texture.displacement", "frames", "a displacement map per frame [tiles, S, S] in a mesh's UV atlas (UDIM "
             "tiles, rows from the top of each tile): mm along the mesh's normal, positive outwards; filled where "
             "not measured (its texture.mask says where it was)", "float32", ("T", "S", "S"), units="mm",
             step=DISPLACEMENT_STEP_MM, bounds=DISPLACEMENT_BOUNDS),
    PortType("texture.map_info", "static", "what a map atlas is: {tiles: its UDIM tiles in the order of the maps' "
             "first dimension, size: texels a side}"),
    PortType("texture.mask", "frames", "where a map of a UV atlas was measured [tiles, S, S]: 1 measured, 0 filled "
             "from its neighbours (or off the mesh)", "uint8", ("T", "S", "S")),
)
