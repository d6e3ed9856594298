"""One-channel OpenEXR images, as the exporters write them: a scanline image, lossless ZIP
compression, float (32-bit) or half (16-bit) pixels, written with the OpenEXR project's own Python
binding (``openexr``)."""

from __future__ import annotations

import numpy as np

#: the EXR pixel types an image can be written in
EXR_PIXELS = {"float": np.float32, "half": np.float16}


def write_exr(path, image: np.ndarray, pixel_type: str, channel: str = "Z") -> None:
    """An image [H, W] as a one-channel OpenEXR scanline image, lossless ZIP."""
    import OpenEXR  # only when writing: the plugins load with every command
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {channel: image.astype(EXR_PIXELS[pixel_type])}) as exr:
        exr.write(str(path))
