"""``python -m codegen``: rewrite every generated file (see :mod:`codegen`)."""
from . import files

for path, text in files().items():
    path.write_text(text)
    print(f"wrote {path}")
