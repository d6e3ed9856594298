"""Writes the project's own .fap files beside this script, one for each dialect of the Greta and
VREng players (whose sample files are GPL and stay out of the repository):

    python data/fap-files/make_dialect_files.py

Each file is a short, smooth movement of a few named FAPs, made from sines, written as text with
the player's layout: mask width, separator, line ending, version, frame numbering, and how FAP 1
(the viseme) is written. It uses nothing of dcsflow: the files test dcsflow's reader.
"""

from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
N_FAPS = 68
UNIDIRECTIONAL = {3, 14, 41, 42, 47}   # FAPs that never go below 0


def rise_and_fall(frame: int, frames: int, peak: float) -> int:
    """0 at the first and last frame, ``peak`` in the middle (half a sine)."""
    return round(peak * math.sin(math.pi * frame / (frames - 1)))


def wave(frame: int, frames: int, amplitude: float, cycles: float, phase: float) -> int:
    return round(amplitude * math.sin(2 * math.pi * cycles * frame / frames + phase))


def write(name: str, header: str, frames: list[dict[int, int]], *, mask_entries: int = N_FAPS,
          separator: str = " ", newline: str = "\n", trailing: str = "", first_frame: int = 0,
          visemes: list[int] | None = None) -> None:
    """One file: the header, then per frame a mask line and a value line. ``frames`` holds the
    FAPs 3..68 each frame sets; ``visemes`` (FAP 1, written as one integer) replaces them."""
    lines = [header]
    for k, faps in enumerate(frames):
        mask = [0] * mask_entries
        for number in faps:
            mask[number - 1] = 1
        values = [first_frame + k] + [faps[number] for number in sorted(faps)]
        if visemes is not None:
            mask[0] = 1
            values = [first_frame + k, visemes[k]]
        lines.append(separator.join(map(str, mask)) + trailing)
        lines.append(separator.join(map(str, values)) + trailing)
    (HERE / name).write_bytes((newline.join(lines) + newline).encode("ascii"))


def raised_brows() -> list[dict[int, int]]:
    """Greta's layout: brows (FAPs 31-36) raised and let down over 13 frames, inner ones most."""
    n = 13
    return [{31: rise_and_fall(f, n, 220), 32: rise_and_fall(f, n, 220), 33: rise_and_fall(f, n, 160),
             34: rise_and_fall(f, n, 160), 35: rise_and_fall(f, n, 90), 36: rise_and_fall(f, n, 90)}
            for f in range(n)]


def tracked_head_turn() -> list[dict[int, int]]:
    """VREng's tracked layout: all 66 low-level FAPs every frame, 40 frames: the head turns (yaw
    0.2 rad, some pitch and roll), the jaw and lips move as in speech, every other FAP drifts."""
    n = 40
    frames = []
    for f in range(n):
        faps = {number: wave(f, n, 40, 1.0 + (number % 5) * 0.5, number * 0.7) for number in range(3, N_FAPS + 1)}
        faps[3] = abs(wave(f, n, 260, 3.0, 0.0))               # open_jaw
        faps[14] = abs(wave(f, n, 30, 1.0, 0.4))               # thrust_jaw
        faps[41] = faps[42] = abs(wave(f, n, 60, 1.0, 1.0))    # lift the cheeks
        faps[47] = 0                                           # tongue_roll
        faps[48] = wave(f, n, 8000, 1.0, 0.5)                  # head_pitch, 1e-5 rad
        faps[49] = wave(f, n, 20000, 1.0, 0.0)                 # head_yaw
        faps[50] = wave(f, n, 5000, 2.0, 0.0)                  # head_roll
        frames.append(faps)
    return frames


def smile() -> list[dict[int, int]]:
    """VREng's joy layout: brows (31-38) and outer lips (51-60) over 20 frames, a smile."""
    n = 20
    return [{31: rise_and_fall(f, n, 80), 32: rise_and_fall(f, n, 80), 33: rise_and_fall(f, n, 60),
             34: rise_and_fall(f, n, 60), 35: rise_and_fall(f, n, 40), 36: rise_and_fall(f, n, 40),
             37: rise_and_fall(f, n, -30), 38: rise_and_fall(f, n, -30),
             51: rise_and_fall(f, n, -60), 52: rise_and_fall(f, n, -40),
             53: rise_and_fall(f, n, 190), 54: rise_and_fall(f, n, 190),
             55: rise_and_fall(f, n, -50), 56: rise_and_fall(f, n, -50),
             57: rise_and_fall(f, n, -30), 58: rise_and_fall(f, n, -30),
             59: rise_and_fall(f, n, 210), 60: rise_and_fall(f, n, 210)} for f in range(n)]


def blinks() -> list[dict[int, int]]:
    """VREng's eyes layout: eyelids (19-22) closing twice and the eyeballs (23-26) looking left,
    right and down, 12 frames."""
    n = 12
    frames = []
    for f in range(n):
        lid = 1000 if f in (3, 8) else 500 if f in (2, 4, 7, 9) else 0
        frames.append({19: lid, 20: lid, 21: lid // 4, 22: lid // 4,
                       23: wave(f, n, 20000, 1.0, 0.0), 24: wave(f, n, 20000, 1.0, 0.0),
                       25: wave(f, n, 8000, 2.0, 0.0), 26: wave(f, n, 8000, 2.0, 0.0)})
    return frames


def main() -> None:
    # Greta: 69-entry masks, a header name with a space, a space at each line's end
    write("brows_69_entry_masks.fap", "2.1 raised brows 25 13", raised_brows(), mask_entries=N_FAPS + 1, trailing=" ")
    write("viseme_as_one_integer.fap", "2.1 visemes.fap 25 5", [{}] * 5, mask_entries=N_FAPS + 1, trailing=" ",
          visemes=[0, 1, 4, 9, 0])
    # VREng: version 2.0 with tabs and CRLF; 2.1 at 10 fps; 2.0 with frames numbered from 1
    write("head_turn_tabs_v2.fap", "2.0 head turn\t5\t40", tracked_head_turn(), separator="\t", newline="\r\n")
    write("smile_10fps.fap", "2.1 smile.fap 10 20", smile(), trailing=" ")
    write("blink_frames_from_1.fap", "2.0 blinks.fap 2 12", blinks(), trailing=" ", first_frame=1)


if __name__ == "__main__":
    main()
