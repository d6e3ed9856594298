"""Every picture in the docs has a command that redraws it (docs/pictures.py), and a record of when,
where and at what commit it was drawn (docs/pictures.md)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMG = ROOT / "docs" / "img"


def _pictures_module():
    spec = importlib.util.spec_from_file_location("docs_pictures", ROOT / "docs" / "pictures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_picture_in_docs_img_has_a_command_and_every_command_a_picture():
    pictures = _pictures_module().PICTURES
    on_disk = {p.name for p in IMG.iterdir() if p.suffix in (".png", ".svg")}
    assert on_disk == set(pictures), (on_disk ^ set(pictures))


def test_every_picture_the_docs_show_is_in_docs_img_and_recorded():
    shown = {m for md in (ROOT / "docs").glob("*.md") for m in re.findall(r"\]\(img/([^)]+)\)", md.read_text())}
    assert shown <= {p.name for p in IMG.iterdir()}, shown - {p.name for p in IMG.iterdir()}
    record = (ROOT / "docs" / "pictures.md").read_text()
    rows = {line.split("|")[1].strip() for line in record.splitlines() if line.startswith("| ") and "---" not in line}
    assert shown <= rows, shown - rows
    for line in record.splitlines():
        if line.split("|")[1:2] and line.split("|")[1].strip() in shown:
            date, machine, commit = (c.strip() for c in line.strip("|").split("|")[2:5])
            assert re.fullmatch(r"\d{4}-\d\d-\d\d", date) and machine and re.match(r"[0-9a-f]{7}", commit), line


def test_the_script_redraws_pictures_and_records_them(tmp_path):
    module = _pictures_module()
    img = tmp_path / "img"
    img.mkdir()
    assert module.main(["architecture", "fap_preview.png", "--img", str(img), "--work", str(tmp_path / "work")]) == 0
    assert (img / "architecture.svg").read_text().startswith("<")
    assert (img / "fap_preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    record = (tmp_path / "pictures.md").read_text()
    assert "| architecture.svg | python docs/architecture.py |" in record and "| fap_preview.png |" in record
