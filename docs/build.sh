#!/usr/bin/env bash
# Build folmi's API reference (docs/api, Sphinx + numpydoc) with warnings as errors.
#   bash docs/build.sh [OUTDIR]      (default: build/api-html, ignored by git)
# Needs the docs extra: pip install -e '.[docs]'
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
out="${1:-$here/../build/api-html}"
exec python -m sphinx -W --keep-going -b html "$here/api" "$out"
