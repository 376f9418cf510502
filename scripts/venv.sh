# Sourced by the entry scripts: create (or reuse) a virtual environment and
# install the project into it. Usage: . scripts/venv.sh DIR EXTRAS
set -eu
venv_dir=$1
extras=$2
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
python=${PYTHON:-python3.11}
command -v "$python" >/dev/null 2>&1 || python=python3
if [ ! -x "$venv_dir/bin/python" ]; then
    "$python" -m venv "$venv_dir"
fi
stamp="$venv_dir/.installed"
# Reinstall when the project's packaging or its C sources changed.
digest=$(cat "$root/pyproject.toml" "$root/setup.py" $(find "$root/src" -name "*.c" -o -name "*.h" | sort) 2>/dev/null | sha256sum | cut -c1-16)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$digest" ]; then
    "$venv_dir/bin/python" -m pip install -q --upgrade pip >/dev/null
    if [ -n "$extras" ]; then target="$root[$extras]"; else target="$root"; fi
    "$venv_dir/bin/python" -m pip install -q -e "$target"
    echo "$digest" >"$stamp"
fi
export PATH="$venv_dir/bin:$PATH"
