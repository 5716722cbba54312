"""Write docs/formats.md from the schema tables in pwb/schema.py (run after changing them)."""

from pathlib import Path

from pwb.schema import markdown

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    out = ROOT / "docs" / "formats.md"
    out.write_text(markdown() + "\n")
    print(f"wrote {out}")
