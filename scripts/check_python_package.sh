#!/usr/bin/env bash
# Checks the Python package installed into .venv by scripts/setup.sh, as a user meets it: the
# README's quick-start lines work from another folder (so the source tree is not what is
# imported), the package comes from .venv, and its version is `facetween --version`'s.
#   bash scripts/check_python_package.sh [BUILD_DIR]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-${FACETWEEN_BUILD_DIR:-$root/build}}"
venv_python="$root/.venv/bin/python"
[ -x "$venv_python" ] || { echo "check: error: $venv_python missing (run scripts/setup.sh)" >&2; exit 1; }
cli_version=$("$build/bin/facetween" --version | awk '{print $2}')
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp"
"$venv_python" -c "import facetween"
"$venv_python" - "$root" "$cli_version" <<'PY'
import importlib.metadata, sys
from pathlib import Path
import facetween as ft
root, cli_version = Path(sys.argv[1]), sys.argv[2]
where = Path(ft.__file__).resolve()
assert (root / ".venv") in where.parents, f"facetween imported from {where}, not .venv"
assert ft.__version__ == cli_version == importlib.metadata.version("facetween"), \
    (ft.__version__, cli_version, importlib.metadata.version("facetween"))
assert "Pipeline" in ft.__doc__ and ft.Pipeline.prepare.__doc__
print(f"check: facetween {ft.__version__} from {where.parent}: import, version and docs ok")
PY
# The README's Python quick start, as written (from the clone, as it says).
cd "$root"
awk '/<!-- python quick start/{f=1; next} f && /^```python/{g=1; next} g && /^```/{exit} g' README.md >"$tmp/quick_start.py"
[ -s "$tmp/quick_start.py" ] || { echo "check: error: no Python quick start in README.md" >&2; exit 1; }
"$venv_python" "$tmp/quick_start.py"
[ -f out/python/report.json ] || { echo "check: error: the quick start wrote no out/python/report.json" >&2; exit 1; }
echo "check: the README's Python quick start ran"
