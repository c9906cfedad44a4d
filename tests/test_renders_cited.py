"""renders/ holds only what the documents cite, and the documents cite only what is there.

A document is README.md, CHANGELOG.md, training/README.md, examples/README.md, docs/**/*.md or
a README.md under renders/. It names a file under renders/ by the file's path, or by a folder
above it (``renders/learning/fig11/`` covers the figures in it; ``renders/`` and
``renders/learning/`` themselves are too broad to count), or, in a README under renders/, by a
path relative to that README's folder. Every ``renders/...`` name a document gives must exist:
as a path, as a glob (``renders/benchmark/fault-*.md``) that matches, or as the stem of files
(``renders/physics/before_after`` for ``before_after.md`` and ``.json``).
"""

from __future__ import annotations

import glob
import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RENDERS = ROOT / "renders"
#: Folders whose mention does not cite what is under them.
TOO_BROAD = {"renders", "renders/learning"}
NAME = re.compile(r"renders/[A-Za-z0-9_.+\-/*]*")


def documents() -> list[Path]:
    fixed = [ROOT / p for p in ("README.md", "CHANGELOG.md", "training/README.md")]
    fixed.append(ROOT / "examples" / "README.md")
    found = sorted((ROOT / "docs").rglob("*.md")) + sorted(RENDERS.rglob("README.md"))
    return [p for p in fixed + found if p.is_file()]


def _names(text: str) -> list[str]:
    return [m.group(0).rstrip(".,:;/") for m in NAME.finditer(text)]


def _resolve(name: str) -> list[str]:
    """The repository paths a name stands for ([] if none exists)."""
    if "*" in name:
        pattern = str(ROOT / name)
    elif (ROOT / name).exists():
        return [name]
    else:
        pattern = glob.escape(str(ROOT / name)) + ".*"
    return sorted(str(Path(p).relative_to(ROOT)) for p in glob.glob(pattern))


def cited_paths() -> set[str]:
    cited: set[str] = set()
    for doc in documents():
        text = doc.read_text(encoding="utf-8")
        for name in _names(text):
            cited.update(_resolve(name))
        if RENDERS in doc.parents:
            folder = doc.parent.relative_to(ROOT)
            cited.add(str(doc.relative_to(ROOT)))
            for rel in re.findall(r"[`(\[]([A-Za-z0-9_.+\-/]+)", text):
                path = os.path.normpath(folder / rel)
                if (ROOT / path).exists() and path.startswith("renders"):
                    cited.add(path)
    return cited


def is_cited(path: str, cited: set[str]) -> bool:
    if path in cited:
        return True
    folder = Path(path).parent
    while str(folder) not in TOO_BROAD and str(folder) != ".":
        if str(folder) in cited:
            return True
        folder = folder.parent
    return False


def test_every_render_is_cited_by_a_document() -> None:
    cited = cited_paths()
    files = [str(p.relative_to(ROOT)) for p in RENDERS.rglob("*") if p.is_file()]
    assert files
    uncited = sorted(f for f in files if not is_cited(f, cited))
    assert not uncited, f"{len(uncited)} files under renders/ no document cites: {uncited[:20]}"


def test_every_renders_name_in_a_document_exists() -> None:
    missing = [
        f"{doc.relative_to(ROOT)}: {name}"
        for doc in documents()
        for name in _names(doc.read_text(encoding="utf-8"))
        if name not in TOO_BROAD and not _resolve(name)
    ]
    assert not missing, missing


def test_a_folder_mention_covers_its_files_but_renders_itself_does_not() -> None:
    cited = {"renders/learning/fig11", "renders"}
    assert is_cited("renders/learning/fig11/fig11.png", cited)
    assert not is_cited("renders/learning/oa/oa_map.png", cited)
    assert not is_cited("renders/bench.json", {"renders"})
    assert _resolve("renders/definitely-not-there.json") == []
