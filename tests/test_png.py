"""The exporters' PNGs (plugins/dcs_export/png.py): the pixels round-trip, and a file already in
place is kept only when it holds the same pixels untouched."""

import cv2
import numpy as np

from dcs_export import png


def _image(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (64, 48, 3), dtype=np.uint8)


def test_the_pixels_round_trip_and_the_stamp_is_a_text_chunk():
    data = png.encoded(_image(0))
    assert np.array_equal(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED), _image(0))
    kinds = [kind for kind, _ in png._chunks(data)]
    assert kinds[:2] == [b"IHDR", b"tEXt"] and kinds[-1] == b"IEND"


def test_a_file_in_place_is_kept_only_with_the_same_pixels_untouched(tmp_path):
    f = tmp_path / "t.png"
    f.write_bytes(png.encoded(_image(0)))
    assert png.encoded(_image(0), f) == f.read_bytes()
    assert np.array_equal(cv2.imdecode(np.frombuffer(png.encoded(_image(1), f), np.uint8), cv2.IMREAD_UNCHANGED),
                          _image(1))
    # re-saved by another program, stamp kept: its image data no longer matches, so it is encoded anew
    edited = _image(0).copy()
    edited[0, 0] = 0
    other = cv2.imencode(".png", edited, [cv2.IMWRITE_PNG_COMPRESSION, 9])[1].tobytes()
    stamp = next(c for c in png._chunks(f.read_bytes()) if c[0] == b"tEXt")
    f.write_bytes(other[:33] + png._chunk(*stamp) + other[33:])
    again = png.encoded(_image(0), f)
    assert again != f.read_bytes()
    assert np.array_equal(cv2.imdecode(np.frombuffer(again, np.uint8), cv2.IMREAD_UNCHANGED), _image(0))
    # a PNG with no stamp, and a file that is no PNG, are encoded anew
    f.write_bytes(cv2.imencode(".png", _image(0))[1].tobytes())
    assert png.encoded(_image(0), f) != f.read_bytes()
    f.write_bytes(b"not a png")
    assert png.encoded(_image(0), f).startswith(png.SIGNATURE)
