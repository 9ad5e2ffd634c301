#!/usr/bin/env bash
# Makes the first `python3` on PATH import the tangle module built in BUILD_DIR/python (a .pth
# file in its site-packages, like an editable install: a rebuild is picked up). The module is
# built against Debian's /usr/bin/python3; another CPython of the same minor version (e.g. a
# pyenv 3.11) shares its ABI, and if it lacks numpy it also gets Debian's dist-packages (after
# its own). Called by tools/setup.sh.
#   usage: tools/install_python.sh BUILD_DIR
set -euo pipefail
build_dir="$(cd "$1" && pwd)"
pkg="$build_dir/python"
if ! ls "$pkg"/tangle/_core*.so >/dev/null 2>&1; then
  echo "setup: the Python module was not built (pybind11 missing?); skipping its installation" >&2
  exit 0
fi
py="$(command -v python3 || true)"
[ -n "$py" ] || { echo "setup: no python3 on PATH; the module is in $pkg" >&2; exit 0; }
built_for="$(/usr/bin/python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
version="$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
if [ "$version" != "$built_for" ]; then
  echo "setup: python3 on PATH ($py) is $version, the module is built for /usr/bin/python3" \
       "$built_for: use /usr/bin/python3, or PYTHONPATH=$pkg with a $built_for" >&2
  py=/usr/bin/python3
fi
# The first site-packages folder we may write to (root: the system's; else the user's).
site_dir="$("$py" - <<'PY'
import os, site
for d in site.getsitepackages() + [site.getusersitepackages()]:
    parent = d
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if os.access(parent, os.W_OK):
        print(d)
        break
PY
)"
[ -n "$site_dir" ] || { echo "setup: no writable site-packages for $py" >&2; exit 1; }
mkdir -p "$site_dir"
echo "$pkg" > "$site_dir/tangle.pth"
rm -f "$site_dir/tangle-debian-numpy.pth"
if ! "$py" -c 'import numpy' 2>/dev/null; then
  echo "/usr/lib/python3/dist-packages" > "$site_dir/tangle-debian-numpy.pth"
fi
if (cd / && "$py" -c 'import tangle, numpy') >/dev/null; then
  echo "setup: python3 ($py) imports tangle from $pkg (via $site_dir/tangle.pth)"
else
  echo "setup: error: $py cannot import tangle after installing $site_dir/tangle.pth" >&2
  exit 1
fi
