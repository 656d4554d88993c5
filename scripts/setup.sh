#!/usr/bin/env bash
# Creates .venv (Python 3.11) and installs the project with every extra.
# Idempotent: a later run only checks, and repairs a .venv that an interrupted run left
# half-built (no working interpreter, no pip, missing packages, an old pyproject.toml).
# Used by scripts/app.sh, scripts/test.sh and .ci/run.
#
# Why Python 3.11: pyproject.toml pins requires-python >=3.11,<3.12 because the pinned
# mujoco==4.0.1 and pin==4.1.0 wheels are the ones served for CPython 3.11 here
# (mujoco 4.1 has no 3.11 wheels). Set PYTHON=/path/to/python3.11 to choose one.
set -euo pipefail
cd "$(dirname "$0")/.."

say() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] error: %s\n' "$*" >&2; exit 1; }

is_py311() { "$1" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' >/dev/null 2>&1; }

# Prints the Python 3.11 to use; fails (printing nothing) when there is none.
find_python() {
  local cand
  if [ -n "${PYTHON:-}" ]; then
    is_py311 "$PYTHON" && command -v "$PYTHON"
    return
  fi
  for cand in python3.11 python3 /usr/bin/python3.11 /usr/bin/python3; do
    if command -v "$cand" >/dev/null 2>&1 && is_py311 "$cand"; then
      command -v "$cand"; return 0
    fi
  done
  return 1
}
version_of() { "$1" --version 2>&1 | head -n 1 || true; }

# Top-level modules that a complete install provides (checked without importing them).
MODULES="estimator app benchmarks testsupport numpy pinocchio nlopt mujoco viser rerun trimesh matplotlib \
tqdm pytest hypothesis scipy playwright"
venv_complete() {
  [ -x .venv/bin/python ] && is_py311 .venv/bin/python || return 1
  .venv/bin/python - "$PWD" $MODULES <<'EOF' >/dev/null 2>&1
import importlib.util, pathlib, sys
root = pathlib.Path(sys.argv[1]).resolve()
missing = [m for m in sys.argv[2:] if importlib.util.find_spec(m) is None]
# The editable install must point at this checkout, not at another clone.
spec = importlib.util.find_spec("estimator")
ok = not missing and spec is not None and pathlib.Path(spec.origin).resolve().is_relative_to(root)
sys.exit(0 if ok else 1)
EOF
}

stamp=.venv/.torque-contact-installed
want="$(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && venv_complete; then
  exit 0
fi

if [ -d .venv ]; then
  if [ -x .venv/bin/python ] && is_py311 .venv/bin/python && .venv/bin/python -m pip --version \
      >/dev/null 2>&1; then
    say "repairing .venv (incomplete or out of date: installing the project again)"
  else
    say "removing a broken .venv (no working Python 3.11 with pip in it) and starting again"
    rm -rf .venv
  fi
fi

make_venv() {
  if ! PY="$(find_python)"; then
    if [ -n "${PYTHON:-}" ]; then
      found="PYTHON=$PYTHON ($(version_of "$PYTHON"))"
    else
      found="$(command -v python3 || echo 'no python3 on PATH') ($(version_of python3))"
    fi
    die "Python 3.11 is needed: the pinned mujoco 4.0.1 and pin 4.1.0 wheels are built for \
CPython 3.11 (pyproject.toml: >=3.11,<3.12). Found: $found. Install it (Debian/Ubuntu: \
apt-get install python3.11 python3.11-venv) or set PYTHON=/path/to/python3.11."
  fi
  "$PY" -c 'import ensurepip, venv' >/dev/null 2>&1 || die "$PY has no venv/ensurepip module. \
Install it: apt-get install python3.11-venv (Debian/Ubuntu; 'sudo' if you are not root)."
  say "setting up .venv with $PY (first run, about a minute)"
  "$PY" -m venv .venv || { rm -rf .venv; die "python -m venv failed (see above)"; }
}

[ -d .venv ] || make_venv

install_project() {
  rm -f "$stamp"
  say "installing the project and its pinned dependencies into .venv"
  .venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip &&
    .venv/bin/python -m pip install -q --disable-pip-version-check -e ".[all]"
}

if ! install_project || ! venv_complete; then
  # pip trusts its own records: files deleted under a package it thinks is installed stay
  # missing. Start again from an empty .venv once.
  say "the repaired .venv is still incomplete: making it again from scratch"
  rm -rf .venv
  make_venv
  install_project || die "pip install failed (see pip's messages above)"
  venv_complete || die ".venv is still incomplete after pip install (see pip's messages above)"
fi
echo "$want" > "$stamp"
say ".venv ready"
