"""Write docs/formats.md: the schema tables in pwb/schema.py, then the hand-written guide to
bringing your own object (docs/formats_own_object.md). Run after changing either."""

from pathlib import Path

from pwb.schema import markdown

ROOT = Path(__file__).resolve().parents[1]
OWN_OBJECT = ROOT / "docs" / "formats_own_object.md"


def formats_markdown() -> str:
    """The whole of docs/formats.md."""
    return markdown() + "\n\n" + OWN_OBJECT.read_text()


if __name__ == "__main__":
    out = ROOT / "docs" / "formats.md"
    out.write_text(formats_markdown())
    print(f"wrote {out}")
