"""Apple ARKit's 52 blend-shape names, and matching weights between shape sets by name.

ARKIT_52 is in the column order of Epic's Live Link Face CSV (after Timecode and BlendShapeCount,
before the head and eye angles), the order Unreal's ARKit Live Link source numbers them in. Names
match when their keys match: case and separators ignored, and the side suffixes ``_L``/``_R``,
``Left``/``Right`` read the same, as the ICT FaceKit names its ARKit shapes (``eyeBlink_L`` is
ARKit's ``eyeBlinkLeft``; left is the subject's own). Where one side has a shape split in two
(ICT's ``browInnerUp_L``/``_R``, ``cheekPuff_L``/``_R``) and the other one shape, the single
weight is the mean of the halves, and a single weight drives both halves.
"""

from __future__ import annotations

import re

import numpy as np

ARKIT_52 = (
    "EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft", "EyeLookOutLeft", "EyeLookUpLeft", "EyeSquintLeft",
    "EyeWideLeft", "EyeBlinkRight", "EyeLookDownRight", "EyeLookInRight", "EyeLookOutRight", "EyeLookUpRight",
    "EyeSquintRight", "EyeWideRight", "JawForward", "JawRight", "JawLeft", "JawOpen", "MouthClose", "MouthFunnel",
    "MouthPucker", "MouthRight", "MouthLeft", "MouthSmileLeft", "MouthSmileRight", "MouthFrownLeft",
    "MouthFrownRight", "MouthDimpleLeft", "MouthDimpleRight", "MouthStretchLeft", "MouthStretchRight",
    "MouthRollLower", "MouthRollUpper", "MouthShrugLower", "MouthShrugUpper", "MouthPressLeft", "MouthPressRight",
    "MouthLowerDownLeft", "MouthLowerDownRight", "MouthUpperUpLeft", "MouthUpperUpRight", "BrowDownLeft",
    "BrowDownRight", "BrowInnerUp", "BrowOuterUpLeft", "BrowOuterUpRight", "CheekPuff", "CheekSquintLeft",
    "CheekSquintRight", "NoseSneerLeft", "NoseSneerRight", "TongueOut",
)
SIDES = ("left", "right")


def key(name: str) -> str:
    """The name as matching sees it: ``eyeBlink_L``, ``EyeBlinkLeft`` and ``eye_blink_left`` are
    all ``eyeblinkleft``."""
    sided = re.sub(r"[_.\- ]([LR])$", lambda m: "left" if m[1] == "L" else "right", name)
    return re.sub(r"[^a-z0-9]", "", sided.lower())


def matrix(source: tuple[str, ...], target: tuple[str, ...]) -> tuple[np.ndarray, list[str]]:
    """M [len(source), len(target)] so that target weights = source weights @ M, and the target
    names no source shape drives (they stay 0)."""
    keys = {key(n): i for i, n in enumerate(source)}
    m = np.zeros((len(source), len(target)))
    unmatched = []
    for j, name in enumerate(target):
        k = key(name)
        halves = [keys.get(k + side) for side in SIDES]
        whole = next((keys[k[:-len(side)]] for side in SIDES if k.endswith(side) and k[:-len(side)] in keys), None)
        if k in keys:
            m[keys[k], j] = 1.0
        elif None not in halves:
            m[halves, j] = 0.5
        elif whole is not None:
            m[whole, j] = 1.0
        else:
            unmatched.append(name)
    return m, unmatched


def duplicates(names: tuple[str, ...]) -> list[str]:
    """Names whose keys another name of the set has already (``JawOpen`` beside ``jawOpen``)."""
    seen, out = set(), []
    for n in names:
        if key(n) in seen:
            out.append(n)
        seen.add(key(n))
    return out
